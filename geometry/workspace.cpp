// The one CGAL translation unit of pkmx_geometry: rings as circular-arc polygons, exact Boolean
// operations, exact point location, and the conversion of the exact boundary to plain arcs.
#include "geometry/workspace.hpp"

#include "geometry/ring_filter.hpp"

#include <CGAL/General_polygon_set_2.h>
#include <CGAL/Gmpq.h>
#include <CGAL/Gps_circle_segment_traits_2.h>
#include <CGAL/Simple_cartesian.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <iterator>
#include <limits>
#include <mutex>
#include <numbers>
#include <optional>
#include <utility>

namespace pkmx::geometry {
namespace {

// The kernel choice, in one place (STYLE.md): exact rational arithmetic (GMP), so the circles'
// centres and squared radii are exact, the circle-circle intersection points are exact one-root
// numbers a + b sqrt(c), and every predicate is decided exactly. A plain (non-lazy) rational
// kernel rather than CGAL::Exact_predicates_exact_constructions_kernel: the arrangement sweep
// forces the lazy kernel's exact values almost everywhere, and each forcing pays a
// thread-safe std::call_once; measured on the three-ring workspace, the plain kernel is about
// three times faster (docs/workspace.md). Swapping the kernel back is this one line.
using Kernel = CGAL::Simple_cartesian<CGAL::Gmpq>;
using FT = Kernel::FT;
using KernelPoint = Kernel::Point_2;
using Circle = Kernel::Circle_2;
using Traits = CGAL::Gps_circle_segment_traits_2<Kernel>;
using PolygonSet = CGAL::General_polygon_set_2<Traits>;
using Polygon = Traits::Polygon_2;
using PolygonWithHoles = Traits::Polygon_with_holes_2;
using XCurve = Traits::X_monotone_curve_2;
using ExactPoint = Traits::Point_2;
using CoordNT = ExactPoint::CoordNT;

/// An exact rational to double: within one ulp (GMP's mpq_get_d truncates).
double accurate_double(const FT& v) { return CGAL::to_double(v); }

/// One-root number a0 + a1 sqrt(root) to double: each part converted accurately, then combined
/// in double (error a few ulps of |a0| + |a1 sqrt(root)|, see docs/workspace.md).
double accurate_double(const CoordNT& v) {
  const double a0 = accurate_double(v.a0());
  if (!v.is_extended()) return a0;
  return a0 + accurate_double(v.a1()) * std::sqrt(accurate_double(v.root()));
}

Vec2 to_vec(const ExactPoint& p) { return {accurate_double(p.x()), accurate_double(p.y())}; }

/// A whole circle as a polygon of its two x-monotone halves, traversed counter-clockwise (an
/// outer boundary) or clockwise (a hole). The radius r is a double, so r^2 and the leftmost and
/// rightmost points (cx -+ r, cy) are exact rationals.
Polygon circle_polygon(const Vec2& centre, double r, CGAL::Orientation orientation) {
  const FT cx(centre.x()), cy(centre.y()), fr(r);
  const Circle circle(KernelPoint(cx, cy), fr * fr, orientation);
  const ExactPoint left(CoordNT(cx - fr), CoordNT(cy));
  const ExactPoint right(CoordNT(cx + fr), CoordNT(cy));
  Polygon pgn;
  // Counter-clockwise: the lower half runs left to right, then the upper half back; clockwise
  // the upper half first.
  pgn.push_back(XCurve(circle, left, right, orientation));
  pgn.push_back(XCurve(circle, right, left, orientation));
  return pgn;
}

/// The ring as a polygon with at most one hole; nullopt when it has no interior.
bool ring_polygon_valid(const Ring& ring) {
  return ring.r_outer > 0.0 && ring.r_outer > ring.r_inner && std::isfinite(ring.r_outer) && ring.centre.allFinite();
}

std::optional<PolygonWithHoles> ring_polygon(const Ring& ring) {
  if (!ring_polygon_valid(ring)) return std::nullopt;
  const Polygon outer = circle_polygon(ring.centre, ring.r_outer, CGAL::COUNTERCLOCKWISE);
  if (ring.r_inner > 0.0) {
    const Polygon hole = circle_polygon(ring.centre, ring.r_inner, CGAL::CLOCKWISE);
    return PolygonWithHoles(outer, &hole, &hole + 1);
  }
  return PolygonWithHoles(outer);
}

/// One x-monotone boundary piece in doubles: its circle, end points and signed sweep.
struct Piece {
  Vec2 centre;
  double r2 = 0.0;  // squared radius, converted
  double r = 0.0;   // the input radius
  int circle = -1;  // the input circle (Arc::circle)
  Vec2 p0, p1;
  double sweep = 0.0;  // rad, signed
};

/// One input circle: ring k's outer (id 2 k) or inner (2 k + 1) circle, exactly and in doubles.
struct InputCircle {
  FT cx, cy, r2;
  double r = 0.0;
  int id = 0;
};

std::vector<InputCircle> input_circles(std::span<const Ring> rings) {
  std::vector<InputCircle> out;
  for (std::size_t k = 0; k < rings.size(); ++k) {
    const Ring& ring = rings[k];
    const FT cx(ring.centre.x()), cy(ring.centre.y());
    const int id = 2 * static_cast<int>(k);
    out.push_back({cx, cy, FT(ring.r_outer) * FT(ring.r_outer), ring.r_outer, id});
    if (ring.r_inner > 0.0) out.push_back({cx, cy, FT(ring.r_inner) * FT(ring.r_inner), ring.r_inner, id + 1});
  }
  return out;
}

Piece to_piece(const XCurve& cv, std::span<const InputCircle> inputs) {
  CGAL_assertion(cv.is_circular());  // rings have no straight edges
  Piece piece;
  const Circle circle = cv.supporting_circle();
  piece.centre = {accurate_double(circle.center().x()), accurate_double(circle.center().y())};
  piece.r2 = accurate_double(circle.squared_radius());
  piece.r = std::sqrt(piece.r2);
  // Every boundary circle is an input circle: its exact centre and squared radius name it (the
  // first match where rings repeat a circle), and its radius is the input double.
  for (const InputCircle& in : inputs) {
    if (in.cx == circle.center().x() && in.cy == circle.center().y() && in.r2 == circle.squared_radius()) {
      piece.circle = in.id;
      piece.r = in.r;
      break;
    }
  }
  piece.p0 = to_vec(cv.source());
  piece.p1 = to_vec(cv.target());
  // An x-monotone arc spans at most pi, so the unsigned angle between its end points is
  // atan2(|cross|, dot) (near pi the cross product's sign is noise, its magnitude is not).
  const Vec2 a0 = piece.p0 - piece.centre;
  const Vec2 a1 = piece.p1 - piece.centre;
  const double angle = std::atan2(std::abs(cross2(a0, a1)), a0.dot(a1));
  piece.sweep = cv.orientation() == CGAL::COUNTERCLOCKWISE ? angle : -angle;
  return piece;
}

/// Same supporting circle and the same direction of travel. Centres are input doubles, so they
/// compare exactly; squared radii are compared as converted (equal exact values convert equally).
bool continues(double cx, double cy, double r2, double sweep, const Arc& arc, double arc_r2) {
  return cx == arc.cx && cy == arc.cy && r2 == arc_r2 && (sweep >= 0.0) == (arc.sweep() >= 0.0);
}

std::atomic<std::uint64_t> g_filter_decided{0};
std::atomic<std::uint64_t> g_filter_fallbacks{0};
std::array<std::atomic<std::uint64_t>, detail::kFilterOutcomes> g_filter_reasons{};

/// Signed area of the region left of the curve, m^2: chord (shoelace) term about `ref` plus the
/// circular-segment term (docs/workspace.md). The shoelace sum is translation invariant over a
/// closed loop; taking coordinates relative to a point near the region keeps it accurate far
/// from the origin.
double piece_area(const Piece& piece, const Vec2& ref) {
  const double chord = 0.5 * cross2(piece.p0 - ref, piece.p1 - ref);
  const double segment = 0.5 * piece.r2 * (piece.sweep - std::sin(piece.sweep));
  return chord + segment;
}

/// The loop's pieces as merged arcs and its signed area.
Loop to_loop(const Polygon& pgn, const Vec2& ref, std::span<const InputCircle> inputs) {
  Loop loop;
  std::vector<double> r2s;  // squared radius of each arc, to compare circles exactly as doubles
  for (auto it = pgn.curves_begin(); it != pgn.curves_end(); ++it) {
    const Piece piece = to_piece(*it, inputs);
    loop.signed_area += piece_area(piece, ref);
    if (!loop.arcs.empty() &&
        continues(piece.centre.x(), piece.centre.y(), piece.r2, piece.sweep, loop.arcs.back(), r2s.back())) {
      Arc& arc = loop.arcs.back();
      arc.end += piece.sweep;
      arc.x1 = piece.p1.x();
      arc.y1 = piece.p1.y();
      continue;
    }
    Arc arc;
    arc.cx = piece.centre.x();
    arc.cy = piece.centre.y();
    arc.r = piece.r;
    arc.circle = piece.circle;
    arc.start = std::atan2(piece.p0.y() - arc.cy, piece.p0.x() - arc.cx);
    arc.end = arc.start + piece.sweep;
    arc.x0 = piece.p0.x();
    arc.y0 = piece.p0.y();
    arc.x1 = piece.p1.x();
    arc.y1 = piece.p1.y();
    loop.arcs.push_back(arc);
    r2s.push_back(piece.r2);
  }
  // The loop's first piece may continue its last one (a circle split where the polygon starts).
  if (loop.arcs.size() > 1) {
    const Arc& last = loop.arcs.back();
    Arc& first = loop.arcs.front();
    if (continues(first.cx, first.cy, r2s.front(), first.sweep(), last, r2s.back())) {
      const double sweep = first.sweep() + last.sweep();
      first.start = last.start;
      first.end = first.start + sweep;
      first.x0 = last.x0;
      first.y0 = last.y0;
      loop.arcs.pop_back();
    }
  }
  return loop;
}

}  // namespace

namespace {

/// The exact intersection of valid rings (ring_polygon of each is set).
PolygonSet exact_intersection(std::span<const Ring> rings) {
  std::vector<PolygonWithHoles> polygons;
  polygons.reserve(rings.size());
  for (const Ring& ring : rings) polygons.push_back(*ring_polygon(ring));
  PolygonSet set(polygons.front());
  for (std::size_t i = 1; i < polygons.size() && !set.is_empty(); ++i) set.intersection(polygons[i]);
  return set;
}

}  // namespace

/// The exact set and the input circles its arcs are named after. A filtered workspace keeps its
/// rings and builds the set on the first exact query (std::call_once: safe from any thread).
struct Workspace::Exact {
  std::vector<InputCircle> circles;
  int ring_count = 0;
  std::vector<Ring> rings;  // non-empty: the set is still to be built from these
  mutable std::once_flag once;
  mutable PolygonSet set;

