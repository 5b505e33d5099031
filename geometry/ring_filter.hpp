#pragma once
/// @file ring_filter.hpp
/// Internal to pkmx_geometry: the filtered route of Workspace::intersection_of (ring_filter.cpp)
/// and the plain-double post-processing shared with the exact route (canonical order, bounding
/// box). docs/workspace.md, "Filtered route", explains the method and its guarantees.

#include <span>
#include <vector>

#include "geometry/workspace.hpp"

namespace pkmx::geometry::detail {

/// What the filter made of a ring set: decided, or why it left it to the exact route.
enum class FilterOutcome : int {
  decided = 0,
  too_many_rings,               ///< more than three rings
  coincident_circles,           ///< two rings share a circle
  tangent_circles,              ///< crossing or not cannot be certified (tangent or nearly)
  wide_point,                   ///< a crossing point's enclosure is too wide (nearly tangent circles)
  point_on_circle,              ///< a crossing point (nearly) on a third circle
  close_points,                 ///< two crossing points on a circle closer than the angle margin
  arc_near_circle,              ///< an arc's midpoint (nearly) on another circle
  tiny_loop,                    ///< a boundary loop too small to orient by its area
  holes_of_several_components,  ///< holes with more than one component (which one holds them?)
  inconsistent,                 ///< an arrangement that does not close up (never seen; guarded)
};
inline constexpr int kFilterOutcomes = 11;

/// The intersection of `rings` (at most three, each valid: finite centre, 0 < r_outer,
/// r_inner < r_outer) from the arrangement of their circles in interval arithmetic. Returns
/// the reason, leaving `components` unspecified, when some predicate cannot be certified; the caller
/// then computes the exact set. On `decided`, `components` holds the region's loops (outer boundary
/// and holes, signed areas; not yet in canonical order, component areas not summed), every
/// arc's `circle` set, and the result is the one the exact
/// computation gives (same components, loops and arcs; end points within the certified
/// enclosures, about 1e-15 m here).
FilterOutcome filtered_ring_intersection(std::span<const Ring> rings, std::vector<Component>& components);

/// Puts loops, holes and components in the canonical order (Loop, Component in workspace.hpp)
/// and gives whole circles their canonical start (the leftmost point, start = pi).
void canonicalise(std::vector<Component>& components);

/// Grows `box` by the arc (end points and the circle's axis extremes within the sweep).
void include_arc(Box& box, const Arc& arc);

}  // namespace pkmx::geometry::detail
