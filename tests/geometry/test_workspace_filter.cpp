// The filtered route of Workspace::intersection_of against the exact CGAL computation: random,
// near-degenerate and degenerate ring sets give the same components, loops and arcs (circles and
// order), counts and bounding boxes; end points and angles agree to 1e-12, areas within the
// documented bound 64 eps (X P + A) (docs/workspace.md, "Filtered route"). The fallback is
// counted and exercised.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "geometry/workspace.hpp"
#include "geometry_fixtures.hpp"

namespace pkmx::geometry {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kEps = 2.220446049250313e-16;

/// Angles a and b (rad) agree modulo 2 pi within tol.
bool same_angle(double a, double b, double tol) {
  const double d = std::remainder(a - b, 2.0 * kPi);
  return std::abs(d) <= tol;
}

/// The documented bound on |area(filtered) - area(exact)|: 64 eps (X P + A), X the coordinate
/// scale (largest |centre| + radius), P the boundary length, A the area.
double area_bound(std::span<const Ring> rings, const Workspace& ws) {
  double x = 0.0;
  for (const Ring& r : rings) x = std::max(x, r.centre.norm() + r.r_outer);
  double p = 0.0;
  for (const Arc& a : ws.arcs()) p += a.r * std::abs(a.sweep());
  return 64.0 * kEps * (x * p + std::abs(ws.area()));
}

void expect_same_loop(const Loop& f, const Loop& e, double tol) {
  ASSERT_EQ(f.arcs.size(), e.arcs.size());
  for (std::size_t k = 0; k < f.arcs.size(); ++k) {
    const Arc& a = f.arcs[k];
    const Arc& b = e.arcs[k];
    EXPECT_EQ(a.circle, b.circle) << "arc " << k;
    EXPECT_EQ(a.cx, b.cx);
    EXPECT_EQ(a.cy, b.cy);
    EXPECT_EQ(a.r, b.r);
    EXPECT_NEAR(a.x0, b.x0, tol);
    EXPECT_NEAR(a.y0, b.y0, tol);
    EXPECT_NEAR(a.x1, b.x1, tol);
    EXPECT_NEAR(a.y1, b.y1, tol);
    EXPECT_TRUE(same_angle(a.start, b.start, tol)) << a.start << " vs " << b.start;
    EXPECT_NEAR(a.sweep(), b.sweep(), tol);
  }
  EXPECT_NEAR(f.signed_area, e.signed_area, 1e-12 * std::max(1.0, std::abs(e.signed_area)));
}

/// The filtered and the exact route give the same region description.
void expect_same(std::span<const Ring> rings, const char* what) {
  SCOPED_TRACE(what);
  const Workspace f = Workspace::intersection_of(rings, WorkspaceRoute::filtered);
  const Workspace e = Workspace::intersection_of(rings, WorkspaceRoute::exact);
  EXPECT_FALSE(e.decided_by_filter());
  ASSERT_EQ(f.component_count(), e.component_count());
  ASSERT_EQ(f.hole_count(), e.hole_count());
  ASSERT_EQ(f.arc_count(), e.arc_count());
  EXPECT_NEAR(f.area(), e.area(), area_bound(rings, e));
  const double tol = 1e-12;
  for (std::size_t c = 0; c < f.components().size(); ++c) {
    const Component& fc = f.components()[c];
    const Component& ec = e.components()[c];
    expect_same_loop(fc.outer, ec.outer, tol);
    ASSERT_EQ(fc.holes.size(), ec.holes.size());
    for (std::size_t h = 0; h < fc.holes.size(); ++h) expect_same_loop(fc.holes[h], ec.holes[h], tol);
    EXPECT_NEAR(fc.area, ec.area, area_bound(rings, e));
  }
  const Box& fb = f.bounding_box();
  const Box& eb = e.bounding_box();
  EXPECT_EQ(fb.empty(), eb.empty());
  if (!eb.empty()) {
    EXPECT_NEAR(fb.x_min, eb.x_min, tol);
    EXPECT_NEAR(fb.x_max, eb.x_max, tol);
    EXPECT_NEAR(fb.y_min, eb.y_min, tol);
    EXPECT_NEAR(fb.y_max, eb.y_max, tol);
  }
}

/// Counts the filter's decisions and fallbacks over a scope.
struct CounterDelta {
  WorkspaceFilterCounters before = workspace_filter_counters();
  std::uint64_t decided() const { return workspace_filter_counters().decided - before.decided; }
  std::uint64_t fallbacks() const { return workspace_filter_counters().fallbacks - before.fallbacks; }
};

TEST(WorkspaceFilter, RandomDesignsAgreeWithTheExactRoute) {
  std::mt19937_64 rng(13);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const CounterDelta count;
  int nonempty = 0, holes = 0, several = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const Design d = test::random_design(rng);
    const double phi = 2.0 * kPi * (u(rng) - 0.5);
    const std::array<Ring, 3> rings = leg_rings(d, phi);
    expect_same(rings, "random design");
    const Workspace ws = constant_orientation_workspace(d, phi);
    nonempty += ws.empty() ? 0 : 1;
    holes += ws.hole_count() > 0 ? 1 : 0;
    several += ws.component_count() > 1 ? 1 : 0;
  }
  EXPECT_GE(nonempty, 150);
  EXPECT_GE(holes, 10);
  // Random designs are generic: the filter decides (nearly) all of them.
  EXPECT_GE(count.decided(), 2 * 300 * 95 / 100);
  // Every fallback has its reason counted, and none is the guard against an arrangement that
  // does not close up (index 10).
  const WorkspaceFilterCounters after = workspace_filter_counters();
  std::uint64_t reasons = 0;
  for (std::size_t k = 0; k < after.by_reason.size(); ++k) reasons += after.by_reason[k] - count.before.by_reason[k];
  EXPECT_EQ(reasons, count.fallbacks());
  EXPECT_EQ(after.by_reason[10], count.before.by_reason[10]);
}

