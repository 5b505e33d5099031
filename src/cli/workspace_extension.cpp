#include "workspace_extension.hpp"

#include <limits>

#include "geometry/singularity_free.hpp"
#include "geometry/workspace.hpp"

namespace pkmx::cli {

WorkspaceExtension::WorkspaceExtension()
    : columns_{
          {"workspace_area", "m^2", "exact area of the constant-orientation workspace at the trajectory's start orientation"},
          {"workspace_area_end", "m^2", "exact area of the constant-orientation workspace at the trajectory's end orientation"},
          {"workspace_components", "1", "connected components of the workspace at the start orientation (whole number)"},
          {"workspace_holes", "1", "holes of the workspace at the start orientation (whole number)"},
          {"singularity_free_area", "m^2",
           "area of the part of the start-orientation workspace connected to the trajectory's start that is free of "
           "Type I/II singularities (margins at or above the study's limits) in the kept mode (grid estimate)"},
          {"singularity_free_error", "m^2", "error bound of singularity_free_area (h^2 x boundary cells)"},
      } {}

void WorkspaceExtension::evaluate(const Design& design, const SampledTrajectory& trajectory, const StudySpec& study,
                                  const DesignMetrics& metrics, double* out) const {
  geometry::SingularityFreeOptions options;
  options.min_type1_margin = study.limits.min_type1_margin;
  options.min_type2_margin = study.limits.min_type2_margin;
  options.resolution = study.workspace_resolution;
  const double phi0 = trajectory.p.empty() ? 0.0 : trajectory.p.front().z();
  // The parts of geometry::workspace_metrics these columns use, by the same calls (so the same
  // bits): the workspace at phi0 and the singularity-free region of the start. The trajectory
  // containment it also computes (an IK-like test per sample) is not stored here, so it is
  // skipped: it was about a sixth of the paper job's time.
  const geometry::Workspace ws = geometry::constant_orientation_workspace(design, phi0);
  out[0] = ws.area();
  out[1] = trajectory.p.empty() ? ws.area()
                                : geometry::constant_orientation_workspace(design, trajectory.p.back().z()).area();
  out[2] = ws.component_count();
  out[3] = ws.hole_count();
  out[4] = std::numeric_limits<double>::quiet_NaN();
  out[5] = std::numeric_limits<double>::quiet_NaN();
  if (!trajectory.p.empty()) {
    options.classify_all = false;
    const Pose& start = trajectory.p.front();
    const geometry::SingularityFreeRegion r = geometry::singularity_free_region(
        design, ws, phi0, {start.x(), start.y()}, WorkingMode{metrics.mode}, options);
    out[4] = r.area;
    out[5] = r.error_bound;
  }
}

void WorkspaceExtension::best_detail(const Design& design, const SampledTrajectory& trajectory, BestDesign& best) const {
  best.arcs_phi = trajectory.p.empty() ? 0.0 : trajectory.p.front().z();
  best.arcs.clear();
  for (const geometry::Arc& a : geometry::constant_orientation_workspace(design, best.arcs_phi).arcs()) {
    best.arcs.insert(best.arcs.end(), {a.cx, a.cy, a.r, a.start, a.end});
  }
}

}  // namespace pkmx::cli
