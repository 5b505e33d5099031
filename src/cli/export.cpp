// pkmx export: being written (see its issue); registers the subcommand so the CLI builds meanwhile.
#include "common.hpp"

namespace pkmx::cli {

Runner add_export(CLI::App& app) {
  app.add_subcommand("export", "(not yet available)");
  return [] { throw std::runtime_error("pkmx export is not available in this build"); return kExitFailure; };
}

}  // namespace pkmx::cli
