#include "geometry/metrics.hpp"

#include "geometry/workspace.hpp"

namespace pkmx::geometry {

WorkspaceMetrics workspace_metrics(const Design& design, double phi, std::span<const Pose> samples, WorkingMode mode,
                                   const SingularityFreeOptions& options) {
  WorkspaceMetrics m;
  m.phi = phi;
  const Workspace ws = constant_orientation_workspace(design, phi);
  m.area = ws.area();
  m.components = ws.component_count();
  m.holes = ws.hole_count();
  m.arcs = static_cast<std::int32_t>(ws.arc_count());
  const Containment c = trajectory_containment(design, samples);
  m.trajectory_inside = c.inside;
  m.first_outside = c.first_outside;
  m.min_clearance = samples.empty() ? m.min_clearance : c.min_clearance;
  if (!samples.empty()) {
    SingularityFreeOptions o = options;
    o.classify_all = false;
    const Pose& start = samples.front();
    const SingularityFreeRegion r = singularity_free_region(design, ws, phi, {start.x(), start.y()}, mode, o);
    m.singularity_free_area = r.area;
    m.singularity_free_error = r.error_bound;
    m.grid_cell = r.cell;
  }
  return m;
}

}  // namespace pkmx::geometry
