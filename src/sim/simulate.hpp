#pragma once
/// @file simulate.hpp
/// The physics twin behind `pkmx simulate` (docs/simulation.md): an export's MuJoCo model
/// (DIR/mujoco/machine.xml) driven by the export's own commands (DIR/trajectory.csv), its
/// platform compared with the planned path (DIR/platform_path.csv). The only layer that links
/// MuJoCo.

#include <array>
#include <cstddef>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>

namespace pkmx::sim {

/// Exit code of a simulation whose tracking errors exceed the tolerance (README, --help).
inline constexpr int kExitOutsideTolerance = 4;

/// Default tolerances of `pkmx simulate`: platform position (m) and orientation (rad).
inline constexpr double kDefaultPositionTolerance = 1e-4;
inline constexpr double kDefaultOrientationTolerance = 1e-4;

/// Default joint-space PD gains of `--pd`: motors N m/rad and N m s/rad, axes N/m and N s/m.
inline constexpr double kDefaultMotorKp = 2000.0, kDefaultMotorKd = 50.0;
inline constexpr double kDefaultAxisKp = 20000.0, kDefaultAxisKd = 400.0;

/// A missing, damaged or foreign input file (exit code 2); what() names the file, the element
/// and what was expected.
class SimInputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct SimulateOptions {
  std::filesystem::path dir;            ///< an export folder with mujoco/machine.xml and trajectory.csv
  std::optional<double> dt;             ///< s, the integration step; none: the model's timestep
  /// Joint-space PD on the exported theta(t) and, for online designs, s(t), added to the
  /// feedforward: motors (N m/rad, N m s/rad) and axes (N/m, N s/m). Zero: feedforward only.
  std::array<double, 3> kp{}, kd{}, axis_kp{}, axis_kd{};
  double scale_torque = 1.0;            ///< multiplies the exported tau (what-if runs)
  double position_tolerance = kDefaultPositionTolerance;        ///< m
  double orientation_tolerance = kDefaultOrientationTolerance;  ///< rad
  bool write_csv = true;                ///< DIR/simulation.csv
};

/// What a simulation measured: maxima over the samples of trajectory.csv.
struct SimulationResult {
  std::size_t samples = 0;            ///< rows of trajectory.csv
  std::size_t steps = 0;              ///< integration steps
  double duration = 0.0;              ///< s
  double dt = 0.0;                    ///< s, the nominal step
  bool online = false;                ///< the axes were driven by the exported forces
  double max_position_error = 0.0;    ///< m, |(x, y) - planned|
  double max_position_error_time = 0.0;  ///< s
  double max_orientation_error = 0.0; ///< rad, |phi - planned|
  double max_joint_error = 0.0;       ///< rad, |theta_i - exported theta_i|
  double max_axis_error = 0.0;        ///< m, |s_i - exported s_i| (offline: the offsets)
  double max_closure_residual = 0.0;  ///< m, the largest |B_i(coupler) - B_i(platform)|
  /// J: the largest |E(t) - E(0) - W(t)|, E the mechanical energy (MuJoCo's), W the actuators'
  /// work; and, for scale, the largest kinetic energy.
  double energy_drift = 0.0, max_kinetic_energy = 0.0;
  bool diverged = false;              ///< MuJoCo reported a bad state (errors then are those up to it)
  std::string divergence;             ///< MuJoCo's warning
  bool within_tolerance = false;
  double wall_time = 0.0;             ///< s, the integration alone
  std::filesystem::path csv;          ///< DIR/simulation.csv when written
};

/// Loads DIR/mujoco/machine.xml, starts from its keyframe, applies the exported feedforward
/// (tau scaled by scale_torque; an online design's F) interpolated at every step, plus the PD,
/// integrates over the motion and measures. Throws SimInputError for missing, damaged or
/// foreign inputs and bad options, std::runtime_error for I/O failures.
SimulationResult simulate(const SimulateOptions& options);

}  // namespace pkmx::sim
