#pragma once
/// @file realtime.hpp
/// The model for a controller's real-time loop: prepare a design once (outside the loop), then
/// per cycle `inverse_dynamics(prepared, pose, vel, acc[, axes])`: no heap allocation, no
/// exception, no lock, and the same bits as evaluate_pose (evaluate.hpp), which it calls.
/// docs/library.md describes the contract and how it is tested.

#include <cstdint>
#include <optional>

#include "core/evaluate.hpp"
#include "core/model.hpp"
#include "core/types.hpp"

namespace pkmx::rt {

/// Outcome of a call. The first four are evaluate_pose's PoseStatus, with the same codes.
enum class Status : std::uint8_t {
  ok = 0,
  unreachable = 1,      ///< a leg cannot reach its platform joint: nothing but the status is valid
  type1_singular = 2,   ///< a leg is straight or folded: theta and the margins valid, no torques
  type2_singular = 3,   ///< det J_p = 0: theta and the margins valid, no torques
  invalid_input = 4,    ///< a pose, rate or axis value is NaN or infinite (nothing evaluated)
  not_prepared = 5,     ///< the PreparedDesign was never prepared, or its prepare() failed
  invalid_design = 6,   ///< prepare(): a length, mass or rail that no machine has (see prepare)
};

/// "ok", "unreachable", ... (static strings).
const char* to_string(Status status) noexcept;

/// The linear axes' state at this cycle: positions (the legs' offsets, m from the rail centre
/// along +u_i), speeds (m/s) and accelerations (m/s^2). Without it the axes stand still at the
/// prepared design's offsets.
struct AxisState {
  Vec3 s = Vec3::Zero();
  Vec3 s_dot = Vec3::Zero();
  Vec3 s_ddot = Vec3::Zero();
};

/// The singularity measures of the pose (valid unless unreachable); see Jacobians.
struct Margins {
  double type1 = 0.0;   ///< in [0, 1], 0 at a Type I singularity
  double type2 = 0.0;   ///< in [0, 1], 0 at a Type II singularity
  double det_Jp = 0.0;  ///< m^4; its sign is the platform's assembly branch
};

/// What a cycle gets back. Fields that the status makes undefined are 0, never NaN.
struct Result {
  Status status = Status::not_prepared;
  Vec3 theta = Vec3::Zero();  ///< rad, crank angles (reachable poses)
  Vec3 tau = Vec3::Zero();    ///< N m, motor torques (status ok)
  Vec3 force = Vec3::Zero();  ///< N, linear-motor forces on the carriages along +u_i (status ok)
  Margins margins;

  bool ok() const noexcept { return status == Status::ok; }
};

/// A design and its working mode, with the per-leg constants packed for the pose kernel.
/// Immutable after prepare(): one PreparedDesign may be shared by any number of threads.
class PreparedDesign {
 public:
  PreparedDesign() = default;  ///< not prepared: inverse_dynamics returns Status::not_prepared

  bool prepared() const noexcept { return evaluator_.has_value(); }
  /// The prepared design; only when prepared().
  const Design& design() const noexcept { return evaluator_->design(); }
  WorkingMode mode() const noexcept { return mode_; }

 private:
  friend Status prepare(const Design& design, WorkingMode mode, PreparedDesign& out) noexcept;
  friend Result inverse_dynamics(const PreparedDesign& prepared, const Pose& p, const Vec3& pdot,
                                 const Vec3& pddot) noexcept;
  friend Result inverse_dynamics(const PreparedDesign& prepared, const Pose& p, const Vec3& pdot,
                                 const Vec3& pddot, const AxisState& axes) noexcept;
  std::optional<PoseEvaluator> evaluator_;
  WorkingMode mode_;
};

/// Prepares design in working mode for inverse_dynamics: checks it (finite values, positive link
/// lengths and characteristic length, unit rails to 1e-9, non-negative masses and inertias;
/// else invalid_design and out left unprepared), packs it and makes one evaluation, so that
/// the SIMD target choice and every other first-call cost happen here, not in the loop. Not
/// real-time: call it before the loop. Returns ok or invalid_design.
Status prepare(const Design& design, WorkingMode mode, PreparedDesign& out) noexcept;

/// Inverse kinematics, margins and inverse dynamics of the prepared design at pose p (x, y in
/// m, phi in rad) with platform velocity pdot and acceleration pddot, the linear axes at rest
/// at the design's offsets. Bit for bit evaluate_pose(design, p, pdot, pddot, mode).
Result inverse_dynamics(const PreparedDesign& prepared, const Pose& p, const Vec3& pdot,
                        const Vec3& pddot) noexcept;

/// The same with the linear axes at axes.s moving at axes.s_dot, axes.s_ddot (online
/// redundancy). Bit for bit evaluate_pose(design with offsets axes.s, p, pdot, pddot, mode,
/// false, &AxisMotion{axes.s_dot, axes.s_ddot}). The axis positions are not checked against
/// the strokes: that is the trajectory's business (pkmx export checks it at every sample).
Result inverse_dynamics(const PreparedDesign& prepared, const Pose& p, const Vec3& pdot, const Vec3& pddot,
                        const AxisState& axes) noexcept;

}  // namespace pkmx::rt
