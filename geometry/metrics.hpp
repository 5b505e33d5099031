#pragma once
/// @file metrics.hpp
/// Workspace metrics of one design point, plain doubles: the entry point for batch runs (one
/// call per design point, no CGAL type in sight, nothing shared between calls).

#include <cstdint>
#include <limits>
#include <span>

#include "core/model.hpp"
#include "core/types.hpp"
#include "geometry/singularity_free.hpp"

namespace pkmx::geometry {

struct WorkspaceMetrics {
  double phi = 0.0;    ///< rad, the orientation of the constant-orientation workspace
  double area = 0.0;   ///< m^2, exact area of the workspace at phi
  std::int32_t components = 0;
  std::int32_t holes = 0;
  std::int32_t arcs = 0;
  /// Every trajectory sample lies in the workspace at its own orientation (= the IK reaches it).
  bool trajectory_inside = false;
  std::int64_t first_outside = -1;  ///< first sample outside, -1 if none
  double min_clearance = std::numeric_limits<double>::quiet_NaN();  ///< m, see Containment
  /// m^2: area of the singularity-free region of the first sample's (x, y) at phi in the given
  /// mode (0 when that point is outside the workspace or not free); NaN without samples.
  double singularity_free_area = std::numeric_limits<double>::quiet_NaN();
  double singularity_free_error = std::numeric_limits<double>::quiet_NaN();  ///< m^2, its error bound
  double grid_cell = std::numeric_limits<double>::quiet_NaN();               ///< m, the grid's cell side
};

/// The workspace metrics of `design` at orientation phi for the trajectory `samples` (poses, the
/// first is the start), in working mode `mode`, with singularity limits and grid resolution
/// from `options` (options.classify_all is ignored). Usually phi = samples.front().z().
WorkspaceMetrics workspace_metrics(const Design& design, double phi, std::span<const Pose> samples, WorkingMode mode,
                                   const SingularityFreeOptions& options = {});

}  // namespace pkmx::geometry
