#pragma once
/// @file evaluate.hpp
/// Evaluation of design points along a trajectory, two ways:
///  - per pose (evaluate_design_direct): the core's full evaluation at every sample; works for
///    any design, the reference;
///  - separated (LegTables + evaluate_design_separated): each leg's kinematics and its share of
///    the task-space inertial force depend only on that leg's base, lengths and mode, so they
///    are computed once per leg, offset value and mode sign; a design point then costs only the
///    3x3 assembly, two determinants and the solve per sample.
/// Both give the same metrics (tested).

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "core/model.hpp"
#include "core/trajectory.hpp"
#include "engine/metrics.hpp"
#include "job/job.hpp"

namespace pkmx {

/// Per-sample torques of a design in one mode (optional output of evaluate_design_direct).
struct TorqueSeries {
  std::vector<Vec3> tau;
  std::vector<double> type1_margin, type2_margin, det_Jp;
};

/// Evaluates one mode of a design along a trajectory with the core per-pose evaluation.
DesignMetrics evaluate_mode_direct(const Design& design, const SampledTrajectory& traj, WorkingMode mode,
                                   const StudyLimits& limits, TorqueSeries* series = nullptr);

/// Evaluates every candidate mode and keeps the best (see better_candidate). Once some mode is
/// feasible, a later mode stops at its first infeasible sample (it cannot be kept): the result,
/// feasible_modes included, is that of evaluate_design_direct_full.
DesignMetrics evaluate_design_direct(const Design& design, const SampledTrajectory& traj,
                                     const std::vector<WorkingMode>& modes, const StudyLimits& limits);
/// Every candidate mode evaluated in full, the best kept: the reference of evaluate_design_direct.
DesignMetrics evaluate_design_direct_full(const Design& design, const SampledTrajectory& traj,
                                          const std::vector<WorkingMode>& modes, const StudyLimits& limits);

/// True when candidate a is better than b: feasible before infeasible; among feasible the lower
/// peak torque; among infeasible the later status in DesignStatus order (torque_limit is the
/// least bad), then the lower peak torque (NaN last). Ties keep b (the earlier candidate).
bool better_candidate(const DesignMetrics& a, const DesignMetrics& b);

/// One leg's precomputed terms at one sample: kLegFields doubles, one cache line.
struct LegSample {
  double jp[3];      ///< row of J_p
  double j_theta;    ///< J_theta_ii
  double force[3];   ///< task-space force F_i of the leg's crank and coupler
  /// |[jp_x, jp_y, jp_z / L]| = l2 |N_i|: with it the Type II margin |det N| / prod |N_i| is
  /// |det J_p| / (L prod_i row_norm_i), so the row of N need not be stored.
  double row_norm;
};
inline constexpr std::size_t kLegFields = sizeof(LegSample) / sizeof(double);
static_assert(kLegFields == 8);

/// What a leg's samples say about the whole trajectory, at one offset value and mode sign.
struct LegSummary {
  std::int32_t first_unreachable = -1;  ///< first sample the leg cannot reach; -1 if none
  std::int32_t first_singular = -1;     ///< first sample with |sin(alpha - theta)| <= kSingularMargin
  std::int32_t first_below_type1 = -1;  ///< first sample with |sin(alpha - theta)| < the study's minimum
  double min_type1_margin = 1.0;        ///< min |sin(alpha - theta)| over the samples
};

/// A leg at one offset value and mode sign, along the whole trajectory, on its own.
struct LegTable : LegSummary {
  std::vector<LegSample> samples;  ///< zero past the last sample the leg reaches without singularity
};

/// Leg tables of one outer combination (trajectory, platform, lengths), for every leg, offset
/// index and mode sign (sign index 0 for '-', 1 for '+'). The samples are stored as structure of
/// arrays, the offsets of a leg innermost: field c of sample k of offset j of leg i is
/// lanes(i, sign)[(k * kLegFields + c) * stride(i) + j], and the entries q from offsets(i) to
/// stride(i) - 1 of each such row repeat entry q mod offsets(i) (at least 7 of them). The SIMD
/// kernel's lanes are consecutive design points, which differ mostly in leg 3's offset, the
/// innermost axis: it loads a field of a sample for all its lanes with one vector load, also
/// where leg 3's offsets wrap around.
class LegTables {
 public:
  /// Builds the tables for `design` (offsets taken from the grids) in parallel when called from a
  /// oneTBB context; only the signs used by `modes` are built.
  LegTables(const Design& design, const std::array<Grid, 3>& offsets, const SampledTrajectory& traj,
            const std::vector<WorkingMode>& modes, const StudyLimits& limits, bool parallel);

