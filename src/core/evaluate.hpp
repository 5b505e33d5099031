#pragma once
/// @file evaluate.hpp
/// One full pose evaluation: IK, Jacobians, margins, joint rates and inverse dynamics. The unit
/// of work of `pkmx inspect`, of studies that do not separate per leg, and of the benchmark.

#include <cstdint>
#include <string>

#include "core/dynamics.hpp"
#include "core/kinematics.hpp"
#include "core/model.hpp"
#include "core/pose_kernel.hpp"

namespace pkmx {

/// Outcome of a pose evaluation, in order of precedence.
enum class PoseStatus : std::uint8_t {
  ok = 0,
  unreachable = 1,     ///< a leg cannot reach its platform joint (see IkResult::reason)
  type1_singular = 2,  ///< a leg is exactly straight or folded: thetadot undefined
  type2_singular = 3,  ///< det J_p = 0: the actuators cannot hold the platform
};

const char* to_string(PoseStatus status);

/// Margins at or below this are treated as exact singularities (no rates, no torques).
inline constexpr double kSingularMargin = 1e-12;

struct PoseEvaluation {
  PoseStatus status = PoseStatus::unreachable;
  IkResult ik;
  Jacobians jac;      ///< valid unless unreachable
  JointRates rates;   ///< valid when ok
  Vec3 tau = Vec3::Zero();  ///< N m, valid when ok
  /// N, valid when ok: the force each linear motor applies to its carriage, positive along +u_i.
  /// Non-zero in general even with the axes at rest: it is the force that holds the carriage
  /// against the legs' reaction and gravity. Includes the carriage mass (Leg::carriage_mass).
  Vec3 force = Vec3::Zero();

  bool ok() const { return status == PoseStatus::ok; }
  /// Human-readable reason; "" when ok.
  std::string reason() const;
};

/// Evaluates the design at (p, pdot, pddot) in the given working mode. Allocation-free.
/// with_svd adds the SVD-based Type II measure (Jacobians::type2_inverse_condition).
/// axes: the linear axes' rates (positions are the legs' offsets); nullptr = at rest, where tau
/// is bit for bit the offline torque. The rates and torques include the moving-base terms.
/// The axes at rest go through the SIMD kernel (pose_kernel.hpp), one leg per lane; moving axes
/// and the special cases of solve_leg through evaluate_pose_scalar, whose bits the kernel gives.
PoseEvaluation evaluate_pose(const Design& design, const Pose& p, const Vec3& pdot, const Vec3& pddot,
                             WorkingMode mode, bool with_svd = false, const AxisMotion* axes = nullptr);

/// The reference route of evaluate_pose: the same steps one leg at a time in scalar code.
PoseEvaluation evaluate_pose_scalar(const Design& design, const Pose& p, const Vec3& pdot, const Vec3& pddot,
                                    WorkingMode mode, bool with_svd = false, const AxisMotion* axes = nullptr);

/// What a batch run keeps of a pose evaluation: status, margins, det J_p and (when ok) tau.
struct PoseBrief {
  PoseStatus status = PoseStatus::unreachable;
  double type1_margin = 0.0;  ///< valid unless unreachable
  double type2_margin = 0.0;
  double det_Jp = 0.0;
  Vec3 tau = Vec3::Zero();    ///< valid when ok
};

/// evaluate_pose for one design at many poses, with the design's per-leg constants packed for
/// the kernels once: the same bits.
class PoseEvaluator {
 public:
  /// Poses per call of evaluate_briefs.
  static constexpr std::size_t kMaxBatch = pose_kernel::kBlock;

  explicit PoseEvaluator(const Design& design);
  PoseEvaluation evaluate(const Pose& p, const Vec3& pdot, const Vec3& pddot, WorkingMode mode,
                          bool with_svd = false, const AxisMotion* axes = nullptr) const;
  /// The briefs of evaluate(p[k], pdot[k], pddot[k], mode) for k < count <= kMaxBatch, axes at
  /// rest, lanes across the poses (the engine's per-pose route along a trajectory). cos_phi and
  /// sin_phi, when given, hold std::cos and std::sin of each p[k].z() (computed once by a caller
  /// that evaluates several modes along one trajectory).
  void evaluate_briefs(const Pose* p, const Vec3* pdot, const Vec3* pddot, std::size_t count, WorkingMode mode,
                       PoseBrief* out, const double* cos_phi = nullptr, const double* sin_phi = nullptr) const;
  const Design& design() const { return design_; }

 private:
  Design design_;
  pose_kernel::LegLanes lanes_;
};

}  // namespace pkmx
