/// @file dynamics_lagrange.cpp
/// The paper's inverse-dynamics route (Santos, Rocha, da Silva, COBEM 2013, Section 2.2,
/// Eqs. 18-32): a Lagrangian in the generalised coordinates
///   q = (theta_1, theta_2, theta_3, alpha_1, alpha_2, alpha_3, phi, s_1, s_2, s_3),
/// the four loop-closure constraints eta(q) = 0 closing legs 1 and 3 onto leg 2 (Eqs. 26-29),
/// and the projection with J_q_a = [I; J_psi_a] (Eqs. 31-32, with the actuated coordinates
/// a = (theta, s): the paper's seven coordinates plus the linear axes, so that moving axes and
/// their carriages are covered) that removes the constraint forces J_eta_q^T lambda (Eqs. 21-25).
/// With the axes at rest the s rows only add the axis forces: tau is the paper's.
///
/// Written independently of the virtual-work route in dynamics.cpp: the only shared input is the
/// IK angles (theta_i, alpha_i). Joint rates qdot, qddot are obtained here from the constraint
/// view (a 7x7 linear system), not from kinematics.cpp. Fixed-size Eigen only: no heap allocation.

#include <Eigen/LU>
#include <cassert>
#include <cmath>

#include "core/dynamics.hpp"

namespace pkmx {

namespace {

constexpr int kNq = 10;  ///< number of generalised coordinates
constexpr int kPhi = 6;  ///< index of phi in q
constexpr int theta_index(int leg) { return leg; }
constexpr int alpha_index(int leg) { return 3 + leg; }
constexpr int axis_index(int leg) { return 7 + leg; }

using VecQ = Eigen::Matrix<double, kNq, 1>;
using MatQ = Eigen::Matrix<double, kNq, kNq>;
using Mat2Q = Eigen::Matrix<double, 2, kNq>;
using Mat4Q = Eigen::Matrix<double, 4, kNq>;
using Mat4 = Eigen::Matrix<double, 4, 4>;
using Mat46 = Eigen::Matrix<double, 4, 6>;
using MatQ6 = Eigen::Matrix<double, kNq, 6>;
using Vec6 = Eigen::Matrix<double, 6, 1>;

/// The platform centre as reached through the serial chain of leg i:
///   K_i(q) = A0_i + s_i u_i + l1_i u(theta_i) + l2_i u(alpha_i) - R(phi) cb_i.
/// (In the paper's notation -R(phi) cb_i = L_CGi (cos(phi + beta_i), sin(phi + beta_i)).)
struct ChainToCentre {
  Vec2 u_theta;   ///< u(theta_i)
  Vec2 u_alpha;   ///< u(alpha_i)
  Vec2 r_cb;      ///< R(phi) cb_i
  Vec2 rail;      ///< u_i
  double l1 = 0;  ///< crank length
  double l2 = 0;  ///< coupler length
  int leg = 0;
  Mat2Q J = Mat2Q::Zero();  ///< dK_i/dq (2x10), analytic

  ChainToCentre(const Leg& l, int leg_index, double theta, double alpha, double phi)
      : u_theta(unit_at(theta)),
        u_alpha(unit_at(alpha)),
        r_cb(rotate(phi, l.platform_joint)),
        rail(l.rail),
        l1(l.crank_length),
        l2(l.coupler_length),
        leg(leg_index) {
    J.col(theta_index(leg)) = l1 * perp(u_theta);  // d/dtheta_i of l1 u(theta_i) = l1 E u(theta_i)
    J.col(alpha_index(leg)) = l2 * perp(u_alpha);  // d/dalpha_i of l2 u(alpha_i)
    J.col(kPhi) = -perp(r_cb);                     // d/dphi of -R(phi) cb_i = -E R(phi) cb_i
    J.col(axis_index(leg)) = rail;                 // d/ds_i of s_i u_i
  }