  const LegSummary& summary(int leg, std::uint32_t offset_index, int sign) const {
    return summaries_[static_cast<std::size_t>(leg)][offset_index * 2 + sign_index(sign)];
  }
  /// The leg's samples for one mode sign (empty where no mode uses the sign).
  const double* lanes(int leg, int sign) const { return lanes_[static_cast<std::size_t>(leg)][sign_index(sign)]; }
  /// Offsets of the leg (its grid's size).
  std::size_t offsets(int leg) const { return count_[static_cast<std::size_t>(leg)]; }
  /// Distance between a row of offsets and the next (next field or sample), in doubles.
  std::size_t stride(int leg) const { return stride_[static_cast<std::size_t>(leg)]; }
  /// Field c of sample k of one leg table.
  double field(int leg, std::uint32_t offset_index, int sign, std::size_t k, std::size_t c) const {
    return lanes(leg, sign)[(k * kLegFields + c) * stride(leg) + offset_index];
  }
  std::size_t samples() const { return samples_; }
  /// The platform's own task-space force [m (a_C - g); I phidd] at every sample.
  const std::vector<Vec3>& platform_force() const { return platform_force_; }
  double characteristic_length() const { return characteristic_length_; }
  std::size_t bytes() const;

 private:
  static std::size_t sign_index(int sign) { return sign > 0 ? 1 : 0; }
  struct FreeAligned {
    void operator()(double* p) const;
  };
  std::array<std::vector<LegSummary>, 3> summaries_;
  std::unique_ptr<double[], FreeAligned> block_;
  std::array<std::array<double*, 2>, 3> lanes_{};
  std::array<std::size_t, 3> count_{};
  std::array<std::size_t, 3> stride_{};
  std::vector<Vec3> platform_force_;
  std::size_t samples_ = 0;
  double characteristic_length_ = 1.0;
};

/// Builds one leg's table (the unit the parallel build distributes).
LegTable build_leg_table(const Design& design, int leg, const SampledTrajectory& traj, int sign,
                         const StudyLimits& limits);

/// Evaluates one mode of a design point from leg tables. Allocation-free.
DesignMetrics evaluate_mode_separated(const LegTables& tables, const std::array<std::uint32_t, 3>& offset_index,
                                      WorkingMode mode,
                                      const StudyLimits& limits);

/// Many design points of one LegTables at once, each as evaluate_design_separated would give it
/// (identical results, every field), in tiles of design points x chunks of samples so the tables
/// stay in cache. out.size() == offset_index.size(). Allocation-free.
///
/// With bound_modes (the default) and several modes, a mode stops being evaluated as soon as it
/// cannot be the kept one: at its first infeasible sample once another mode of the design is
/// feasible, and, once its running peak |tau| exceeds the best feasible peak of the design's
/// modes so far, only its feasibility is followed further (for feasible_modes). Designs with no
/// feasible mode are finished in full. bound_modes = false evaluates every mode in full.
void evaluate_designs_separated(const LegTables& tables, std::span<const std::array<std::uint32_t, 3>> offset_index,
                                const std::vector<WorkingMode>& modes, const StudyLimits& limits,
                                std::span<DesignMetrics> out, bool bound_modes = true);

/// Every candidate mode, best kept (better_candidate).
DesignMetrics evaluate_design_separated(const LegTables& tables, const std::array<std::uint32_t, 3>& offset_index,
                                        const std::vector<WorkingMode>& modes, const StudyLimits& limits);

}  // namespace pkmx
