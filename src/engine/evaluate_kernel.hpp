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

#include "core/types.hpp"

namespace pkmx {

struct LegSample;

namespace kernel {

/// Designs per tile: a multiple of every target's lane count.
inline constexpr std::size_t kTileLanes = 32;

/// Per-design state of one mode along the samples, structure of arrays over the tile. Sample
/// indices are held as doubles (exact below 2^53). -1: none yet.
struct alignas(64) TileState {
  double sum_sq[3][kTileLanes];
  double peak_motor[3][kTileLanes];
  double peak[kTileLanes];          ///< running peak |tau|, -1 before the first sample
  double peak_sample[kTileLanes];
  double peak_motor_index[kTileLanes];
  double min_type2[kTileLanes];     ///< starts at 1
  double first_type2[kTileLanes];   ///< first sample with a Type II margin below the minimum
  double first_crossed[kTileLanes]; ///< first sample where det J_p changes sign
  double first_torque[kTileLanes];  ///< first sample with |tau| above max_torque
  double failed[kTileLanes];        ///< sample where the Type II margin is singular (lane stops)
  double last_positive[kTileLanes]; ///< 1 when det J_p > 0 at the last sample
  double active[kTileLanes];        ///< 1 while the lane is evaluated
  double count[kTileLanes];         ///< samples evaluated
  // Bounded evaluation only (see ModeRun::advance_bounded in evaluate.cpp):
  double bound[kTileLanes];         ///< best feasible peak of the design's other modes (+inf: none)
  double pruned[kTileLanes];        ///< 1 once the running peak exceeded the bound
  double next[kTileLanes];          ///< first sample not evaluated
};

/// What the kernel reads: per lane the three legs' sample arrays, and the study's constants.
struct TileInput {
  const LegSample* legs[3][kTileLanes];
  const Vec3* platform_force = nullptr;
  double inv_length = 1.0;
  double min_type2_margin = 0.0;
  double max_torque = 0.0;
  double singular_margin = 0.0;
};

/// Advances lanes [0, lanes) over samples [k_begin, k_end). Lanes past `lanes` up to the next
/// multiple of the vector width must hold valid pointers and active = 0. With `bounded`, a
/// lane stops after the first sample where a condition of infeasibility appears (next = that
/// sample + 1) and is marked pruned once its running peak exceeds its bound; lanes that reach
/// k_end get next = k_end.
void advance_tile(const TileInput& in, TileState& st, std::size_t lanes, std::size_t k_begin, std::size_t k_end,
                  bool bounded = false);

/// Name of the target advance_tile dispatches to now (e.g. "AVX2").
const char* dispatch_target_name();

}  // namespace kernel
}  // namespace pkmx
