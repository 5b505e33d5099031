// The singularity-free region by flood fill over a grid of the core's singularity measures,
// clipped by the leg rings (the fast double form of the exact workspace).
#include "geometry/singularity_free.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>

#include "core/evaluate.hpp"
#include "core/kinematics.hpp"

namespace pkmx::geometry {
namespace {

/// The grid over a workspace's bounding box: square cells of side h = extent / resolution,
/// centred on the box, with one cell of padding on every side so the region never touches the
/// grid's edge (padding cells lie outside the box, hence outside the workspace).
struct Grid {
  double h = 0.0, x0 = 0.0, y0 = 0.0;
  int nx = 0, ny = 0;

  Vec2 centre(int ix, int iy) const { return {x0 + (ix + 0.5) * h, y0 + (iy + 0.5) * h}; }
  std::size_t index(int ix, int iy) const {
    return static_cast<std::size_t>(iy) * static_cast<std::size_t>(nx) + static_cast<std::size_t>(ix);
  }
  std::size_t size() const { return static_cast<std::size_t>(nx) * static_cast<std::size_t>(ny); }
};

Grid make_grid(const Box& box, int resolution) {
  if (resolution < 2) throw std::invalid_argument("grid: expected resolution >= 2, got " + std::to_string(resolution));
  Grid g;
  const double w = box.x_max - box.x_min, t = box.y_max - box.y_min;
  const double extent = std::max(w, t);
  g.h = extent > 0.0 ? extent / resolution : 1e-9;
  const int cx = std::max(1, static_cast<int>(std::ceil(w / g.h - 1e-9)));
  const int cy = std::max(1, static_cast<int>(std::ceil(t / g.h - 1e-9)));
  g.nx = cx + 2;
  g.ny = cy + 2;
  g.x0 = 0.5 * (box.x_min + box.x_max) - 0.5 * g.nx * g.h;
  g.y0 = 0.5 * (box.y_min + box.y_max) - 0.5 * g.ny * g.h;
  return g;
}

constexpr int kDx[4] = {1, -1, 0, 0};
constexpr int kDy[4] = {0, 0, 1, -1};

/// h^2 times the number of cells with a 4-neighbour of the other kind (in / not in).
template <class InSet>
double boundary_error(const Grid& g, InSet in_set) {
  std::size_t n = 0;
  for (int iy = 0; iy < g.ny; ++iy) {
    for (int ix = 0; ix < g.nx; ++ix) {
      const bool in = in_set(ix, iy);
      for (int k = 0; k < 4; ++k) {
        const int jx = ix + kDx[k], jy = iy + kDy[k];
        if (jx < 0 || jy < 0 || jx >= g.nx || jy >= g.ny) continue;
        if (in_set(jx, jy) != in) {
          ++n;
          break;
        }
      }
    }
  }
  return static_cast<double>(n) * g.h * g.h;
}

}  // namespace

SingularityFreeRegion singularity_free_region(const Design& design, const Workspace& workspace, double phi,
                                              const Vec2& start, WorkingMode mode,
                                              const SingularityFreeOptions& options) {
  SingularityFreeRegion out;
  out.phi = phi;
  out.mode = mode;
  if (workspace.empty()) return out;
  const Grid g = make_grid(workspace.bounding_box(), options.resolution);
  out.cell = g.h;
  out.x0 = g.x0;
  out.y0 = g.y0;
  out.nx = g.nx;
  out.ny = g.ny;
  out.cells.assign(g.size(), Cell::unvisited);
  std::vector<std::int8_t> det_sign(g.size(), 0);
  const std::array<Ring, 3> rings = leg_rings(design, phi);
  const double cos_phi = std::cos(phi), sin_phi = std::sin(phi);  // one orientation for every cell

  // The free test of the batch (engine/evaluate.cpp): a margin below the study's minimum, or at
  // most kSingularMargin, is singular. Sets the sign of det J_p.
  const auto verdict = [&](double det_Jp, double type1_margin, double type2_margin, int& sign) {
    sign = det_Jp > 0.0 ? 1 : (det_Jp < 0.0 ? -1 : 0);
    const bool free = type1_margin > kSingularMargin && type1_margin >= options.min_type1_margin &&
                      type2_margin > kSingularMargin && type2_margin >= options.min_type2_margin;
    return free ? Cell::free : Cell::singular;
  };
  const auto classify_point = [&](const Vec2& c, int& sign) {
    if (!inside_rings(rings, c)) return Cell::outside;
    const Pose p(c.x(), c.y(), phi);
    const IkResult ik = inverse_kinematics(design, p, mode, cos_phi, sin_phi);
    if (!ik.reachable) return Cell::outside;
    const Jacobians jac = jacobians(design, p, ik);
    return verdict(jac.det_Jp, jac.type1_margin, jac.type2_margin, sign);
  };
  // The cells are classified a row block of kBatch cells at a time, when the flood fill first
  // needs one of them, through the kernel's batch route (poses in lanes): classify_point's test
  // on the same bits (the kernel gives those of inverse_kinematics + jacobians, test_pose_kernel).
  // A cell's class is a function of the cell alone, so the block's other cells are kept in
  // `cached` until the flood fill asks for them: out.cells marks only the cells it visits.
  constexpr std::size_t kBatch = PoseEvaluator::kMaxBatch;
  const PoseEvaluator evaluator(design);
  std::vector<Cell> cached(g.size(), Cell::unvisited);
  std::array<Pose, kBatch> poses;
  std::array<Vec3, kBatch> rest;
  std::array<double, kBatch> cosines, sines;
  std::array<std::size_t, kBatch> slots;
  std::array<PoseBrief, kBatch> briefs;
  rest.fill(Vec3::Zero());
  cosines.fill(cos_phi);
  sines.fill(sin_phi);
  const auto classify_block = [&](int first, int iy) {
    const int last = std::min(g.nx, first + static_cast<int>(kBatch));
    std::size_t count = 0;
    for (int ix = first; ix < last; ++ix) {
      const std::size_t i = g.index(ix, iy);
      const Vec2 c = g.centre(ix, iy);
      if (!inside_rings(rings, c)) {
        cached[i] = Cell::outside;
        continue;
      }
      poses[count] = Pose(c.x(), c.y(), phi);
      slots[count++] = i;
    }
    evaluator.evaluate_briefs(poses.data(), rest.data(), rest.data(), count, mode, briefs.data(), cosines.data(),
                              sines.data());
    for (std::size_t k = 0; k < count; ++k) {
      const PoseBrief& b = briefs[k];
      const std::size_t i = slots[k];
      if (b.status == PoseStatus::unreachable) {
        cached[i] = Cell::outside;
        continue;
      }
      int sign = 0;
      cached[i] = verdict(b.det_Jp, b.type1_margin, b.type2_margin, sign);
      det_sign[i] = static_cast<std::int8_t>(sign);
    }
  };
  const auto classify = [&](int ix, int iy) {
    const std::size_t i = g.index(ix, iy);
    if (out.cells[i] == Cell::unvisited) {
      if (cached[i] == Cell::unvisited) classify_block(ix - ix % static_cast<int>(kBatch), iy);
      out.cells[i] = cached[i];
    }
    return out.cells[i];
  };

  int start_sign = 0;
  out.seeded = classify_point(start, start_sign) == Cell::free;
  if (out.seeded) {
    const int sx = std::clamp(static_cast<int>(std::floor((start.x() - g.x0) / g.h)), 0, g.nx - 1);
    const int sy = std::clamp(static_cast<int>(std::floor((start.y() - g.y0) / g.h)), 0, g.ny - 1);
    // Every cell of a singularity-free region has det J_p of the start's sign (det J_p is
    // continuous and non-zero there), so growing through free cells of that sign never crosses
    // a Type II curve between two centres. The start's cell belongs to the region even if its
    // centre, a fraction of a cell away, does not.
    classify(sx, sy);
    out.cells[g.index(sx, sy)] = Cell::region;
    std::vector<std::pair<int, int>> stack{{sx, sy}};
    while (!stack.empty()) {
      const auto [ix, iy] = stack.back();
      stack.pop_back();
      for (int k = 0; k < 4; ++k) {
        const int jx = ix + kDx[k], jy = iy + kDy[k];
        if (jx < 0 || jy < 0 || jx >= g.nx || jy >= g.ny) continue;
        const std::size_t j = g.index(jx, jy);
        if (classify(jx, jy) == Cell::free && det_sign[j] == start_sign) {
          out.cells[j] = Cell::region;
          stack.emplace_back(jx, jy);
        }
      }
    }
  }
  if (options.classify_all) {
    for (int iy = 0; iy < g.ny; ++iy) {
      for (int ix = 0; ix < g.nx; ++ix) classify(ix, iy);
    }
  }
  if (!out.seeded) return out;
  for (const Cell c : out.cells) out.region_cells += c == Cell::region ? 1 : 0;
  out.area = static_cast<double>(out.region_cells) * g.h * g.h;
  out.error_bound =
      boundary_error(g, [&](int ix, int iy) { return out.cells[g.index(ix, iy)] == Cell::region; });
  return out;
}

GridArea grid_area(const Workspace& workspace, std::span<const Ring> rings, int resolution) {
  GridArea out;
  if (workspace.empty()) return out;
  const Grid g = make_grid(workspace.bounding_box(), resolution);
  std::vector<std::uint8_t> in(g.size(), 0);
  std::size_t count = 0;
  for (int iy = 0; iy < g.ny; ++iy) {
    for (int ix = 0; ix < g.nx; ++ix) {
      const bool inside = inside_rings(rings, g.centre(ix, iy));
      in[g.index(ix, iy)] = inside ? 1 : 0;
      count += inside ? 1 : 0;
    }
  }
  out.cell = g.h;
  out.area = static_cast<double>(count) * g.h * g.h;
  out.error_bound = boundary_error(g, [&](int ix, int iy) { return in[g.index(ix, iy)] != 0; });
  return out;
}

}  // namespace pkmx::geometry
