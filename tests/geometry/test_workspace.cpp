// Exact constant-orientation workspaces: closed forms, degenerate input, Monte-Carlo and grid
// estimates, exact point location against the double test and the inverse kinematics.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <vector>

#include "core/kinematics.hpp"
#include "geometry/singularity_free.hpp"
#include "geometry/workspace.hpp"
#include "geometry_fixtures.hpp"

namespace pkmx::geometry {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kRel = 1e-12;  // the closed-form tolerance, relative

Workspace of(std::initializer_list<Ring> rings) {
  const std::vector<Ring> v(rings);
  return Workspace::intersection_of(v);
}

/// The sum of arc terms reproduces the component areas (a second route to the area).
double area_from_arcs(const Workspace& ws) {
  double a = 0.0;
  for (const Arc& arc : ws.arcs()) a += arc.area_term();
  return a;
}

/// Consecutive arcs of every loop join, and each arc's end points lie on its circle at its angles.
void expect_consistent_loops(const Workspace& ws) {
  const auto check_loop = [](const Loop& loop) {
    ASSERT_FALSE(loop.arcs.empty());
    for (std::size_t k = 0; k < loop.arcs.size(); ++k) {
      const Arc& a = loop.arcs[k];
      const Arc& next = loop.arcs[(k + 1) % loop.arcs.size()];
      EXPECT_NEAR(a.x1, next.x0, 1e-12);
      EXPECT_NEAR(a.y1, next.y0, 1e-12);
      EXPECT_NEAR(a.x0, a.cx + a.r * std::cos(a.start), 1e-12);
      EXPECT_NEAR(a.y0, a.cy + a.r * std::sin(a.start), 1e-12);
      EXPECT_NEAR(a.x1, a.cx + a.r * std::cos(a.end), 1e-12);
      EXPECT_NEAR(a.y1, a.cy + a.r * std::sin(a.end), 1e-12);
      EXPECT_LE(std::abs(a.sweep()), 2.0 * kPi + 1e-12);
      EXPECT_GT(a.start, -kPi - 1e-15);
      EXPECT_LE(a.start, kPi + 1e-15);
    }
  };
  for (const Component& c : ws.components()) {
    check_loop(c.outer);
    EXPECT_GT(c.outer.signed_area, 0.0);
    for (const Loop& h : c.holes) {
      check_loop(h);
      EXPECT_LT(h.signed_area, 0.0);
    }
  }
}

TEST(WorkspaceClosedForm, OneDisk) {
  const Workspace ws = of({{{0.3, -0.2}, 0.0, 1.7}});
  EXPECT_NEAR(ws.area(), kPi * 1.7 * 1.7, kRel * kPi * 1.7 * 1.7);
  EXPECT_EQ(ws.component_count(), 1);
  EXPECT_EQ(ws.hole_count(), 0);
  ASSERT_EQ(ws.arc_count(), 1U);  // the two x-monotone halves merge into one whole circle
  const Arc arc = ws.arcs()[0];
  EXPECT_NEAR(arc.sweep(), 2.0 * kPi, 1e-15);
  EXPECT_DOUBLE_EQ(arc.r, 1.7);
  EXPECT_NEAR(area_from_arcs(ws), ws.area(), kRel * ws.area());
  const Box& box = ws.bounding_box();
  EXPECT_NEAR(box.x_min, 0.3 - 1.7, 1e-15);
  EXPECT_NEAR(box.x_max, 0.3 + 1.7, 1e-15);
  EXPECT_NEAR(box.y_min, -0.2 - 1.7, 1e-15);
  EXPECT_NEAR(box.y_max, -0.2 + 1.7, 1e-15);
  expect_consistent_loops(ws);
}

TEST(WorkspaceClosedForm, OneAnnulusFarFromTheOrigin) {
  // Far from the origin the shoelace terms are large; the area must not lose digits to them.
  const Workspace ws = of({{{250.0, -130.0}, 0.35, 1.2}});
  const double expected = kPi * (1.2 * 1.2 - 0.35 * 0.35);
  EXPECT_NEAR(ws.area(), expected, kRel * expected);
  EXPECT_EQ(ws.component_count(), 1);
  EXPECT_EQ(ws.hole_count(), 1);
  EXPECT_EQ(ws.arc_count(), 2U);
  expect_consistent_loops(ws);
}

TEST(WorkspaceClosedForm, TwoDiskLens) {
  const double r1 = 1.0, r2 = 0.8, d = 1.1;
  const Workspace ws = of({{{-0.2, 0.1}, 0.0, r1}, {{-0.2 + d, 0.1}, 0.0, r2}});
  const double expected = test::lens_area(r1, r2, d);
  EXPECT_NEAR(ws.area(), expected, kRel * expected);
  EXPECT_EQ(ws.component_count(), 1);
  EXPECT_EQ(ws.hole_count(), 0);
  EXPECT_EQ(ws.arc_count(), 2U);
  EXPECT_NEAR(area_from_arcs(ws), expected, kRel * expected);
  expect_consistent_loops(ws);
}

TEST(WorkspaceClosedForm, ReuleauxTriangle) {
  // Three disks of radius s centred on the corners of an equilateral triangle of side s:
  // a Reuleaux triangle, area (pi - sqrt 3) s^2 / 2.
  const double s = 1.3;
  const double rho = s / std::sqrt(3.0);
  std::vector<Ring> rings;
  for (int k = 0; k < 3; ++k) {
    const double a = kPi / 2.0 + 2.0 * kPi * k / 3.0;
    rings.push_back({rho * Vec2(std::cos(a), std::sin(a)), 0.0, s});
  }
  const Workspace ws = Workspace::intersection_of(rings);
  const double expected = 0.5 * (kPi - std::sqrt(3.0)) * s * s;
  EXPECT_NEAR(ws.area(), expected, kRel * expected);
  EXPECT_EQ(ws.component_count(), 1);
  EXPECT_EQ(ws.arc_count(), 3U);
  expect_consistent_loops(ws);
}

TEST(WorkspaceClosedForm, ThreeEqualLegDisksOfKnownGeometry) {
  // Legs with l1 = l2 = 1/2 (disks of radius r = 1) whose ring centres sit rho = 0.5 from the
  // origin, 120 degrees apart. Circles j and k meet, inside the third disk, at s u_i with
  // s^2 + s rho + rho^2 = r^2; the region is the triangle of these three points plus three
  // circular segments on chords sqrt(3) s.
  const double r = 1.0, rho = 0.5;
  Design d;
  for (int i = 0; i < 3; ++i) {
    Leg& leg = d.legs[static_cast<std::size_t>(i)];
    const double a = kPi / 2.0 + 2.0 * kPi * i / 3.0;
    leg.crank_length = 0.5;
    leg.coupler_length = 0.5;
    leg.platform_joint = 0.2 * Vec2(std::cos(a + 0.3), std::sin(a + 0.3));
    // A_i - R(phi) cb_i = rho u_i at phi = 0.4.
    leg.base0 = rho * Vec2(std::cos(a), std::sin(a)) + rotate(0.4, leg.platform_joint);
  }
  const Workspace ws = constant_orientation_workspace(d, 0.4);
  const double s = 0.5 * (-rho + std::sqrt(4.0 * r * r - 3.0 * rho * rho));
  const double chord = std::sqrt(3.0) * s;
  const double theta = 2.0 * std::asin(chord / (2.0 * r));
  const double expected = 0.75 * std::sqrt(3.0) * s * s + 3.0 * 0.5 * r * r * (theta - std::sin(theta));
  EXPECT_NEAR(ws.area(), expected, kRel * expected);
  EXPECT_EQ(ws.component_count(), 1);
  EXPECT_EQ(ws.hole_count(), 0);
  EXPECT_EQ(ws.arc_count(), 3U);
  expect_consistent_loops(ws);
}

TEST(WorkspaceClosedForm, AnnulusPairWithAHole) {
  // Ring 2's outer disk holds ring 1's, so the result is ring 1's outer disk less the union of
  // the two inner disks, which overlap: one hole bounded by two arcs.
  const Workspace ws = of({{{0.0, 0.0}, 1.0, 3.0}, {{0.8, 0.0}, 0.6, 4.0}});
  const double hole = kPi * 1.0 + kPi * 0.36 - test::lens_area(1.0, 0.6, 0.8);
  const double expected = 9.0 * kPi - hole;
  EXPECT_NEAR(ws.area(), expected, kRel * expected);
  EXPECT_EQ(ws.component_count(), 1);
  EXPECT_EQ(ws.hole_count(), 1);
  EXPECT_EQ(ws.arc_count(), 3U);
  ASSERT_EQ(ws.components()[0].holes.size(), 1U);
  EXPECT_NEAR(ws.components()[0].holes[0].signed_area, -hole, kRel * hole);
  EXPECT_NEAR(area_from_arcs(ws), expected, kRel * expected);
  expect_consistent_loops(ws);
}

TEST(WorkspaceClosedForm, AnnulusPairWithTwoHoles) {
  const Workspace ws = of({{{0.0, 0.0}, 1.0, 3.0}, {{1.8, 0.0}, 0.5, 5.0}});
  const double expected = 9.0 * kPi - kPi - 0.25 * kPi;
  EXPECT_NEAR(ws.area(), expected, kRel * expected);
  EXPECT_EQ(ws.component_count(), 1);
  EXPECT_EQ(ws.hole_count(), 2);
  expect_consistent_loops(ws);
}

TEST(WorkspaceClosedForm, TwoComponents) {
  // Concentric first: ring [1, 2] inside the disks of radii 1.5 and 3 leaves the ring [1, 1.5].
  const Workspace band = of({{{0.0, 0.0}, 1.0, 2.0}, {{0.0, 0.0}, 0.0, 1.5}, {{0.0, 0.0}, 0.0, 3.0}});
  EXPECT_EQ(band.component_count(), 1);
  EXPECT_EQ(band.hole_count(), 1);
  EXPECT_NEAR(band.area(), kPi * (2.25 - 1.0), kRel * kPi * 1.25);
  // Ring A = (0, 0) [1, 2] cut by ring B = (0, 3) [2.1, 3.9]: A's top lies within 2 of B's
  // centre (B's hole), its bottom beyond 4 (outside B), leaving a left and a right piece. With
  // c = (0, 3), inclusion-exclusion over the four disks gives four lenses:
  // |A & B| = |D(2) & D(c, 3.9)| - |D(1) & D(c, 3.9)| - |D(2) & D(c, 2.1)| + |D(1) & D(c, 2.1)|.
  const Workspace two = of({{{0.0, 0.0}, 1.0, 2.0}, {{0.0, 3.0}, 2.1, 3.9}});
  const double expected = test::lens_area(2.0, 3.9, 3.0) - test::lens_area(1.0, 3.9, 3.0) -
                          test::lens_area(2.0, 2.1, 3.0) + test::lens_area(1.0, 2.1, 3.0);
  EXPECT_NEAR(two.area(), expected, kRel * expected);
  EXPECT_EQ(two.component_count(), 2);
  EXPECT_EQ(two.hole_count(), 0);
  ASSERT_EQ(two.components().size(), 2U);
  EXPECT_NEAR(two.components()[0].area, 0.5 * expected, kRel * expected);  // mirror images
  EXPECT_NEAR(two.components()[1].area, 0.5 * expected, kRel * expected);
  expect_consistent_loops(two);
}

TEST(WorkspaceClosedForm, DisjointRingsHaveAreaZero) {
  const Workspace apart = of({{{0.0, 0.0}, 0.0, 1.0}, {{3.0, 0.0}, 0.5, 1.0}});
  EXPECT_TRUE(apart.empty());
  EXPECT_EQ(apart.area(), 0.0);
  EXPECT_EQ(apart.component_count(), 0);
  EXPECT_EQ(apart.arc_count(), 0U);
  EXPECT_TRUE(apart.bounding_box().empty());
  EXPECT_EQ(apart.locate({0.0, 0.0}), Location::outside);
  // A disk inside the other ring's hole.
  const Workspace in_hole = of({{{0.0, 0.0}, 2.0, 3.0}, {{0.5, 0.0}, 0.0, 1.0}});
  EXPECT_TRUE(in_hole.empty());
  EXPECT_EQ(in_hole.area(), 0.0);
}

TEST(WorkspaceDegenerate, CoincidentCentres) {
  // Concentric rings: [1, 3] and [2, 4] leave [2, 3].
  const Workspace ws = of({{{0.1, 0.2}, 1.0, 3.0}, {{0.1, 0.2}, 2.0, 4.0}});
  EXPECT_NEAR(ws.area(), 5.0 * kPi, kRel * 5.0 * kPi);
  EXPECT_EQ(ws.hole_count(), 1);
  // Three identical rings: the ring itself, each circle once.
  const Workspace same = of({{{0.1, 0.2}, 0.5, 1.0}, {{0.1, 0.2}, 0.5, 1.0}, {{0.1, 0.2}, 0.5, 1.0}});
  EXPECT_NEAR(same.area(), 0.75 * kPi, kRel * 0.75 * kPi);
  EXPECT_EQ(same.component_count(), 1);
  EXPECT_EQ(same.hole_count(), 1);
  EXPECT_EQ(same.arc_count(), 2U);
  // A design whose three legs have the same ring: all bases at the origin, no platform.
  Design d;
  for (Leg& leg : d.legs) {
    leg.base0 = Vec2::Zero();
    leg.crank_length = 1.0;
    leg.coupler_length = 0.4;
  }
  const Workspace design_ws = constant_orientation_workspace(d, 0.7);
  EXPECT_NEAR(design_ws.area(), kPi * (1.4 * 1.4 - 0.6 * 0.6), kRel * kPi);
}

TEST(WorkspaceDegenerate, TangentCircles) {
  // Externally tangent disks touch in one point: no area, no component.
  const Workspace outer = of({{{0.0, 0.0}, 0.0, 1.0}, {{2.0, 0.0}, 0.0, 1.0}});
  EXPECT_TRUE(outer.empty());
  EXPECT_EQ(outer.area(), 0.0);
  // Internally tangent: the small disk.
  const Workspace inner = of({{{0.0, 0.0}, 0.0, 2.0}, {{1.0, 0.0}, 0.0, 1.0}});
  EXPECT_NEAR(inner.area(), kPi, kRel * kPi);
  EXPECT_EQ(inner.component_count(), 1);
  // A disk touching both circles of a ring from inside the band: the disk.
  const Workspace band = of({{{0.0, 0.0}, 1.0, 3.0}, {{2.0, 0.0}, 0.0, 1.0}});
  EXPECT_NEAR(band.area(), kPi, kRel * kPi);
  EXPECT_EQ(band.component_count(), 1);
  EXPECT_EQ(band.hole_count(), 0);
  EXPECT_EQ(band.locate({1.0, 0.0}), Location::boundary);
  // A disk tangent to a ring's hole from inside it: only the tangency point is shared.
  const Workspace touching = of({{{0.0, 0.0}, 1.0, 3.0}, {{0.5, 0.0}, 0.0, 0.5}});
  EXPECT_TRUE(touching.empty());
  // Three disks through one common point with a proper overlap elsewhere.
  const Workspace triple = of({{{1.0, 0.0}, 0.0, 1.0}, {{-1.0, 0.0}, 0.0, 1.0}, {{0.0, 1.0}, 0.0, 1.0}});
  EXPECT_TRUE(triple.empty());  // D1 and D2 only touch at the origin
}

TEST(WorkspaceDegenerate, ZeroInnerRadiusAndEmptyRings) {
  // l1 = l2: a disk, no hole.
  Design d = test::cobem_design();
  const Workspace ws = constant_orientation_workspace(d, 0.0);
  EXPECT_EQ(ws.hole_count(), 0);
  for (const Arc& arc : ws.arcs()) EXPECT_DOUBLE_EQ(arc.r, 2.0);
  // r_inner = r_outer (no interior), negative or zero radii: empty, no crash.
  EXPECT_TRUE(of({{{0.0, 0.0}, 1.0, 1.0}}).empty());
  EXPECT_TRUE(of({{{0.0, 0.0}, 0.0, 0.0}}).empty());
  EXPECT_TRUE(of({{{0.0, 0.0}, 0.0, -1.0}}).empty());
  EXPECT_TRUE(Workspace::intersection_of({}).empty());
  const double inf = std::numeric_limits<double>::infinity(), nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(of({{{0.0, 0.0}, 0.0, inf}}).empty());
  EXPECT_TRUE(of({{{nan, 0.0}, 0.0, 1.0}}).empty());
  EXPECT_TRUE(of({{{0.0, 0.0}, nan, 1.0}}).empty());
  EXPECT_EQ(ws.locate({nan, 0.0}), Location::outside);
  EXPECT_FALSE(inside_rings(leg_rings(d, 0.0), {nan, 0.0}));
  // A tiny inner radius still makes a (tiny) hole.
  const Workspace pin = of({{{0.0, 0.0}, 1e-9, 1.0}});
  EXPECT_EQ(pin.hole_count(), 1);
  EXPECT_NEAR(pin.area(), kPi * (1.0 - 1e-18), kRel * kPi);
}

TEST(WorkspaceRandom, AreaMatchesMonteCarloAndGrid) {
  std::mt19937_64 rng(20130601);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  int nonempty = 0, with_holes = 0;
  for (int trial = 0; trial < 24; ++trial) {
    const Design d = test::random_design(rng);
    const double phi = 2.0 * kPi * (u(rng) - 0.5);
    const std::array<Ring, 3> rings = leg_rings(d, phi);
    const Workspace ws = constant_orientation_workspace(d, phi);
    if (ws.empty()) continue;
    ++nonempty;
    with_holes += ws.hole_count() > 0 ? 1 : 0;
    EXPECT_NEAR(area_from_arcs(ws), ws.area(), 1e-12 * ws.area());
    expect_consistent_loops(ws);
    // Uniform points in the bounding box grown by 5 %: every hit must lie in the box.
    Box box = ws.bounding_box();
    const double gx = 0.05 * (box.x_max - box.x_min), gy = 0.05 * (box.y_max - box.y_min);
    std::uniform_real_distribution<double> ux(box.x_min - gx, box.x_max + gx), uy(box.y_min - gy, box.y_max + gy);
    const double box_area = (box.x_max - box.x_min + 2 * gx) * (box.y_max - box.y_min + 2 * gy);
    const int n = 200000;
    int hits = 0;
    for (int k = 0; k < n; ++k) {
      const Vec2 p(ux(rng), uy(rng));
      if (inside_rings(rings, p)) {
        ++hits;
        EXPECT_TRUE(p.x() >= box.x_min - 1e-12 && p.x() <= box.x_max + 1e-12 && p.y() >= box.y_min - 1e-12 &&
                    p.y() <= box.y_max + 1e-12);
      }
    }
    const double frac = static_cast<double>(hits) / n;
    const double mc = box_area * frac;
    const double se = box_area * std::sqrt(frac * (1.0 - frac) / n);
    EXPECT_NEAR(ws.area(), mc, 4.0 * se) << "trial " << trial;
    const GridArea grid = grid_area(ws, rings, 200);
    EXPECT_NEAR(ws.area(), grid.area, grid.error_bound) << "trial " << trial;
    EXPECT_LT(grid.error_bound, 0.25 * ws.area() + 1e-3);
  }
  EXPECT_GE(nonempty, 12);
  EXPECT_GE(with_holes, 2);
}

TEST(WorkspaceRandom, PointLocationAgreesWithRingsAndInverseKinematics) {
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  int inside = 0, outside = 0;
  for (int trial = 0; trial < 8; ++trial) {
    const Design d = test::random_design(rng);
    const double phi = 2.0 * kPi * (u(rng) - 0.5);
    const std::array<Ring, 3> rings = leg_rings(d, phi);
    const Workspace ws = constant_orientation_workspace(d, phi);
    for (int k = 0; k < 300; ++k) {
      const Vec2 p(4.0 * (u(rng) - 0.5), 4.0 * (u(rng) - 0.5));
      const WorkingMode mode{static_cast<std::uint8_t>(k % 8)};
      const bool ik = inverse_kinematics(d, Pose(p.x(), p.y(), phi), mode).reachable;
      const bool exact = ws.contains(p);
      EXPECT_EQ(exact, ik) << "trial " << trial << " point " << p.transpose();
      EXPECT_EQ(inside_rings(rings, p), ik);
      EXPECT_NE(ws.locate(p), Location::boundary);  // random points miss the boundary
      (ik ? inside : outside) += 1;
    }
  }
  EXPECT_GT(inside, 100);
  EXPECT_GT(outside, 100);
}

TEST(WorkspaceRandom, ExactLocationOnArcPoints) {
  // Points on an arc are on the boundary; nudged inwards or outwards by 1e-9 m they are in or out.
  const Workspace ws = of({{{0.0, 0.0}, 1.0, 3.0}, {{0.8, 0.0}, 0.6, 4.0}});
  for (const Component& c : ws.components()) {
    const auto probe = [&](const Loop& loop) {
      for (const Arc& arc : loop.arcs) {
        const double mid = 0.5 * (arc.start + arc.end);
        const Vec2 radial(std::cos(mid), std::sin(mid));
        const Vec2 on = Vec2(arc.cx, arc.cy) + arc.r * radial;
        // The region is left of travel: inwards is -radial for counter-clockwise arcs.
        const Vec2 in_dir = arc.sweep() > 0.0 ? Vec2(-radial) : radial;
        EXPECT_EQ(ws.locate(on + 1e-9 * in_dir), Location::inside);
        EXPECT_EQ(ws.locate(on - 1e-9 * in_dir), Location::outside);
      }
    };
    probe(c.outer);
    for (const Loop& h : c.holes) probe(h);
  }
  // An exactly representable boundary point: (3, 0) on the outer circle.
  EXPECT_EQ(ws.locate({3.0, 0.0}), Location::boundary);
}

TEST(WorkspaceBoolean, UnionAndIntersection) {
  const Workspace a = of({{{0.0, 0.0}, 0.0, 1.0}});
  const Workspace b = of({{{1.1, 0.0}, 0.0, 0.8}});
  const double lens = test::lens_area(1.0, 0.8, 1.1);
  EXPECT_NEAR(a.intersected(b).area(), lens, kRel * lens);
  const double uni = kPi + 0.64 * kPi - lens;
  EXPECT_NEAR(a.united(b).area(), uni, kRel * uni);
  EXPECT_EQ(a.united(b).component_count(), 1);
  EXPECT_TRUE(a.intersected(Workspace()).empty());
  EXPECT_NEAR(Workspace().united(a).area(), kPi, kRel * kPi);
}

TEST(WorkspacePolylines, SampledBoundaryEnclosesTheArea) {
  const Workspace ws = of({{{0.0, 0.0}, 1.0, 3.0}, {{0.8, 0.0}, 0.6, 4.0}});
  const auto lines = ws.polylines(0.001);
  ASSERT_EQ(lines.size(), 2U);
  double area = 0.0;
  for (const auto& line : lines) {
    EXPECT_EQ(line.front(), line.back());
    for (std::size_t k = 0; k + 1 < line.size(); ++k) area += 0.5 * cross2(line[k], line[k + 1]);
  }
  // The inscribed polygon misses r^2 (d - sin d) / 2 ~ r^2 d^3 / 12 per step d = 0.001.
  EXPECT_NEAR(area, ws.area(), 1e-5);
  EXPECT_LT(area, ws.area() + 1e-6);  // chords cut the outer arcs, so the outer loop loses more
}

}  // namespace
}  // namespace pkmx::geometry
