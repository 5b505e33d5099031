#include "core/evaluate.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdio>
#include <limits>

namespace pkmx {

const char* to_string(PoseStatus status) {
  switch (status) {
    case PoseStatus::ok: return "ok";
    case PoseStatus::unreachable: return "unreachable";
    case PoseStatus::type1_singular: return "type1_singular";
    case PoseStatus::type2_singular: return "type2_singular";
  }
  return "unknown";
}

std::string PoseEvaluation::reason() const {
  char buf[160];
  switch (status) {
    case PoseStatus::ok: return "";
    case PoseStatus::unreachable: return ik.reason();
    case PoseStatus::type1_singular:
      std::snprintf(buf, sizeof buf, "Type I singularity: a leg is straight or folded (type1_margin = %.3g)",
                    jac.type1_margin);
      return buf;
    case PoseStatus::type2_singular:
      std::snprintf(buf, sizeof buf, "Type II singularity: J_p is singular (type2_margin = %.3g)", jac.type2_margin);
      return buf;
  }
  return "";
}

namespace {

/// The per-leg part of evaluate_pose: joint rates, task forces and axis loads. kMoving = false
/// is the offline arithmetic (the axes' rates are not read).
template <bool kMoving>
inline void leg_loop(const Design& design, const Pose& p, const Vec3& pdot, const Vec3& pddot,
                     const AxisMotion& axes, PoseEvaluation& ev, Vec3& F, Vec3& load, Vec3& along) {
  for (int i = 0; i < 3; ++i) {
    const Leg& leg = design.legs[static_cast<std::size_t>(i)];
    const LegSolution& s = ev.ik.legs[static_cast<std::size_t>(i)];
    const Vec2 arm = platform_arm(s, p);
    Vec2 v_B, a_B;
    platform_joint_motion(arm, pdot, pddot, v_B, a_B);
    if constexpr (kMoving) {
      const Vec2 a_A = axes.s_ddot(i) * leg.rail;
      const LegRates r = leg_rates(leg, s, v_B, a_B, axes.s_dot(i) * leg.rail, a_A);
      ev.rates.theta_dot(i) = r.theta_dot;
      ev.rates.alpha_dot(i) = r.alpha_dot;
      ev.rates.theta_ddot(i) = r.theta_ddot;
      ev.rates.alpha_ddot(i) = r.alpha_ddot;
      const LegAxisTerms t = leg_axis_terms(leg, s, arm, r, design.gravity, a_A);
      F += t.task.force;
      load(i) = t.axis_load;
      along(i) = t.coupler_along_rail;
    } else {
      const LegRates r = leg_rates(leg, s, v_B, a_B);
      ev.rates.theta_dot(i) = r.theta_dot;
      ev.rates.alpha_dot(i) = r.alpha_dot;
      ev.rates.theta_ddot(i) = r.theta_ddot;
      ev.rates.alpha_ddot(i) = r.alpha_ddot;
      const LegAxisTerms t = leg_axis_terms_at_rest(leg, s, arm, r, design.gravity);
      F += t.task.force;
      load(i) = t.axis_load;
      along(i) = t.coupler_along_rail;
    }
  }
}

}  // namespace

PoseEvaluation evaluate_pose_scalar(const Design& design, const Pose& p, const Vec3& pdot, const Vec3& pddot,
                                    WorkingMode mode, bool with_svd, const AxisMotion* axes) {
  PoseEvaluation ev;
  ev.ik = inverse_kinematics(design, p, mode, std::cos(p.z()), std::sin(p.z()));
  if (!ev.ik.reachable) {
    ev.status = PoseStatus::unreachable;
    return ev;
  }
  ev.jac = jacobians(design, p, ev.ik, with_svd);
  if (ev.jac.type1_margin <= kSingularMargin) {
    ev.status = PoseStatus::type1_singular;
    return ev;
  }
  if (ev.jac.type2_margin <= kSingularMargin) {
    ev.status = PoseStatus::type2_singular;
    return ev;
  }
  ev.status = PoseStatus::ok;
  // The same steps as inverse_dynamics_virtual_work, keeping the joint rates and reusing the
  // Jacobians already computed. Axes at rest (nullptr): the offline arithmetic plus the axis
  // loads. Zero axis rates take the moving-base terms, which then add exactly +0.0: the same
  // torques bit for bit (tested).
  Vec3 F = platform_task_force(design, pddot);
  Vec3 load, along;
  if (axes) {
    leg_loop<true>(design, p, pdot, pddot, *axes, ev, F, load, along);
  } else {
    leg_loop<false>(design, p, pdot, pddot, AxisMotion{}, ev, F, load, along);
  }
  torques_and_axis_forces(ev.jac.J_p, ev.jac.J_theta, F, load, along, ev.tau, ev.force);
  return ev;
}


namespace pose_kernel {

LegLanes pack_legs(const Design& design) {
  LegLanes lanes;
  for (std::size_t lane = 0; lane < kLanes; ++lane) {
    const LegConstants c = leg_constants(design.legs[std::min<std::size_t>(lane, 2)]);
    lanes.base_x[lane] = c.base_x;
    lanes.base_y[lane] = c.base_y;
    lanes.base0_x[lane] = design.legs[std::min<std::size_t>(lane, 2)].base0.x();
    lanes.base0_y[lane] = design.legs[std::min<std::size_t>(lane, 2)].base0.y();
    lanes.cb_x[lane] = c.cb_x;
    lanes.cb_y[lane] = c.cb_y;
    lanes.l1[lane] = c.l1;
    lanes.l2[lane] = c.l2;
    lanes.reach_max[lane] = c.reach_max;
    lanes.reach_min[lane] = c.reach_min;
    lanes.crank_mass[lane] = c.crank_mass;
    lanes.crank_c1[lane] = c.crank_c1;
    lanes.crank_inertia[lane] = c.crank_inertia;
    lanes.coupler_mass[lane] = c.coupler_mass;
    lanes.coupler_c2[lane] = c.coupler_c2;
    lanes.coupler_inertia[lane] = c.coupler_inertia;
    lanes.carriage_mass[lane] = c.carriage_mass;
    lanes.rail_x[lane] = c.rail_x;
    lanes.rail_y[lane] = c.rail_y;
  }
  lanes.gravity_x = design.gravity.x();
  lanes.gravity_y = design.gravity.y();
  lanes.inv_length = 1.0 / design.characteristic_length;
  lanes.platform_mass = design.platform.mass;
  lanes.platform_inertia = design.platform.inertia;
  return lanes;
}

void assemble(const Design& design, const Vec3& pddot, const LegOutput& out, PoseEvaluation& ev) {
  // What evaluate_pose_scalar computes, from the lanes in its order, in plain doubles: Eigen's
  // 3x3 determinant (bruteforce_det3_helper) and cross and dot products as cofactor_solve and
  // torques_and_axis_forces take them. (Eigen matrices filled element by element and read
  // back two elements at a time made each read wait for the stores: 30-50 ns a pose.)
  const auto det3 = [](double a0, double a1, double a2, double b0, double b1, double b2, double c0, double c1,
                       double c2) {
    return a0 * (b1 * c2 - b2 * c1) - a1 * (b0 * c2 - b2 * c0) + a2 * (b0 * c1 - b1 * c0);
  };
  const double* nx = out.n_x;
  const double* ny = out.n_y;
  const double* nz = out.jp_phi;
  const double* ux = out.u_alpha_x;
  const double* uy = out.u_alpha_y;
  const double* uz = out.type2_phi;
  const double row_norms = ((1.0 * out.type2_row_norm[0]) * out.type2_row_norm[1]) * out.type2_row_norm[2];
  const double type1 =
      std::min(std::min(std::min(1.0, std::abs(out.sin_gap[0])), std::abs(out.sin_gap[1])), std::abs(out.sin_gap[2]));
  const double det_Jp = det3(nx[0], ny[0], nz[0], nx[1], ny[1], nz[1], nx[2], ny[2], nz[2]);
  const double type2 =
      std::min(1.0, std::abs(det3(ux[0], uy[0], uz[0], ux[1], uy[1], uz[1], ux[2], uy[2], uz[2])) / row_norms);
  double tau[3] = {0.0, 0.0, 0.0}, force[3] = {0.0, 0.0, 0.0};
  if (type1 > kSingularMargin && type2 > kSingularMargin) {
    const Vec3 Fp = platform_task_force(design, pddot);
    double F[3] = {Fp.x(), Fp.y(), Fp.z()};
    for (std::size_t i = 0; i < 3; ++i) {
      F[0] += out.force_x[i];
      F[1] += out.force_y[i];
      F[2] += out.force_phi[i];
    }
    // cofactor_solve: rows r_i = (nx, ny, nz)[i], c1 = r2 x r3, det = r1 . c1,
    // cf = (c1 . F, (r3 x r1) . F, (r1 x r2) . F).
    double cf[3], det = 0.0;
    for (std::size_t i = 0; i < 3; ++i) {
      const std::size_t j = (i + 1) % 3, k = (i + 2) % 3;
      const double cx = ny[j] * nz[k] - nz[j] * ny[k];
      const double cy = nz[j] * nx[k] - nx[j] * nz[k];
      const double cz = nx[j] * ny[k] - ny[j] * nx[k];
      cf[i] = (cx * F[0] + cy * F[1]) + cz * F[2];
      if (i == 0) det = (nx[0] * cx + ny[0] * cy) + nz[0] * cz;
    }
    if (std::abs(det) > 0.0) {
      const double inv_det = 1.0 / det;
      for (std::size_t i = 0; i < 3; ++i) {
        tau[i] = out.j_theta[i] * cf[i] * inv_det;
        force[i] = out.axis_load[i] + cf[i] * inv_det * out.along[i];
      }
    }
  }

  ev.ik.reachable = true;
  for (std::size_t i = 0; i < 3; ++i) {
    LegSolution& s = ev.ik.legs[i];
    s.reachable = true;
    s.base_A = design.legs[i].base();
    s.platform_B = Vec2(out.platform_x[i], out.platform_y[i]);
    s.elbow_M = Vec2(out.elbow_x[i], out.elbow_y[i]);
    s.u_theta = Vec2(out.u_theta_x[i], out.u_theta_y[i]);
    s.u_alpha = Vec2(out.u_alpha_x[i], out.u_alpha_y[i]);
    s.sin_gap = out.sin_gap[i];
  }
  for (std::size_t i = 0; i < 3; ++i) {
    const auto r = static_cast<Eigen::Index>(i);
    ev.jac.J_p.row(r) << nx[i], ny[i], nz[i];
    ev.jac.J_theta(r) = out.j_theta[i];
  }
  ev.jac.det_Jp = det_Jp;
  ev.jac.type1_margin = type1;
  ev.jac.type2_margin = type2;
  if (type1 <= kSingularMargin) {
    ev.status = PoseStatus::type1_singular;
  } else if (type2 <= kSingularMargin) {
    ev.status = PoseStatus::type2_singular;
  } else {
    ev.status = PoseStatus::ok;
    for (std::size_t i = 0; i < 3; ++i) {
      const auto r = static_cast<Eigen::Index>(i);
      ev.rates.theta_dot(r) = out.theta_dot[i];
      ev.rates.alpha_dot(r) = out.alpha_dot[i];
      ev.rates.theta_ddot(r) = out.theta_ddot[i];
      ev.rates.alpha_ddot(r) = out.alpha_ddot[i];
    }
    ev.tau = Vec3(tau[0], tau[1], tau[2]);
    ev.force = Vec3(force[0], force[1], force[2]);
  }
}

}  // namespace pose_kernel

namespace {

/// evaluate_pose with the axes at rest, through the kernel: with the design packed once
/// (PoseEvaluator), or, lanes = nullptr, with its constants put in lanes by the kernel.
PoseEvaluation evaluate_at_rest(const Design& design, const pose_kernel::LegLanes* lanes, const Pose& p,
                                const Vec3& pdot, const Vec3& pddot, WorkingMode mode, bool with_svd) {
  const pose_kernel::PoseInput in{pose_kernel::kModeSigns[mode.bits & 7U], &p, &pdot, &pddot};
  // One object returned on every path (named return value: no copy of the ~700 bytes).
  PoseEvaluation ev = pose_kernel::evaluate_pose(design, lanes, in, std::cos(p.z()), std::sin(p.z()));
  if (!ev.ik.reachable) {
    // Out of reach, or a leg on its base or folded onto B: solve_leg's special cases.
    ev = evaluate_pose_scalar(design, p, pdot, pddot, mode, with_svd);
    return ev;
  }
  ev.ik.mode = mode;
  if (with_svd) {
    // N as jacobians builds it, from the kernel's legs (the same bits).
    Mat3 N;
    const double inv_length = 1.0 / design.characteristic_length;
    for (int i = 0; i < 3; ++i) {
      const LegSolution& s = ev.ik.legs[static_cast<std::size_t>(i)];
      N.row(i) << s.u_alpha.x(), s.u_alpha.y(), s.u_alpha.dot(perp(platform_arm(s, p))) * inv_length;
    }
    ev.jac.type2_inverse_condition = detail::inverse_condition(N);
  }
  return ev;
}

}  // namespace

PoseEvaluator::PoseEvaluator(const Design& design) : design_(design), lanes_(pose_kernel::pack_legs(design)) {}

PoseEvaluation PoseEvaluator::evaluate(const Pose& p, const Vec3& pdot, const Vec3& pddot, WorkingMode mode,
                                       bool with_svd, const AxisMotion* axes) const {
  if (axes) return evaluate_pose_scalar(design_, p, pdot, pddot, mode, with_svd, axes);
  return evaluate_at_rest(design_, &lanes_, p, pdot, pddot, mode, with_svd);
}

void PoseEvaluator::evaluate_briefs(const Pose* p, const Vec3* pdot, const Vec3* pddot, std::size_t count,
                                    WorkingMode mode, PoseBrief* out, const double* cos_phi,
                                    const double* sin_phi) const {
  assert(count <= kMaxBatch);
  if (count == 0) return;
  pose_kernel::PoseBlock block;
  block.count = count;
  // Lanes past count up to the block's end repeat the last pose (evaluated, ignored).
  for (std::size_t k = 0; k < pose_kernel::kBlock; ++k) {
    const std::size_t j = std::min(k, count - 1);
    block.x[k] = p[j].x();
    block.y[k] = p[j].y();
    block.cos_phi[k] = cos_phi ? cos_phi[j] : std::cos(p[j].z());
    block.sin_phi[k] = sin_phi ? sin_phi[j] : std::sin(p[j].z());
    block.xd[k] = pdot[j].x();
    block.yd[k] = pdot[j].y();
    block.phid[k] = pdot[j].z();
    block.xdd[k] = pddot[j].x();
    block.ydd[k] = pddot[j].y();
    block.phidd[k] = pddot[j].z();
    if (k + 1 >= count && (k + 1) % 8 == 0) break;
  }
  pose_kernel::PoseSummary summary;
  pose_kernel::evaluate_poses(lanes_, pose_kernel::kModeSigns[mode.bits & 7U], block, summary);
  for (std::size_t k = 0; k < count; ++k) {
    PoseBrief& b = out[k];
    if (summary.regular[k] == 0.0) {
      // Out of reach (most such lanes on a grid of cells): in_reach says so without solving the
      // legs, as the scalar route's inverse_kinematics would (block.cos_phi and sin_phi are
      // std::cos and std::sin of p[k].z()); the brief is evaluate_pose_scalar's for such a pose.
      if (!in_reach(design_, p[k], block.cos_phi[k], block.sin_phi[k])) {
        b = PoseBrief{};
        b.status = PoseStatus::unreachable;
        b.type1_margin = Jacobians{}.type1_margin;
        b.type2_margin = Jacobians{}.type2_margin;
        b.det_Jp = Jacobians{}.det_Jp;
        continue;
      }
      const PoseEvaluation ev = evaluate_pose_scalar(design_, p[k], pdot[k], pddot[k], mode);
      b.status = ev.status;
      b.type1_margin = ev.jac.type1_margin;
      b.type2_margin = ev.jac.type2_margin;
      b.det_Jp = ev.jac.det_Jp;
      b.tau = ev.tau;
      continue;
    }
    // evaluate_pose's order of precedence.
    b.type1_margin = summary.type1_margin[k];
    b.type2_margin = summary.type2_margin[k];
    b.det_Jp = summary.det_Jp[k];
    if (b.type1_margin <= kSingularMargin) {
      b.status = PoseStatus::type1_singular;
      b.tau = Vec3::Zero();
    } else if (b.type2_margin <= kSingularMargin) {
      b.status = PoseStatus::type2_singular;
      b.tau = Vec3::Zero();
    } else {
      b.status = PoseStatus::ok;
      b.tau = Vec3(summary.tau0[k], summary.tau1[k], summary.tau2[k]);
    }
  }
}

PoseEvaluation evaluate_pose(const Design& design, const Pose& p, const Vec3& pdot, const Vec3& pddot,
                             WorkingMode mode, bool with_svd, const AxisMotion* axes) {
  if (axes) return evaluate_pose_scalar(design, p, pdot, pddot, mode, with_svd, axes);
  return evaluate_at_rest(design, nullptr, p, pdot, pddot, mode, with_svd);
}

}  // namespace pkmx
