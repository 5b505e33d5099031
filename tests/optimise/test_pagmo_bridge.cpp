// pagmo's door (src/optimise/pagmo_bridge.hpp): the unit that owns pagmo objects allocates
// Eigen storage as libpagmo does, and it is the only unit that includes pagmo.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "optimise/pagmo_bridge.hpp"

namespace {

using pkmx::opt::pagmo_bridge::Algorithm;
using pkmx::opt::pagmo_bridge::Evolution;
using pkmx::opt::pagmo_bridge::Fitness;

// The rule CMake read for libpagmo (cmake/PagmoEigenRule.cmake) against the rule the bridge
// unit was compiled with. A unit built with -march=native (alignment 32 or 64) or with
// AddressSanitizer (malloc "not aligned") differs here, and would free libpagmo's Eigen blocks
// through Eigen's handmade allocator.
TEST(PagmoBridge, EigenAllocationRuleIsLibpagmos) {
  const auto rule = pkmx::opt::pagmo_bridge::eigen_rule();
  EXPECT_EQ(rule.malloc_already_aligned, PKMX_PAGMO_EIGEN_MALLOC_ALREADY_ALIGNED != 0);
  EXPECT_EQ(rule.max_align_bytes, PKMX_PAGMO_EIGEN_ALIGN_BYTES);
}

struct Sphere final : Fitness {
  int calls = 0;
  std::vector<double> fitness(const std::vector<double>& x) override {
    ++calls;
    double s = 0.0;
    for (double v : x) s += (v - 0.25) * (v - 0.25);
    return {s};
  }
  std::vector<double> batch_fitness(const std::vector<double>& xs) override {
    std::vector<double> f;
    for (std::size_t i = 0; i < xs.size(); i += 3) {
      const auto one = fitness({xs.begin() + static_cast<std::ptrdiff_t>(i), xs.begin() + static_cast<std::ptrdiff_t>(i + 3)});
      f.push_back(one[0]);
    }
    return f;
  }
};

// cmaes and xnes keep Eigen members that libpagmo allocates in evolve() and this unit's inline
// destructors free: under AddressSanitizer (scripts/test-sanitize) a mismatch is a report here.
TEST(PagmoBridge, EigenHoldingAlgorithmsEvolveAndFreeCleanly) {
  for (Algorithm a : {Algorithm::cmaes, Algorithm::xnes}) {
    Sphere sphere;
    double first_best = 0.0, last_best = 0.0;
    {
      Evolution evolution(a, 7u, 12, {-1.0, -1.0, -1.0}, {1.0, 1.0, 1.0}, 1, sphere);
      for (int i = 0; i < 12; ++i) {
        const std::vector<double> x{-0.9 + 0.15 * i, 0.8 - 0.1 * i, 0.05 * i};
        evolution.push_back(x, sphere.fitness(x));
      }
      auto best = [&] {
        double b = evolution.fs()[0][0];
        for (const auto& f : evolution.fs()) b = std::min(b, f[0]);
        return b;
      };
      first_best = best();
      for (int g = 0; g < 40; ++g) evolution.evolve();
      last_best = best();
      EXPECT_EQ(evolution.xs().size(), 12u);
    }
    EXPECT_LT(last_best, 0.1 * first_best) << static_cast<int>(a);
    EXPECT_GT(sphere.calls, 12 * 40);
  }
}

// No other unit may construct or destroy pagmo objects: nothing outside the bridge includes pagmo.
TEST(PagmoBridge, OnlyTheBridgeIncludesPagmo) {
  const std::filesystem::path root(PKMX_SOURCE_DIR);
  const std::string angled = std::string("#include <") + "pagmo/", quoted = std::string("#include \"") + "pagmo/";
  int scanned = 0;
  for (const char* dir : {"src", "storage", "geometry", "python", "tests"}) {
    if (!std::filesystem::exists(root / dir)) continue;
    for (const auto& entry : std::filesystem::recursive_directory_iterator(root / dir)) {
      const auto ext = entry.path().extension();
      if (!entry.is_regular_file() || (ext != ".cpp" && ext != ".hpp" && ext != ".hxx" && ext != ".h")) continue;
      ++scanned;
      std::ifstream in(entry.path());
      const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
      const bool includes = text.find(angled) != std::string::npos || text.find(quoted) != std::string::npos;
      if (entry.path().filename() == "pagmo_bridge.cpp") {
        EXPECT_TRUE(includes);
      } else {
        EXPECT_FALSE(includes) << entry.path().lexically_relative(root) << " includes pagmo: go through optimise/pagmo_bridge.hpp";
      }
    }
  }
  EXPECT_GT(scanned, 50);
}

}  // namespace
