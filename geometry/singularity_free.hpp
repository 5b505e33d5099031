#pragma once
/// @file singularity_free.hpp
/// The singularity-free workspace: the connected part of a constant-orientation workspace that
/// contains a start point and no Type I or Type II singularity, on a grid of the singularity
/// measures clipped by the workspace. Method, resolution and error bound: docs/workspace.md.

#include <cstdint>
#include <span>
#include <vector>

#include "core/model.hpp"
#include "core/types.hpp"
#include "geometry/workspace.hpp"

namespace pkmx::geometry {

struct SingularityFreeOptions {
  /// A point is free when its Type I margin is >= this and > kSingularMargin (core/evaluate.hpp),
  /// the test the batch applies to a study's limits.min_type1_margin.
  double min_type1_margin = 0.0;
  double min_type2_margin = 0.0;  ///< the same for the Type II margin
  /// Cells along the longer side of the workspace's bounding box (>= 2); the cell side is
  /// h = max(width, height) / resolution.
  int resolution = 128;
  /// Classify every cell of the grid, not only those the flood fill reaches (for plots).
  bool classify_all = false;
};

/// What a grid cell's centre is.
enum class Cell : std::uint8_t {
  unvisited = 0,  ///< not classified (the flood fill never reached it)
  outside = 1,    ///< outside the workspace
  singular = 2,   ///< in the workspace, a margin below its limit
  free = 3,       ///< free of singularities but not connected to the start
  region = 4,     ///< in the singularity-free region of the start
};

struct SingularityFreeRegion {
  bool seeded = false;    ///< the start lies in the workspace, free of singularities
  double area = 0.0;      ///< m^2: h^2 times the number of region cells
  /// m^2: h^2 times the number of cells that have a 4-neighbour across the region's boundary
  /// (on either side). Bounds |area - true area| when the boundary has no feature smaller than a
  /// cell (docs/workspace.md); roughly 2 h times the boundary length.
  double error_bound = 0.0;
  double cell = 0.0;           ///< m, the cell side h
  double x0 = 0.0, y0 = 0.0;   ///< m, the lower-left corner of cell (0, 0)
  int nx = 0, ny = 0;
  double phi = 0.0;            ///< rad
  WorkingMode mode;
  std::size_t region_cells = 0;
  /// nx * ny cells, cell (ix, iy) at index iy * nx + ix, centre (x0 + (ix + 1/2) h, y0 + (iy + 1/2) h).
  std::vector<Cell> cells;
};

/// The singularity-free region of `start` (its x, y) in `workspace`, the constant-orientation
/// workspace of `design` at orientation phi, in working mode `mode`. Cells are joined across a
/// shared edge when both are free and det J_p has the same sign at both centres (a sign change
/// means a Type II singularity lies between them, even where no centre falls below the margin).
SingularityFreeRegion singularity_free_region(const Design& design, const Workspace& workspace, double phi,
                                              const Vec2& start, WorkingMode mode,
                                              const SingularityFreeOptions& options = {});

/// The workspace area from the same grid without the singularity test, for cross-checks:
/// h^2 times the number of cells whose centre is inside, with the same kind of error bound.
struct GridArea {
  double area = 0.0;         ///< m^2
  double error_bound = 0.0;  ///< m^2
  double cell = 0.0;         ///< m
};
GridArea grid_area(const Workspace& workspace, std::span<const Ring> rings, int resolution);

}  // namespace pkmx::geometry
