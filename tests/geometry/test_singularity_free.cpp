// Singularity-free regions: the flood fill against an independent full-grid labelling, the
// region's cells against the core's margins, and the batch metrics entry point.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <utility>
#include <vector>

#include "core/evaluate.hpp"
#include "core/kinematics.hpp"
#include "geometry/metrics.hpp"
#include "geometry/singularity_free.hpp"
#include "geometry/workspace.hpp"
#include "geometry_fixtures.hpp"

namespace pkmx::geometry {
namespace {

/// Reference: every point of an n x n lattice over the box labelled by evaluate_pose, then the
/// lattice component of the start under the same joining rule (free, det J_p of the start's
/// sign), by a breadth-first search written independently of the library's.
double reference_area(const Design& d, double phi, const Box& box, const Vec2& start, WorkingMode mode,
                      double min1, double min2, int n) {
  const double h = std::max(box.x_max - box.x_min, box.y_max - box.y_min) / n;
  const int nx = static_cast<int>(std::ceil((box.x_max - box.x_min) / h)) + 1;
  const int ny = static_cast<int>(std::ceil((box.y_max - box.y_min) / h)) + 1;
  const auto sign_at = [&](const Vec2& c) -> int {
    const PoseEvaluation ev = evaluate_pose(d, Pose(c.x(), c.y(), phi), Vec3::Zero(), Vec3::Zero(), mode);
    if (!ev.ik.reachable) return 0;
    const bool free = ev.jac.type1_margin > kSingularMargin && ev.jac.type1_margin >= min1 &&
                      ev.jac.type2_margin > kSingularMargin && ev.jac.type2_margin >= min2;
    if (!free) return 0;
    return ev.jac.det_Jp > 0.0 ? 1 : -1;
  };
  const int s0 = sign_at(start);
  if (s0 == 0) return 0.0;
  std::vector<int> label(static_cast<std::size_t>(nx * ny));
  for (int iy = 0; iy < ny; ++iy) {
    for (int ix = 0; ix < nx; ++ix) {
      label[static_cast<std::size_t>(iy * nx + ix)] = sign_at({box.x_min + (ix + 0.5) * h, box.y_min + (iy + 0.5) * h});
    }
  }
  const int sx = static_cast<int>((start.x() - box.x_min) / h), sy = static_cast<int>((start.y() - box.y_min) / h);
  std::vector<char> seen(label.size(), 0);
  std::vector<int> queue{sy * nx + sx};
  seen[static_cast<std::size_t>(queue[0])] = 1;
  std::size_t count = 0;
  for (std::size_t q = 0; q < queue.size(); ++q) {
    ++count;
    const int ix = queue[q] % nx, iy = queue[q] / nx;
    const int nb[4][2] = {{ix + 1, iy}, {ix - 1, iy}, {ix, iy + 1}, {ix, iy - 1}};
    for (const auto& c : nb) {
      if (c[0] < 0 || c[1] < 0 || c[0] >= nx || c[1] >= ny) continue;
      const int j = c[1] * nx + c[0];
      if (seen[static_cast<std::size_t>(j)] || label[static_cast<std::size_t>(j)] != s0) continue;
      seen[static_cast<std::size_t>(j)] = 1;
      queue.push_back(j);
    }
  }
  return static_cast<double>(count) * h * h;
}

Vec2 centre_of(const SingularityFreeRegion& r, std::size_t i) {
  const int ix = static_cast<int>(i % static_cast<std::size_t>(r.nx));
  const int iy = static_cast<int>(i / static_cast<std::size_t>(r.nx));
  return {r.x0 + (ix + 0.5) * r.cell, r.y0 + (iy + 0.5) * r.cell};
}

TEST(SingularityFree, AgreesWithAnIndependentFinerGrid) {
  const Design d = test::cobem_design();
  const double phi = 0.0;
  const Workspace ws = constant_orientation_workspace(d, phi);
  const Vec2 start(-0.2, -0.2);
  for (const WorkingMode mode : {WorkingMode{7}, WorkingMode{0}, WorkingMode{5}}) {
    SingularityFreeOptions o;
    o.min_type1_margin = 0.05;
    o.min_type2_margin = 0.05;
    o.resolution = 120;
    const SingularityFreeRegion r = singularity_free_region(d, ws, phi, start, mode, o);
    const double ref = reference_area(d, phi, ws.bounding_box(), start, mode, 0.05, 0.05, 240);
    ASSERT_EQ(r.seeded, ref > 0.0) << mode.to_string();
    if (!r.seeded) continue;
    EXPECT_GT(r.area, 0.0);
    // The fine lattice's own error is about half the coarse one's.
    EXPECT_NEAR(r.area, ref, 1.5 * r.error_bound) << mode.to_string();
    EXPECT_LE(r.area, ws.area() + r.error_bound);
  }
}

TEST(SingularityFree, RegionCellsAreFreeAndOfOneSign) {
  std::mt19937_64 rng(3);
  int checked = 0, split_by_type2 = 0;
  for (int trial = 0; trial < 12; ++trial) {
    const Design d = test::random_design(rng);
    const double phi = 0.2 * trial - 1.0;
    const Workspace ws = constant_orientation_workspace(d, phi);
    if (ws.empty()) continue;
    SingularityFreeOptions o;
    o.resolution = 60;
    o.classify_all = true;
    const WorkingMode mode{static_cast<std::uint8_t>(trial % 8)};
    // A start far outside seeds nothing but, with classify_all, labels every cell; its first
    // free cell centre then seeds the real run.
    const SingularityFreeRegion probe = singularity_free_region(d, ws, phi, {1e9, 1e9}, mode, o);
    EXPECT_FALSE(probe.seeded);
    EXPECT_EQ(probe.area, 0.0);
    Vec2 start;
    bool found = false;
    for (std::size_t i = 0; i < probe.cells.size() && !found; ++i) {
      if (probe.cells[i] == Cell::free) {
        start = centre_of(probe, i);
        found = true;
      }
    }
    if (!found) continue;
    const SingularityFreeRegion r = singularity_free_region(d, ws, phi, start, mode, o);
    ASSERT_TRUE(r.seeded);
    int sign = 0;
    bool other_sign_free = false;
    for (std::size_t i = 0; i < r.cells.size(); ++i) {
      const Vec2 c = centre_of(r, i);
      const Pose p(c.x(), c.y(), phi);
      const IkResult ik = inverse_kinematics(d, p, mode);
      if (r.cells[i] == Cell::outside) {
        EXPECT_FALSE(ik.reachable && inside_rings(leg_rings(d, phi), c));
        continue;
      }
      ASSERT_TRUE(ik.reachable);
      const Jacobians jac = jacobians(d, p, ik);
      const bool free = jac.type1_margin > kSingularMargin && jac.type2_margin > kSingularMargin;
      EXPECT_EQ(r.cells[i] == Cell::singular, !free);
      const int s = jac.det_Jp > 0.0 ? 1 : -1;
      if (r.cells[i] == Cell::region) {
        EXPECT_TRUE(free);
        if (sign == 0) sign = s;
        EXPECT_EQ(s, sign);
      } else if (r.cells[i] == Cell::free && s != sign) {
        other_sign_free = true;
      }
    }
    // Without classify_all, the cells marked are exactly those the flood fill visits: the
    // region and its 4-neighbours (cells classified ahead, a row block at a time, stay unvisited
    // until the fill asks for them), with the same region.
    SingularityFreeOptions fill_only = o;
    fill_only.classify_all = false;
    const SingularityFreeRegion f = singularity_free_region(d, ws, phi, start, mode, fill_only);
    ASSERT_EQ(f.cells.size(), r.cells.size());
    EXPECT_EQ(f.region_cells, r.region_cells);
    int unvisited = 0;
    for (std::size_t i = 0; i < f.cells.size(); ++i) {
      const int ix = static_cast<int>(i % static_cast<std::size_t>(f.nx));
      const int iy = static_cast<int>(i / static_cast<std::size_t>(f.nx));
      bool next_to_region = false;
      for (const auto& [dx, dy] : {std::pair{1, 0}, {-1, 0}, {0, 1}, {0, -1}}) {
        const int jx = ix + dx, jy = iy + dy;
        if (jx < 0 || jy < 0 || jx >= f.nx || jy >= f.ny) continue;
        next_to_region |= f.cells[static_cast<std::size_t>(jy * f.nx + jx)] == Cell::region;
      }
      EXPECT_EQ(f.cells[i] == Cell::region, r.cells[i] == Cell::region) << i;
      if (f.cells[i] == Cell::region) continue;
      EXPECT_EQ(f.cells[i] != Cell::unvisited, next_to_region) << i;
      if (f.cells[i] != Cell::unvisited) {
        EXPECT_EQ(f.cells[i], r.cells[i]) << i;
      }
      unvisited += f.cells[i] == Cell::unvisited ? 1 : 0;
    }
    EXPECT_GT(unvisited, 0);
    split_by_type2 += other_sign_free ? 1 : 0;
    EXPECT_LE(r.area, ws.area() + r.error_bound);
    ++checked;
  }
  EXPECT_GE(checked, 6);
  EXPECT_GE(split_by_type2, 1);  // some workspace is cut by a Type II curve the fill respects
}

TEST(SingularityFree, ConvergesWithResolution) {
  const Design d = test::cobem_design();
  const Workspace ws = constant_orientation_workspace(d, 0.3);
  SingularityFreeOptions coarse, fine;
  coarse.resolution = 80;
  fine.resolution = 320;
  coarse.min_type1_margin = fine.min_type1_margin = 0.05;
  coarse.min_type2_margin = fine.min_type2_margin = 0.05;
  const SingularityFreeRegion a = singularity_free_region(d, ws, 0.3, {0.0, 0.0}, WorkingMode{7}, coarse);
  const SingularityFreeRegion b = singularity_free_region(d, ws, 0.3, {0.0, 0.0}, WorkingMode{7}, fine);
  ASSERT_TRUE(a.seeded && b.seeded);
  EXPECT_NEAR(a.area, b.area, a.error_bound + b.error_bound);
  EXPECT_LT(b.error_bound, 0.3 * a.error_bound);  // the bound falls like h
  EXPECT_NEAR(a.cell, 4.0 * b.cell, 1e-12);
}

TEST(SingularityFree, UnseededStarts) {
  const Design d = test::cobem_design();
  const Workspace ws = constant_orientation_workspace(d, 0.0);
  SingularityFreeOptions o;
  // Outside the workspace.
  EXPECT_FALSE(singularity_free_region(d, ws, 0.0, {3.0, 3.0}, WorkingMode{7}, o).seeded);
  // Margins no pose reaches.
  o.min_type2_margin = 1.01;
  const SingularityFreeRegion r = singularity_free_region(d, ws, 0.0, {0.0, 0.0}, WorkingMode{7}, o);
  EXPECT_FALSE(r.seeded);
  EXPECT_EQ(r.area, 0.0);
  // An empty workspace.
  EXPECT_FALSE(singularity_free_region(d, Workspace(), 0.0, {0.0, 0.0}, WorkingMode{7}, {}).seeded);
  o.resolution = 1;
  EXPECT_THROW(singularity_free_region(d, ws, 0.0, {0.0, 0.0}, WorkingMode{7}, o), std::invalid_argument);
}

TEST(WorkspaceMetricsBatch, MatchesTheParts) {
  const Design d = test::cobem_design();
  std::vector<Pose> samples;
  for (int k = 0; k <= 100; ++k) samples.emplace_back(-0.2 + 0.004 * k, -0.2 + 0.004 * k, 0.00735 * k);
  SingularityFreeOptions o;
  o.min_type1_margin = 0.05;
  o.min_type2_margin = 0.05;
  const WorkspaceMetrics m = workspace_metrics(d, 0.0, samples, WorkingMode{7}, o);
  const Workspace ws = constant_orientation_workspace(d, 0.0);
  EXPECT_DOUBLE_EQ(m.area, ws.area());
  EXPECT_EQ(m.components, ws.component_count());
  EXPECT_EQ(m.holes, ws.hole_count());
  EXPECT_EQ(m.arcs, static_cast<int>(ws.arc_count()));
  EXPECT_TRUE(m.trajectory_inside);
  EXPECT_EQ(m.first_outside, -1);
  const SingularityFreeRegion r = singularity_free_region(d, ws, 0.0, {-0.2, -0.2}, WorkingMode{7}, o);
  EXPECT_DOUBLE_EQ(m.singularity_free_area, r.area);
  EXPECT_DOUBLE_EQ(m.singularity_free_error, r.error_bound);
  EXPECT_DOUBLE_EQ(m.grid_cell, r.cell);
  EXPECT_GT(m.singularity_free_area, 0.0);
  const WorkspaceMetrics none = workspace_metrics(d, 0.0, {}, WorkingMode{7}, o);
  EXPECT_TRUE(std::isnan(none.singularity_free_area));
  EXPECT_DOUBLE_EQ(none.area, ws.area());
}

}  // namespace
}  // namespace pkmx::geometry
