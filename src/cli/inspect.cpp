// pkmx inspect: one pose of the job's design, every quantity of the core model.
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>

#include "app.hpp"
#include "common.hpp"
#include "core/evaluate.hpp"
#include "job/job.hpp"

namespace pkmx::cli {
namespace {

struct InspectOptions {
  std::string job;
  std::string pose, vel, acc, offsets, axis_vel, axis_acc, mode;
  bool json = false;
};

nlohmann::ordered_json vec_json(const Vec3& v) { return nlohmann::ordered_json::array({v(0), v(1), v(2)}); }
nlohmann::ordered_json mat_json(const Mat3& m) {
  nlohmann::ordered_json rows = nlohmann::ordered_json::array();
  for (int r = 0; r < 3; ++r) rows.push_back(vec_json(m.row(r).transpose()));
  return rows;
}

nlohmann::ordered_json to_json(const PoseEvaluation& ev) {
  const bool reachable = ev.ik.reachable;
  const bool rates = ev.ok();
  const nlohmann::ordered_json null;
  return {
      {"reachable", reachable},
      {"reason", ev.reason()},
      {"mode", ev.ik.mode.to_string()},
      {"theta", reachable ? vec_json(ev.ik.theta()) : null},
      {"alpha", reachable ? vec_json(ev.ik.alpha()) : null},
      {"Jp", reachable ? mat_json(ev.jac.J_p) : null},
      {"Jtheta", reachable ? vec_json(ev.jac.J_theta) : null},
      {"J", rates ? mat_json(ev.jac.J()) : null},
      {"det_Jp", reachable ? nlohmann::ordered_json(ev.jac.det_Jp) : null},
      {"type1_margin", reachable ? nlohmann::ordered_json(ev.jac.type1_margin) : null},
      {"type2_margin", reachable ? nlohmann::ordered_json(ev.jac.type2_margin) : null},
      {"tau", rates ? vec_json(ev.tau) : null},
      {"force", rates ? vec_json(ev.force) : null},
  };
}

void print_vec(const char* name, const Vec3& v, const char* unit) {
  std::printf("  %-14s % .9g  % .9g  % .9g  %s\n", name, v(0), v(1), v(2), unit);
}
void print_mat(const char* name, const Mat3& m) {
  for (int r = 0; r < 3; ++r) {
    std::printf("  %-14s % .9g  % .9g  % .9g\n", r == 0 ? name : "", m(r, 0), m(r, 1), m(r, 2));
  }
}

void print_text(const PoseEvaluation& ev) {
  std::printf("mode %s: %s%s%s\n", ev.ik.mode.to_string().c_str(), ev.ik.reachable ? "reachable" : "unreachable",
              ev.ok() ? "" : ", ", ev.ok() ? "" : ev.reason().c_str());
  if (!ev.ik.reachable) return;
  print_vec("theta", ev.ik.theta(), "rad");
  print_vec("alpha", ev.ik.alpha(), "rad");
  print_mat("J_p", ev.jac.J_p);
  print_vec("J_theta", ev.jac.J_theta, "(diagonal)");
  if (ev.ok()) {
    print_mat("J", ev.jac.J());
  }
  std::printf("  %-14s % .9g\n", "det J_p", ev.jac.det_Jp);
  std::printf("  %-14s % .6f   (min |sin(alpha_i - theta_i)|; 0 = leg straight or folded)\n", "type1_margin",
              ev.jac.type1_margin);
  std::printf("  %-14s % .6f   (|det N| / prod |N_i|; 0 = Type II singular)\n", "type2_margin", ev.jac.type2_margin);
  std::printf("  %-14s % .6f   (sigma_min / sigma_max of N)\n", "type2_invcond", ev.jac.type2_inverse_condition);
  if (ev.ok()) {
    print_vec("thetadot", ev.rates.theta_dot, "rad/s");
    print_vec("thetaddot", ev.rates.theta_ddot, "rad/s^2");
    print_vec("tau", ev.tau, "N m");
    print_vec("force", ev.force, "N (linear motors, along +u_i)");
  }
}

}  // namespace

Design design_with_offsets(const Job& job, const std::array<double, 3>& s, const std::string& option) {
  Design design = job.design;
  for (std::size_t i = 0; i < 3; ++i) {
    Leg& leg = design.legs[i];
    if (!(std::abs(s[i]) <= 0.5 * leg.stroke + 1e-12)) {
      throw UsageError(option + ": expected |s" + std::to_string(i + 1) + "| <= stroke/2 = " +
                       std::to_string(0.5 * leg.stroke) + " m, got " + std::to_string(s[i]));
    }
    leg.offset = s[i];
  }
  return design;
}

namespace {

int run_inspect(const InspectOptions& o) {
  Job job = load_job(o.job);
  const auto p = parse_triple("--pose", o.pose);
  const auto v = o.vel.empty() ? std::array<double, 3>{} : parse_triple("--vel", o.vel);
  const auto a = o.acc.empty() ? std::array<double, 3>{} : parse_triple("--acc", o.acc);
  if (!o.offsets.empty()) job.design = design_with_offsets(job, parse_triple("--offsets", o.offsets));
  AxisMotion axes;
  if (!o.axis_vel.empty()) {
    const auto sd = parse_triple("--axis-vel", o.axis_vel);
    axes.s_dot = Vec3(sd[0], sd[1], sd[2]);
  }
  if (!o.axis_acc.empty()) {
    const auto sdd = parse_triple("--axis-acc", o.axis_acc);
    axes.s_ddot = Vec3(sdd[0], sdd[1], sdd[2]);
  }
  std::vector<WorkingMode> modes = job.modes;
  if (o.mode == "all") {
    const auto all = all_working_modes();
    modes.assign(all.begin(), all.end());
  } else if (!o.mode.empty()) {
    const auto m = WorkingMode::parse(o.mode);
    if (!m) throw UsageError("--mode: expected three of '+' or '-' such as +-+, or all, got '" + o.mode + "'");
    modes = {*m};
  }
  const Pose pose(p[0], p[1], p[2]);
  const Vec3 vel(v[0], v[1], v[2]), acc(a[0], a[1], a[2]);
  nlohmann::ordered_json list = nlohmann::ordered_json::array();
  for (const WorkingMode mode : modes) {
    const PoseEvaluation ev = evaluate_pose(job.design, pose, vel, acc, mode, true, &axes);
    if (o.json) {
      list.push_back(to_json(ev));
    } else {
      print_text(ev);
    }
  }
  if (o.json) std::cout << (list.size() == 1 ? list[0] : list).dump(2) << "\n";
  return kExitOk;
}

}  // namespace

Runner add_inspect(CLI::App& app) {
  auto o = std::make_shared<InspectOptions>();
  CLI::App* sub = app.add_subcommand("inspect", "Evaluate one pose of the job's design: IK, Jacobians, margins, torques and linear-motor forces (axes moving with --axis-vel/--axis-acc)");
  sub->add_option("job", o->job, "Job file (TOML)")->required();
  sub->add_option("--pose", o->pose, "Platform pose X,Y,PHI (m, m, rad); use --pose=-0.2,0.1,0 for negatives")
      ->required();
  sub->add_option("--vel", o->vel, "Platform velocity VX,VY,W (m/s, m/s, rad/s), default 0");
  sub->add_option("--acc", o->acc, "Platform acceleration AX,AY,ALPHA (m/s^2, m/s^2, rad/s^2), default 0");
  sub->add_option("--offsets", o->offsets, "Linear-axis offsets S1,S2,S3 (m), default the job's [design].offset");
  sub->add_option("--axis-vel", o->axis_vel, "Linear-axis velocities SD1,SD2,SD3 (m/s along each rail), default 0");
  sub->add_option("--axis-acc", o->axis_acc,
                  "Linear-axis accelerations SDD1,SDD2,SDD3 (m/s^2 along each rail), default 0");
  sub->add_option("--mode", o->mode, "Working mode such as +-+, or all; default the job's [design].mode");
  sub->add_flag("--json", o->json, "Print one JSON object (a list of them for several modes)");
  return [o] { return run_inspect(*o); };
}

}  // namespace pkmx::cli
