// pkmx simulate: an export's MuJoCo model driven by its commands (docs/simulation.md); exit
// code 4 when the platform leaves the tolerance. The work is in pkmx_sim (src/sim/).
#include <cmath>
#include <cstdio>
#include <memory>

#include <nlohmann/json.hpp>

#include "common.hpp"
#if PKMX_HAVE_MUJOCO
#include "sim/simulate.hpp"
#endif

namespace pkmx::cli {
namespace {

struct SimulateCliOptions {
  std::string dir;
  std::string kp, kd, axis_kp, axis_kd, tolerance;
  double dt = 0.0, scale_torque = 1.0;
  bool pd = false, json = false, no_csv = false;
};

#if PKMX_HAVE_MUJOCO
nlohmann::ordered_json number(double v) { return std::isfinite(v) ? nlohmann::ordered_json(v) : nlohmann::ordered_json(); }

nlohmann::ordered_json arr(const std::array<double, 3>& a) { return nlohmann::ordered_json::array({a[0], a[1], a[2]}); }

int run_simulate(const SimulateCliOptions& c, const CLI::App& sub) {
  sim::SimulateOptions o;
  o.dir = c.dir;
  if (sub.count("--dt")) {
    if (!(std::isfinite(c.dt) && c.dt > 0.0 && c.dt <= 0.01)) throw UsageError("--dt: expected a time step in (0, 0.01] s");
    o.dt = c.dt;
  }
  if (c.pd) {
    o.kp.fill(sim::kDefaultMotorKp);
    o.kd.fill(sim::kDefaultMotorKd);
    o.axis_kp.fill(sim::kDefaultAxisKp);
    o.axis_kd.fill(sim::kDefaultAxisKd);
  }
  if (!c.kp.empty()) o.kp = parse_one_or_three("--kp", c.kp, true);
  if (!c.kd.empty()) o.kd = parse_one_or_three("--kd", c.kd, true);
  if (!c.axis_kp.empty()) o.axis_kp = parse_one_or_three("--axis-kp", c.axis_kp, true);
  if (!c.axis_kd.empty()) o.axis_kd = parse_one_or_three("--axis-kd", c.axis_kd, true);
  if (!std::isfinite(c.scale_torque)) throw UsageError("--scale-torque: expected a finite number");
  o.scale_torque = c.scale_torque;
  if (!c.tolerance.empty()) {
    const std::size_t comma = c.tolerance.find(',');
    auto positive = [&](const std::string& text) {
      const std::optional<double> x = parse_finite(text);
      if (!x || !(*x > 0.0)) {
        throw UsageError("--tolerance: expected POSITION_M or POSITION_M,ORIENTATION_RAD (positive numbers), got '" +
                         c.tolerance + "'");
      }
      return *x;
    };
    o.position_tolerance = positive(c.tolerance.substr(0, comma));
    o.orientation_tolerance = comma == std::string::npos ? o.position_tolerance : positive(c.tolerance.substr(comma + 1));
  }
  o.write_csv = !c.no_csv;
  sim::SimulationResult r;
  try {
    r = sim::simulate(o);
  } catch (const sim::SimInputError& e) {
    std::fprintf(stderr, "pkmx: error: %s\n", e.what());
    return kExitBadInput;
  }
  if (c.json) {
    nlohmann::ordered_json j = {
        {"dir", c.dir},
        {"online", r.online},
        {"samples", r.samples},
        {"steps", r.steps},
        {"duration", r.duration},
        {"dt", r.dt},
        {"scale_torque", o.scale_torque},
        {"kp", arr(o.kp)},
        {"kd", arr(o.kd)},
        {"axis_kp", arr(o.axis_kp)},
        {"axis_kd", arr(o.axis_kd)},
        {"max_position_error", number(r.max_position_error)},
        {"max_position_error_time", number(r.max_position_error_time)},
        {"max_orientation_error", number(r.max_orientation_error)},
        {"max_joint_error", number(r.max_joint_error)},
        {"max_axis_error", number(r.max_axis_error)},
        {"max_closure_residual", number(r.max_closure_residual)},
        {"energy_drift", number(r.energy_drift)},
        {"max_kinetic_energy", number(r.max_kinetic_energy)},
        {"diverged", r.diverged},
        {"divergence", r.divergence},
        {"tolerance", {{"position", o.position_tolerance}, {"orientation", o.orientation_tolerance}}},
        {"within_tolerance", r.within_tolerance},
        {"csv", r.csv.empty() ? nlohmann::ordered_json() : nlohmann::ordered_json(r.csv.string())},
        {"wall_time", r.wall_time},
    };
    std::printf("%s\n", j.dump(2).c_str());
  } else {
    std::printf("pkmx: simulated %s: %zu samples, %zu steps of %.3g s (%s), %.3g s wall time\n", c.dir.c_str(),
                r.samples, r.steps, r.dt, r.online ? "axes driven by their forces" : "axes held at their offsets",
                r.wall_time);
    std::printf("tracking: platform max error %.4g m (at t = %.4g s), %.4g rad; joints %.4g rad, axes %.4g m; "
                "loop closure max residual %.3g m; energy drift %.3g J (max kinetic energy %.3g J)\n",
                r.max_position_error, r.max_position_error_time, r.max_orientation_error, r.max_joint_error,
                r.max_axis_error, r.max_closure_residual, r.energy_drift, r.max_kinetic_energy);
    if (r.diverged) std::printf("diverged: %s\n", r.divergence.c_str());
    std::printf("%s: tolerance %.3g m, %.3g rad\n", r.within_tolerance ? "within tolerance" : "OUTSIDE TOLERANCE",
                o.position_tolerance, o.orientation_tolerance);
  }
  if (!r.within_tolerance) {
    std::fprintf(stderr, "pkmx: simulation outside tolerance: platform error %.4g m, %.4g rad (tolerance %.3g m, %.3g rad)%s\n",
                 r.max_position_error, r.max_orientation_error, o.position_tolerance, o.orientation_tolerance,
                 r.diverged ? " (diverged)" : "");
    return sim::kExitOutsideTolerance;
  }
  return kExitOk;
}
#else
int run_simulate(const SimulateCliOptions&, const CLI::App&) {
  std::fprintf(stderr, "pkmx: error: this pkmx was built without MuJoCo (install libmujoco-dev and rebuild)\n");
  return kExitFailure;
}
#endif

}  // namespace

Runner add_simulate(CLI::App& app) {
  auto o = std::make_shared<SimulateCliOptions>();
  CLI::App* sub = app.add_subcommand(
      "simulate", "Drive an export's MuJoCo model (DIR/mujoco/machine.xml) with its exported commands and compare "
                  "the platform with the planned path; exit code 4 when outside the tolerance");
  sub->add_option("dir", o->dir, "Export folder of pkmx export (--format all or mujoco)")->required();
  sub->add_flag("--pd", o->pd,
                "Add the default joint-space PD on the exported theta(t), s(t): motors kp 2000 N m/rad, kd 50 N m s/rad; "
                "axes kp 20000 N/m, kd 400 N s/m");
  sub->add_option("--kp", o->kp, "Motor PD stiffness, N m/rad (one or three values; default 0: feedforward only)");
  sub->add_option("--kd", o->kd, "Motor PD damping, N m s/rad (one or three values)");
  sub->add_option("--axis-kp", o->axis_kp, "Online designs: linear-axis PD stiffness, N/m (one or three values)");
  sub->add_option("--axis-kd", o->axis_kd, "Online designs: linear-axis PD damping, N s/m (one or three values)");
  sub->add_option("--dt", o->dt, "Integration step, s (default: the model's, 1e-4; RK4)");
  sub->add_option("--scale-torque", o->scale_torque, "Multiply the exported motor torques by K (what-if runs; default 1)");
  sub->add_option("--tolerance", o->tolerance,
                  "Largest platform error allowed: POSITION_M[,ORIENTATION_RAD] (default 1e-4,1e-4)");
  sub->add_flag("--json", o->json, "Print one JSON object (max_position_error, ..., within_tolerance)");
  sub->add_flag("--no-csv", o->no_csv, "Do not write DIR/simulation.csv");
  return [o, sub] { return run_simulate(*o, *sub); };
}

}  // namespace pkmx::cli
