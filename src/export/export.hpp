#pragma once
/// @file export.hpp
/// The machine-config emitter behind `pkmx export`: from one design point of an explore output
/// to the files that program the real machine (docs/machine-config.md), verified before they
/// are written and refused when unsafe.
///
///   results.h5 --(job text, study, row)--> Design + working mode + platform path
///     --IK, rates, inverse dynamics per sample--> JointTrajectory (theta unwrapped)
///     --checks: stored metrics, limits, FK round trip, ID round trip, continuity-->
///     DIR/machine.json, DIR/trajectory.csv, DIR/platform_path.csv, DIR/ros2/*.yaml
///
/// Everything is written into a temporary folder beside DIR, re-read and re-verified there
/// (check_export), and only then renamed to DIR, so DIR either appears complete or not at all.

#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "core/model.hpp"
#include "core/trajectory.hpp"
#include "export/machine_limits.hpp"
#include "job/job.hpp"

namespace pkmx {

/// Exit code of a safety refusal (documented in docs/machine-config.md). The CLI's other codes
/// are in src/cli/common.hpp: 0 ok, 1 I/O or internal error, 2 bad input.
inline constexpr int kExitRefused = 3;

inline constexpr const char* kMachineConfigFormat = "pkmx-machine-config";
/// format_version of an offline export (the axes stand still during the motion).
inline constexpr int kMachineConfigVersion = 1;
/// format_version of an online export: the linear axes move during the motion (axis_paths,
/// six-joint motion goal, 25-column trajectory.csv). A version-1 reader must refuse it.
inline constexpr int kMachineConfigOnlineVersion = 2;

/// The export would be unsafe, or could not be verified: nothing was written (exit code 3).
/// what() names the violated limit or check, the sample time and the value.
class ExportRefused : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Bad input to the exporter: an unreadable results file, a bad option, DIR in the way (exit 2).
class ExportInputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Which files an export writes. machine.json and platform_path.csv are always written.
enum class ExportFormat {
  all,      ///< trajectory.csv, ros2/ and mujoco/
  neutral,  ///< trajectory.csv only
  ros2,     ///< ros2/ only
  mujoco,   ///< mujoco/machine.xml, with trajectory.csv (the commands `pkmx simulate` applies)
};
std::optional<ExportFormat> parse_export_format(std::string_view text);
const char* to_string(ExportFormat format);

/// The joint-space trajectory the rotary motors follow, structure of arrays, SI units.
struct JointTrajectory {
  std::vector<double> t;           ///< s
  std::vector<Vec3> theta;         ///< rad, unwrapped: continuous along the motion
  std::vector<Vec3> theta_dot;     ///< rad/s
  std::vector<Vec3> theta_ddot;    ///< rad/s^2
  std::vector<Vec3> tau;           ///< N m, the torque each motor applies to its crank
  /// Online exports only (empty otherwise): the linear axes along the motion, s_i along +u_i
  /// from the rail centre A0_i (m, m/s, m/s^2), and F_i, the force each linear motor applies to
  /// its carriage (N, positive along +u_i).
  std::vector<Vec3> s, s_dot, s_ddot, force;
  std::size_t size() const { return t.size(); }
  bool online() const { return !s.empty(); }
};

/// The axis paths of an online design (core/axis_path.hpp): per axis a clamped B-spline of
/// `degree` over [0, duration] with `knots` free control values; the full control polygon
/// repeats the first and the last value three times. An inactive axis has constant values
/// (its offset).
struct AxisPathDefinition {
  int degree = 5;
  int knots = 0;
  double duration = 0.0;                          ///< s
  std::vector<double> knot_vector;                ///< s, clamped, knots + degree - 1 + degree + 1 entries
  std::array<std::vector<double>, 3> control;     ///< m, the free values v_0 .. v_{k-1} per axis
  std::vector<int> active;                        ///< 0-based axes that move
  std::array<double, 3> carriage_mass{};          ///< kg

