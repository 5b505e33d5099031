// pkmx export: a chosen design to the files that program the machine (docs/machine-config.md),
// verified before writing; unsafe exports are refused with exit code 3.
#include <cmath>
#include <cstdio>
#include <memory>

#include "common.hpp"
#include "export/export.hpp"
#include "storage/interrupt.hpp"

namespace pkmx::cli {
namespace {

struct ExportCliOptions {
  std::string results;
  std::string best, index;
  std::string out;
  double rate = 0.0;
  std::string format = "all";
  std::string max_torque, max_speed, max_accel, stroke;
  std::string axis_max_speed, axis_max_accel, axis_max_force;
  std::string elbow_range, platform_joint_range;
  double min_margin = -1.0, axis_speed = 0.0;
  std::string check;
};

// "MIN,MAX" in degrees (MIN <= MAX, both finite) as radians: a real joint's range.
std::array<double, 2> parse_degree_range(const std::string& option, const std::string& text) {
  const std::size_t comma = text.find(',');
  const std::optional<double> lo = comma == std::string::npos ? std::nullopt : parse_finite(text.substr(0, comma));
  const std::optional<double> hi = comma == std::string::npos ? std::nullopt : parse_finite(text.substr(comma + 1));
  if (!lo || !hi || *lo > *hi) {
    throw UsageError(option + ": expected MIN,MAX in degrees with MIN <= MAX, got '" + text + "'");
  }
  constexpr double rad = 3.14159265358979323846 / 180.0;
  return {*lo * rad, *hi * rad};
}

void print_verification(const Verification& v, bool online) {
  std::printf("verification: FK max error %.3g m, %.3g rad; rebuilt platform rates max relative error %.3g/%.3g; "
              "inverse dynamics max torque error %.3g N m (%.3g relative); continuity %.3g of its allowance\n",
              v.fk_position_error, v.fk_orientation_error, v.velocity_error, v.acceleration_error, v.torque_error,
              v.torque_error_relative, v.continuity_ratio);
  if (online) {
    std::printf("verification (axes): inverse dynamics max force error %.3g N (%.3g relative); axis paths max relative "
                "error %.3g; axis continuity %.3g of its allowance\n",
                v.force_error, v.force_error_relative, v.axis_path_error, v.axis_continuity_ratio);
  }
}

void print_expected(const ExpectedMetrics& e, bool online) {
  std::printf("expected: peak torque %.6g N m (motor %d at t = %.6g s); peak speed %.4g/%.4g/%.4g rad/s; "
              "peak acceleration %.4g/%.4g/%.4g rad/s^2; min margins %.4g (Type I), %.4g (Type II)\n",
              e.peak_torque, e.peak_torque_motor + 1, e.peak_torque_time, e.peak_speed[0], e.peak_speed[1],
              e.peak_speed[2], e.peak_acceleration[0], e.peak_acceleration[1], e.peak_acceleration[2],
              e.min_type1_margin, e.min_type2_margin);
  if (online) {
    std::printf("expected (axes): peak speed %.4g/%.4g/%.4g m/s; peak acceleration %.4g/%.4g/%.4g m/s^2; "
                "peak force %.4g/%.4g/%.4g N\n",
                e.peak_axis_speed[0], e.peak_axis_speed[1], e.peak_axis_speed[2], e.peak_axis_acceleration[0],
                e.peak_axis_acceleration[1], e.peak_axis_acceleration[2], e.peak_force[0], e.peak_force[1],
                e.peak_force[2]);
  }
}

int run_check(const ExportCliOptions& o) {
  const CheckReport r = check_export(o.check);
  std::printf("pkmx: %s: ok, %zu samples, %zu files with matching SHA-256\n", o.check.c_str(), r.samples, r.files.size());
  print_verification(r.verification, r.online);
  print_expected(r.expected, r.online);
  return kExitOk;
}

int run_export(const ExportCliOptions& o, const CLI::App& sub) {
  const bool any_export_option = !o.results.empty() || !o.best.empty() || !o.index.empty() || !o.out.empty() ||
                                 sub.count("--rate") || sub.count("--format") || !o.max_torque.empty() ||
                                 !o.max_speed.empty() || !o.max_accel.empty() || !o.stroke.empty() ||
                                 sub.count("--min-margin") || sub.count("--axis-speed") ||
                                 !o.axis_max_speed.empty() || !o.axis_max_accel.empty() || !o.axis_max_force.empty() ||
                                 !o.elbow_range.empty() || !o.platform_joint_range.empty();
  if (!o.check.empty()) {
    if (any_export_option) throw UsageError("--check: expected no other argument or option (pkmx export --check DIR)");
    return run_check(o);
  }
  if (o.results.empty()) throw UsageError("expected the explore or optimise output OUT.h5 (or --check DIR)");
  if (o.best.empty() == o.index.empty()) throw UsageError("expected exactly one of --best STUDY and --index STUDY:I");
  if (o.out.empty()) throw UsageError("-o: expected the output folder DIR");
  ExportRequest req;
  req.results = o.results;
  req.out_dir = o.out;
  if (!o.best.empty()) {
    req.study = o.best;
  } else {
    const std::size_t colon = o.index.rfind(':');
    const std::string digits = colon == std::string::npos ? "" : o.index.substr(colon + 1);
    if (colon == std::string::npos || colon == 0 || digits.empty() ||
        digits.find_first_not_of("0123456789") != std::string::npos || digits.size() > 19) {
      throw UsageError("--index: expected STUDY:I with I a row number (0-based), got '" + o.index + "'");
    }
    req.study = o.index.substr(0, colon);
    req.index = std::stoull(digits);
  }
  if (sub.count("--rate")) {
    if (!(std::isfinite(o.rate) && o.rate > 0.0)) throw UsageError("--rate: expected a positive number of Hz");
    req.rate = o.rate;
  }
  const auto format = parse_export_format(o.format);
  if (!format) throw UsageError("--format: expected all, neutral, ros2 or mujoco, got '" + o.format + "'");
  req.format = *format;
  if (!o.max_torque.empty()) req.limits.max_torque = parse_one_or_three("--max-torque", o.max_torque, false);
  if (!o.max_speed.empty()) req.limits.max_speed = parse_one_or_three("--max-speed", o.max_speed, false);
  if (!o.max_accel.empty()) req.limits.max_acceleration = parse_one_or_three("--max-accel", o.max_accel, false);
  if (!o.stroke.empty()) req.limits.stroke = parse_one_or_three("--stroke", o.stroke, true);
  if (!o.axis_max_speed.empty()) req.limits.axis_max_speed = parse_one_or_three("--axis-max-speed", o.axis_max_speed, false);
  if (!o.axis_max_accel.empty()) req.limits.axis_max_acceleration = parse_one_or_three("--axis-max-accel", o.axis_max_accel, false);
  if (!o.axis_max_force.empty()) req.limits.axis_max_force = parse_one_or_three("--axis-max-force", o.axis_max_force, false);
  if (!o.elbow_range.empty()) req.limits.elbow_range = parse_degree_range("--elbow-range", o.elbow_range);
  if (!o.platform_joint_range.empty()) {
    req.limits.platform_joint_range = parse_degree_range("--platform-joint-range", o.platform_joint_range);
  }
  if (sub.count("--min-margin")) {
    if (!(o.min_margin >= 0.0 && o.min_margin <= 1.0)) throw UsageError("--min-margin: expected a number in [0, 1]");
    req.limits.min_margin = o.min_margin;
  }
  if (sub.count("--axis-speed")) {
    if (!(std::isfinite(o.axis_speed) && o.axis_speed > 0.0)) throw UsageError("--axis-speed: expected a positive number");
    req.limits.axis_speed = o.axis_speed;
  }
  // SIGINT/SIGTERM: Interrupted at the next file or before the rename, the staging folder
  // removed, exit 128 + signal (storage/interrupt.hpp).
  const StopOnSignals stop;
  const ExportReport r = export_design(req);
  for (const std::string& w : r.warnings) std::fprintf(stderr, "pkmx: warning: %s\n", w.c_str());
  if (r.online) {
    std::printf("pkmx: exported the online optimum of '%s' (moving axes, %zu samples) to %s\n", r.study.c_str(),
                r.samples, r.dir.string().c_str());
  } else {
    std::printf("pkmx: exported design '%s':%llu (%zu samples) to %s\n", r.study.c_str(),
                static_cast<unsigned long long>(r.index), r.samples, r.dir.string().c_str());
  }
  print_verification(r.verification, r.online);
  print_expected(r.expected, r.online);
  return kExitOk;
}

}  // namespace

Runner add_export(CLI::App& app) {
  auto o = std::make_shared<ExportCliOptions>();
  CLI::App* sub = app.add_subcommand(
      "export", "Write the machine configuration of one design (machine.json, trajectory.csv, ROS 2 goals, MuJoCo "
                "model), verified; "
                "exit code 3 when the export is refused as unsafe");
  sub->add_option("results", o->results, "Output of pkmx explore or pkmx optimise (.h5)");
  sub->add_option("--best", o->best,
                  "Export the best feasible design of STUDY (lowest peak torque; an online study: its online "
                  "optimum, the axes moving during the motion)");
  sub->add_option("--index", o->index, "Export design point I (0-based) of STUDY, written STUDY:I");
  sub->add_option("-o,--output", o->out, "Output folder DIR (must not exist); written atomically");
  sub->add_option("--rate", o->rate, "Controller rate in Hz (default: the trajectory's own samples)");
  sub->add_option("--format", o->format, "Files to write: all (default), neutral (machine.json + CSV), ros2 or mujoco (the MuJoCo model "
                  "mujoco/machine.xml + CSV, for pkmx simulate)");
  sub->add_option("--max-torque", o->max_torque, "Motor torque limit, N m (one value, or three per motor); wins over [machine]");
  sub->add_option("--max-speed", o->max_speed, "Motor speed limit, rad/s (one or three values)");
  sub->add_option("--max-accel", o->max_accel, "Motor acceleration limit, rad/s^2 (one or three values)");
  sub->add_option("--min-margin", o->min_margin, "Smallest allowed Type I and Type II margin, in [0, 1] "
                                                 "(default: the study's limits)");
  sub->add_option("--stroke", o->stroke, "Travel of the real linear axes, m (one or three values; default: the design's)");
  sub->add_option("--axis-speed", o->axis_speed, "Speed the linear-axis goal is timed for, m/s (default 0.05)");
  sub->add_option("--axis-max-speed", o->axis_max_speed,
                  "Online designs: linear-axis speed limit along the motion, m/s (one or three values; "
                  "default: [machine].axis_max_speed, else the study's [study.online])");
  sub->add_option("--axis-max-accel", o->axis_max_accel,
                  "Online designs: linear-axis acceleration limit, m/s^2 (one or three values)");
  sub->add_option("--axis-max-force", o->axis_max_force,
                  "Online designs: linear-motor force limit, N (one or three values)");
  sub->add_option("--elbow-range", o->elbow_range,
                  "Range of the real elbow joints, degrees, MIN,MAX (every leg, continuous along the path); wins over [machine]");
  sub->add_option("--platform-joint-range", o->platform_joint_range,
                  "Range of the real platform joints, degrees, MIN,MAX; wins over [machine]");
  sub->add_option("--check", o->check, "Re-read the export in DIR and re-run its verification (nothing else given)");
  return [o, sub] {
    try {
      return run_export(*o, *sub);
    } catch (const ExportRefused& e) {
      std::fprintf(stderr, "pkmx: refused: %s\n", e.what());
      return kExitRefused;
    } catch (const ExportInputError& e) {
      std::fprintf(stderr, "pkmx: error: %s\n", e.what());
      return kExitBadInput;
    }
  };
}

}  // namespace pkmx::cli
