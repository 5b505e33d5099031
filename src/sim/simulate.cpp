// pkmx simulate: an export's MuJoCo model driven by the export's commands (sim/simulate.hpp).
#include "sim/simulate.hpp"

#include <unistd.h>

#include <mujoco/mujoco.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <memory>
#include <sstream>
#include <string_view>
#include <vector>

#include "export/export.hpp"
#include "export/files.hpp"
#include "export/mjcf.hpp"
#include "sim/mujoco_handles.hpp"

namespace pkmx::sim {
namespace {

namespace fs = std::filesystem;


// MuJoCo's default warning handler prints and appends to MUJOCO_LOG.TXT in the working folder;
// a simulation keeps the last warning instead (MuJoCo counts them in mjData::warning too).
std::string& last_warning() {
  static thread_local std::string text;
  return text;
}
void keep_warning(const char* msg) { last_warning() = msg ? msg : ""; }

// Installs keep_warning for one simulation and restores the previous handler after it.
class WarningHandler {
 public:
  WarningHandler() : previous_(mju_user_warning) { mju_user_warning = keep_warning; }
  ~WarningHandler() { mju_user_warning = previous_; }
  WarningHandler(const WarningHandler&) = delete;
  WarningHandler& operator=(const WarningHandler&) = delete;

 private:
  void (*previous_)(const char*);
};

// The elements of a pkmx model that the simulation uses, by id and address.
struct Layout {
  std::array<int, 3> axis_q{}, axis_v{}, motor_q{}, motor_v{};  // qpos / qvel addresses
  std::array<int, 3> motor_act{}, axis_act{};                   // actuator ids
  std::array<int, 3> site_coupler{}, site_platform{};           // B_i on the coupler, on the platform
  std::array<int, 3> loop_eq{}, hold_eq{};
  int platform_x = 0, platform_y = 0, platform_phi = 0;        // qpos addresses
  int key = 0;
};

Layout read_layout(const mjModel* m, const fs::path& xml) {
  auto fail = [&](const std::string& what) -> SimInputError {
    return SimInputError(xml.string() + ": " + what + " (not a model written by pkmx export; docs/simulation.md)");
  };
  const int tag = mj_name2id(m, mjOBJ_TEXT, "pkmx");
  if (tag < 0) throw fail("no <custom><text name=\"pkmx\">");
  const std::string_view data(m->text_data + m->text_adr[tag]);
  if (data.substr(0, std::strlen(kMjcfTag)) != kMjcfTag) {
    throw fail("<text name=\"pkmx\"> is '" + std::string(data) + "', expected '" + kMjcfTag + " ...'");
  }
  auto id = [&](int type, const std::string& name, const char* element) {
    const int i = mj_name2id(m, type, name.c_str());
    if (i < 0) throw fail(std::string("no ") + element + " named '" + name + "'");
    return i;
  };
  auto joint = [&](const std::string& name, int type) {
    const int j = id(mjOBJ_JOINT, name, "<joint>");
    if (m->jnt_type[j] != type) throw fail("<joint name=\"" + name + "\"> has the wrong type");
    return j;
  };
  Layout l;
  for (int i = 0; i < 3; ++i) {
    const std::string n = std::to_string(i + 1);
    const int axis = joint("axis_" + n, mjJNT_SLIDE), motor = joint("motor_" + n, mjJNT_HINGE);
    (void)joint("elbow_" + n, mjJNT_HINGE);
    l.axis_q[i] = m->jnt_qposadr[axis];
    l.axis_v[i] = m->jnt_dofadr[axis];
    l.motor_q[i] = m->jnt_qposadr[motor];
    l.motor_v[i] = m->jnt_dofadr[motor];
    l.motor_act[i] = id(mjOBJ_ACTUATOR, "motor_" + n, "<motor>");
    l.axis_act[i] = id(mjOBJ_ACTUATOR, "axis_" + n, "<motor>");
    for (const auto& [act, jnt] : {std::pair{l.motor_act[i], motor}, std::pair{l.axis_act[i], axis}}) {
      if (m->actuator_trntype[act] != mjTRN_JOINT || m->actuator_trnid[2 * act] != jnt || m->actuator_gear[6 * act] != 1.0 ||
          m->actuator_gaintype[act] != mjGAIN_FIXED || m->actuator_gainprm[mjNGAIN * act] != 1.0 ||
          m->actuator_biastype[act] != mjBIAS_NONE || m->actuator_dyntype[act] != mjDYN_NONE) {
        throw fail("actuator '" + std::string(mj_id2name(m, mjOBJ_ACTUATOR, act)) +
                   "' is not a unit-gear motor on its joint");
      }
    }
    l.site_coupler[i] = id(mjOBJ_SITE, "B_" + n, "<site>");
    l.site_platform[i] = id(mjOBJ_SITE, "platform_B_" + n, "<site>");
    l.loop_eq[i] = id(mjOBJ_EQUALITY, "loop_" + n, "<connect>");
    l.hold_eq[i] = id(mjOBJ_EQUALITY, "hold_axis_" + n, "<joint> equality");
    if (m->eq_type[l.loop_eq[i]] != mjEQ_CONNECT || m->eq_type[l.hold_eq[i]] != mjEQ_JOINT) {
      throw fail("equality 'loop_" + n + "' or 'hold_axis_" + n + "' has the wrong type");
    }
  }
  l.platform_x = m->jnt_qposadr[joint("platform_x", mjJNT_SLIDE)];
  l.platform_y = m->jnt_qposadr[joint("platform_y", mjJNT_SLIDE)];
  l.platform_phi = m->jnt_qposadr[joint("platform_phi", mjJNT_HINGE)];
  l.key = id(mjOBJ_KEY, "start", "<key>");
  return l;
}

// Cubic Hermite interpolation on [t0, t1] with values y and slopes m at both ends: the PD's
// references theta (slopes thetadot) and thetadot (slopes thetaddot), exported exactly.
double hermite(double t0, double t1, double y0, double y1, double m0, double m1, double t) {
  const double h = t1 - t0, u = (t - t0) / h, u2 = u * u, u3 = u2 * u;
  return (2 * u3 - 3 * u2 + 1) * y0 + (u3 - 2 * u2 + u) * h * m0 + (-2 * u3 + 3 * u2) * y1 + (u3 - u2) * h * m1;
}

// A sampled column (tau, F) at time `at` in interval k: the cubic through the four samples
// nearest to the interval (k - 1 .. k + 2, shifted inwards at the ends; Lagrange's form, any
// spacing). Its error is O(h^4): on the 200 Hz test export (tests/sim) the open-loop drift was
// 4.6e-7 m and 1.2e-5 rad, against 2.4e-5 m and 1.5e-4 rad with Hermite slopes from differences.
Vec3 cubic_through_samples(const std::vector<double>& t, std::size_t k, const std::vector<Vec3>& y, double at) {
  const std::size_t n = t.size();
  if (n < 4) {  // too few samples for a cubic: the straight line
    const double u = (at - t[k]) / (t[k + 1] - t[k]);
    return (1.0 - u) * y[k] + u * y[k + 1];
  }
  const std::size_t j0 = std::min(k == 0 ? 0 : k - 1, n - 4);
  Vec3 out = Vec3::Zero();
  for (std::size_t a = j0; a < j0 + 4; ++a) {
    double w = 1.0;
    for (std::size_t b = j0; b < j0 + 4; ++b)
      if (b != a) w *= (at - t[b]) / (t[a] - t[b]);
    out += w * y[a];
  }
  return out;
}

Vec3 hermite3(const std::vector<double>& t, std::size_t k, const std::vector<Vec3>& y, const std::vector<Vec3>& m,
              double at) {
  Vec3 out;
  for (int i = 0; i < 3; ++i) out(i) = hermite(t[k], t[k + 1], y[k](i), y[k + 1](i), m[k](i), m[k + 1](i), at);
  return out;
}

bool finite_state(const mjModel* m, const mjData* d) {
  for (int i = 0; i < m->nq; ++i)
    if (!std::isfinite(d->qpos[i])) return false;
  for (int i = 0; i < m->nv; ++i)
    if (!std::isfinite(d->qvel[i])) return false;
  return true;
}

template <class T>
T read_export_file(const fs::path& file, T (*reader)(const fs::path&)) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) throw SimInputError(file.string() + ": missing (expected an export folder of pkmx export)");
  try {
    return reader(file);
  } catch (const ExportRefused& e) {
    throw SimInputError(e.what());
  }
}

}  // namespace