TEST(WorkspaceFilter, RandomRingSetsOfEveryTopologyAgree) {
  // Rings drawn over a small square, so that they cross, nest, split into several components
  // and leave holes of one or several arcs.
  std::mt19937_64 rng(2013);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const std::uint64_t inconsistent_before = workspace_filter_counters().by_reason[10];
  int several = 0, holes = 0, empty = 0, decided = 0;
  for (int trial = 0; trial < 1500; ++trial) {
    const int n = 1 + trial % 3;
    std::vector<Ring> rings;
    for (int k = 0; k < n; ++k) {
      const double ro = 0.3 + 1.7 * u(rng);
      const double ri = u(rng) < 0.25 ? 0.0 : ro * 0.9 * u(rng);
      rings.push_back({{2.0 * u(rng) - 1.0, 2.0 * u(rng) - 1.0}, ri, ro});
    }
    expect_same(rings, "random rings");
    const Workspace ws = Workspace::intersection_of(rings);
    several += ws.component_count() > 1 ? 1 : 0;
    holes += ws.hole_count() > 0 ? 1 : 0;
    empty += ws.empty() ? 1 : 0;
    decided += ws.decided_by_filter() ? 1 : 0;
  }
  EXPECT_GE(several, 20);
  EXPECT_GE(holes, 100);
  EXPECT_GE(empty, 50);
  EXPECT_GE(decided, 1450);
  EXPECT_EQ(workspace_filter_counters().by_reason[10], inconsistent_before);
}

TEST(WorkspaceFilter, NearTangentCirclesAgreeOrFallBack) {
  // Disks and rings moved from tangency by delta, down to 0: wherever the filter decides, it
  // gives the exact answer; at and very near tangency it must fall back.
  const double deltas[] = {1e-3, 1e-6, 1e-9, 1e-12, 1e-14, 1e-15, 0.0, -1e-15, -1e-14, -1e-12, -1e-9, -1e-6};
  for (const double delta : deltas) {
    const std::vector<Ring> outside{{{0.0, 0.0}, 0.0, 1.0}, {{2.0 + delta, 0.0}, 0.0, 1.0}};
    const std::vector<Ring> inside{{{0.0, 0.0}, 0.0, 2.0}, {{1.0 + delta, 0.3 * delta}, 0.0, 1.0}};
    const std::vector<Ring> hole{{{0.0, 0.0}, 1.0, 3.0}, {{0.5 + delta, 0.0}, 0.0, 0.5}};
    const std::vector<Ring> band{{{0.0, 0.0}, 1.0, 3.0}, {{2.0, delta}, 0.0, 1.0}, {{0.1, 0.2}, 0.0, 3.5}};
    expect_same(outside, "outside tangency");
    expect_same(inside, "inside tangency");
    expect_same(hole, "hole tangency");
    expect_same(band, "band tangency");
    if (delta == 0.0) {
      EXPECT_FALSE(Workspace::intersection_of(outside).decided_by_filter());
      EXPECT_FALSE(Workspace::intersection_of(inside).decided_by_filter());
      EXPECT_FALSE(Workspace::intersection_of(hole).decided_by_filter());
    }
    if (std::abs(delta) >= 1e-3) {
      EXPECT_TRUE(Workspace::intersection_of(outside).decided_by_filter()) << delta;
    }
  }
}

