// The joint-space trajectory of an export, its verification and its limit checks.
#include <Eigen/LU>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <numbers>

#include "core/axis_path.hpp"
#include "core/dynamics.hpp"
#include "core/evaluate.hpp"
#include "core/kinematics.hpp"
#include "export/export.hpp"

namespace pkmx {
namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;
// Offsets that sit exactly on the end of the stroke after decimal rounding (as the job parser).
constexpr double kStrokeTolerance = 1e-12;

std::string num(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

std::string at_sample(const std::vector<double>& t, std::size_t k) {
  return "at t = " + num(t[k]) + " s (sample " + std::to_string(k) + ")";
}

}  // namespace

std::optional<ExportFormat> parse_export_format(std::string_view text) {
  if (text == "all") return ExportFormat::all;
  if (text == "neutral") return ExportFormat::neutral;
  if (text == "ros2") return ExportFormat::ros2;
  if (text == "mujoco") return ExportFormat::mujoco;
  return std::nullopt;
}

const char* to_string(ExportFormat format) {
  switch (format) {
    case ExportFormat::all: return "all";
    case ExportFormat::neutral: return "neutral";
    case ExportFormat::ros2: return "ros2";
    case ExportFormat::mujoco: return "mujoco";
  }
  return "all";
}

std::string format_float(double value) {
  if (!std::isfinite(value)) throw std::invalid_argument("format_float: not a finite number");
  if (value == 0.0) value = 0.0;  // -0.0 prints as 0.0
  char buf[64];
  const auto [end, ec] = std::to_chars(buf, buf + sizeof buf, value);
  std::string s(buf, end);
  const std::size_t e = s.find('e');
  const std::string mantissa = s.substr(0, e);
  std::string exponent = e == std::string::npos ? "" : s.substr(e + 1);
  std::string out = mantissa;
  if (mantissa.find('.') == std::string::npos) out += ".0";
  if (!exponent.empty()) {
    if (exponent[0] != '-' && exponent[0] != '+') exponent = "+" + exponent;
    out += "e" + exponent;
  }
  return out;
}

double unwrap_near(double angle, double reference) {
  return angle + kTwoPi * std::round((reference - angle) / kTwoPi);
}

namespace {

// de Boor's algorithm: the degree-q spline with control points c on knot vector u at t.
double de_boor(const std::vector<double>& c, const std::vector<double>& u, int q, double t) {
  const int n = static_cast<int>(c.size());
  int l = q;
  while (l < n - 1 && !(t < u[static_cast<std::size_t>(l + 1)])) ++l;
  std::array<double, kAxisPathDegree + 1> d{};
  for (int j = 0; j <= q; ++j) d[static_cast<std::size_t>(j)] = c[static_cast<std::size_t>(j + l - q)];
  for (int r = 1; r <= q; ++r) {
    for (int j = q; j >= r; --j) {
      const double lo = u[static_cast<std::size_t>(j + l - q)], hi = u[static_cast<std::size_t>(j + 1 + l - r)];
      const double a = hi > lo ? (t - lo) / (hi - lo) : 0.0;
      d[static_cast<std::size_t>(j)] = (1.0 - a) * d[static_cast<std::size_t>(j - 1)] + a * d[static_cast<std::size_t>(j)];
    }
  }
  return d[static_cast<std::size_t>(q)];
}

// The derivative of a degree-q spline: control points q (c_{j+1} - c_j) / (u_{j+q+1} - u_{j+1})
// on the knot vector without its first and last knot.
void differentiate(std::vector<double>& c, std::vector<double>& u, int& q) {
  std::vector<double> d(c.size() - 1);
  for (std::size_t j = 0; j + 1 < c.size(); ++j) {
    const double span = u[j + static_cast<std::size_t>(q) + 1] - u[j + 1];
    d[j] = span > 0.0 ? q * (c[j + 1] - c[j]) / span : 0.0;
  }
  c = std::move(d);
  u = std::vector<double>(u.begin() + 1, u.end() - 1);
  --q;
}

void check_definition(const AxisPathDefinition& a, std::size_t axis) {
  const auto k = static_cast<std::size_t>(a.knots);
  if (a.degree != kAxisPathDegree || a.knots < kMinAxisKnots || a.knots > kMaxAxisKnots || !(a.duration > 0.0) ||
      axis > 2 || a.control[axis].size() != k || a.knot_vector.size() != k + 4 + kAxisPathDegree + 1) {
    throw std::invalid_argument("axis_paths: expected degree 5, 2..32 control values per axis, a positive duration "
                                "and a knot vector of knots + 10 entries");
  }
}

}  // namespace

std::vector<double> AxisPathDefinition::clamped_knots(int knots, double duration, int degree) {
  std::vector<double> u;
  for (int j = 0; j <= degree; ++j) u.push_back(0.0);
  for (int j = 1; j <= knots - 2; ++j) u.push_back(duration * j / (knots - 1));
  for (int j = 0; j <= degree; ++j) u.push_back(duration);
  return u;
}

std::vector<double> AxisPathDefinition::polygon(std::size_t axis) const {
  check_definition(*this, axis);
  const std::vector<double>& v = control[axis];
  std::vector<double> c{v.front(), v.front()};
  c.insert(c.end(), v.begin(), v.end());
  c.push_back(v.back());
  c.push_back(v.back());
  return c;
}

std::array<double, 3> AxisPathDefinition::state(std::size_t axis, double t) const {
  std::vector<double> c = polygon(axis), u = knot_vector;
  int q = degree;
  t = std::clamp(t, 0.0, duration);
  std::array<double, 3> out{};
  for (std::size_t d = 0; d < 3; ++d) {
    out[d] = de_boor(c, u, q, t);
    if (d < 2) differentiate(c, u, q);
  }
  return out;
}

double AxisPathDefinition::jerk_bound(std::size_t axis) const {
  std::vector<double> c = polygon(axis), u = knot_vector;
  int q = degree;
  for (int d = 0; d < 3; ++d) differentiate(c, u, q);
  double bound = 0.0;
  for (const double x : c) bound = std::max(bound, std::abs(x));
  return bound;
}

JointTrajectory joint_trajectory(const Design& design, const SampledTrajectory& path, WorkingMode mode,
                                 const AxisPathDefinition& axes, PathMeasures* measures) {
  for (std::size_t i = 0; i < 3; ++i) check_definition(axes, i);
  const AxisPathBasis basis(axes.knots, axes.duration);
  const AxisPathTable table(basis, path.t);
  JointTrajectory j;
  const std::size_t n = path.size();
  j.t = path.t;
  for (auto* v : {&j.theta, &j.theta_dot, &j.theta_ddot, &j.tau, &j.s, &j.s_dot, &j.s_ddot, &j.force}) v->resize(n);
  if (measures) {
    measures->type1_margin.resize(n);
    measures->type2_margin.resize(n);
    measures->det_Jp.resize(n);
  }
  Design d = design;
  for (std::size_t k = 0; k < n; ++k) {
    AxisMotion rates;
    for (std::size_t i = 0; i < 3; ++i) {
      const AxisState a = table.at(k, axes.control[i]);
      const int c = static_cast<int>(i);
      d.legs[i].offset = a.s;
      rates.s_dot(c) = a.s_dot;
      rates.s_ddot(c) = a.s_ddot;
      j.s[k](c) = a.s;
    }
    j.s_dot[k] = rates.s_dot;
    j.s_ddot[k] = rates.s_ddot;
    const PoseEvaluation ev = evaluate_pose(d, path.p[k], path.pdot[k], path.pddot[k], mode, false, &rates);
    if (!ev.ok()) {
      throw ExportRefused("design cannot follow the trajectory: " + ev.reason() + " " + at_sample(path.t, k) +
                          " in working mode " + mode.to_string() + " with the axes at s = (" + num(j.s[k](0)) + ", " +
                          num(j.s[k](1)) + ", " + num(j.s[k](2)) + ") m");
    }
    Vec3 theta = ev.ik.theta();
    if (k > 0) {
      for (int i = 0; i < 3; ++i) theta(i) = unwrap_near(theta(i), j.theta[k - 1](i));
    }
    j.theta[k] = theta;
    j.theta_dot[k] = ev.rates.theta_dot;
    j.theta_ddot[k] = ev.rates.theta_ddot;
    j.tau[k] = ev.tau;
    j.force[k] = ev.force;
    if (measures) {
      measures->type1_margin[k] = ev.jac.type1_margin;
      measures->type2_margin[k] = ev.jac.type2_margin;
      measures->det_Jp[k] = ev.jac.det_Jp;
    }
  }
  return j;
}

JointTrajectory joint_trajectory(const Design& design, const SampledTrajectory& path, WorkingMode mode,
                                 PathMeasures* measures) {
  JointTrajectory j;
  const std::size_t n = path.size();
  j.t = path.t;
  j.theta.resize(n);
  j.theta_dot.resize(n);
  j.theta_ddot.resize(n);
  j.tau.resize(n);
  if (measures) {
    measures->type1_margin.resize(n);
    measures->type2_margin.resize(n);
    measures->det_Jp.resize(n);
  }
  for (std::size_t k = 0; k < n; ++k) {
    const PoseEvaluation ev = evaluate_pose(design, path.p[k], path.pdot[k], path.pddot[k], mode);
    if (!ev.ok()) {
      throw ExportRefused("design cannot follow the trajectory: " + ev.reason() + " " + at_sample(path.t, k) +
                          " in working mode " + mode.to_string());
    }
    Vec3 theta = ev.ik.theta();
    if (k > 0) {
      for (int i = 0; i < 3; ++i) theta(i) = unwrap_near(theta(i), j.theta[k - 1](i));
    }
    j.theta[k] = theta;
    j.theta_dot[k] = ev.rates.theta_dot;
    j.theta_ddot[k] = ev.rates.theta_ddot;
    j.tau[k] = ev.tau;
    if (measures) {
      measures->type1_margin[k] = ev.jac.type1_margin;
      measures->type2_margin[k] = ev.jac.type2_margin;
      measures->det_Jp[k] = ev.jac.det_Jp;
    }
  }
  return j;
}

PathMeasures path_measures(const Design& design, const SampledTrajectory& path, WorkingMode mode,
                           const JointTrajectory* joints) {
  PathMeasures m;
  const bool online = joints && joints->online();
  if (online && joints->s.size() != path.size()) throw ExportRefused("verification failed: axis columns and path differ in length");
  Design d = design;
  for (std::size_t k = 0; k < path.size(); ++k) {
    if (online) {
      for (int i = 0; i < 3; ++i) d.legs[static_cast<std::size_t>(i)].offset = joints->s[k](i);
    }
    const IkResult ik = inverse_kinematics(d, path.p[k], mode);
    if (!ik.reachable) throw ExportRefused("platform path unreachable: " + ik.reason() + " " + at_sample(path.t, k));
    const Jacobians jac = jacobians(d, path.p[k], ik);
    m.type1_margin.push_back(jac.type1_margin);
    m.type2_margin.push_back(jac.type2_margin);
    m.det_Jp.push_back(jac.det_Jp);
  }
  return m;
}

namespace {

// The axis columns of an online trajectory against their definition, and their continuity.
void verify_axis_columns(const SampledTrajectory& path, const JointTrajectory& joints, const VerifyTolerances& tol,
                         const AxisPathDefinition& axes, Verification& v) {
  const std::size_t n = path.size();
  if (joints.s.size() != n || joints.s_dot.size() != n || joints.s_ddot.size() != n || joints.force.size() != n) {
    throw ExportRefused("verification failed: the axis columns have " + std::to_string(joints.s.size()) +
                        " samples, the platform path " + std::to_string(n));
  }
  std::array<double, 3> peak_axis{1.0, 1.0, 1.0};
  for (std::size_t k = 0; k < n; ++k) {
    peak_axis[0] = std::max(peak_axis[0], joints.s[k].cwiseAbs().maxCoeff());
    peak_axis[1] = std::max(peak_axis[1], joints.s_dot[k].cwiseAbs().maxCoeff());
    peak_axis[2] = std::max(peak_axis[2], joints.s_ddot[k].cwiseAbs().maxCoeff());
  }
  // The axis columns are the paths the definition describes (de Boor, independent of the weight
  // tables that produced them), and continuous: s by the corrected trapezoid of sdot and sddot,
  // sdot by the trapezoid of sddot (error <= J h^2 / 4 for |d sddot/dt| <= J), sddot by
  // |step| <= J h, with J the jerk bound of the path's control polygon.
  const char* names[3] = {"position", "speed", "acceleration"};
  const char* units[3] = {"m", "m/s", "m/s^2"};
  std::array<double, 3> jerk{};
  for (std::size_t i = 0; i < 3; ++i) jerk[i] = axes.jerk_bound(i);
  for (std::size_t k = 0; k < n; ++k) {
    for (std::size_t i = 0; i < 3; ++i) {
      const int c = static_cast<int>(i);
      const std::array<double, 3> ref = axes.state(i, path.t[k]);
      const double emitted[3] = {joints.s[k](c), joints.s_dot[k](c), joints.s_ddot[k](c)};
      for (std::size_t d = 0; d < 3; ++d) {
        const double err = std::abs(emitted[d] - ref[d]) / peak_axis[d];
        v.axis_path_error = std::max(v.axis_path_error, err);
        if (!(err <= tol.axis_relative)) {
          throw ExportRefused("verification failed: axis " + std::to_string(i + 1) + " " + names[d] + " " +
                              num(emitted[d]) + " " + units[d] + " " + at_sample(path.t, k) +
                              " differs from its path definition's " + num(ref[d]) + " " + units[d]);
        }
      }
      if (k == 0) continue;
      const double h = path.t[k] - path.t[k - 1];
      const double s0 = joints.s[k - 1](c), s1 = joints.s[k](c);
      const double w0 = joints.s_dot[k - 1](c), w1 = joints.s_dot[k](c);
      const double a0 = joints.s_ddot[k - 1](c), a1 = joints.s_ddot[k](c);
      const double slack = 1e-12 * (1.0 + peak_axis[0]);
      const double ratios[3] = {
          std::abs(s1 - s0 - (0.5 * h * (w0 + w1) + h * h / 12.0 * (a0 - a1))) /
              (0.5 * h * h * std::max(std::abs(a0), std::abs(a1)) + 0.1 * std::abs(s1 - s0) + slack),
          std::abs(w1 - w0 - 0.5 * h * (a0 + a1)) / (0.25 * jerk[i] * h * h * (1.0 + 1e-9) + slack),
          std::abs(a1 - a0) / (jerk[i] * h * (1.0 + 1e-9) + slack),
      };
      for (std::size_t d = 0; d < 3; ++d) {
        v.axis_continuity_ratio = std::max(v.axis_continuity_ratio, ratios[d]);
        if (!(ratios[d] <= 1.0)) {
          throw ExportRefused("verification failed: axis " + std::to_string(i + 1) + " " + names[d] + " jumps between t = " +
                              num(path.t[k - 1]) + " s and t = " + num(path.t[k]) + " s (sample " + std::to_string(k) +
                              "): " + num(ratios[d]) + " times what its path allows");
        }
      }
    }
  }
}

// Per sample, offline and online alike (offline: the axes fixed at the design's offsets, zero
// rates): FK from the emitted joint angles at the (moved) bases, the assembly sign and the
// singularity margins, the platform rates rebuilt from the joint and axis rates, the Lagrangian
// inverse dynamics ((theta, s) route; with zero axis rates it is the offline route exactly) and
// the joints' continuity.
void verify_samples(const Design& design, WorkingMode mode, const SampledTrajectory& path,
                    const JointTrajectory& joints, const VerifyTolerances& tol, Verification& v) {
  const std::size_t n = path.size();
  const bool online = joints.online();
  double peak_pdot = 1.0, peak_pddot = 1.0, peak_tau = 1.0, peak_force = 1.0;
  for (std::size_t k = 0; k < n; ++k) {
    peak_pdot = std::max(peak_pdot, path.pdot[k].cwiseAbs().maxCoeff());
    peak_pddot = std::max(peak_pddot, path.pddot[k].cwiseAbs().maxCoeff());
    peak_tau = std::max(peak_tau, joints.tau[k].cwiseAbs().maxCoeff());
    if (online) peak_force = std::max(peak_force, joints.force[k].cwiseAbs().maxCoeff());
  }
  Design d = design;
  AxisMotion rates;  // offline: zero
  Pose guess = path.p[0];
  for (std::size_t k = 0; k < n; ++k) {
    if (online) {
      for (int i = 0; i < 3; ++i) d.legs[static_cast<std::size_t>(i)].offset = joints.s[k](i);
      rates.s_dot = joints.s_dot[k];
      rates.s_ddot = joints.s_ddot[k];
    }
    // Forward kinematics from the previous sample's FK pose: the assembly mode is carried along
    // the motion rather than taken from the path.
    const std::optional<Pose> fk = forward_kinematics(d, joints.theta[k], guess);
    if (!fk) throw ExportRefused("verification failed: forward kinematics does not converge " + at_sample(path.t, k));
    guess = *fk;
    const double pos_err = (fk->head<2>() - path.p[k].head<2>()).norm();
    const double ori_err = std::abs(std::remainder(fk->z() - path.p[k].z(), kTwoPi));
    v.fk_position_error = std::max(v.fk_position_error, pos_err);
    v.fk_orientation_error = std::max(v.fk_orientation_error, ori_err);
    if (!(pos_err <= tol.fk_position) || !(ori_err <= tol.fk_orientation)) {
      throw ExportRefused(std::string("verification failed: forward kinematics ") +
                          (online ? "at the moved bases" : "of the emitted joint angles") +
                          " misses the platform path by " + num(pos_err) + " m and " + num(ori_err) + " rad " +
                          at_sample(path.t, k) + " (tolerance " + num(tol.fk_position) + " m, " +
                          num(tol.fk_orientation) + " rad)");
    }
    const IkResult ik = inverse_kinematics(d, *fk, mode);
    if (!ik.reachable) throw ExportRefused("verification failed: FK pose unreachable " + at_sample(path.t, k));
    const Jacobians jac = jacobians(d, *fk, ik);
    const int sign = jac.det_Jp > 0.0 ? 1 : -1;
    if (k == 0) v.assembly_sign = sign;
    if (sign != v.assembly_sign || jac.type1_margin <= kSingularMargin || jac.type2_margin <= kSingularMargin) {
      throw ExportRefused("verification failed: the motion reaches or crosses a singularity (det J_p = " +
                          num(jac.det_Jp) + ") " + at_sample(path.t, k));
    }
    // Eq. (35) with moving bases: J_p pdot = J_theta thetadot + diag(n_i . u_i) sdot, so
    // thetadot is affine in pdot with the matrix J_theta^-1 J_p; its constant part is the
    // thetadot of pdot = 0 (zero offline), and likewise thetaddot in pddot.
    const Eigen::PartialPivLU<Mat3> lu(jac.J_p);
    const Vec3 bias_v = joint_rates(d, *fk, Vec3::Zero(), Vec3::Zero(), ik, rates).theta_dot;
    const Vec3 pdot = lu.solve(jac.J_theta.cwiseProduct(joints.theta_dot[k] - bias_v));
    const Vec3 bias_a = joint_rates(d, *fk, pdot, Vec3::Zero(), ik, rates).theta_ddot;
    const Vec3 pddot = lu.solve(jac.J_theta.cwiseProduct(joints.theta_ddot[k] - bias_a));
    const double vel_err = (pdot - path.pdot[k]).cwiseAbs().maxCoeff() / peak_pdot;
    const double acc_err = (pddot - path.pddot[k]).cwiseAbs().maxCoeff() / peak_pddot;
    v.velocity_error = std::max(v.velocity_error, vel_err);
    v.acceleration_error = std::max(v.acceleration_error, acc_err);
    if (!(vel_err <= tol.rates_relative) || !(acc_err <= tol.rates_relative)) {
      throw ExportRefused(std::string("verification failed: the joint ") + (online ? "and axis rates" : "rates") +
                          " do not reproduce the platform motion " + at_sample(path.t, k) + " (relative error " +
                          num(std::max(vel_err, acc_err)) + ", tolerance " + num(tol.rates_relative) + ")");
    }
    Vec3 force;
    const Vec3 tau = inverse_dynamics_lagrange(d, *fk, pdot, pddot, ik, rates, force);
    const double tau_err = (tau - joints.tau[k]).cwiseAbs().maxCoeff();
    v.torque_error = std::max(v.torque_error, tau_err);
    v.torque_error_relative = v.torque_error / peak_tau;
    const char* route = online ? " (Lagrangian route, moving axes)" : "";
    if (!(tau_err / peak_tau <= tol.torque_relative)) {
      throw ExportRefused(std::string("verification failed: inverse dynamics") + route + " of the emitted motion " +
                          "gives torques " + num(tau_err) + " N m away from the emitted ones " + at_sample(path.t, k) +
                          " (tolerance " + num(tol.torque_relative * peak_tau) + " N m)");
    }
    if (online) {
      const double force_err = (force - joints.force[k]).cwiseAbs().maxCoeff();
      v.force_error = std::max(v.force_error, force_err);
      v.force_error_relative = v.force_error / peak_force;
      if (!(force_err / peak_force <= tol.torque_relative)) {
        throw ExportRefused(std::string("verification failed: inverse dynamics") + route + " of the emitted motion " +
                            "gives linear-motor forces " + num(force_err) + " N away from the emitted ones " +
                            at_sample(path.t, k) + " (tolerance " + num(tol.torque_relative * peak_force) + " N)");
      }
    }
    if (k == 0) continue;
    // Continuity: the angle step must match the integral of the emitted speed. The corrected
    // trapezoid h/2 (w0 + w1) + h^2/12 (a0 - a1) (Euler-Maclaurin) is exact to O(h^5) for a
    // smooth motion (residuals ~1e-6 of the allowance); the allowance h^2/2 max|a| + |step|/10
    // also admits speeds that are only estimates (CSV paths, local fits). A 2 pi slip or a jump
    // to the other branch of a leg adds a finite angle J to one step, and fails as soon as
    // J > (|step|/10 + h^2/2 max|a|) / 0.9, a small fraction of a normal step.
    const double h = path.t[k] - path.t[k - 1];
    for (int i = 0; i < 3; ++i) {
      const double step = joints.theta[k](i) - joints.theta[k - 1](i);
      const double w0 = joints.theta_dot[k - 1](i), w1 = joints.theta_dot[k](i);
      const double a0 = joints.theta_ddot[k - 1](i), a1 = joints.theta_ddot[k](i);
      const double predicted = 0.5 * h * (w0 + w1) + h * h / 12.0 * (a0 - a1);
      const double allowed = 0.5 * h * h * std::max(std::abs(a0), std::abs(a1)) + 0.1 * std::abs(step) + 1e-9;
      const double ratio = std::abs(step - predicted) / allowed;
      v.continuity_ratio = std::max(v.continuity_ratio, ratio);
      if (!(ratio <= 1.0)) {
        throw ExportRefused("verification failed: joint " + std::to_string(i + 1) + " jumps by " + num(step) +
                            " rad between t = " + num(path.t[k - 1]) + " s and t = " + num(path.t[k]) +
                            " s (sample " + std::to_string(k) + "), where its speed allows " + num(predicted) +
                            " rad: a branch change or a too low rate");
      }
    }
  }
}

}  // namespace

Verification verify_joint_trajectory(const Design& design, WorkingMode mode, const SampledTrajectory& path,
                                     const JointTrajectory& joints, const VerifyTolerances& tol,
                                     const AxisPathDefinition* axes) {
  const std::size_t n = path.size();
  if (joints.size() != n || joints.theta.size() != n || joints.theta_dot.size() != n ||
      joints.theta_ddot.size() != n || joints.tau.size() != n) {
    throw ExportRefused("verification failed: the joint trajectory has " + std::to_string(joints.size()) +
                        " samples, the platform path " + std::to_string(n));
  }
  if (n == 0) throw ExportRefused("verification failed: the trajectory has no samples");
  if ((joints.online() || axes) && !(axes && joints.online())) {
    throw ExportRefused("verification failed: an online trajectory needs its axis paths and axis columns");
  }
  for (std::size_t k = 0; k < n; ++k) {
    const double t_tol = 1e-9 * (1.0 + std::abs(path.t[k]));
    if (!(std::abs(joints.t[k] - path.t[k]) <= t_tol)) {
      throw ExportRefused("verification failed: joint trajectory time " + num(joints.t[k]) + " s differs from the path's " +
                          num(path.t[k]) + " s at sample " + std::to_string(k));
    }
    if (k > 0 && !(path.t[k] > path.t[k - 1])) throw ExportRefused("verification failed: time does not increase " + at_sample(path.t, k));
  }
  Verification v;
  if (axes) verify_axis_columns(path, joints, tol, *axes, v);
  verify_samples(design, mode, path, joints, tol, v);
  return v;
}

ResolvedLimits resolve_limits(const std::optional<MachineLimits>& job, const MachineLimits& command_line,
                              const StudyLimits& study, const Design& design, const OnlineSpec* online) {
  const MachineLimits from_job = job.value_or(MachineLimits{});
  const MachineLimits m = from_job.overridden_by(command_line);
  ResolvedLimits r;
  auto source = [&](const char* name, bool cli, bool in_job, const char* fallback) {
    r.sources.emplace_back(name, cli ? "command line" : in_job ? "job" : fallback);
  };
  r.max_torque = m.max_torque;
  r.max_speed = m.max_speed;
  r.max_acceleration = m.max_acceleration;
  source("max_torque", command_line.max_torque.has_value(), from_job.max_torque.has_value(), "not given");
  source("max_speed", command_line.max_speed.has_value(), from_job.max_speed.has_value(), "not given");
  source("max_acceleration", command_line.max_acceleration.has_value(), from_job.max_acceleration.has_value(),
         "not given");
  r.min_type1_margin = m.min_margin.value_or(study.min_type1_margin);
  r.min_type2_margin = m.min_margin.value_or(study.min_type2_margin);
  source("min_type1_margin", command_line.min_margin.has_value(), from_job.min_margin.has_value(), "study limits");
  source("min_type2_margin", command_line.min_margin.has_value(), from_job.min_margin.has_value(), "study limits");
  for (std::size_t i = 0; i < 3; ++i) r.stroke[i] = m.stroke ? (*m.stroke)[i] : design.legs[i].stroke;
  source("stroke", command_line.stroke.has_value(), from_job.stroke.has_value(), "design");
  r.axis_speed = m.axis_speed.value_or(kDefaultAxisSpeed);
  source("axis_speed", command_line.axis_speed.has_value(), from_job.axis_speed.has_value(), "default");
  if (m.motor_joints) r.motor_joints = *m.motor_joints;
  if (m.axis_joints) r.axis_joints = *m.axis_joints;
  if (online) {
    auto axis = [&](const char* name, const std::optional<std::array<double, 3>>& cli,
                    const std::optional<std::array<double, 3>>& in_job, std::optional<double> study_value,
                    std::optional<std::array<double, 3>>& out) {
      if (cli || in_job) {
        out = cli ? cli : in_job;
      } else if (study_value && std::isfinite(*study_value) && *study_value > 0.0) {
        out = std::array<double, 3>{*study_value, *study_value, *study_value};
      }
      r.sources.emplace_back(name, cli ? "command line" : in_job ? "job" : out ? "study online" : "not given");
    };
    axis("axis_max_speed", command_line.axis_max_speed, from_job.axis_max_speed, online->max_axis_speed,
         r.axis_max_speed);
    axis("axis_max_acceleration", command_line.axis_max_acceleration, from_job.axis_max_acceleration,
         online->max_axis_acceleration, r.axis_max_acceleration);
    axis("axis_max_force", command_line.axis_max_force, from_job.axis_max_force, online->max_axis_force,
         r.axis_max_force);
  }
  return r;
}

ExpectedMetrics expected_metrics(const JointTrajectory& j, const PathMeasures& measures) {
  ExpectedMetrics e;
  std::array<double, 3> sum_sq{};
  e.peak_torque = -1.0;
  for (std::size_t k = 0; k < j.size(); ++k) {
    for (std::size_t i = 0; i < 3; ++i) {
      const int c = static_cast<int>(i);
      const double tau = std::abs(j.tau[k](c));
      if (tau > e.peak_torque) {
        e.peak_torque = tau;
        e.peak_torque_motor = c;
        e.peak_torque_time = j.t[k];
      }
      e.peak_torque_per_motor[i] = std::max(e.peak_torque_per_motor[i], tau);
      e.peak_speed[i] = std::max(e.peak_speed[i], std::abs(j.theta_dot[k](c)));
      e.peak_acceleration[i] = std::max(e.peak_acceleration[i], std::abs(j.theta_ddot[k](c)));
      sum_sq[i] += j.tau[k](c) * j.tau[k](c);
    }
    e.min_type1_margin = std::min(e.min_type1_margin, measures.type1_margin.at(k));
    e.min_type2_margin = std::min(e.min_type2_margin, measures.type2_margin.at(k));
  }
  e.peak_torque = std::max(e.peak_torque, 0.0);
  if (j.online()) {
    for (std::size_t i = 0; i < 3; ++i) {
      const int c = static_cast<int>(i);
      e.min_s[i] = e.max_s[i] = j.s.front()(c);
      for (std::size_t k = 0; k < j.size(); ++k) {
        e.peak_axis_speed[i] = std::max(e.peak_axis_speed[i], std::abs(j.s_dot[k](c)));
        e.peak_axis_acceleration[i] = std::max(e.peak_axis_acceleration[i], std::abs(j.s_ddot[k](c)));
        e.peak_force[i] = std::max(e.peak_force[i], std::abs(j.force[k](c)));
        e.min_s[i] = std::min(e.min_s[i], j.s[k](c));
        e.max_s[i] = std::max(e.max_s[i], j.s[k](c));
      }
    }
  }
  for (std::size_t i = 0; i < 3; ++i) {
    e.rms_torque[i] = j.size() ? std::sqrt(sum_sq[i] / static_cast<double>(j.size())) : 0.0;
  }
  return e;
}

void check_limits(const Design& design, const JointTrajectory& j, const PathMeasures& measures,
                  const ResolvedLimits& limits) {
  for (std::size_t i = 0; i < 3 && !j.online(); ++i) {
    const double s = design.legs[i].offset, half = 0.5 * limits.stroke[i];
    if (!(std::abs(s) <= half + kStrokeTolerance)) {
      throw ExportRefused("stroke: axis " + std::to_string(i + 1) + " offset " + num(s) +
                          " m is outside its stroke (|s| <= " + num(half) + " m for a stroke of " +
                          num(limits.stroke[i]) + " m) at t = 0 s (the axis is set before the motion)");
    }
  }
  // The first violation in time; within a sample: margins, (online) the axes' stroke, speed,
  // acceleration and force, then torque, speed, acceleration.
  struct PerMotor {
    const char* limit;
    const char* quantity;
    const char* unit;
    const std::optional<std::array<double, 3>>* bound;
    const std::vector<Vec3>* values;
  };
  const PerMotor per_motor[] = {
      {"max_torque", "torque", "N m", &limits.max_torque, &j.tau},
      {"max_speed", "speed", "rad/s", &limits.max_speed, &j.theta_dot},
      {"max_acceleration", "acceleration", "rad/s^2", &limits.max_acceleration, &j.theta_ddot},
  };
  // Online: the linear motors, checked after the margins and the stroke, before the rotary
  // motors (empty for offline exports).
  std::vector<PerMotor> per_axis;
  if (j.online()) {
    per_axis = {
        {"axis_max_speed", "speed", "m/s", &limits.axis_max_speed, &j.s_dot},
        {"axis_max_acceleration", "acceleration", "m/s^2", &limits.axis_max_acceleration, &j.s_ddot},
        {"axis_max_force", "force", "N", &limits.axis_max_force, &j.force},
    };
  }
  auto peak_of = [&](const std::vector<Vec3>& values, int motor) {
    std::size_t at = 0;
    for (std::size_t k = 0; k < values.size(); ++k)
      if (std::abs(values[k](motor)) > std::abs(values[at](motor))) at = k;
    return at;
  };
  auto lowest_of = [&](const std::vector<double>& values) {
    return static_cast<std::size_t>(std::min_element(values.begin(), values.end()) - values.begin());
  };
  for (std::size_t k = 0; k < j.size(); ++k) {
    const struct {
      const char* limit;
      const char* name;
      const std::vector<double>& values;
      double minimum;
    } margins[] = {
        {"min_type1_margin", "Type I margin", measures.type1_margin, limits.min_type1_margin},
        {"min_type2_margin", "Type II margin", measures.type2_margin, limits.min_type2_margin},
    };
    for (const auto& m : margins) {
      if (m.values[k] < m.minimum) {
        const std::size_t low = lowest_of(m.values);
        throw ExportRefused(std::string(m.limit) + ": " + m.name + " " + num(m.values[k]) + " " + at_sample(j.t, k) +
                            " is below the minimum " + num(m.minimum) + "; lowest " + num(m.values[low]) +
                            " at t = " + num(j.t[low]) + " s");
      }
    }
    for (std::size_t i = 0; i < 3 && j.online(); ++i) {
      const double s = j.s[k](static_cast<int>(i)), half = 0.5 * limits.stroke[i];
      if (!(std::abs(s) <= half + kStrokeTolerance)) {
        const std::size_t peak = peak_of(j.s, static_cast<int>(i));
        throw ExportRefused("stroke: axis " + std::to_string(i + 1) + " position " + num(s) + " m " + at_sample(j.t, k) +
                            " is outside its stroke (|s| <= " + num(half) + " m for a stroke of " + num(limits.stroke[i]) +
                            " m); peak |s| " + num(std::abs(j.s[peak](static_cast<int>(i)))) + " m at t = " +
                            num(j.t[peak]) + " s");
      }
    }
    for (const PerMotor& p : per_axis) {
      if (!p.bound->has_value()) continue;
      for (int i = 0; i < 3; ++i) {
        const double value = (*p.values)[k](i), bound = (**p.bound)[static_cast<std::size_t>(i)];
        if (std::abs(value) > bound) {
          const std::size_t peak = peak_of(*p.values, i);
          throw ExportRefused(std::string(p.limit) + ": axis " + std::to_string(i + 1) + " " + p.quantity + " " +
                              num(value) + " " + p.unit + " " + at_sample(j.t, k) + " exceeds the limit " + num(bound) +
                              " " + p.unit + "; peak " + num(std::abs((*p.values)[peak](i))) + " " + p.unit +
                              " at t = " + num(j.t[peak]) + " s");
        }
      }
    }
    for (const PerMotor& p : per_motor) {
      if (!p.bound->has_value()) continue;
      for (int i = 0; i < 3; ++i) {
        const double value = (*p.values)[k](i), bound = (**p.bound)[static_cast<std::size_t>(i)];
        if (std::abs(value) > bound) {
          const std::size_t peak = peak_of(*p.values, i);
          throw ExportRefused(std::string(p.limit) + ": motor " + std::to_string(i + 1) + " " + p.quantity + " " +
                              num(value) + " " + p.unit + " " + at_sample(j.t, k) + " exceeds the limit " + num(bound) +
                              " " + p.unit + "; peak " + num(std::abs((*p.values)[peak](i))) + " " + p.unit +
                              " at t = " + num(j.t[peak]) + " s");
        }
      }
    }
  }
}

}  // namespace pkmx
