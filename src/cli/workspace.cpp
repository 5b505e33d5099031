// pkmx workspace: being written (see its issue); registers the subcommand so the CLI builds meanwhile.
#include "common.hpp"

namespace pkmx::cli {

Runner add_workspace(CLI::App& app) {
  app.add_subcommand("workspace", "(not yet available)");
  return [] { throw std::runtime_error("pkmx workspace is not available in this build"); return kExitFailure; };
}

}  // namespace pkmx::cli
