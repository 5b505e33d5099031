// check_export: re-read an export folder and re-run every verification on what is on disk.
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "export/export.hpp"
#include "export/files.hpp"
#include "export/sha256.hpp"

namespace pkmx {
namespace {

namespace fs = std::filesystem;
using exporter::Json;

using exporter::num;

std::optional<std::array<double, 3>> opt3(const Json& j) {
  if (j.is_null()) return std::nullopt;
  return std::array<double, 3>{j.at(0).get<double>(), j.at(1).get<double>(), j.at(2).get<double>()};
}
std::array<std::string, 3> names3(const Json& j) {
  return {j.at(0).get<std::string>(), j.at(1).get<std::string>(), j.at(2).get<std::string>()};
}

// A listed file: relative, inside the export, no '..'.
fs::path member(const fs::path& dir, const std::string& rel) {
  const fs::path p(rel);
  if (rel.empty() || p.is_absolute() || std::find(p.begin(), p.end(), fs::path("..")) != p.end()) {
    throw ExportRefused("machine.json: file path '" + rel + "' is not inside the export");
  }
  return dir / p;
}

void expect_close(const char* key, double stored, double computed, double slack) {
  if (!(std::abs(stored - computed) <= slack)) {
    throw ExportRefused(std::string("machine.json: expected.") + key + " = " + num(stored) +
                        " disagrees with the exported trajectory, which gives " + num(computed));
  }
}

CheckReport check(const fs::path& dir, const Json& config) {
  if (config.at("format").get<std::string>() != kMachineConfigFormat) {
    throw ExportRefused("machine.json: 'format' is not '" + std::string(kMachineConfigFormat) + "'");
  }
  const int version = config.at("format_version").get<int>();
  if (version != kMachineConfigVersion) {
    throw ExportRefused("machine.json: format_version " + std::to_string(version) + " is not supported (this pkmx reads " +
                        std::to_string(kMachineConfigVersion) + ")");
  }
  CheckReport report;
  // Every listed file: present and unchanged.
  auto hash_of_role = [&](const std::string& role) -> std::optional<std::string> {
    for (const Json& f : config.at("files"))
      if (f.at("role").get<std::string>() == role) return f.at("sha256").get<std::string>();
    return std::nullopt;
  };
  for (const Json& f : config.at("files")) {
    const std::string rel = f.at("path").get<std::string>();
    const fs::path file = member(dir, rel);
    std::error_code ec;
    if (!fs::is_regular_file(file, ec)) throw ExportRefused(file.string() + ": listed in machine.json but missing");
    const std::string expected = f.at("sha256").get<std::string>();
    const std::string actual = sha256_file_hex(file);
    if (actual != expected) {
      throw ExportRefused(file.string() + ": SHA-256 mismatch (machine.json has " + expected + ", the file has " + actual +
                          "): the file was changed or truncated after the export");
    }
    report.files.push_back(rel);
  }
  const Json& traj = config.at("trajectory");
  const Json& ros2 = config.at("ros2");
  const bool has_csv = !traj.at("file").is_null();
  if (has_csv && (hash_of_role("joint_trajectory") != traj.at("sha256").get<std::string>() ||
                  traj.at("file").get<std::string>() != "trajectory.csv")) {
    throw ExportRefused("machine.json: trajectory.sha256 does not match the listed trajectory.csv");
  }
  if (hash_of_role("platform_path") != config.at("platform_path").at("sha256").get<std::string>()) {
    throw ExportRefused("machine.json: platform_path.sha256 does not match the listed platform_path.csv");
  }
  if (!has_csv && ros2.is_null()) throw ExportRefused("machine.json: the export holds neither trajectory.csv nor ros2/");

  const Design design = exporter::design_from_json(config.at("design"));
  const int code = config.at("working_mode").at("code").get<int>();
  if (code < 0 || code > 7) throw ExportRefused("machine.json: working_mode.code " + std::to_string(code) + " is not 0..7");
  const WorkingMode mode{static_cast<std::uint8_t>(code)};
  if (config.at("working_mode").at("name").get<std::string>() != mode.to_string()) {
    throw ExportRefused("machine.json: working_mode.name does not match working_mode.code");
  }
  const SampledTrajectory path = exporter::read_path_csv(member(dir, config.at("platform_path").at("file").get<std::string>()));
  const std::size_t samples = traj.at("samples").get<std::size_t>();
  if (path.size() != samples) {
    throw ExportRefused("platform_path.csv: " + std::to_string(path.size()) + " samples, machine.json says " +
                        std::to_string(samples) + " (truncated?)");
  }

  JointTrajectory joints;
  if (has_csv) {
    joints = exporter::read_joint_csv(member(dir, "trajectory.csv"));
    if (joints.size() != samples) {
      throw ExportRefused("trajectory.csv: " + std::to_string(joints.size()) + " samples, machine.json says " +
                          std::to_string(samples) + " (truncated?)");
    }
  }
  if (!ros2.is_null()) {
    if (hash_of_role("ros2_motion_goal") != ros2.at("motion_goal").at("sha256").get<std::string>() ||
        hash_of_role("ros2_axes_goal") != ros2.at("axes_goal").at("sha256").get<std::string>()) {
      throw ExportRefused("machine.json: the ros2 goals' sha256 do not match the listed files");
    }
    const fs::path motion_file = member(dir, ros2.at("motion_goal").at("file").get<std::string>());
    const exporter::Goal motion = exporter::read_goal_yaml(motion_file);
    const auto motors = names3(ros2.at("motor_joints"));
    if (motion.joint_names != std::vector<std::string>(motors.begin(), motors.end())) {
      throw ExportRefused(motion_file.string() + ": joint_names differ from machine.json ros2.motor_joints");
    }
    if (motion.points.size() != samples) {
      throw ExportRefused(motion_file.string() + ": " + std::to_string(motion.points.size()) +
                          " points, machine.json says " + std::to_string(samples));
    }
    JointTrajectory from_goal;
    for (std::size_t k = 0; k < samples; ++k) {
      const exporter::GoalPoint& p = motion.points[k];
      if (p.positions.size() != 3 || p.velocities.size() != 3 || p.accelerations.size() != 3 || p.effort.size() != 3) {
        throw ExportRefused(motion_file.string() + ": point " + std::to_string(k) + " does not hold 3 values per field");
      }
      const double t = static_cast<double>(p.time_from_start.sec) + 1e-9 * static_cast<double>(p.time_from_start.nanosec);
      if (!(std::abs(t - path.t[k]) <= 0.5e-9 + 1e-12 * std::abs(path.t[k]))) {
        throw ExportRefused(motion_file.string() + ": point " + std::to_string(k) + " at " + num(t) +
                            " s, the platform path at " + num(path.t[k]) + " s");
      }
      from_goal.t.push_back(path.t[k]);
      from_goal.theta.emplace_back(p.positions[0], p.positions[1], p.positions[2]);
      from_goal.theta_dot.emplace_back(p.velocities[0], p.velocities[1], p.velocities[2]);
      from_goal.theta_ddot.emplace_back(p.accelerations[0], p.accelerations[1], p.accelerations[2]);
      from_goal.tau.emplace_back(p.effort[0], p.effort[1], p.effort[2]);
    }
    if (has_csv) {
      for (std::size_t k = 0; k < samples; ++k) {
        if (from_goal.theta[k] != joints.theta[k] || from_goal.theta_dot[k] != joints.theta_dot[k] ||
            from_goal.theta_ddot[k] != joints.theta_ddot[k] || from_goal.tau[k] != joints.tau[k]) {
          throw ExportRefused(motion_file.string() + ": point " + std::to_string(k) + " differs from trajectory.csv");
        }
      }
    } else {
      joints = std::move(from_goal);
    }
    const fs::path axes_file = member(dir, ros2.at("axes_goal").at("file").get<std::string>());
    const exporter::Goal axes_goal = exporter::read_goal_yaml(axes_file);
    const auto axis_names = names3(ros2.at("axis_joints"));
    if (axes_goal.joint_names != std::vector<std::string>(axis_names.begin(), axis_names.end()) ||
        axes_goal.points.size() != 1 || axes_goal.points[0].positions.size() != 3) {
      throw ExportRefused(axes_file.string() + ": expected one point for the joints of machine.json ros2.axis_joints");
    }
    for (std::size_t i = 0; i < 3; ++i) {
      if (axes_goal.points[0].positions[i] != design.legs[i].offset) {
        throw ExportRefused(axes_file.string() + ": axis " + std::to_string(i + 1) + " target " +
                            num(axes_goal.points[0].positions[i]) + " m differs from the design offset " +
                            num(design.legs[i].offset) + " m");
      }
    }
  }
  const Json& axes = config.at("axes");
  for (std::size_t i = 0; i < 3; ++i) {
    if (axes.at(i).at("offset").get<double>() != design.legs[i].offset) {
      throw ExportRefused("machine.json: axes[" + std::to_string(i) + "].offset differs from the design's offset");
    }
  }

  report.samples = samples;
  report.verification = verify_joint_trajectory(design, mode, path, joints);
  if (report.verification.assembly_sign != config.at("assembly_mode").at("det_Jp_sign").get<int>()) {
    throw ExportRefused("machine.json: assembly_mode.det_Jp_sign differs from the exported motion's");
  }
  const PathMeasures measures = path_measures(design, path, mode);

  const Json& l = config.at("limits");
  ResolvedLimits limits;
  limits.max_torque = opt3(l.at("max_torque"));
  limits.max_speed = opt3(l.at("max_speed"));
  limits.max_acceleration = opt3(l.at("max_acceleration"));
  limits.min_type1_margin = l.at("min_type1_margin").get<double>();
  limits.min_type2_margin = l.at("min_type2_margin").get<double>();
  limits.stroke = *opt3(l.at("stroke"));
  limits.axis_speed = l.at("axis_speed").get<double>();
  check_limits(design, joints, measures, limits);

  report.expected = expected_metrics(joints, measures);
  const Json& e = config.at("expected");
  const ExpectedMetrics& x = report.expected;
  const double torque_slack = 1e-12 * std::max(1.0, x.peak_torque);
  expect_close("peak_torque", e.at("peak_torque").get<double>(), x.peak_torque, torque_slack);
  for (std::size_t i = 0; i < 3; ++i) {
    expect_close("peak_torque_per_motor", e.at("peak_torque_per_motor").at(i).get<double>(), x.peak_torque_per_motor[i],
                 torque_slack);
    expect_close("peak_speed", e.at("peak_speed").at(i).get<double>(), x.peak_speed[i], 1e-12 * (1 + x.peak_speed[i]));
    expect_close("peak_acceleration", e.at("peak_acceleration").at(i).get<double>(), x.peak_acceleration[i],
                 1e-12 * (1 + x.peak_acceleration[i]));
  }
  // Margins are recomputed from the path's poses: equal to the exporter's to rounding.
  expect_close("min_type1_margin", e.at("min_type1_margin").get<double>(), x.min_type1_margin, 1e-12);
  expect_close("min_type2_margin", e.at("min_type2_margin").get<double>(), x.min_type2_margin, 1e-12);
  return report;
}

}  // namespace

CheckReport check_export(const fs::path& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw ExportInputError(dir.string() + ": not a folder");
  const fs::path config_file = dir / "machine.json";
  if (!fs::is_regular_file(config_file, ec)) throw ExportInputError(dir.string() + ": not a pkmx export (no machine.json)");
  Json config;
  try {
    config = Json::parse(exporter::read_file(config_file));
  } catch (const Json::exception& e) {
    throw ExportRefused(config_file.string() + ": not valid JSON (corrupted export?): " + e.what());
  }
  try {
    return check(dir, config);
  } catch (const Json::exception& e) {
    throw ExportRefused(config_file.string() + ": missing or malformed entry (corrupted export?): " + e.what());
  } catch (const std::invalid_argument& e) {
    throw ExportRefused(config_file.string() + ": " + e.what());
  }
}

}  // namespace pkmx
