#pragma once
/// @file workspace.hpp
/// Exact workspaces of the planar 3RRR with (possibly moved) base joints, paper Section 2.4
/// (Eqs. 36-41): the set of platform centres C that every leg can reach is the intersection of
/// three rings (annuli), computed exactly with CGAL as a set of circular-arc polygons.
///
/// This header hands out plain doubles and arc lists only; the CGAL types live behind a pointer
/// in geometry/workspace.cpp. The method, the area formula and the accuracy are documented in
/// docs/workspace.md.

#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <memory>
#include <span>
#include <vector>

#include "core/model.hpp"
#include "core/types.hpp"

namespace pkmx::geometry {

/// The closed annulus r_inner <= |p - centre| <= r_outer; a disk when r_inner == 0.
struct Ring {
  Vec2 centre = Vec2::Zero();
  double r_inner = 0.0;  ///< m, >= 0
  double r_outer = 1.0;  ///< m, > r_inner for a ring with an interior
};

/// Leg i's ring at platform orientation phi: the platform centre C = B_i - R(phi) cb_i can be
/// anywhere with |A_i B_i| in [|l1 - l2|, l1 + l2] (Eqs. 36-37), so C lies in the ring centred at
/// A_i - R(phi) cb_i with those radii (Eqs. 38-39). A disk when l1 = l2.
Ring leg_ring(const Leg& leg, double phi);
std::array<Ring, 3> leg_rings(const Design& design, double phi);

/// The paper's "total workspace" rings (Eqs. 40-41): centred at A_i, radii the least and
/// greatest |A_i C| over all orientations, |A_i C| in [max(0, r_min - b, b - r_max), r_max + b]
/// with b = |cb_i|. Their intersection contains every constant-orientation workspace, but
/// intersecting per leg after the union over phi makes it larger than the true union over phi
/// (the maximal workspace); see docs/workspace.md.
std::array<Ring, 3> total_workspace_rings(const Design& design);

/// Signed clearance of p in the ring, m: > 0 inside, < 0 outside, 0 on the boundary:
/// min(|p - c| - r_inner, r_outer - |p - c|) (for a disk, r_outer - |p - c|).
double ring_clearance(const Ring& ring, const Vec2& p);

/// p lies in every ring, each widened outwards by tol (m). The fast double test; it agrees with
/// Workspace::locate except within about tol of the boundary (see docs/workspace.md).
bool inside_rings(std::span<const Ring> rings, const Vec2& p, double tol = 0.0);

/// One boundary arc of a workspace: the circle of centre (cx, cy) and radius r, traversed from
/// angle `start` to angle `end` (rad, from the x axis, start in (-pi, pi]); end - start is the
/// signed sweep: > 0 counter-clockwise, < 0 clockwise, |end - start| <= 2 pi (2 pi: a whole
/// circle). The region lies to the left of the direction of travel, so outer boundaries run
/// counter-clockwise and holes clockwise. (x0, y0) and (x1, y1) are the end points, rounded from
/// the exact ones; they join the neighbouring arcs exactly in the exact model.
struct Arc {
  double cx = 0.0, cy = 0.0, r = 0.0;  ///< m
  /// The supporting circle among the input rings': 2 k for ring k's outer circle, 2 k + 1 for
  /// its inner one (rings numbered in input order; for intersected/united results, the rings of
  /// the left operand first, then the right one's). r is that ring's input radius.
  std::int32_t circle = -1;
  double start = 0.0, end = 0.0;       ///< rad
  double x0 = 0.0, y0 = 0.0;           ///< m, the point at `start`
  double x1 = 0.0, y1 = 0.0;           ///< m, the point at `end`

