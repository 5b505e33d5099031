// pkmx summary: the best design of each study of an explore output.
#include <cmath>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>

#include "app.hpp"
#include "common.hpp"
#include "storage/results.hpp"

namespace pkmx::cli {
namespace {

struct SummaryOptions {
  std::string file;
  bool json = false;
};

}  // namespace

nlohmann::ordered_json summary_json(const std::filesystem::path& file) {
  nlohmann::ordered_json list = nlohmann::ordered_json::array();
  for (const StudySummary& s : read_summary(file)) {
    const bool any = s.best_index.has_value();
    nlohmann::ordered_json j = {
        {"study", s.name},
        {"index", any ? nlohmann::ordered_json(*s.best_index) : nlohmann::ordered_json()},
        {"offsets", any ? nlohmann::ordered_json(s.offsets) : nlohmann::ordered_json()},
        {"mode", any ? nlohmann::ordered_json(s.mode) : nlohmann::ordered_json()},
        {"max_torque", any ? nlohmann::ordered_json(s.max_torque) : nlohmann::ordered_json()},
        {"min_type2_margin", any ? nlohmann::ordered_json(s.min_type2_margin) : nlohmann::ordered_json()},
        {"feasible_count", s.feasible_count},
        {"total_count", s.total_count},
    };
    list.push_back(j);
  }
  return list;
}

namespace {

int run_summary(const SummaryOptions& o) {
  if (o.json) {
    std::cout << summary_json(o.file).dump(2) << "\n";
    return kExitOk;
  }
  const std::vector<StudySummary> studies = read_summary(o.file);
  bool any_reference = false;
  for (const StudySummary& s : studies) any_reference |= s.reference_max_torque.has_value();
  std::printf("%-16s %9s %9s %9s  %-4s %11s %s %9s %9s  %-14s %s\n", "study", "s1 [m]", "s2 [m]", "s3 [m]", "mode",
              "peak [N m]", any_reference ? "  ref [N m]" : "", "min m1", "min m2", "feasible", "lengths l1/l2 [m]");
  for (const StudySummary& s : studies) {
    char feasible[32];
    std::snprintf(feasible, sizeof feasible, "%llu/%llu", static_cast<unsigned long long>(s.feasible_count),
                  static_cast<unsigned long long>(s.total_count));
    char ref[24] = "";
    if (any_reference) {
      if (s.reference_max_torque) {
        std::snprintf(ref, sizeof ref, " %10.2f", *s.reference_max_torque);
      } else {
        std::snprintf(ref, sizeof ref, " %10s", "-");
      }
    }
    if (!s.best_index) {
      std::printf("%-16s %9s %9s %9s  %-4s %11s%s %9s %9s  %-14s (no feasible design)\n", s.name.c_str(), "-", "-", "-",
                  "-", "-", ref, "-", "-", feasible);
      continue;
    }
    std::printf("%-16s %9.3f %9.3f %9.3f  %-4s %11.3f%s %9.4f %9.4f  %-14s %.3g,%.3g,%.3g / %.3g,%.3g,%.3g\n",
                s.name.c_str(), s.offsets[0], s.offsets[1], s.offsets[2], s.mode.c_str(), s.max_torque, ref,
                s.min_type1_margin, s.min_type2_margin, feasible, s.crank_length[0], s.crank_length[1],
                s.crank_length[2], s.coupler_length[0], s.coupler_length[1], s.coupler_length[2]);
  }
  return kExitOk;
}

}  // namespace

Runner add_summary(CLI::App& app) {
  auto o = std::make_shared<SummaryOptions>();
  CLI::App* sub = app.add_subcommand("summary", "Print the best feasible design of each study of an explore output");
  sub->add_option("file", o->file, "Output of pkmx explore (.h5)")->required()->check(CLI::ExistingFile);
  sub->add_flag("--json", o->json, "Print a JSON list, one object per study in the job's order");
  return [o] { return run_summary(*o); };
}

}  // namespace pkmx::cli
