// The filtered route of Workspace::intersection_of: the arrangement of the rings' circles with
// certified interval bounds (CGAL::Interval_nt, the number type of CGAL's filtered kernels), and
// the plain-double post-processing both routes share. docs/workspace.md, "Filtered route".
//
// Every decision the topology rests on is either certified by interval arithmetic (which side of
// a circle an intersection point or an arc's midpoint lies on, whether two circles cross) or
// guarded by a margin far larger than the error it covers (the angular order of intersection
// points on a circle). Anything else returns false and the caller computes the exact set.
#include "geometry/ring_filter.hpp"

#include <CGAL/Interval_nt.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <tuple>

namespace pkmx::geometry::detail {
namespace {

// Interval_nt<false> assumes the FPU rounds upwards: its operations are used only inside a
// Protector scope (which sets that mode and restores round-to-nearest when it ends); the plain
// double work (atan2, cos, sin, areas) runs outside those scopes.
using I = CGAL::Interval_nt<false>;
using Protector = I::Protector;

constexpr double kPi = std::numbers::pi;
constexpr double kTwoPi = 2.0 * std::numbers::pi;

constexpr int kMaxRings = 3;
constexpr int kMaxCircles = 2 * kMaxRings;
constexpr int kMaxPoints = kMaxCircles * (kMaxCircles - 1);  // two per pair
constexpr int kMaxOnCircle = 2 * (kMaxCircles - 2);          // two per circle of another ring
constexpr int kMaxArcs = 2 * kMaxPoints + kMaxCircles;     // pieces: each point ends two, plus whole circles

/// A crossing point's enclosure may be at most this wide, relative to its circles' radii: the
/// point handed out (the enclosure's midpoint) is then within 1e-13 r of the exact one, and its
/// direction from either centre known to within about 1e-13 rad. Wider enclosures come from
/// nearly tangent circles (the half chord is the root of a small difference); those go exact.
constexpr double kMaxRelativeWidth = 2e-13;
/// Least angle between consecutive crossing points on one circle, rad. Two orders of magnitude
/// above the direction error, so the angular order and the arc midpoints are certain.
constexpr double kMinGap = 1e-8;
/// A loop whose |signed area| is below this fraction of the largest r^2 is left to the exact
/// route (its orientation would rest on a sum of rounded terms).
constexpr double kMinLoopArea = 1e-9;

struct FilterCircle {
  double cx = 0.0, cy = 0.0, r = 0.0;
  int id = 0;    // 2 k (outer) or 2 k + 1 (inner) of ring k
  int ring = 0;
  bool inner = false;  // the region lies outside an inner circle, inside an outer one
};

struct Crossing {
  int a = 0, b = 0;  // the two circles (indices into the circle list)
  I x, y;            // certified enclosure of the point
  double px = 0.0, py = 0.0;  // its midpoint
  bool vertex = false;        // on the region's boundary
};

enum class Side : unsigned char { in, out, unsure };

/// Which side of circle c's constraint the enclosed point lies on (inside the rounding mode
/// scope): `in` where the region's side holds for every point of the enclosure.
Side side_of(const FilterCircle& c, const I& x, const I& y) {
  const I r(c.r);
  const I s = CGAL::square(x - c.cx) + CGAL::square(y - c.cy) - CGAL::square(r);
  if (s.sup() < 0.0) return c.inner ? Side::out : Side::in;
  if (s.inf() > 0.0) return c.inner ? Side::in : Side::out;
  return Side::unsure;
}

/// The point against every circle of the other rings than `ring_a` and `ring_b` (its own rings'
/// constraints hold by construction: the two circles of a ring are concentric and the point lies
/// on one of them, so it is strictly inside the outer and outside the inner one).
Side against_others(std::span<const FilterCircle> circles, int ring_a, int ring_b, const I& x, const I& y) {
  bool unsure = false;
  for (const FilterCircle& c : circles) {
    if (c.ring == ring_a || c.ring == ring_b) continue;
    const Side s = side_of(c, x, y);
    if (s == Side::out) return Side::out;
    unsure = unsure || s == Side::unsure;
  }
  return unsure ? Side::unsure : Side::in;
}

struct OnCircle {
  int point = 0;
  double angle = 0.0;  // rad, (-pi, pi]
};

struct BoundaryArc {
  int circle = 0;         // index into the circle list
  int from = -1, to = -1;  // crossing points, in the direction of travel; -1 for a whole circle
  double start = 0.0;     // rad
  double sweep = 0.0;     // rad, signed
};

double width(const I& v) { return v.sup() - v.inf(); }

bool arc_less(const Arc& a, const Arc& b) { return std::tie(a.circle, a.start) < std::tie(b.circle, b.start); }

void canonicalise_loop(Loop& loop) {
  if (loop.arcs.size() == 1) {
    Arc& a = loop.arcs.front();
    const double sweep = a.sweep() >= 0.0 ? kTwoPi : -kTwoPi;
    a.start = kPi;
    a.end = kPi + sweep;
    a.x0 = a.x1 = a.cx - a.r;
    a.y0 = a.y1 = a.cy;
    return;
  }
  const auto first = std::min_element(loop.arcs.begin(), loop.arcs.end(), arc_less);
  std::rotate(loop.arcs.begin(), first, loop.arcs.end());
}

}  // namespace

void canonicalise(std::vector<Component>& components) {
  const auto loop_less = [](const Loop& a, const Loop& b) { return arc_less(a.arcs.front(), b.arcs.front()); };
  for (Component& c : components) {
    canonicalise_loop(c.outer);
    for (Loop& h : c.holes) canonicalise_loop(h);
    std::sort(c.holes.begin(), c.holes.end(), loop_less);
  }
  std::sort(components.begin(), components.end(),
            [&](const Component& a, const Component& b) { return loop_less(a.outer, b.outer); });
}

void include_arc(Box& box, const Arc& arc) {
  const auto add = [&](double x, double y) {
    box.x_min = std::min(box.x_min, x);
    box.x_max = std::max(box.x_max, x);
    box.y_min = std::min(box.y_min, y);
    box.y_max = std::max(box.y_max, y);
  };
  add(arc.x0, arc.y0);
  add(arc.x1, arc.y1);
  const double sweep = arc.sweep();
  for (int k = 0; k < 4; ++k) {
    const double theta = 0.5 * kPi * k;
    // Angle travelled from start to theta in the arc's direction, in [0, 2 pi).
    double travelled = sweep >= 0.0 ? theta - arc.start : arc.start - theta;
    travelled = std::fmod(travelled, kTwoPi);
    if (travelled < 0.0) travelled += kTwoPi;
    if (travelled <= std::abs(sweep)) add(arc.cx + arc.r * std::cos(theta), arc.cy + arc.r * std::sin(theta));
  }
}

FilterOutcome filtered_ring_intersection(std::span<const Ring> rings, std::vector<Component>& components) {
  components.clear();
  if (rings.empty() || rings.size() > static_cast<std::size_t>(kMaxRings)) return FilterOutcome::too_many_rings;

  std::array<FilterCircle, kMaxCircles> circle_store;
  int nc = 0;
  double r_max = 0.0;
  for (std::size_t k = 0; k < rings.size(); ++k) {
    const Ring& ring = rings[k];
    const int id = 2 * static_cast<int>(k);
    circle_store[static_cast<std::size_t>(nc++)] = {ring.centre.x(), ring.centre.y(), ring.r_outer, id,
                                                    static_cast<int>(k), false};
    if (ring.r_inner > 0.0) {
      circle_store[static_cast<std::size_t>(nc++)] = {ring.centre.x(), ring.centre.y(), ring.r_inner, id + 1,
                                                      static_cast<int>(k), true};
    }
    r_max = std::max(r_max, ring.r_outer);
  }
  const std::span<const FilterCircle> circles(circle_store.data(), static_cast<std::size_t>(nc));

  // 1. Crossing points of every pair of circles of different rings, certified; which of them
  //    are vertices of the region.
  std::array<Crossing, kMaxPoints> points;
  int np = 0;
  {
    Protector guard;
    for (int ia = 0; ia < nc; ++ia) {
      for (int ib = ia + 1; ib < nc; ++ib) {
        const FilterCircle& a = circles[static_cast<std::size_t>(ia)];
        const FilterCircle& b = circles[static_cast<std::size_t>(ib)];
        if (a.ring == b.ring) continue;  // concentric, different radii
        if (a.cx == b.cx && a.cy == b.cy) {
          if (a.r == b.r) return FilterOutcome::coincident_circles;
          continue;                      // concentric: no crossing
        }
        const I dx = I(b.cx) - a.cx, dy = I(b.cy) - a.cy;
        const I d2 = CGAL::square(dx) + CGAL::square(dy);
        const I sum2 = CGAL::square(I(a.r) + b.r), dif2 = CGAL::square(I(a.r) - b.r);
        if (d2.inf() > sum2.sup() || d2.sup() < dif2.inf()) continue;  // apart, or one inside the other
        if (!(d2.sup() < sum2.inf() && d2.inf() > dif2.sup())) return FilterOutcome::tangent_circles;
        const I ra2 = CGAL::square(I(a.r)), rb2 = CGAL::square(I(b.r));
        const I t = (d2 + ra2 - rb2) / (I(2.0) * d2);  // foot of the chord, along (dx, dy)
        // Half chord squared, over d^2, in product form (Heron): well conditioned unless the
        // circles are nearly tangent, where one factor is a small difference.
        const I h2 = (sum2 - d2) * (d2 - dif2) / (I(4.0) * CGAL::square(d2));
        if (!(h2.inf() > 0.0)) return FilterOutcome::tangent_circles;
        const I h = CGAL::sqrt(h2);
        const I fx = I(a.cx) + t * dx, fy = I(a.cy) + t * dy;
        points[static_cast<std::size_t>(np++)] = {ia, ib, fx - h * dy, fy + h * dx};
        points[static_cast<std::size_t>(np++)] = {ia, ib, fx + h * dy, fy - h * dx};
      }
    }
    for (int k = 0; k < np; ++k) {
      Crossing& p = points[static_cast<std::size_t>(k)];
      const FilterCircle& a = circles[static_cast<std::size_t>(p.a)];
      const FilterCircle& b = circles[static_cast<std::size_t>(p.b)];
      const double limit = kMaxRelativeWidth * std::min(a.r, b.r);
      if (!(width(p.x) <= limit && width(p.y) <= limit)) return FilterOutcome::wide_point;
      const Side s = against_others(circles, a.ring, b.ring, p.x, p.y);
      if (s == Side::unsure) return FilterOutcome::point_on_circle;
      p.vertex = s == Side::in;
    }
  }

  // 2. The crossing points of each circle in angular order; each piece between consecutive
  //    points lies on one side of every other circle, decided at its midpoint.
  std::array<std::array<OnCircle, kMaxOnCircle>, kMaxCircles> on;
  std::array<int, kMaxCircles> n_on{};
  for (int k = 0; k < np; ++k) {
    Crossing& p = points[static_cast<std::size_t>(k)];
    p.px = 0.5 * (p.x.inf() + p.x.sup());
    p.py = 0.5 * (p.y.inf() + p.y.sup());
    for (const int c : {p.a, p.b}) {
      const FilterCircle& circle = circles[static_cast<std::size_t>(c)];
      const std::size_t ci = static_cast<std::size_t>(c);
      on[ci][static_cast<std::size_t>(n_on[ci]++)] = {k, std::atan2(p.py - circle.cy, p.px - circle.cx)};
    }
  }
  struct Piece {
    int circle = 0, j = 0;         // circle index, position of its first point in on[circle]
    double lo = 0.0, hi = 0.0;     // rad, hi > lo (hi may exceed pi on the wrap-around)
    double clo = 0.0, chi = 0.0;   // enclosure of cos of the midpoint angle
    double slo = 0.0, shi = 0.0;   // and of its sin
    bool boundary = false;
  };
  std::array<Piece, kMaxArcs> pieces;
  int n_pieces = 0;
  // glibc's cos and sin are within 1 ulp (< 2.3e-16 for |value| <= 1); 1e-15 covers that.
  constexpr double kTrig = 1e-15;
  for (int c = 0; c < nc; ++c) {
    const std::size_t ci = static_cast<std::size_t>(c);
    auto* first = on[ci].data();
    const int n = n_on[ci];
    std::sort(first, first + n, [](const OnCircle& u, const OnCircle& v) { return u.angle < v.angle; });
    if (n == 0) {
      // The whole circle: its point at angle 0 decides.
      pieces[static_cast<std::size_t>(n_pieces++)] = {c, -1, 0.0, kTwoPi, 1.0, 1.0, 0.0, 0.0, false};
      continue;
    }
    for (int j = 0; j < n; ++j) {
      const double lo = first[j].angle;
      const double hi = j + 1 < n ? first[j + 1].angle : first[0].angle + kTwoPi;
      if (!(hi - lo >= kMinGap)) return FilterOutcome::close_points;  // a (near) triple point
      const double mid = 0.5 * (lo + hi);
      const double cm = std::cos(mid), sm = std::sin(mid);
      pieces[static_cast<std::size_t>(n_pieces++)] = {c, j, lo, hi, cm - kTrig, cm + kTrig, sm - kTrig, sm + kTrig, false};
    }
  }
  {
    Protector guard;
    for (int k = 0; k < n_pieces; ++k) {
      Piece& piece = pieces[static_cast<std::size_t>(k)];
      const FilterCircle& c = circles[static_cast<std::size_t>(piece.circle)];
      const I r(c.r);
      const I x = I(c.cx) + r * I(piece.clo, piece.chi);
      const I y = I(c.cy) + r * I(piece.slo, piece.shi);
      const Side s = against_others(circles, c.ring, c.ring, x, y);
      if (s == Side::unsure) return FilterOutcome::arc_near_circle;
      piece.boundary = s == Side::in;
    }
  }

  // 3. Boundary arcs in their direction of travel (region on the left: outer circles counter-
  //    clockwise, inner ones clockwise), linked into loops at the vertices.
  std::array<BoundaryArc, kMaxArcs> arcs;
  int na = 0;
  std::array<int, kMaxPoints> leaving;
  std::array<int, kMaxPoints> arriving{};
  leaving.fill(-1);
  for (int k = 0; k < n_pieces; ++k) {
    const Piece& piece = pieces[static_cast<std::size_t>(k)];
    if (!piece.boundary) continue;
    const FilterCircle& c = circles[static_cast<std::size_t>(piece.circle)];
    BoundaryArc arc;
    arc.circle = piece.circle;
    if (piece.j >= 0) {
      const std::size_t ci = static_cast<std::size_t>(piece.circle);
      const int n = n_on[ci];
      const OnCircle& u = on[ci][static_cast<std::size_t>(piece.j)];
      const OnCircle& v = on[ci][static_cast<std::size_t>((piece.j + 1) % n)];
      if (!points[static_cast<std::size_t>(u.point)].vertex || !points[static_cast<std::size_t>(v.point)].vertex) {
        return FilterOutcome::inconsistent;  // cannot happen for a certified arrangement
      }
      arc.from = c.inner ? v.point : u.point;
      arc.to = c.inner ? u.point : v.point;
      arc.start = c.inner ? v.angle : u.angle;
      arc.sweep = c.inner ? -(piece.hi - piece.lo) : piece.hi - piece.lo;
      if (leaving[static_cast<std::size_t>(arc.from)] >= 0) return FilterOutcome::inconsistent;
      leaving[static_cast<std::size_t>(arc.from)] = na;
      ++arriving[static_cast<std::size_t>(arc.to)];
    } else {
      arc.start = kPi;
      arc.sweep = c.inner ? -kTwoPi : kTwoPi;
    }
    arcs[static_cast<std::size_t>(na++)] = arc;
  }
  for (int k = 0; k < np; ++k) {
    const std::size_t i = static_cast<std::size_t>(k);
    const bool used = leaving[i] >= 0 || arriving[i] > 0;
    if (points[i].vertex ? !(leaving[i] >= 0 && arriving[i] == 1) : used) return FilterOutcome::inconsistent;
  }
  if (na == 0) return FilterOutcome::decided;  // empty region

  const auto to_arc = [&](const BoundaryArc& b) {
    const FilterCircle& c = circles[static_cast<std::size_t>(b.circle)];
    Arc arc;
    arc.cx = c.cx;
    arc.cy = c.cy;
    arc.r = c.r;
    arc.circle = c.id;
    arc.start = b.start;
    arc.end = b.start + b.sweep;
    if (b.from >= 0) {
      const Crossing& p0 = points[static_cast<std::size_t>(b.from)];
      const Crossing& p1 = points[static_cast<std::size_t>(b.to)];
      arc.x0 = p0.px;
      arc.y0 = p0.py;
      arc.x1 = p1.px;
      arc.y1 = p1.py;
    } else {
      arc.x0 = arc.x1 = c.cx - c.r;
      arc.y0 = arc.y1 = c.cy;
    }
    return arc;
  };
  // Shoelace terms relative to a point of the boundary (see docs/workspace.md, Area formula).
  const Arc first_arc = to_arc(arcs[0]);
  const double ref_x = first_arc.x0, ref_y = first_arc.y0;
  std::array<bool, kMaxArcs> done{};
  std::vector<Loop> outers, holes;
  for (int k = 0; k < na; ++k) {
    if (done[static_cast<std::size_t>(k)]) continue;
    Loop loop;
    int cur = k;
    while (!done[static_cast<std::size_t>(cur)]) {
      done[static_cast<std::size_t>(cur)] = true;
      const BoundaryArc& b = arcs[static_cast<std::size_t>(cur)];
      const Arc arc = to_arc(b);
      const double d = b.sweep;
      loop.signed_area += 0.5 * ((arc.x0 - ref_x) * (arc.y1 - ref_y) - (arc.x1 - ref_x) * (arc.y0 - ref_y)) +
                          0.5 * arc.r * arc.r * (d - std::sin(d));
      loop.arcs.push_back(arc);
      if (b.to < 0) break;  // a whole circle is its own loop
      cur = leaving[static_cast<std::size_t>(b.to)];
    }
    if (cur != k && arcs[static_cast<std::size_t>(k)].to >= 0) return FilterOutcome::inconsistent;
    if (!(std::abs(loop.signed_area) > kMinLoopArea * r_max * r_max)) return FilterOutcome::tiny_loop;
    (loop.signed_area > 0.0 ? outers : holes).push_back(std::move(loop));
  }
  // Which outer boundary a hole belongs to is only obvious with one component.
  if (outers.empty() || (outers.size() > 1 && !holes.empty())) return FilterOutcome::holes_of_several_components;
  components.reserve(outers.size());
  for (Loop& outer : outers) {
    Component c;
    c.outer = std::move(outer);
    components.push_back(std::move(c));
  }
  if (!holes.empty()) components.front().holes = std::move(holes);
  return FilterOutcome::decided;
}

}  // namespace pkmx::geometry::detail