TEST(WorkspaceFilter, NearTriplePointsAgreeOrFallBack) {
  // Three disks through (nearly) one point: circles of radius 5 centred at (3, 4) and (-3, 4)
  // meet at the origin, a vertex of their lens; the third passes delta from it.
  for (const double delta : {1e-3, 1e-7, 1e-10, 1e-13, 1e-15, -1e-15, -1e-13, -1e-10, -1e-7, -1e-3}) {
    const std::vector<Ring> rings{{{3.0, 4.0}, 0.0, 5.0}, {{-3.0, 4.0}, 0.0, 5.0}, {{0.0, 5.0 + delta}, 0.0, 5.0}};
    expect_same(rings, "near triple point");
  }
  // Exactly through one point.
  const std::vector<Ring> exact_triple{{{3.0, 4.0}, 0.0, 5.0}, {{-3.0, 4.0}, 0.0, 5.0}, {{0.0, 5.0}, 0.0, 5.0}};
  expect_same(exact_triple, "triple point");
  EXPECT_FALSE(Workspace::intersection_of(exact_triple).decided_by_filter());
}

TEST(WorkspaceFilter, DegenerateRingSetsAgree) {
  const std::vector<std::vector<Ring>> cases{
      // coincident centres, different radii: decided
      {{{0.1, 0.2}, 1.0, 3.0}, {{0.1, 0.2}, 2.0, 4.0}},
      // identical rings: coincident circles
      {{{0.1, 0.2}, 0.5, 1.0}, {{0.1, 0.2}, 0.5, 1.0}, {{0.1, 0.2}, 0.5, 1.0}},
      // an outer circle equal to another ring's inner one
      {{{0.0, 0.0}, 1.0, 2.0}, {{0.0, 0.0}, 2.0, 3.0}},
      // empty intersections: apart, and a disk in another ring's hole
      {{{0.0, 0.0}, 0.0, 1.0}, {{3.0, 0.0}, 0.5, 1.0}},
      {{{0.0, 0.0}, 2.0, 3.0}, {{0.5, 0.0}, 0.0, 1.0}},
      // one ring inside another (whole circles only), and a ring inside another's hole
      {{{0.0, 0.0}, 0.5, 4.0}, {{1.0, 0.5}, 0.2, 1.5}},
      {{{0.0, 0.0}, 2.0, 4.0}, {{2.9, 0.0}, 0.1, 0.6}},
      // a ring around a disk that lies in its hole
      {{{0.0, 0.0}, 1.5, 2.0}, {{0.2, 0.0}, 0.0, 1.0}},
      // the same centres in all three rings, nested radii
      {{{0.0, 0.0}, 1.0, 2.0}, {{0.0, 0.0}, 0.0, 1.5}, {{0.0, 0.0}, 0.0, 3.0}},
      // two components and a hole shape from the closed-form tests
      {{{0.0, 0.0}, 1.0, 2.0}, {{0.0, 3.0}, 2.1, 3.9}},
      {{{0.0, 0.0}, 1.0, 3.0}, {{0.8, 0.0}, 0.6, 4.0}},
      {{{0.0, 0.0}, 1.0, 3.0}, {{1.8, 0.0}, 0.5, 5.0}},
      // a tiny hole and a thin ring
      {{{0.0, 0.0}, 1e-9, 1.0}},
      {{{0.0, 0.0}, 1.0 - 1e-12, 1.0}, {{0.5, 0.0}, 0.0, 1.0}},
      // far from the origin
      {{{250.0, -130.0}, 0.35, 1.2}, {{250.5, -130.2}, 0.1, 1.0}},
  };
  for (const auto& rings : cases) expect_same(rings, "degenerate");
  // Coincident circles are left to the exact route.
  EXPECT_FALSE(Workspace::intersection_of(cases[1]).decided_by_filter());
  EXPECT_FALSE(Workspace::intersection_of(cases[2]).decided_by_filter());
  // Coincident centres with distinct radii are decided.
  EXPECT_TRUE(Workspace::intersection_of(cases[0]).decided_by_filter());
  EXPECT_TRUE(Workspace::intersection_of(cases[8]).decided_by_filter());
}

