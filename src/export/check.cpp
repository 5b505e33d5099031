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
  if (version != kMachineConfigVersion && version != kMachineConfigOnlineVersion) {
    throw ExportRefused("machine.json: format_version " + std::to_string(version) + " is not supported (this pkmx reads " +
                        std::to_string(kMachineConfigVersion) + " and " + std::to_string(kMachineConfigOnlineVersion) + ")");
  }
  const bool online = version == kMachineConfigOnlineVersion;
  std::optional<AxisPathDefinition> axis_paths;
  if (online) {
    if (config.value("strategy", "") != "online") throw ExportRefused("machine.json: format_version 2 without strategy \"online\"");
    const Json& a = config.at("axis_paths");
    AxisPathDefinition d;
    d.degree = a.at("degree").get<int>();
    d.knots = a.at("knots").get<int>();
    d.duration = a.at("duration").get<double>();
    d.knot_vector = a.at("knot_vector").get<std::vector<double>>();
    if (a.at("control").size() != 3) throw ExportRefused("machine.json: axis_paths.control: expected 3 axes");
    for (std::size_t i = 0; i < 3; ++i) d.control[i] = a.at("control").at(i).get<std::vector<double>>();
    for (const Json& i : a.at("active")) d.active.push_back(i.get<int>() - 1);
    d.carriage_mass = *opt3(a.at("carriage_mass"));
    (void)d.polygon(0);  // throws std::invalid_argument for an inconsistent definition
    const std::vector<double> knots = AxisPathDefinition::clamped_knots(d.knots, d.duration, d.degree);
    for (std::size_t j = 0; j < knots.size(); ++j) {
      if (!(std::abs(d.knot_vector.at(j) - knots[j]) <= 1e-12 * std::max(1.0, d.duration))) {
        throw ExportRefused("machine.json: axis_paths.knot_vector is not the clamped uniform knot vector of its knots");
      }
    }
    axis_paths = d;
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
  if (axis_paths) {
    for (std::size_t i = 0; i < 3; ++i) {
      if (design.legs[i].carriage_mass != axis_paths->carriage_mass[i]) {
        throw ExportRefused("machine.json: axis_paths.carriage_mass differs from design.legs[" + std::to_string(i) +
                            "].carriage_mass");
      }
    }
  }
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
    if (joints.online() != online) {
      throw ExportRefused(std::string("trajectory.csv: ") + (online ? "an online export needs the axis columns s1..force3"
                                                                    : "axis columns in an offline export"));
    }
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
    std::vector<std::string> expected_names(motors.begin(), motors.end());
    if (online) {
      const auto axis_names = names3(ros2.at("axis_joints"));
      expected_names.insert(expected_names.begin(), axis_names.begin(), axis_names.end());
      if (ros2.at("motion_joints").get<std::vector<std::string>>() != expected_names) {
        throw ExportRefused("machine.json: ros2.motion_joints is not axis_joints then motor_joints");
      }
    }
    if (motion.joint_names != expected_names) {
      throw ExportRefused(motion_file.string() + ": joint_names differ from machine.json ros2." +
                          (online ? "motion_joints" : "motor_joints"));
    }
    const std::size_t width = online ? 6 : 3, m0 = online ? 3 : 0;
    if (motion.points.size() != samples) {
      throw ExportRefused(motion_file.string() + ": " + std::to_string(motion.points.size()) +
                          " points, machine.json says " + std::to_string(samples));
    }
    JointTrajectory from_goal;
    for (std::size_t k = 0; k < samples; ++k) {
      const exporter::GoalPoint& p = motion.points[k];
      if (p.positions.size() != width || p.velocities.size() != width || p.accelerations.size() != width ||
          p.effort.size() != width) {
        throw ExportRefused(motion_file.string() + ": point " + std::to_string(k) + " does not hold " +
                            std::to_string(width) + " values per field");
      }
      const double t = static_cast<double>(p.time_from_start.sec) + 1e-9 * static_cast<double>(p.time_from_start.nanosec);
      if (!(std::abs(t - path.t[k]) <= 0.5e-9 + 1e-12 * std::abs(path.t[k]))) {
        throw ExportRefused(motion_file.string() + ": point " + std::to_string(k) + " at " + num(t) +
                            " s, the platform path at " + num(path.t[k]) + " s");
      }
      from_goal.t.push_back(path.t[k]);
      auto three = [](const std::vector<double>& v, std::size_t first) { return Vec3(v[first], v[first + 1], v[first + 2]); };
      from_goal.theta.push_back(three(p.positions, m0));
      from_goal.theta_dot.push_back(three(p.velocities, m0));
      from_goal.theta_ddot.push_back(three(p.accelerations, m0));
      from_goal.tau.push_back(three(p.effort, m0));
      if (online) {
        from_goal.s.push_back(three(p.positions, 0));
        from_goal.s_dot.push_back(three(p.velocities, 0));
        from_goal.s_ddot.push_back(three(p.accelerations, 0));
        from_goal.force.push_back(three(p.effort, 0));
      }
    }
    if (has_csv) {
      for (std::size_t k = 0; k < samples; ++k) {
        if (from_goal.theta[k] != joints.theta[k] || from_goal.theta_dot[k] != joints.theta_dot[k] ||
            from_goal.theta_ddot[k] != joints.theta_ddot[k] || from_goal.tau[k] != joints.tau[k] ||
            (online && (from_goal.s[k] != joints.s[k] || from_goal.s_dot[k] != joints.s_dot[k] ||
                        from_goal.s_ddot[k] != joints.s_ddot[k] || from_goal.force[k] != joints.force[k]))) {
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

  if (online) {
    for (std::size_t i = 0; i < 3; ++i) {
      if (joints.s.front()(static_cast<int>(i)) != design.legs[i].offset) {
        throw ExportRefused("machine.json: design.legs[" + std::to_string(i) + "].offset differs from the axis path's s(0)");
      }
    }
  }
  report.samples = samples;
  report.online = online;
  report.verification = verify_joint_trajectory(design, mode, path, joints, {}, axis_paths ? &*axis_paths : nullptr);
  if (report.verification.assembly_sign != config.at("assembly_mode").at("det_Jp_sign").get<int>()) {
    throw ExportRefused("machine.json: assembly_mode.det_Jp_sign differs from the exported motion's");
  }
  const PathMeasures measures = path_measures(design, path, mode, &joints);

  const Json& l = config.at("limits");
  ResolvedLimits limits;
  limits.max_torque = opt3(l.at("max_torque"));
  limits.max_speed = opt3(l.at("max_speed"));
  limits.max_acceleration = opt3(l.at("max_acceleration"));
  limits.min_type1_margin = l.at("min_type1_margin").get<double>();
  limits.min_type2_margin = l.at("min_type2_margin").get<double>();
  limits.stroke = *opt3(l.at("stroke"));
  limits.axis_speed = l.at("axis_speed").get<double>();
  if (online) {
    limits.axis_max_speed = opt3(l.at("axis_max_speed"));
    limits.axis_max_acceleration = opt3(l.at("axis_max_acceleration"));
    limits.axis_max_force = opt3(l.at("axis_max_force"));
  }
  check_limits(design, joints, measures, limits);
  // The real joints' ranges (degrees in the file), along the exported motion.
  MachineLimits ranges;
  auto range = [&](const char* key) -> std::optional<std::array<double, 2>> {
    if (!l.contains(key) || l.at(key).is_null()) return std::nullopt;
    constexpr double rad = 3.14159265358979323846 / 180.0;
    const double lo = l.at(key).at(0).get<double>(), hi = l.at(key).at(1).get<double>();
    if (!(lo <= hi)) throw ExportRefused(std::string("machine.json: limits.") + key + ": expected [min, max] with min <= max");
    return std::array<double, 2>{lo * rad, hi * rad};
  };
  ranges.elbow_range = range("elbow_range");
  ranges.platform_joint_range = range("platform_joint_range");
  check_joint_ranges(design, path, mode, axis_paths ? &*axis_paths : nullptr, ranges);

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
  if (online) {
    for (std::size_t i = 0; i < 3; ++i) {
      expect_close("peak_axis_speed", e.at("peak_axis_speed").at(i).get<double>(), x.peak_axis_speed[i],
                   1e-12 * (1 + x.peak_axis_speed[i]));
      expect_close("peak_axis_acceleration", e.at("peak_axis_acceleration").at(i).get<double>(),
                   x.peak_axis_acceleration[i], 1e-12 * (1 + x.peak_axis_acceleration[i]));
      expect_close("peak_force", e.at("peak_force").at(i).get<double>(), x.peak_force[i], 1e-12 * (1 + x.peak_force[i]));
      expect_close("min_s", e.at("min_s").at(i).get<double>(), x.min_s[i], 1e-15);
      expect_close("max_s", e.at("max_s").at(i).get<double>(), x.max_s[i], 1e-15);
    }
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
