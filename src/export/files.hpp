#pragma once
/// @file files.hpp
/// The file formats of an export (docs/machine-config.md): writers and strict readers for the
/// joint-trajectory CSV, the platform-path CSV, the ROS 2 goal YAML, and the design's JSON form.
/// Internal to pkmx_export (export.cpp and check.cpp).

#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/model.hpp"
#include "core/trajectory.hpp"
#include "export/export.hpp"

namespace pkmx::exporter {

using Json = nlohmann::ordered_json;

/// The header line of trajectory.csv (without the newline).
inline constexpr const char* kJointCsvHeader =
    "t,theta1,theta2,theta3,thetadot1,thetadot2,thetadot3,thetaddot1,thetaddot2,thetaddot3,tau1,tau2,tau3";
/// The header of an online export's trajectory.csv: the 13 columns above, then the linear axes.
inline constexpr const char* kOnlineJointCsvHeader =
    "t,theta1,theta2,theta3,thetadot1,thetadot2,thetadot3,thetaddot1,thetaddot2,thetaddot3,tau1,tau2,tau3,"
    "s1,s2,s3,sdot1,sdot2,sdot3,sddot1,sddot2,sddot3,force1,force2,force3";
/// The header line of platform_path.csv.
inline constexpr const char* kPathCsvHeader = "t,x,y,phi,xdot,ydot,phidot,xddot,yddot,phiddot";

/// 13 columns, or 25 when joints.online().
std::string joint_csv(const JointTrajectory& joints);
std::string path_csv(const SampledTrajectory& path);
/// Strict readers: exactly the header (read_joint_csv: either header), then rows of finite numbers. Throw ExportRefused naming
/// the file and line (a malformed file in an export is a corrupt export).
JointTrajectory read_joint_csv(const std::filesystem::path& file);
SampledTrajectory read_path_csv(const std::filesystem::path& file);

/// builtin_interfaces/Duration of t seconds, rounded to the nanosecond.
struct RosDuration {
  long long sec = 0;
  long long nanosec = 0;
};
RosDuration ros_duration(double t);

/// One trajectory_msgs/JointTrajectoryPoint as written and read back.
struct GoalPoint {
  std::vector<double> positions, velocities, accelerations, effort;
  RosDuration time_from_start;
};
struct Goal {
  std::vector<std::string> joint_names;
  std::vector<GoalPoint> points;
};

/// control_msgs/action/FollowJointTrajectory goal of the rotary motors: one point per sample.
std::string motion_goal_yaml(const JointTrajectory& joints, const std::array<std::string, 3>& names,
                             const std::string& comment);
/// Online: one goal for the six joints, the linear axes first (positions s, velocities sdot,
/// accelerations sddot, effort F), then the rotary motors (theta, thetadot, thetaddot, tau).
std::string online_motion_goal_yaml(const JointTrajectory& joints, const std::array<std::string, 3>& axis_names,
                                    const std::array<std::string, 3>& motor_names, const std::string& comment);
/// Goal of the linear axes: one point at the offsets, at rest, time_from_start = duration.
std::string axes_goal_yaml(const std::array<double, 3>& offsets, const std::array<std::string, 3>& names,
                           double duration, const std::string& comment);
/// Reads a goal in exactly the layout the writers above produce. Throws ExportRefused.
Goal read_goal_yaml(const std::filesystem::path& file);

/// The design in machine.json form, and back (bitwise: doubles are written round-trip exact).
/// with_carriage adds legs[i].carriage_mass (online exports); design_from_json reads it when
/// present (0 otherwise).
Json design_json(const Design& design, double platform_radius, bool with_carriage = false);
Design design_from_json(const Json& j);

/// Writes a file and fsyncs it. Throws std::runtime_error naming the file.
void write_file(const std::filesystem::path& file, const std::string& content);
/// fsync(2) on a file or folder. Throws std::runtime_error naming it.
void fsync_path(const std::filesystem::path& path);
std::string read_file(const std::filesystem::path& file);

/// A number in messages: 6 significant digits ("%.6g").
std::string num(double v);

}  // namespace pkmx::exporter
