// pkmx: a thin dispatcher over the subcommands; each lives in its own file.
#include <cstdio>
#include <iostream>
#include <map>

#include "common.hpp"
#include "job/job.hpp"
#include "pkmx/version.hpp"

namespace pkmx::cli {

std::array<double, 3> parse_triple(const std::string& option, const std::string& text) {
  std::array<double, 3> out{};
  std::size_t pos = 0;
  for (int k = 0; k < 3; ++k) {
    const std::size_t end = text.find(',', pos);
    const std::string item = text.substr(pos, end == std::string::npos ? std::string::npos : end - pos);
    std::size_t used = 0;
    double value = 0.0;
    try {
      value = std::stod(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    const bool last = k == 2;
    if (item.empty() || used != item.size() || !std::isfinite(value) || (last != (end == std::string::npos))) {
      throw UsageError(option + ": expected three comma-separated numbers such as 0.1,-0.2,0.3, got '" + text + "'");
    }
    out[static_cast<std::size_t>(k)] = value;
    pos = end + 1;
  }
  return out;
}

}  // namespace pkmx::cli

int main(int argc, char** argv) {
  using namespace pkmx::cli;
  CLI::App app{"pkmx: design-space explorer for planar 3RRR parallel manipulators and their "
               "kinematically redundant (P)RRR variants"};
  app.set_version_flag("--version", std::string("pkmx ") + pkmx::kVersion);
  app.require_subcommand(1);
  std::map<CLI::App*, Runner> runners;
  const auto add = [&](auto adder) {
    Runner r = adder(app);
    runners[app.get_subcommands({}).back()] = std::move(r);
  };
  add(add_inspect);
  add(add_explore);
  add(add_summary);
  add(add_merge);
  add(add_workspace);
  add(add_export);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : kExitBadInput;
  }
  try {
    for (auto& [sub, run] : runners) {
      if (sub->parsed()) return run();
    }
  } catch (const pkmx::JobError& e) {
    std::fprintf(stderr, "pkmx: error: %s\n", e.what());
    return kExitBadInput;
  } catch (const UsageError& e) {
    std::fprintf(stderr, "pkmx: error: %s\n", e.what());
    return kExitBadInput;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pkmx: error: %s\n", e.what());
    return kExitFailure;
  }
  return kExitFailure;
}