  /// (d/dt dK_i/dq) qdot = d^2 K_i / dt^2 - (dK_i/dq) qddot, from the analytic second derivatives:
  ///   -l1 u(theta) thetadot^2 - l2 u(alpha) alphadot^2 + R(phi) cb phidot^2 (the rail is straight).
  Vec2 velocity_product(const VecQ& qd) const {
    const double td = qd(theta_index(leg));
    const double ad = qd(alpha_index(leg));
    const double pd = qd(kPhi);
    return -l1 * td * td * u_theta - l2 * ad * ad * u_alpha + pd * pd * r_cb;
  }
};

}  // namespace

Vec3 inverse_dynamics_lagrange(const Design& design, const Pose& p, const Vec3& pdot, const Vec3& pddot,
                               const IkResult& ik) {
  Vec3 force;
  return inverse_dynamics_lagrange(design, p, pdot, pddot, ik, AxisMotion{}, force);
}

Vec3 inverse_dynamics_lagrange(const Design& design, const Pose& p, const Vec3& pdot, const Vec3& pddot,
                               const IkResult& ik, const AxisMotion& axes, Vec3& force) {
  const double phi = p.z();

  // Generalised coordinates q = (theta_1..3, alpha_1..3, phi, s_1..3) from the IK angles.
  const ChainToCentre K[3] = {
      ChainToCentre(design.legs[0], 0, ik.legs[0].theta(), ik.legs[0].alpha(), phi),
      ChainToCentre(design.legs[1], 1, ik.legs[1].theta(), ik.legs[1].alpha(), phi),
      ChainToCentre(design.legs[2], 2, ik.legs[2].theta(), ik.legs[2].alpha(), phi),
  };
  // Leg 2 (index 1) is the reference chain: C(q) = K_2(q).
  const ChainToCentre& ref = K[1];

  // Eqs. 26-29: eta = [K_1 - K_2; K_3 - K_2] = 0. Its Jacobian J_eta_q = d eta/dq (4x10), analytic.
  Mat4Q J_eta_q;
  J_eta_q.topRows<2>() = K[0].J - ref.J;
  J_eta_q.bottomRows<2>() = K[2].J - ref.J;

  // Eq. 30 with the actuated coordinates a = (theta, s) and psi = (alpha_1..3, phi):
  // d eta/da adot + d eta/dpsi psidot = 0.
  Mat46 deta_da;
  deta_da.leftCols<3>() = J_eta_q.leftCols<3>();
  deta_da.rightCols<3>() = J_eta_q.rightCols<3>();
  const Mat4 deta_dpsi = J_eta_q.middleCols<4>(3);
  // Eq. 31: J_psi_a = -(d eta/dpsi)^-1 d eta/da (requires det(d eta/dpsi) != 0).
  const Mat46 J_psi_a = -Eigen::FullPivLU<Mat4>(deta_dpsi).solve(deta_da);
  // Eq. 32: J_q_a (10x6): identity rows on theta and s, J_psi_a on psi.
  MatQ6 J_q_a = MatQ6::Zero();
  J_q_a.topLeftCorner<3, 3>().setIdentity();
  J_q_a.middleRows<4>(3) = J_psi_a;
  J_q_a.bottomRightCorner<3, 3>().setIdentity();

  // Text after Eq. 24: J_eta_q J_q_a = 0, which is what removes J_eta_q^T lambda below.
#ifndef NDEBUG
  {
    const double residual = (J_eta_q * J_q_a).norm();
    const double scale = (1.0 + J_eta_q.norm()) * (1.0 + J_q_a.norm());
    assert(!(residual > 1e-8 * scale) && "J_eta_q * J_q_a must vanish (Eqs. 30-32)");
    (void)residual;
    (void)scale;
  }
#endif

  // Joint velocities from the constraint view: the 10x10 system
  //   J_eta_q qdot = 0                       (Eq. 19, 4 rows)
  //   dC/dq qdot   = (xdot, ydot)            (C = K_2(q), 2 rows)
  //   phidot       = pdot_z                  (1 row)
  //   sdot_i       = axes.s_dot_i            (3 rows)
  MatQ A = MatQ::Zero();
  A.topRows<4>() = J_eta_q;
  A.middleRows<2>(4) = ref.J;
  A(6, kPhi) = 1.0;
  for (int i = 0; i < 3; ++i) A(7 + i, axis_index(i)) = 1.0;
  const Eigen::PartialPivLU<MatQ> lu(A);

  VecQ rhs_v;
  rhs_v << 0.0, 0.0, 0.0, 0.0, pdot.x(), pdot.y(), pdot.z(), axes.s_dot(0), axes.s_dot(1), axes.s_dot(2);
  const VecQ qd = lu.solve(rhs_v);

  // Accelerations from the differentiated system (Eq. 20 with eta_ddot = 0):
  //   J_eta_q qddot = -Jdot_eta_q qdot,  dC/dq qddot = (xdd, ydd) - (d/dt dC/dq) qdot,  phidd, sdd.
  Vec2 h[3];
  for (int i = 0; i < 3; ++i) h[i] = K[i].velocity_product(qd);
  VecQ rhs_a;
  rhs_a.segment<2>(0) = -(h[0] - h[1]);
  rhs_a.segment<2>(2) = -(h[2] - h[1]);
  rhs_a.segment<2>(4) = Vec2(pddot.x(), pddot.y()) - h[1];
  rhs_a(6) = pddot.z();
  rhs_a.segment<3>(7) = axes.s_ddot;
  const VecQ qdd = lu.solve(rhs_a);

  // Eq. 18: M qddot + C qdot + tau_g, assembled body by body from the body Jacobians
  //   M = sum_b m_b Jv_b^T Jv_b + I_b Jw_b^T Jw_b,  C qdot = sum_b m_b Jv_b^T (Jdot_v_b qdot),
  //   tau_g = dV/dq = -sum_b m_b Jv_b^T g.
  // Body angles are single coordinates (theta_i, alpha_i, phi), so Jw_b is a unit row and
  // Jdot_w_b = 0. Every leg body rides on its base A_i = A0_i + s_i u_i: Jv has u_i in column s_i.
  const Vec2& g = design.gravity;
  MatQ M = MatQ::Zero();
  VecQ c = VecQ::Zero();
  VecQ g_q = VecQ::Zero();

  for (int i = 0; i < 3; ++i) {
    const Leg& leg = design.legs[static_cast<std::size_t>(i)];
    const ChainToCentre& k = K[i];
    const int ti = theta_index(i);
    const int ai = alpha_index(i);
    const int si = axis_index(i);
    const double td = qd(ti);
    const double ad = qd(ai);

    // Crank i: COM at A_i + com1 l1 u(theta_i), angle theta_i; the rotor turns with it.
    {
      Mat2Q Jv = Mat2Q::Zero();
      Jv.col(ti) = leg.crank.com * k.l1 * perp(k.u_theta);
      Jv.col(si) = k.rail;
      const Vec2 jdot_qd = -leg.crank.com * k.l1 * td * td * k.u_theta;
      const double m1 = leg.crank.mass;
      M.noalias() += m1 * (Jv.transpose() * Jv);
      M(ti, ti) += leg.crank.inertia + leg.rotor_inertia;
      c.noalias() += m1 * (Jv.transpose() * jdot_qd);
      g_q.noalias() -= m1 * (Jv.transpose() * g);
    }

    // Coupler i: COM at A_i + l1 u(theta_i) + com2 l2 u(alpha_i), angle alpha_i.
    {
      Mat2Q Jv = Mat2Q::Zero();
      Jv.col(ti) = k.l1 * perp(k.u_theta);
      Jv.col(ai) = leg.coupler.com * k.l2 * perp(k.u_alpha);
      Jv.col(si) = k.rail;
      const Vec2 jdot_qd = -k.l1 * td * td * k.u_theta - leg.coupler.com * k.l2 * ad * ad * k.u_alpha;
      const double m2 = leg.coupler.mass;
      M.noalias() += m2 * (Jv.transpose() * Jv);
      M(ai, ai) += leg.coupler.inertia;
      c.noalias() += m2 * (Jv.transpose() * jdot_qd);
      g_q.noalias() -= m2 * (Jv.transpose() * g);
    }

    // Carriage i: a point mass at A_i, translating along u_i (|u_i| = 1).
    M(si, si) += leg.carriage_mass;
    g_q(si) -= leg.carriage_mass * k.rail.dot(g);
  }

  // Platform: COM at C = K_2(q), angle phi.
  {
    const double mp = design.platform.mass;
    M.noalias() += mp * (ref.J.transpose() * ref.J);
    M(kPhi, kPhi) += design.platform.inertia;
    c.noalias() += mp * (ref.J.transpose() * h[1]);
    g_q.noalias() -= mp * (ref.J.transpose() * g);
  }

  // Eq. 22: M qddot + C qdot + tau_g = Q_a + J_eta_q^T lambda, Q_a = tau on theta, F on s.
  // Eq. 24: pre-multiplying by J_q_a^T removes J_eta_q^T lambda since J_eta_q J_q_a = 0, and
  // J_q_a^T Q_a = (tau, F) (identity rows). Eq. 25 in this form: (tau, F) = J_q_a^T (M qdd + C qd + tau_g).
  const VecQ generalised = M * qdd + c + g_q;
  const Vec6 actuated = J_q_a.transpose() * generalised;
  force = actuated.tail<3>();
  return actuated.head<3>();
}

}  // namespace pkmx
