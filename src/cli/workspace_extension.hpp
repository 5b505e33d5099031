#pragma once
// Exact workspace metrics per design point for studies with `workspace = true`: the adapter
// between the engine's DesignExtension and pkmx_geometry (the CLI is where the layers meet).
#include "engine/explore.hpp"

namespace pkmx::cli {

class WorkspaceExtension : public DesignExtension {
 public:
  WorkspaceExtension();
  const std::vector<ExtraColumn>& columns() const override { return columns_; }
  bool enabled(const StudySpec& study) const override { return study.workspace; }
  void evaluate(const Design& design, const SampledTrajectory& trajectory, const StudySpec& study,
                const DesignMetrics& metrics, double* out) const override;
  void best_detail(const Design& design, const SampledTrajectory& trajectory, BestDesign& best) const override;

 private:
  std::vector<ExtraColumn> columns_;
};

}  // namespace pkmx::cli
