#pragma once
/// @file buildable_tables.hpp
/// The buildable measures (core/buildable.hpp) of a whole offset grid on the batch route, with
/// the bits of evaluate_build. What depends on one leg only (its joint angles, motor rates, its
/// part of the footprint, its crank against the platform, whose joints do not move with the
/// offsets) is reduced once per leg, sign and offset, as the torque route's leg tables are; the
/// link pairs of two legs once per pair of their offsets: a lower bound per run of samples (the
/// links' boxes over it, or their distance at its middle sample less how far their ends stray),
/// the runs visited lowest bound first until the bound reaches the minimum, and a box test per
/// sample before any exact capsule distance. Per design there remain the error from the
/// motors' resolution and the dexterity, which need the three legs together: bounds from the
/// legs' Jacobian rows (tabled) at a stride of samples give values to beat (the scalar route at
/// their extremes), perturbation bounds from the strided samples and the legs' row drifts (tabled
/// per half run) rule out whole runs of samples, a branch-free, division-free pass over each
/// sample of the others rules out those that cannot reach them, bounds at the samples left
/// tighten them, and only the samples the bounds cannot rule out are evaluated by the scalar
/// route (in sample order, with its update rules, so the sample and value kept are its own).

#include <array>
#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

#include "core/buildable.hpp"
#include "core/trajectory.hpp"
#include "job/job.hpp"

namespace pkmx {

/// Per-thread buffers of BuildTables::evaluate (sized on first use, then reused).
struct BuildScratch {
  std::vector<double> position, orientation, dexterity, top, packed;
  std::vector<std::uint64_t> candidate;
  std::vector<std::uint32_t> index;
  std::vector<double> reference;        ///< per strided sample: the perturbation bounds' values
  std::vector<std::uint64_t> ruled_out;  ///< per half run
  std::size_t exact = 0;  ///< samples evaluated by the scalar route (for tests and benchmarks)
};

class BuildTables {
 public:
  /// Tables of `design` (its offsets replaced by the grid's) along traj for the signs the modes
  /// use; moving: the study's active axes. parallel: build with oneTBB (the result is the same).
  BuildTables(const Design& design, const std::array<Grid, 3>& offsets, const SampledTrajectory& traj,
              const std::vector<WorkingMode>& modes, const std::array<bool, 3>& moving, bool parallel = true);

  /// evaluate_build(design, traj, mode, moving), bit for bit, for the design at offset_index
  /// (design: the grid's design there, StudyPlan::design).
  BuildMetrics evaluate(const Design& design, const std::array<std::uint32_t, 3>& offset_index, WorkingMode mode,
                        BuildScratch& scratch) const;

  /// The smallest clearance of one body pair group along the motion: value, first sample where
  /// it is reached and the pair's place in pose_clearance's order (its bodies).
  struct Reach {
    double value = std::numeric_limits<double>::infinity();
    std::int32_t sample = -1;
    std::int8_t order = -1;
  };

 private:
  // Per leg, sign and offset: everything that depends on that leg alone.
  struct LegEntry {
    bool ok = false;  // every sample reachable with sin_gap != 0
    std::array<double, 2> elbow{}, joint{};  // min, max (continuous)
    double speed = 0.0, accel = 0.0;         // peak |thetadot|, |thetaddot|
    std::int32_t speed_sample = 0, accel_sample = 0;
    Box box;
    Vec2 base = Vec2::Zero();  // A_i
    Reach crank_platform;
  };
  // Fields of the per-sample rows of a leg (structure of arrays, samples contiguous).
  enum Field : std::size_t { kMx, kMy, kRx, kRy, kRz, kW, kQ, kFields };

  std::size_t entry(int leg, int sign_index, std::uint32_t offset) const {
    return (static_cast<std::size_t>(leg) * 2 + static_cast<std::size_t>(sign_index)) * max_offsets_ + offset;
  }
  const double* row(std::size_t e, Field f) const { return rows_.get() + (e * kFields + f) * samples_count_; }
  std::size_t pair_entry(int pair, int si, int sj, std::uint32_t oi, std::uint32_t oj) const {
    return ((static_cast<std::size_t>(pair) * 4 + static_cast<std::size_t>(si * 2 + sj)) * max_offsets_ + oi) *
               max_offsets_ +
           oj;
  }
  void build_leg(const Design& design, int leg, int sign_index, std::uint32_t offset, double value);
  void build_pair(const Design& design, int pair, int si, int sj, std::uint32_t oi, std::uint32_t oj);

  const SampledTrajectory* traj_;
  std::array<bool, 3> moving_{};
  std::size_t samples_count_ = 0, max_offsets_ = 0, chunks_ = 0, halves_ = 0;
  std::array<std::size_t, 3> offsets_{};
  std::vector<std::array<Vec2, 3>> triangle_;  // platform joints B_i per sample (no offset in them)
  std::vector<LegEntry> legs_;
  std::unique_ptr<double[]> rows_;  // written where a leg is built, never read elsewhere
  // Per entry: the rows x, y, z, w, q at the strided samples (evaluate's seeds), contiguous.
  std::unique_ptr<double[]> strided_rows_;
  std::size_t strided_count_ = 0;
  std::vector<std::array<Box, 2>> chunk_boxes_;  // per entry and chunk: crank, coupler
  std::vector<std::array<double, 2>> chunk_radius_;  // per entry and chunk: how far crank, coupler stray
  // Per entry, field and half run (fields contiguous over the halves): the largest |r - r_f|^2
  // of the J_p row, |w - w_f|^2 of the weight, |(q x, q y) - (q x, q y)_f|^2 and
  // |q z - (q z)_f|^2 (f the half's strided sample).
  enum DriftField : std::size_t { kDriftRow, kDriftWeight, kDriftHxy, kDriftHz, kDriftFields };
  std::vector<double> drift_;
  std::vector<Reach> pairs_;
  std::array<BodyShape, 3> crank_{}, coupler_{};
};

}  // namespace pkmx
