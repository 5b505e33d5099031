#pragma once
/// @file machine_limits.hpp
/// The motor and axis limits of the real machine: the optional `[machine]` section of a job file
/// (documented in docs/machine-config.md), which `pkmx export` checks an export against.
///
/// This part depends on toml++ only (no other pkmx library), so the job parser can call
/// parse_machine_limits to validate the section without a dependency cycle.

#include <array>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>

#include <toml++/toml.h>

namespace pkmx {

/// Limits of the real machine. An empty optional means "not given": the corresponding check is
/// skipped, and the export records (and `pkmx export` prints) that it was not checked.
struct MachineLimits {
  std::optional<std::array<double, 3>> max_torque;        ///< N m, per motor, > 0
  std::optional<std::array<double, 3>> max_speed;         ///< rad/s, per motor, > 0
  std::optional<std::array<double, 3>> max_acceleration;  ///< rad/s^2, per motor, > 0
  /// Smallest allowed Type I and Type II margin, in [0, 1]. Not given: the study's own
  /// [study.limits] minima are used.
  std::optional<double> min_margin;
  /// m, per linear axis, >= 0: the travel of the real axis (|s_i| <= stroke_i / 2). Not given:
  /// the design's stroke.
  std::optional<std::array<double, 3>> stroke;
  /// m/s, > 0: the speed the linear-axis positioning goal is timed for. Not given: 0.05 m/s.
  std::optional<double> axis_speed;
  /// Limits of the linear motors along an online motion (the axes move during it), per axis,
  /// > 0: |sdot_i| in m/s, |sddot_i| in m/s^2, |F_i| in N. Not given: the online study's own
  /// [study.online] limits; unchecked for offline exports (the axes stand still).
  std::optional<std::array<double, 3>> axis_max_speed;
  std::optional<std::array<double, 3>> axis_max_acceleration;
  std::optional<std::array<double, 3>> axis_max_force;
  /// The real machine's passive-joint ranges, rad ([min, max] in degrees in the file), for every
  /// leg: the elbow angle (coupler relative to crank) and the platform-joint angle (coupler
  /// relative to the platform joint's direction towards the centre), continuous along the motion
  /// as core/buildable.hpp measures them. Not given: not checked beyond the study's own limits.
  std::optional<std::array<double, 2>> elbow_range;
  std::optional<std::array<double, 2>> platform_joint_range;
  std::optional<std::array<std::string, 3>> motor_joints;  ///< ROS 2 joint names of the motors
  std::optional<std::array<std::string, 3>> axis_joints;   ///< ROS 2 joint names of the linear axes

  /// This set with every value that `over` gives replacing ours (the command line over the job).
  [[nodiscard]] MachineLimits overridden_by(const MachineLimits& over) const;
};

/// A bad value in the [machine] section. Carries the pieces of the job parser's message so it
/// can be re-thrown as a JobError(file, key(), expected(), got()).
class MachineConfigError : public std::runtime_error {
 public:
  MachineConfigError(std::string key, std::string expected, std::string got);
  /// Full dotted key, e.g. "machine.max_torque[1]".
  const std::string& key() const { return key_; }
  const std::string& expected() const { return expected_; }
  const std::string& got() const { return got_; }

 private:
  std::string key_, expected_, got_;
};

/// Reads and validates a [machine] table; `path` is the table's own key path (used in messages).
/// Unknown keys are errors, as everywhere in a job file. Throws MachineConfigError.
MachineLimits parse_machine_limits(const toml::table& machine, std::string_view path = "machine");

/// The [machine] section of a job's TOML text, nullopt when it has none. Throws
/// MachineConfigError for a bad section, and for text that is not valid TOML (key "").
std::optional<MachineLimits> machine_limits_from_job_text(std::string_view text, std::string_view file);

}  // namespace pkmx
