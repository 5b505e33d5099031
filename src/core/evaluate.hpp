#pragma once
/// @file evaluate.hpp
/// One full pose evaluation: IK, Jacobians, margins, joint rates and inverse dynamics. The unit
/// of work of `pkmx inspect`, of studies that do not separate per leg, and of the benchmark.

#include <cstdint>
#include <string>

#include "core/dynamics.hpp"
#include "core/kinematics.hpp"
#include "core/model.hpp"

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
PoseEvaluation evaluate_pose(const Design& design, const Pose& p, const Vec3& pdot, const Vec3& pddot,
                             WorkingMode mode, bool with_svd = false, const AxisMotion* axes = nullptr);

}  // namespace pkmx