  /// The clamped knot vector of core/axis_path.hpp for knots values over [0, duration].
  static std::vector<double> clamped_knots(int knots, double duration, int degree = 5);
  /// The full control polygon of axis i (knots + 4 points).
  std::vector<double> polygon(std::size_t axis) const;
  /// s, sdot, sddot of axis i at t by de Boor's recursion on the polygon and its derivative
  /// polygons (independent of AxisPathBasis' weight tables). Throws std::invalid_argument for
  /// an inconsistent definition.
  std::array<double, 3> state(std::size_t axis, double t) const;
  /// A bound on |d^3 s_i/dt^3| over [0, T]: the largest |control point| of the third-derivative
  /// spline (convex hull), m/s^3.
  double jerk_bound(std::size_t axis) const;
};

/// Singularity measures along the path, per sample (see Jacobians).
struct PathMeasures {
  std::vector<double> type1_margin, type2_margin, det_Jp;
};

/// angle + 2 pi k for the integer k that brings it closest to reference (ties: the smaller).
double unwrap_near(double angle, double reference);

/// IK, joint rates and inverse dynamics (virtual-work route) at every sample of the platform
/// path in `mode`; theta is unwrapped sample to sample. Throws ExportRefused at the first sample
/// the design cannot follow (unreachable or exactly singular), naming its time and the reason.
JointTrajectory joint_trajectory(const Design& design, const SampledTrajectory& path, WorkingMode mode,
                                 PathMeasures* measures = nullptr);

/// The same with the linear axes following `axes` (online): per sample the bases move to s(t),
/// IK, rates and inverse dynamics include the moving-base terms, and the result carries s,
/// sdot, sddot and the linear-motor forces F.
JointTrajectory joint_trajectory(const Design& design, const SampledTrajectory& path, WorkingMode mode,
                                 const AxisPathDefinition& axes, PathMeasures* measures = nullptr);

/// Singularity measures at the path's poses in `mode` (every pose must be reachable).
/// With joints.online(), at the moved bases of each sample.
PathMeasures path_measures(const Design& design, const SampledTrajectory& path, WorkingMode mode,
                           const JointTrajectory* joints = nullptr);

/// Tolerances of verify_joint_trajectory.
struct VerifyTolerances {
  double fk_position = 1e-9;     ///< m
  double fk_orientation = 1e-9;  ///< rad
  /// Platform velocity and acceleration rebuilt from the joint rates vs the path's, relative to
  /// max(1, the path's peak) of each (unit-free).
  double rates_relative = 1e-8;
  /// Torques from the Lagrangian route on the rebuilt motion vs the emitted ones, relative to
  /// max(1 N m, the emitted peak |tau|).
  double torque_relative = 1e-8;
  /// Online: s, sdot, sddot of the emitted columns vs an independent evaluation of the axis
  /// paths, relative to max(1, peak) of each (m, m/s, m/s^2); linear-motor forces as torques.
  double axis_relative = 1e-9;
};

/// What verify_joint_trajectory measured (maxima over the samples).
struct Verification {
  double fk_position_error = 0.0;     ///< m: |FK(theta_k) - (x_k, y_k)|
  double fk_orientation_error = 0.0;  ///< rad: |FK(theta_k).phi - phi_k|
  double velocity_error = 0.0;        ///< relative, see VerifyTolerances::rates_relative
  double acceleration_error = 0.0;    ///< relative
  double torque_error = 0.0;          ///< N m: |tau_Lagrange - tau_emitted|
  double torque_error_relative = 0.0; ///< torque_error / max(1 N m, peak |tau|)
  /// Largest continuity residual as a fraction of its allowance (<= 1 passes), see the .cpp.
  double continuity_ratio = 0.0;
  int assembly_sign = 0;              ///< sign of det J_p, the same at every sample
  // Online exports only (0 otherwise).
  double force_error = 0.0;           ///< N: |F_Lagrange - F_emitted|
  double force_error_relative = 0.0;  ///< force_error / max(1 N, peak |F|)
  double axis_path_error = 0.0;       ///< relative: emitted s, sdot, sddot vs the path definition
  double axis_continuity_ratio = 0.0; ///< largest continuity residual of s, sdot, sddot / allowance
};

/// Checks the emitted joint trajectory against the platform path it was made for, with only the
/// joint-space data: forward kinematics (Newton from the previous sample's FK pose) reproduces
/// every pose; J_p^-1 J_theta maps the joint rates back onto the path's velocity and
/// acceleration; the Lagrangian inverse dynamics of that motion (an independent route)
/// reproduces the emitted torques; theta is continuous (no 2 pi slip, no branch jump); det J_p
/// keeps its sign (one assembly mode). Throws ExportRefused naming the check, time and value.
/// Online (joints.online()): FK at each sample's moved bases; the rates are rebuilt with the
/// axes' rates; the Lagrangian route with (theta, s) actuated reproduces tau and F; s, sdot,
/// sddot equal `axes` evaluated independently and are continuous (s by the corrected
/// trapezoid, sdot by the trapezoid of sddot, sddot by the path's jerk bound). `axes` is
/// required when joints.online().
Verification verify_joint_trajectory(const Design& design, WorkingMode mode, const SampledTrajectory& path,
                                     const JointTrajectory& joints, const VerifyTolerances& tol = {},
                                     const AxisPathDefinition* axes = nullptr);

/// The limits an export is checked against, resolved: command line over the job's [machine]
/// over defaults. An empty optional is a limit that was not given and is not checked.
struct ResolvedLimits {
  std::optional<std::array<double, 3>> max_torque;        ///< N m
  std::optional<std::array<double, 3>> max_speed;         ///< rad/s
  std::optional<std::array<double, 3>> max_acceleration;  ///< rad/s^2
  double min_type1_margin = 0.0;
  double min_type2_margin = 0.0;
  std::array<double, 3> stroke{};  ///< m, the real axes' travel
  double axis_speed = 0.05;        ///< m/s
  std::array<std::string, 3> motor_joints{"motor_1", "motor_2", "motor_3"};
  std::array<std::string, 3> axis_joints{"axis_1", "axis_2", "axis_3"};
  /// Online exports: the linear motors' limits along the motion (m/s, m/s^2, N per axis).
  std::optional<std::array<double, 3>> axis_max_speed, axis_max_acceleration, axis_max_force;
  /// Per limit, where its value came from: "command line", "job", "study limits", "design",
  /// "default" or "not given". Keys: max_torque, max_speed, max_acceleration, min_type1_margin,
  /// min_type2_margin, stroke, axis_speed.
  std::vector<std::pair<std::string, std::string>> sources;
};

/// Default speed of the linear-axis positioning goal, m/s.
inline constexpr double kDefaultAxisSpeed = 0.05;

/// `online`: the online study's [study.online] (fallback for the axis limits, source "study
/// online"); nullptr for offline exports, which record no axis limits.
ResolvedLimits resolve_limits(const std::optional<MachineLimits>& job, const MachineLimits& command_line,
                              const StudyLimits& study, const Design& design, const OnlineSpec* online = nullptr);

/// What the motors will see along the emitted trajectory.
struct ExpectedMetrics {
  double peak_torque = 0.0;       ///< N m, max over motors and samples of |tau|
  int peak_torque_motor = 0;      ///< 0-based
  double peak_torque_time = 0.0;  ///< s
  std::array<double, 3> peak_torque_per_motor{}, rms_torque{};  ///< N m
  std::array<double, 3> peak_speed{};         ///< rad/s, max |thetadot_i|
  std::array<double, 3> peak_acceleration{};  ///< rad/s^2, max |thetaddot_i|
  double min_type1_margin = 1.0, min_type2_margin = 1.0;
  // Online exports only.
  std::array<double, 3> peak_axis_speed{};         ///< m/s
  std::array<double, 3> peak_axis_acceleration{};  ///< m/s^2
  std::array<double, 3> peak_force{};              ///< N
  std::array<double, 3> min_s{}, max_s{};          ///< m
};
ExpectedMetrics expected_metrics(const JointTrajectory& joints, const PathMeasures& measures);

/// Refuses (ExportRefused) when an axis offset lies outside its stroke, or when at some sample a
/// margin is below its minimum or a torque, speed or acceleration above its limit; the message
/// names the first violation in time (limit, motor or axis, sample time, value, limit value)
/// and the peak of that quantity. Online (joints.online()): the stroke at every sample, and the
/// linear motors' speed, acceleration and force limits (axis_max_*), after the rotary ones.
void check_limits(const Design& design, const JointTrajectory& joints, const PathMeasures& measures,
                  const ResolvedLimits& limits);

/// One `pkmx export` run.
struct ExportRequest {
  std::filesystem::path results;           ///< explore output (.h5)
  std::string study;
  std::optional<std::uint64_t> index;      ///< design point of the study; none: its best feasible one
  std::filesystem::path out_dir;           ///< DIR: must not exist, or be an empty folder
  std::optional<double> rate;              ///< Hz; none: the trajectory's own samples
  ExportFormat format = ExportFormat::all;
  MachineLimits limits;                    ///< from the command line; wins over the job's [machine]
};

struct ExportReport {
  std::filesystem::path dir;
  std::string study;
  std::uint64_t index = 0;
  std::size_t samples = 0;
  Verification verification;
  ExpectedMetrics expected;
  ResolvedLimits limits;
  std::vector<std::string> warnings;  ///< e.g. limits that were not given and so not checked
  bool online = false;                ///< the online optimum of an online study (moving axes)
};

/// Exports one design (see the file comment). Throws ExportRefused (nothing written),
/// ExportInputError, JobError (the stored job does not parse) or std::runtime_error (I/O).
ExportReport export_design(const ExportRequest& request);

struct CheckReport {
  std::size_t samples = 0;
  Verification verification;
  ExpectedMetrics expected;
  std::vector<std::string> files;  ///< the data files whose SHA-256 matched
  bool online = false;             ///< an online export (format_version 2)
};

/// Re-reads an export and re-runs the verification: every listed file's SHA-256, the CSV and
/// YAML contents, FK/ID/continuity, the limits and the expected metrics. Throws ExportRefused
/// for an export that is corrupt or fails a check, ExportInputError when DIR is not an export.
CheckReport check_export(const std::filesystem::path& dir);

/// The passive joints along `path` (the bases moving along `axes`, when given) against the real
/// machine's elbow_range / platform_joint_range (radians): ExportRefused naming the limit, the
/// leg and the range it turns over when one is left; nothing when neither range is given.
void check_joint_ranges(const Design& design, const SampledTrajectory& path, WorkingMode mode,
                        const AxisPathDefinition* axes, const MachineLimits& machine);

/// The shortest decimal text that reads back as exactly `value` and that YAML 1.1 readers
/// (PyYAML, hence `ros2 action send_goal`) take as a float: always a '.' in the mantissa and a
/// signed exponent ("0.0", "1.5", "1.0e-05"). Finite values only.
std::string format_float(double value);

}  // namespace pkmx