TEST(WorkspaceFilter, FallbackIsCountedAndGivesTheExactResult) {
  // Externally tangent disks: the filter cannot decide whether they cross, so the exact route
  // answers (empty: a touching point has no area) and the fallback counter moves by one.
  const std::vector<Ring> tangent{{{0.0, 0.0}, 0.0, 1.0}, {{2.0, 0.0}, 0.0, 1.0}};
  {
    const CounterDelta count;
    const Workspace ws = Workspace::intersection_of(tangent);
    EXPECT_EQ(count.fallbacks(), 1U);
    EXPECT_EQ(count.decided(), 0U);
    EXPECT_FALSE(ws.decided_by_filter());
    EXPECT_TRUE(ws.empty());
  }
  // Internally tangent: the exact route gives the small disk, its one whole circle.
  const std::vector<Ring> inner{{{0.0, 0.0}, 0.0, 2.0}, {{1.0, 0.0}, 0.0, 1.0}};
  {
    const CounterDelta count;
    const Workspace ws = Workspace::intersection_of(inner);
    EXPECT_EQ(count.fallbacks(), 1U);
    EXPECT_FALSE(ws.decided_by_filter());
    EXPECT_NEAR(ws.area(), kPi, 1e-12);
    ASSERT_EQ(ws.arc_count(), 1U);
    EXPECT_EQ(ws.arcs()[0].circle, 2);
  }
  // More than three rings are not filtered.
  const std::vector<Ring> four{{{0.0, 0.0}, 0.0, 1.0}, {{0.5, 0.0}, 0.0, 1.0}, {{0.0, 0.5}, 0.0, 1.0}, {{0.3, 0.3}, 0.0, 1.0}};
  {
    const CounterDelta count;
    EXPECT_FALSE(Workspace::intersection_of(four).decided_by_filter());
    EXPECT_EQ(count.fallbacks(), 1U);
  }
  // A generic case is decided and counted as such; the exact route counts nothing.
  const std::vector<Ring> lens{{{0.0, 0.0}, 0.0, 1.0}, {{1.1, 0.0}, 0.0, 0.8}};
  {
    const CounterDelta count;
    EXPECT_TRUE(Workspace::intersection_of(lens).decided_by_filter());
    EXPECT_EQ(count.decided(), 1U);
    EXPECT_EQ(count.fallbacks(), 0U);
    EXPECT_FALSE(Workspace::intersection_of(lens, WorkspaceRoute::exact).decided_by_filter());
    EXPECT_EQ(count.decided(), 1U);
    EXPECT_EQ(count.fallbacks(), 0U);
  }
}

TEST(WorkspaceFilter, ExactQueriesOnAFilteredWorkspace) {
  // The exact set of a filtered workspace is built on the first exact query; it answers like
  // the exact route's, and Boolean operations with it are exact.
  const std::vector<Ring> rings{{{0.0, 0.0}, 0.4, 1.5}, {{0.9, 0.2}, 0.3, 1.2}, {{0.3, 0.9}, 0.0, 1.4}};
  const Workspace f = Workspace::intersection_of(rings);
  const Workspace e = Workspace::intersection_of(rings, WorkspaceRoute::exact);
  ASSERT_TRUE(f.decided_by_filter());
  ASSERT_FALSE(f.empty());
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  for (int k = 0; k < 200; ++k) {
    const Vec2 p(u(rng), u(rng));
    EXPECT_EQ(f.locate(p), e.locate(p));
  }
  const Workspace copy = f;  // copies share the (now built) exact set
  EXPECT_EQ(copy.locate({0.5, 0.4}), e.locate({0.5, 0.4}));
  const Workspace other = Workspace::intersection_of(std::vector<Ring>{{{0.5, 0.5}, 0.0, 0.8}});
  EXPECT_NEAR(f.intersected(other).area(), e.intersected(other).area(), 1e-12);
  EXPECT_NEAR(f.united(other).area(), e.united(other).area(), 1e-12);
}

}  // namespace
}  // namespace pkmx::geometry