  double sweep() const { return end - start; }
  /// This arc's term of the signed area of its loop, m^2: the chord (shoelace) term
  /// (x0 y1 - x1 y0) / 2 plus the circular segment r^2 (d - sin d) / 2, d = sweep().
  double area_term() const;
  /// Points along the arc from (x0, y0) to (x1, y1), at most max_step rad apart.
  std::vector<Vec2> sample(double max_step) const;
};

/// One closed boundary curve: arcs in the order of travel, each ending where the next starts.
/// Arcs of the same circle that follow each other are merged, so a whole circle is one arc; a
/// whole circle starts and ends at its leftmost point (start = pi). Canonical order: the loop
/// starts with its arc of least (circle, start).
struct Loop {
  std::vector<Arc> arcs;
  double signed_area = 0.0;  ///< m^2: > 0 for an outer boundary, < 0 for a hole
};

/// One connected piece of a workspace: an outer boundary and the holes inside it (holes in the
/// canonical order of their first arcs; components likewise ordered by their outer loops').
struct Component {
  Loop outer;
  std::vector<Loop> holes;
  double area = 0.0;  ///< m^2: outer area less the holes
};

/// Where a point lies with respect to a workspace, decided exactly.
enum class Location : std::uint8_t { outside = 0, boundary = 1, inside = 2 };

/// Axis-aligned bounding box, m. Empty (min > max) for an empty workspace.
struct Box {
  double x_min = std::numeric_limits<double>::infinity();
  double y_min = std::numeric_limits<double>::infinity();
  double x_max = -std::numeric_limits<double>::infinity();
  double y_max = -std::numeric_limits<double>::infinity();
  bool empty() const { return !(x_min <= x_max && y_min <= y_max); }
};

/// How Workspace::intersection_of computes the plain description (docs/workspace.md, "Filtered
/// route"). Both give the same components, loops and arcs (circles and order), counts and
/// topology; end points, angles and areas agree to rounding (documented bound).
enum class WorkspaceRoute : std::uint8_t {
  /// The default: the arrangement of the rings' circles in interval arithmetic (certified
  /// bounds on every intersection point and predicate), falling back to `exact` whenever a
  /// predicate cannot be decided (tangent, near-tangent or coincident circles, three circles
  /// through one point, more than three rings, ...).
  filtered = 0,
  exact = 1,  ///< always the exact CGAL computation
};

/// How often the filter decided a ring intersection and how often it fell back to the exact
/// computation, over the whole process (relaxed atomic counters; any thread).
struct WorkspaceFilterCounters {
  std::uint64_t decided = 0;
  std::uint64_t fallbacks = 0;
  /// Fallbacks by reason (index = geometry/ring_filter.hpp's FilterOutcome; 0 unused): too many
  /// rings, coincident circles, tangent circles, wide point, point on a circle, close points,
  /// arc near a circle, tiny loop, holes of several components, inconsistent.
  std::array<std::uint64_t, 11> by_reason{};
};
WorkspaceFilterCounters workspace_filter_counters();

/// A region bounded by circular arcs, held exactly (CGAL general polygon set over circle-segment
/// traits with an exact kernel), with its plain-double description computed once. Immutable and
/// cheap to copy: copies share the exact set. The plain data may be read from any thread; the
/// exact queries (locate, intersected, united) of one object and its copies belong to one thread
/// at a time (CGAL's handles are shared), while distinct objects are independent.
///
/// All regions are regularised (the closure of their interior): a tangency point or a
/// zero-width sliver where two rings only touch has no area and is not part of the set.
///
/// A ring intersection decided by the filter builds its exact set only when an exact query
/// (locate, intersected, united) first needs it (once, thread-safe).
class Workspace {
 public:
  /// The empty region.
  Workspace();

  /// The intersection of the rings. A ring with r_outer <= r_inner, r_outer <= 0 or a
  /// non-finite value has no interior and makes the result empty; r_inner <= 0 is a disk.
  /// Centres and radii are taken as exact doubles; the squared radii are squared exactly.
  static Workspace intersection_of(std::span<const Ring> rings, WorkspaceRoute route = WorkspaceRoute::filtered);

  /// Whether the plain description came from the filter (false: from the exact set).
  bool decided_by_filter() const { return decided_by_filter_; }

  double area() const { return area_; }  ///< m^2, see docs/workspace.md for its accuracy
  bool empty() const { return components_.empty(); }
  int component_count() const { return static_cast<int>(components_.size()); }
  int hole_count() const;
  std::size_t arc_count() const;
  const std::vector<Component>& components() const { return components_; }
  /// Every arc: per component its outer loop, then its holes.
  std::vector<Arc> arcs() const;
  const Box& bounding_box() const { return box_; }

