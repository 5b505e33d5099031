// The singularity-free region by flood fill over a grid of the core's singularity measures,
// clipped by the leg rings (the fast double form of the exact workspace).
#include "geometry/singularity_free.hpp"

#include <algorithm>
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
  // most kSingularMargin, is singular.
  const auto classify_point = [&](const Vec2& c, int& sign) {
    if (!inside_rings(rings, c)) return Cell::outside;
    const Pose p(c.x(), c.y(), phi);
    const IkResult ik = inverse_kinematics(design, p, mode, cos_phi, sin_phi);
    if (!ik.reachable) return Cell::outside;
    const Jacobians jac = jacobians(design, p, ik);
    sign = jac.det_Jp > 0.0 ? 1 : (jac.det_Jp < 0.0 ? -1 : 0);
    const bool free = jac.type1_margin > kSingularMargin && jac.type1_margin >= options.min_type1_margin &&
                      jac.type2_margin > kSingularMargin && jac.type2_margin >= options.min_type2_margin;
    return free ? Cell::free : Cell::singular;
  };
  const auto classify = [&](int ix, int iy) {
    const std::size_t i = g.index(ix, iy);
    if (out.cells[i] == Cell::unvisited) {
      int sign = 0;
      out.cells[i] = classify_point(g.centre(ix, iy), sign);
      det_sign[i] = static_cast<std::int8_t>(sign);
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
