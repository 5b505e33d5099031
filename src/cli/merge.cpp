// pkmx merge: shard files of one job into the file a single run writes.
#include <cstdio>

#include "common.hpp"
#include "optimise_app.hpp"
#include "storage/interrupt.hpp"
#include "storage/merge.hpp"
#include "storage/optimise_output.hpp"

namespace pkmx::cli {
namespace {

struct MergeOptions {
  std::vector<std::string> shards;
  std::string out;
  bool quiet = false;
};

int run_merge(const MergeOptions& o) {
  // SIGINT/SIGTERM: Interrupted at the next write, the partial output removed, exit 128 + signal.
  const StopOnSignals stop;
  std::vector<std::filesystem::path> paths(o.shards.begin(), o.shards.end());
  // Optimise shards (pkmx optimise --shard) merge by restarts; all files must be of one kind.
  std::size_t optimise = 0;
  for (const auto& p : paths) optimise += is_optimise_file(p) ? 1 : 0;
  if (optimise > 0) {
    if (optimise != paths.size()) {
      std::fprintf(stderr, "pkmx: error: merge: expected shards of one kind, got %zu optimise and %zu other files\n",
                   optimise, paths.size() - optimise);
      return kExitBadInput;
    }
    try {
      app::merge_optimise(paths, o.out);
    } catch (const app::OptimiseUsageError& e) {
      std::fprintf(stderr, "pkmx: error: %s\n", e.what());
      return kExitBadInput;
    }
    if (!o.quiet) std::fprintf(stderr, "pkmx: merged %zu optimise shards into %s\n", paths.size(), o.out.c_str());
    return kExitOk;
  }
  try {
    merge_shards(paths, o.out);
  } catch (const MergeError& e) {
    std::fprintf(stderr, "pkmx: error: %s\n", e.what());
    return kExitBadInput;
  }
  if (!o.quiet) std::fprintf(stderr, "pkmx: merged %zu shards into %s\n", paths.size(), o.out.c_str());
  return kExitOk;
}

}  // namespace

Runner add_merge(CLI::App& app) {
  auto o = std::make_shared<MergeOptions>();
  CLI::App* sub = app.add_subcommand("merge", "Merge the shard files of one job (pkmx explore --shard or pkmx optimise --shard) into one file");
  sub->add_option("shards", o->shards, "Shard files (DIR/shard-*-of-N.h5 or DIR/optimise-*-of-N.h5)")->required();
  sub->add_option("-o,--output", o->out, "Merged output file")->required();
  sub->add_flag("-q,--quiet", o->quiet, "No closing line");
  return [o] { return run_merge(*o); };
}

}  // namespace pkmx::cli