  /// Exact point location (the point's double coordinates taken exactly).
  Location locate(const Vec2& p) const;
  /// locate(p) != outside.
  bool contains(const Vec2& p) const { return locate(p) != Location::outside; }

  /// Every loop sampled as a closed polyline (first point repeated at the end), m; consecutive
  /// points on an arc are at most max_step rad apart. For plotting.
  std::vector<std::vector<Vec2>> polylines(double max_step = 0.02) const;

  /// Exact Boolean operations.
  Workspace intersected(const Workspace& other) const;
  Workspace united(const Workspace& other) const;

 private:
  struct Exact;
  explicit Workspace(std::shared_ptr<const Exact> exact);

  void set_plain(std::vector<Component> components);

  std::shared_ptr<const Exact> exact_;
  std::vector<Component> components_;
  double area_ = 0.0;
  Box box_;
  bool decided_by_filter_ = false;
};

/// The constant-orientation workspace at orientation phi: the platform centres every leg
/// reaches, leg_rings(design, phi) intersected. Independent of the working mode.
Workspace constant_orientation_workspace(const Design& design, double phi);

/// The paper's total workspace, the intersection of total_workspace_rings (Eqs. 40-41). Exact.
Workspace total_workspace(const Design& design);

/// A workspace over a range of orientations, from exact constant-orientation pieces at
/// `samples` equally spaced orientations phi_k = phi_min + k (phi_max - phi_min) / (samples - 1),
/// and exact bounds on what the sampling misses.
///
/// Between samples a ring centre A_i - R(phi) cb_i moves at most delta = max_i |cb_i| dphi / 2
/// from the nearest sample's (dphi the sample spacing). Widening every ring by delta (W+) or
/// shrinking it by delta (W-) therefore brackets the true sets exactly:
///   maximal:   union_k W(phi_k)       <= W_max <= union_k W+(phi_k)
///   dexterous: intersection_k W-(phi_k) <= W_dex <= intersection_k W(phi_k)
/// `region` is the sampled set (the left bound for maximal, the right one for dexterous);
/// area_lower and area_upper are the exact areas of the two bounds.
struct OrientationRangeWorkspace {
  Workspace region;
  double area_lower = 0.0;  ///< m^2
  double area_upper = 0.0;  ///< m^2
  double delta = 0.0;       ///< m, the ring displacement bound
  std::vector<double> phi;  ///< rad, the sampled orientations
};

/// Union over phi in [phi_min, phi_max] of the constant-orientation workspaces: the points the
/// platform centre reaches with at least one orientation of the range. samples >= 1 (1 when the
/// range is a single orientation); with_bounds = false skips the bracketing set (area_upper NaN).
OrientationRangeWorkspace maximal_workspace(const Design& design, double phi_min, double phi_max, int samples,
                                            bool with_bounds = true);
/// Intersection over phi in [phi_min, phi_max]: the points reached with every orientation of the
/// range. with_bounds = false skips the bracketing set (area_lower NaN).
OrientationRangeWorkspace dexterous_workspace(const Design& design, double phi_min, double phi_max, int samples,
                                              bool with_bounds = true);

/// Whether a sampled trajectory stays inside the workspace, each sample tested against the
/// constant-orientation workspace at its own phi. It uses the same distance |A_i B_i| and the
/// same few-ulp tolerance as the inverse kinematics, so `inside` is exactly "the IK reaches
/// every sample" (in any working mode: reachability does not depend on the mode).
struct Containment {
  bool inside = true;
  std::int64_t first_outside = -1;  ///< first sample outside, -1 if none
  int leg = -1;                     ///< a leg (0-based) that cannot reach first_outside
  /// m: the least ring clearance over samples and legs (> 0: inside with that much room;
  /// < 0: the worst violation). +inf for no samples.
  double min_clearance = std::numeric_limits<double>::infinity();
  std::int64_t min_clearance_sample = -1;
};
Containment trajectory_containment(const Design& design, std::span<const Pose> samples);

}  // namespace pkmx::geometry
