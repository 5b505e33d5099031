#pragma once
/// @file mjcf.hpp
/// The designed machine as a MuJoCo model (MJCF, mujoco/machine.xml of an export): plain text
/// built from the Design, so writing it needs no MuJoCo (docs/simulation.md).
///
/// Per leg i a carriage on a slide joint `axis_i` along the rail u_i, the crank on a hinge
/// `motor_i` at the carriage, the coupler on a hinge `elbow_i` at the crank's end; the platform
/// on two slides `platform_x`, `platform_y` and a hinge `platform_phi`; each loop closed by a
/// `connect` equality at B_i. The model is assembled at the first sample (MuJoCo takes the
/// second body's point of a connect from qpos0), with every joint's `ref` set so that qpos holds
/// the export's own coordinates: s_i (m from the rail centre), theta_i (absolute crank angle),
/// alpha_i - theta_i, and x, y, phi.

#include <array>
#include <optional>
#include <string>

#include "core/model.hpp"
#include "core/types.hpp"

namespace pkmx {

/// MuJoCo's integration and closure settings written into the model (docs/simulation.md).
struct MjcfSolver {
  double timestep = 1e-4;  ///< s; RK4
  /// Time constant of the loop closures and axis holds, s: twice the time step (the smallest
  /// MuJoCo accepts), damping ratio 1.
  double closure_timeconst = 2e-4;
  /// solimp of the closures: impedance d close to 1 (nearly hard constraints).
  std::array<double, 3> closure_solimp{0.9999, 0.9999, 0.001};
};

/// What the model is built from: the machine at t = 0 and the motion's first sample.
struct MjcfInput {
  Design design;              ///< the legs' offsets are s(0)
  WorkingMode mode;
  Vec3 start_pose = Vec3::Zero();     ///< (x, y, phi) at the first sample
  Vec3 start_pose_dot = Vec3::Zero(); ///< its rate (keyframe qvel)
  Vec3 start_theta = Vec3::Zero();    ///< rad, the first row of trajectory.csv
  Vec3 start_theta_dot = Vec3::Zero();  ///< rad/s
  Vec3 start_s_dot = Vec3::Zero();    ///< m/s, online designs
  bool online = false;                ///< the axes move (their holds are inactive)
  std::array<double, 3> stroke{};     ///< m, the real axes' travel: slide ranges
  std::optional<std::array<double, 3>> max_torque;      ///< N m: motor control ranges
  std::optional<std::array<double, 3>> axis_max_force;  ///< N: axis control ranges
  std::string name = "pkmx";          ///< the model's name
  MjcfSolver solver;
};

/// Smallest mass (kg) and inertia (kg m^2) MuJoCo accepts for a moving body; a job's zero (a
/// massless carriage, a point-mass link) is written as these (docs/simulation.md).
inline constexpr double kMjcfMinMass = 1e-6;
inline constexpr double kMjcfMinInertia = 1e-12;

/// Tag in the model's <custom><text name="pkmx"> so that `pkmx simulate` recognises its own
/// models.
inline constexpr const char* kMjcfTag = "pkmx-mujoco-twin 1";

/// The MJCF text. Throws std::invalid_argument when the start pose is not reachable in `mode`.
std::string mjcf_model(const MjcfInput& input);

/// The body masses and z-inertias (about the centre of mass) the model gives a leg's bodies and
/// the platform: the job's values, raised to kMjcfMinMass / kMjcfMinInertia where smaller.
double mjcf_mass(double job_mass);
double mjcf_inertia(double job_inertia);

}  // namespace pkmx
