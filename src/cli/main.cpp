// pkmx: a thin dispatcher over the subcommands; each lives in its own file.
#include <cstdio>
#include <iostream>
#include <map>
#if defined(__GLIBC__)  // set by the C library headers above
#include <malloc.h>
#endif

#include "common.hpp"
#include "job/job.hpp"
#include "pkmx/version.hpp"
#include "core/pose_kernel.hpp"
#include "core/trajectory.hpp"
#include "storage/h5.hpp"
#include "storage/interrupt.hpp"

int main(int argc, char** argv) {
  using namespace pkmx::cli;
#if defined(__GLIBC__)
  // Keep freed memory for reuse instead of handing it back to the kernel: the big buffers of a
  // run (leg tables, result blocks, singularity fields, HDF5 chunks) are allocated and freed
  // over and over, and with glibc's defaults each one is a fresh mmap whose pages fault in
  // again (about a tenth of the paper job's CPU time; docs/performance.md). The process then
  // keeps its peak heap until it exits, which a one-shot command can afford.
  mallopt(M_MMAP_THRESHOLD, 256 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
#endif
  CLI::App app{"pkmx: design-space explorer for planar 3RRR parallel manipulators and their "
               "kinematically redundant (P)RRR variants"};
  // The version, and the SIMD target the kernels dispatch to on this CPU (docs/performance.md).
  app.set_version_flag("--version", [] {
    return std::string("pkmx ") + pkmx::kVersion + " (SIMD: " + pkmx::pose_kernel::dispatch_target_name() + ")";
  });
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
  add(add_optimise);
  add(add_simulate);
  for (CLI::App* sub : app.get_subcommands({})) sub->footer(kExitCodesHelp);
  app.footer(kExitCodesHelp);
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
  } catch (const pkmx::TrajectoryFileError& e) {
    // A CSV trajectory that is missing, malformed or beyond the limits: bad input.
    std::fprintf(stderr, "pkmx: error: %s\n", e.what());
    return kExitBadInput;
  } catch (const pkmx::Interrupted& e) {
    // merge, export (storage/interrupt.hpp): stopped at an interruption point, and the unwinding
    // removed whatever was half written.
    std::fprintf(stderr, "pkmx: interrupted by signal %d; nothing written\n", e.signal());
    return 128 + e.signal();
  } catch (const pkmx::h5::InputError& e) {
    // A damaged or unsuitable input file (missing, not HDF5, truncated, bad checksum).
    std::fprintf(stderr, "pkmx: error: %s\n", e.what());
    return kExitBadInput;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pkmx: error: %s\n", e.what());
    return kExitFailure;
  }
  return kExitFailure;
}