  const PolygonSet& get() const {
    std::call_once(once, [this] {
      if (!rings.empty()) set = exact_intersection(rings);
    });
    return set;
  }
  /// The circles of a and then b's, b's renumbered after a's rings (intersected, united).
  static std::vector<InputCircle> joined(const Exact& a, const Exact& b) {
    std::vector<InputCircle> out = a.circles;
    for (InputCircle c : b.circles) {
      c.id += 2 * a.ring_count;
      out.push_back(std::move(c));
    }
    return out;
  }
};

Workspace::Workspace() = default;

WorkspaceFilterCounters workspace_filter_counters() {
  WorkspaceFilterCounters c;
  c.decided = g_filter_decided.load(std::memory_order_relaxed);
  c.fallbacks = g_filter_fallbacks.load(std::memory_order_relaxed);
  static_assert(std::tuple_size_v<decltype(c.by_reason)> == detail::kFilterOutcomes);
  for (std::size_t k = 0; k < c.by_reason.size(); ++k) c.by_reason[k] = g_filter_reasons[k].load(std::memory_order_relaxed);
  return c;
}

void Workspace::set_plain(std::vector<Component> components) {
  // Canonical order first, then the sums in that order: both routes add the same terms alike.
  detail::canonicalise(components);
  area_ = 0.0;
  box_ = Box{};
  for (Component& c : components) {
    c.area = c.outer.signed_area;
    for (const Loop& hole : c.holes) c.area += hole.signed_area;
    for (const Arc& arc : c.outer.arcs) detail::include_arc(box_, arc);
    area_ += c.area;
  }
  components_ = std::move(components);
}

Workspace::Workspace(std::shared_ptr<const Exact> exact) : exact_(std::move(exact)) {
  if (!exact_ || exact_->get().is_empty()) {
    exact_.reset();
    return;
  }
  const PolygonSet& set = exact_->get();
  std::vector<PolygonWithHoles> pieces;
  pieces.reserve(set.number_of_polygons_with_holes());
  set.polygons_with_holes(std::back_inserter(pieces));
  // A reference point inside the region's extent, for the shoelace sums.
  Vec2 ref = Vec2::Zero();
  {
    const auto it = pieces.front().outer_boundary().curves_begin();
    ref = to_vec(it->source());
  }
  std::vector<Component> components;
  components.reserve(pieces.size());
  for (const PolygonWithHoles& pwh : pieces) {
    Component c;
    c.outer = to_loop(pwh.outer_boundary(), ref, exact_->circles);
    for (auto h = pwh.holes_begin(); h != pwh.holes_end(); ++h) c.holes.push_back(to_loop(*h, ref, exact_->circles));
    components.push_back(std::move(c));
  }
  set_plain(std::move(components));
}

Workspace Workspace::intersection_of(std::span<const Ring> rings, WorkspaceRoute route) {
  if (rings.empty()) return Workspace();
  for (const Ring& ring : rings) {
    if (!ring_polygon_valid(ring)) return Workspace();
  }
  if (route == WorkspaceRoute::filtered) {
    std::vector<Component> components;
    const detail::FilterOutcome outcome = detail::filtered_ring_intersection(rings, components);
    if (outcome == detail::FilterOutcome::decided) {
      g_filter_decided.fetch_add(1, std::memory_order_relaxed);
      Workspace ws;
      ws.decided_by_filter_ = true;
      if (components.empty()) return ws;
      auto exact = std::make_shared<Exact>();
      exact->circles = input_circles(rings);
      exact->ring_count = static_cast<int>(rings.size());
      exact->rings.assign(rings.begin(), rings.end());
      ws.exact_ = std::move(exact);
      ws.set_plain(std::move(components));
      ws.decided_by_filter_ = true;
      return ws;
    }
    g_filter_fallbacks.fetch_add(1, std::memory_order_relaxed);
    g_filter_reasons[static_cast<std::size_t>(outcome)].fetch_add(1, std::memory_order_relaxed);
  }
  auto exact = std::make_shared<Exact>();
  exact->circles = input_circles(rings);
  exact->ring_count = static_cast<int>(rings.size());
  exact->set = exact_intersection(rings);
  return Workspace(std::move(exact));
}

int Workspace::hole_count() const {
  int n = 0;
  for (const Component& c : components_) n += static_cast<int>(c.holes.size());
  return n;
}

std::size_t Workspace::arc_count() const {
  std::size_t n = 0;
  for (const Component& c : components_) {
    n += c.outer.arcs.size();
    for (const Loop& hole : c.holes) n += hole.arcs.size();
  }
  return n;
}

std::vector<Arc> Workspace::arcs() const {
  std::vector<Arc> out;
  out.reserve(arc_count());
  for (const Component& c : components_) {
    out.insert(out.end(), c.outer.arcs.begin(), c.outer.arcs.end());
    for (const Loop& hole : c.holes) out.insert(out.end(), hole.arcs.begin(), hole.arcs.end());
  }
  return out;
}

Location Workspace::locate(const Vec2& p) const {
  if (!exact_ || !p.allFinite()) return Location::outside;
  const ExactPoint q(CoordNT(FT(p.x())), CoordNT(FT(p.y())));
  switch (exact_->get().oriented_side(q)) {
    case CGAL::ON_POSITIVE_SIDE:
      return Location::inside;
    case CGAL::ON_ORIENTED_BOUNDARY:
      return Location::boundary;
    default:
      return Location::outside;
  }
}

std::vector<std::vector<Vec2>> Workspace::polylines(double max_step) const {
  std::vector<std::vector<Vec2>> out;
  const auto add_loop = [&](const Loop& loop) {
    std::vector<Vec2> line;
    // Each arc without its end point (the next arc's start), then the loop closed.
    for (const Arc& arc : loop.arcs) {
      const std::vector<Vec2> pts = arc.sample(max_step);
      line.insert(line.end(), pts.begin(), pts.end() - 1);
    }
    if (!line.empty()) line.push_back(line.front());
    out.push_back(std::move(line));
  };
  for (const Component& c : components_) {
    add_loop(c.outer);
    for (const Loop& hole : c.holes) add_loop(hole);
  }
  return out;
}

Workspace Workspace::intersected(const Workspace& other) const {
  if (!exact_ || !other.exact_) return Workspace();
  auto exact = std::make_shared<Exact>();
  exact->circles = Exact::joined(*exact_, *other.exact_);
  exact->ring_count = exact_->ring_count + other.exact_->ring_count;
  exact->set = exact_->get();
  exact->set.intersection(other.exact_->get());
  return Workspace(std::move(exact));
}

Workspace Workspace::united(const Workspace& other) const {
  if (!exact_) return other;
  if (!other.exact_) return *this;
  auto exact = std::make_shared<Exact>();
  exact->circles = Exact::joined(*exact_, *other.exact_);
  exact->ring_count = exact_->ring_count + other.exact_->ring_count;
  exact->set = exact_->get();
  exact->set.join(other.exact_->get());
  return Workspace(std::move(exact));
}

}  // namespace pkmx::geometry
