#pragma once
/// @file evaluate_kernel.hpp
/// The SIMD kernel of the per-leg-table route (evaluate_designs_separated): one working mode of
/// a tile of design points, lanes across the designs, each lane doing exactly the scalar
/// route's arithmetic in the scalar route's order (no fused multiply-add, no reassociation), so
/// every dispatch target gives the scalar route's bits. Built with Highway for every x86 target
/// it supports (SSE2 .. AVX-512) and dispatched at run time: the default build stays portable
/// and still runs at the machine's full width.

#include <cstddef>
#include <cstdint>
#include <limits>

#include "core/types.hpp"

namespace pkmx::kernel {

/// Designs per tile: a multiple of every target's lane count.
inline constexpr std::size_t kTileLanes = 128;
/// The widest vector of doubles of any target compiled in (AVX-512: 8). LegTables extends each
/// row of offsets cyclically by kMaxVectorLanes - 1 entries for it.
inline constexpr std::size_t kMaxVectorLanes = 8;
/// "No sample": the value of a first-sample field before its condition first holds.
inline constexpr double kNone = std::numeric_limits<double>::infinity();

/// Per-design state of one mode along the samples, structure of arrays over the tile. Sample
/// indices are held as doubles (exact below 2^53).
struct alignas(64) TileState {
  double sum_sq[3][kTileLanes];
  double peak_motor[3][kTileLanes];
  double peak[kTileLanes];          ///< running peak |tau|, -1 before the first sample
  double peak_sample[kTileLanes];
  double peak_motor_index[kTileLanes];
  double min_type2[kTileLanes];     ///< starts at 1
  double first_type2[kTileLanes];   ///< first sample with a Type II margin below the minimum (kNone: none)
  double first_crossed[kTileLanes]; ///< first sample where det J_p changes sign (kNone: none)
  double first_torque[kTileLanes];  ///< first sample with |tau| above max_torque (kNone: none)
  double failed[kTileLanes];        ///< sample where the Type II margin is singular, the lane stops (kNone: none)
  double last_positive[kTileLanes]; ///< 1 when det J_p > 0 at the last sample
  double active[kTileLanes];        ///< 1 while the lane is evaluated
  /// First sample not evaluated: set when the lane stops (the singular sample, or the one after
  /// the flagged sample of a bounded run) and, for lanes still active, to k_end at the end of a call.
  /// Samples evaluated = next - the sample the lane started at.
  double next[kTileLanes];
  // Bounded evaluation only (see evaluate_designs_bounded in evaluate.cpp):
  double bound[kTileLanes];         ///< best feasible peak of the design's other modes (+inf: none)
  double pruned[kTileLanes];        ///< 1 once the running peak exceeded the bound
};

/// What the kernel reads: the three legs' structure-of-arrays tables for the tile's mode (every
/// lane runs the same mode), each lane's offset index per leg, and the study's constants. Field c
/// of sample k of lane l's leg i is legs[i][(k * 8 + c) * stride[i] + index[i][l]]; entries q in
/// [count[i], stride[i]) of a row repeat entry q mod count[i] (LegTables' layout).
struct TileInput {
  const double* legs[3] = {nullptr, nullptr, nullptr};
  std::size_t stride[3] = {0, 0, 0};
  std::size_t count[3] = {0, 0, 0};
  std::int64_t index[3][kTileLanes] = {};
  const Vec3* platform_force = nullptr;
  double inv_length = 1.0;
  double min_type2_margin = 0.0;
  double max_torque = 0.0;  ///< >= 0 or NaN (the kernel flags the torque limit from the running peak)
  double singular_margin = 0.0;
};

/// Advances lanes [0, lanes) over samples [k_begin, k_end). Lanes past `lanes` up to the next
/// multiple of the vector width must hold valid offset indices and active = 0. With `bounded`,
/// a lane stops after the first sample where a condition of infeasibility appears (next = that
/// sample + 1) and is marked pruned once its running peak exceeds its bound.
void advance_tile(const TileInput& in, TileState& st, std::size_t lanes, std::size_t k_begin, std::size_t k_end,
                  bool bounded = false);

/// Name of the target advance_tile dispatches to now (e.g. "AVX2").
const char* dispatch_target_name();

}  // namespace pkmx::kernel