SimulationResult simulate(const SimulateOptions& o) {
  const fs::path xml = o.dir / "mujoco" / "machine.xml";
  const fs::path traj_file = o.dir / "trajectory.csv", path_file = o.dir / "platform_path.csv";
  std::error_code ec;
  if (!fs::is_directory(o.dir, ec)) throw SimInputError(o.dir.string() + ": not a folder (expected an export of pkmx export)");
  if (!fs::is_regular_file(xml, ec)) {
    throw SimInputError(xml.string() + ": missing (export with --format all or mujoco)");
  }
  if (o.dt && !(std::isfinite(*o.dt) && *o.dt > 0.0 && *o.dt <= 0.01)) {
    throw SimInputError("--dt: expected a time step in (0, 0.01] s");
  }
  if (!std::isfinite(o.scale_torque)) throw SimInputError("--scale-torque: expected a finite number");
  if (!(o.position_tolerance > 0.0) || !(o.orientation_tolerance > 0.0)) {
    throw SimInputError("--tolerance: expected positive numbers");
  }
  const JointTrajectory joints = read_export_file<JointTrajectory>(traj_file, exporter::read_joint_csv);
  const SampledTrajectory path = read_export_file<SampledTrajectory>(path_file, exporter::read_path_csv);
  if (joints.size() < 2 || joints.size() != path.size()) {
    throw SimInputError(traj_file.string() + ": expected at least 2 rows and as many as " + path_file.string() + " (" +
                        std::to_string(path.size()) + "), got " + std::to_string(joints.size()));
  }
  for (std::size_t k = 0; k < joints.size(); ++k) {
    if (joints.t[k] != path.t[k] || (k > 0 && !(joints.t[k] > joints.t[k - 1]))) {
      throw SimInputError(traj_file.string() + ": line " + std::to_string(k + 2) + ": t = " + exporter::num(joints.t[k]) +
                          " s is not increasing or differs from " + path_file.string());
    }
  }

  // ---- the model ---------------------------------------------------------------------------
  const WarningHandler warnings;
  char error[1024] = "";
  ModelPtr model(mj_loadXML(xml.c_str(), nullptr, error, sizeof error));
  if (!model) {
    std::string e(error);
    std::replace(e.begin(), e.end(), '\n', ' ');
    throw SimInputError(xml.string() + ": MuJoCo cannot load it: " + e);
  }
  mjModel* m = model.get();
  const Layout l = read_layout(m, xml);
  const double dt = o.dt.value_or(m->opt.timestep);
  if (!(dt > 0.0)) throw SimInputError(xml.string() + ": <option timestep>: expected a positive time step");
  DataPtr data(mj_makeData(m));
  if (!data) throw std::runtime_error("MuJoCo could not allocate its data");
  mjData* d = data.get();
  mj_resetDataKeyframe(m, d, l.key);

  const bool online = joints.online();
  // The closures' (and holds') time constant follows the step: twice it, MuJoCo's smallest.
  for (int e = 0; e < m->neq; ++e) m->eq_solref[mjNREF * e] = 2.0 * dt;
  // An offline design's axes stay at their start positions (ideal position-controlled axes);
  // an online one's are driven by the exported linear-motor forces.
  for (int i = 0; i < 3; ++i) {
    m->eq_active[l.hold_eq[i]] = online ? 0 : 1;
    m->eq_data[mjNEQDATA * l.hold_eq[i]] = d->qpos[l.axis_q[i]] - m->qpos0[l.axis_q[i]];  // q - qpos0 = this
    for (int c = 1; c < 5; ++c) m->eq_data[mjNEQDATA * l.hold_eq[i] + c] = 0.0;
  }
  Vec3 s_hold;
  for (int i = 0; i < 3; ++i) s_hold(i) = d->qpos[l.axis_q[i]];


  SimulationResult r;
  r.samples = joints.size();
  r.duration = joints.t.back() - joints.t.front();
  r.dt = dt;
  r.online = online;

  // Commands at time t in interval k (the feedforward) plus the PD on the state now.
  Vec3 tau_now = Vec3::Zero(), force_now = Vec3::Zero();
  auto command = [&](std::size_t k, double t_ff, double t_ref) {
    const Vec3 tau = o.scale_torque * cubic_through_samples(joints.t, k, joints.tau, t_ff);
    const Vec3 theta_ref = hermite3(joints.t, k, joints.theta, joints.theta_dot, t_ref);
    const Vec3 theta_dot_ref = hermite3(joints.t, k, joints.theta_dot, joints.theta_ddot, t_ref);
    for (int i = 0; i < 3; ++i) {
      tau_now(i) = tau(i) + o.kp[static_cast<std::size_t>(i)] * (theta_ref(i) - d->qpos[l.motor_q[i]]) +
                   o.kd[static_cast<std::size_t>(i)] * (theta_dot_ref(i) - d->qvel[l.motor_v[i]]);
      d->ctrl[l.motor_act[i]] = tau_now(i);
    }
    if (online) {
      const Vec3 force = cubic_through_samples(joints.t, k, joints.force, t_ff);
      const Vec3 s_ref = hermite3(joints.t, k, joints.s, joints.s_dot, t_ref);
      const Vec3 s_dot_ref = hermite3(joints.t, k, joints.s_dot, joints.s_ddot, t_ref);
      for (int i = 0; i < 3; ++i) {
        force_now(i) = force(i) + o.axis_kp[static_cast<std::size_t>(i)] * (s_ref(i) - d->qpos[l.axis_q[i]]) +
                       o.axis_kd[static_cast<std::size_t>(i)] * (s_dot_ref(i) - d->qvel[l.axis_v[i]]);
        d->ctrl[l.axis_act[i]] = force_now(i);
      }
    } else {
      for (int i = 0; i < 3; ++i) d->ctrl[l.axis_act[i]] = 0.0;
    }
  };

  std::ostringstream csv;
  if (o.write_csv) {
    csv << "t,x_planned,y_planned,phi_planned,x,y,phi,position_error,orientation_error,theta1,theta2,theta3,"
           "s1,s2,s3,tau1,tau2,tau3,force1,force2,force3,closure_residual,energy_error\n";
  }
  double energy0 = 0.0, work = 0.0;
  // Measures the state at sample k (after mj_forward) and appends the CSV row.
  auto measure = [&](std::size_t k) {
    mj_forward(m, d);
    const Vec3& p = path.p[k];
    const double x = d->qpos[l.platform_x], y = d->qpos[l.platform_y], phi = d->qpos[l.platform_phi];
    const double e_pos = std::hypot(x - p.x(), y - p.y()), e_ori = std::abs(phi - p.z());
    if (e_pos > r.max_position_error) {
      r.max_position_error = e_pos;
      r.max_position_error_time = joints.t[k];
    }
    r.max_orientation_error = std::max(r.max_orientation_error, e_ori);
    double closure = 0.0;
    for (int i = 0; i < 3; ++i) {
      r.max_joint_error = std::max(r.max_joint_error, std::abs(d->qpos[l.motor_q[i]] - joints.theta[k](i)));
      const double s_ref = online ? joints.s[k](i) : s_hold(i);
      r.max_axis_error = std::max(r.max_axis_error, std::abs(d->qpos[l.axis_q[i]] - s_ref));
      const mjtNum* a = d->site_xpos + 3 * l.site_coupler[i];
      const mjtNum* b = d->site_xpos + 3 * l.site_platform[i];
      closure = std::max(closure, std::sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) +
                                            (a[2] - b[2]) * (a[2] - b[2])));
    }
    r.max_closure_residual = std::max(r.max_closure_residual, closure);
    const double energy = d->energy[0] + d->energy[1];
    if (k == 0) energy0 = energy;
    const double energy_error = energy - energy0 - work;
    r.energy_drift = std::max(r.energy_drift, std::abs(energy_error));
    r.max_kinetic_energy = std::max(r.max_kinetic_energy, d->energy[1]);
    if (o.write_csv) {
      command(std::min(k, joints.size() - 2), joints.t[k], joints.t[k]);  // the command applied from this sample on
      const auto w = [&](double v) { csv << (std::isfinite(v) ? format_float(v) : std::string("nan")); };
      w(joints.t[k]);
      for (const double v : {p.x(), p.y(), p.z(), x, y, phi, e_pos, e_ori}) csv << ',', w(v);
      for (int i = 0; i < 3; ++i) csv << ',', w(d->qpos[l.motor_q[i]]);
      for (int i = 0; i < 3; ++i) csv << ',', w(d->qpos[l.axis_q[i]]);
      for (int i = 0; i < 3; ++i) csv << ',', w(tau_now(i));
      for (int i = 0; i < 3; ++i) csv << ',', w(online ? force_now(i) : 0.0);
      csv << ',', w(closure);
      csv << ',', w(energy_error);
      csv << '\n';
    }
  };

  last_warning().clear();
  const auto start = std::chrono::steady_clock::now();
  measure(0);
  for (std::size_t k = 0; k + 1 < joints.size() && !r.diverged; ++k) {
    const double t0 = joints.t[k], h = joints.t[k + 1] - t0;
    const int n = std::max(1, static_cast<int>(std::ceil(h / dt - 1e-9)));
    const double step = h / n;
    m->opt.timestep = step;
    for (int j = 0; j < n; ++j) {
      const double ts = t0 + j * step;
      // The feedforward at the step's middle (RK4 holds ctrl over the step), the PD on the
      // state at its start, held over the step as a sampled controller does.
      command(k, ts + 0.5 * step, ts);
      std::array<double, 6> q_before{};
      for (int i = 0; i < 3; ++i) {
        q_before[static_cast<std::size_t>(i)] = d->qpos[l.motor_q[i]];
        q_before[static_cast<std::size_t>(i) + 3] = d->qpos[l.axis_q[i]];
      }
      mj_step(m, d);
      ++r.steps;
      // Work of the actuators over the step: ctrl is constant during it (unit gears).
      for (int i = 0; i < 3; ++i) {
        work += d->ctrl[l.motor_act[i]] * (d->qpos[l.motor_q[i]] - q_before[static_cast<std::size_t>(i)]);
        work += d->ctrl[l.axis_act[i]] * (d->qpos[l.axis_q[i]] - q_before[static_cast<std::size_t>(i) + 3]);
      }
    }
    const bool bad = d->warning[mjWARN_BADQACC].number > 0 || d->warning[mjWARN_BADQPOS].number > 0 ||
                     d->warning[mjWARN_BADQVEL].number > 0 || d->warning[mjWARN_BADCTRL].number > 0 ||
                     !finite_state(m, d);
    if (bad) {
      r.diverged = true;
      r.divergence = last_warning().empty() ? "non-finite state" : last_warning();
      r.divergence += " at t = " + exporter::num(joints.t[k + 1]) + " s";
      break;
    }
    measure(k + 1);
  }
  r.wall_time = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  r.within_tolerance = !r.diverged && r.max_position_error <= o.position_tolerance &&
                       r.max_orientation_error <= o.orientation_tolerance;

  if (o.write_csv) {
    // Written beside its final name and renamed: never a half-written simulation.csv.
    const fs::path final_csv = o.dir / "simulation.csv";
    const fs::path temp = o.dir / (".simulation.csv.partial-" + std::to_string(::getpid()));
    try {
      exporter::write_file(temp, csv.str());
      fs::rename(temp, final_csv);
    } catch (...) {
      fs::remove(temp, ec);
      throw;
    }
    r.csv = final_csv;
  }
  return r;
}

}  // namespace pkmx::sim
