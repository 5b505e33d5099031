/// @file test_lagrange.cpp
/// Tests of inverse_dynamics_lagrange (the paper's Lagrangian route, Eqs. 18-32), independent of
/// the virtual-work route and of kinematics.cpp: poses are solved with a small local IK and every
/// reference quantity (energy, body velocities and accelerations, virtual displacements) is built
/// here from first principles by finite differences of body positions.
///
/// Finite-difference error budget (the tolerances below are derived from it):
///  * 5-point first derivative, step h:  truncation h^4 f^(5)/30, round-off ~ 1.5 eps |f| / h.
///  * 5-point second derivative, step h: truncation h^4 f^(6)/90, round-off ~ 5 eps |f| / h^2.
///  * central difference of a displacement, step e: relative truncation ~ e^2, round-off eps / e.
/// With h = 1e-3 s, e = 1e-5 and motion frequencies <= 2.3 rad/s on ~1 m links the expected
/// relative error is <= ~1e-9; the checks use 1e-6, i.e. >= 100x margin, while any missing
/// physical term (a Coriolis term, the rotor, a COM offset, the gravity of one body) changes the
/// result at the 1e-3 .. 1 level.

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <random>

#include "core/dynamics.hpp"
#include "core/kinematics.hpp"
#include "core/model.hpp"

namespace pkmx {
namespace {

constexpr double kPi = 3.14159265358979323846;

/// Non-symmetric machine: bases near the paper's (0, 1.33), (1.15, -0.67), (-1.15, -0.67),
/// lengths ~1 m, platform joints ~0.2 m, distinct inertia for every body, rotors on.
Design test_design(const Vec2& gravity) {
  Design d;
  const std::array<Vec2, 3> bases = {Vec2(0.02, 1.33), Vec2(1.15, -0.66), Vec2(-1.16, -0.68)};
  const std::array<double, 3> l1 = {1.00, 0.95, 1.05};
  const std::array<double, 3> l2 = {1.02, 1.10, 0.93};
  const std::array<double, 3> cb_angle = {kPi / 2 + 0.05, -kPi / 6 - 0.04, 7 * kPi / 6 + 0.03};
  const std::array<double, 3> cb_radius = {0.20, 0.21, 0.19};
  const std::array<LinkInertia, 3> cranks = {
      LinkInertia{1.30, 0.45, 0.11}, LinkInertia{1.10, 0.55, 0.09}, LinkInertia{1.45, 0.40, 0.13}};
  const std::array<LinkInertia, 3> couplers = {LinkInertia{0.90, 0.50, 0.080},
                                               LinkInertia{1.05, 0.42, 0.095},
                                               LinkInertia{0.80, 0.58, 0.060}};
  const std::array<double, 3> rotors = {0.020, 0.035, 0.015};
  for (int i = 0; i < 3; ++i) {
    Leg& leg = d.legs[static_cast<std::size_t>(i)];
    leg.base0 = bases[static_cast<std::size_t>(i)];
    leg.crank_length = l1[static_cast<std::size_t>(i)];
    leg.coupler_length = l2[static_cast<std::size_t>(i)];
    leg.platform_joint =
        cb_radius[static_cast<std::size_t>(i)] * unit_at(cb_angle[static_cast<std::size_t>(i)]);
    leg.crank = cranks[static_cast<std::size_t>(i)];
    leg.coupler = couplers[static_cast<std::size_t>(i)];
    leg.rotor_inertia = rotors[static_cast<std::size_t>(i)];
  }
  d.platform = PlatformInertia{2.40, 0.045};
  d.gravity = gravity;
  return d;
}

const Pose kP0(0.04, -0.03, 0.12);
const Vec2 kGravity(0.7, -9.81);  // slightly tilted plane

/// Everything the tests need about one configuration: local IK plus body positions.
struct Config {
  IkResult ik;
  std::array<Vec2, 3> crank_com{Vec2::Zero(), Vec2::Zero(), Vec2::Zero()};
  std::array<Vec2, 3> coupler_com{Vec2::Zero(), Vec2::Zero(), Vec2::Zero()};
  Vec3 theta = Vec3::Zero(), alpha = Vec3::Zero();
  Vec2 C = Vec2::Zero();
  double phi = 0.0;
};

/// Local IK: theta = atan2(B - A) - sign acos((l1^2 + d^2 - l2^2) / (2 l1 d)), alpha = atan2(B -
/// M).
Config solve(const Design& design, const Pose& p, WorkingMode mode) {
  Config c;
  c.ik.reachable = true;
  c.ik.mode = mode;
  c.C = Vec2(p.x(), p.y());
  c.phi = p.z();
  for (int i = 0; i < 3; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const Leg& leg = design.legs[k];
    const Vec2 A = leg.base();
    const Vec2 B = c.C + rotate(p.z(), leg.platform_joint);
    const Vec2 AB = B - A;
    const double dist = AB.norm();
    const double l1 = leg.crank_length;
    const double l2 = leg.coupler_length;
    const double cos_gamma = (l1 * l1 + dist * dist - l2 * l2) / (2.0 * l1 * dist);
    EXPECT_LT(std::abs(cos_gamma), 1.0) << "test pose out of reach, leg " << i;
    const double theta = std::atan2(AB.y(), AB.x()) - mode.sign(i) * std::acos(cos_gamma);
    const Vec2 M = A + l1 * unit_at(theta);
    const double alpha = std::atan2(B.y() - M.y(), B.x() - M.x());
    LegSolution& s = c.ik.legs[k];
    s.reachable = true;
    s.base_A = A;
    s.elbow_M = M;
    s.platform_B = B;
    s.u_theta = unit_at(theta);
    s.u_alpha = unit_at(alpha);
    s.sin_gap = std::sin(alpha - theta);
    c.theta(i) = theta;
    c.alpha(i) = alpha;
    c.crank_com[k] = A + leg.crank.com * l1 * unit_at(theta);
    c.coupler_com[k] = M + leg.coupler.com * l2 * unit_at(alpha);
  }
  return c;
}

/// Angle difference a - b wrapped to (-pi, pi].
double angle_diff(double a, double b) { return std::remainder(a - b, 2.0 * kPi); }

/// Stencil offsets and weights for the 5-point first and second derivatives.
constexpr std::array<int, 4> kOff = {-2, -1, 1, 2};
constexpr std::array<double, 4> kW1 = {1.0 / 12.0, -8.0 / 12.0, 8.0 / 12.0, -1.0 / 12.0};
// (The centre weight of the second derivative, -30/12, multiplies f(t) - f(t) = 0 below.)
constexpr std::array<double, 4> kW2 = {-1.0 / 12.0, 16.0 / 12.0, 16.0 / 12.0, -1.0 / 12.0};

/// Body velocities (first derivative) or accelerations (second derivative) at t along a path.
struct BodyRates {
  // Eigen vectors are not zeroed by value-initialisation: zero them explicitly.
  std::array<Vec2, 3> crank_com{Vec2::Zero(), Vec2::Zero(), Vec2::Zero()};
  std::array<Vec2, 3> coupler_com{Vec2::Zero(), Vec2::Zero(), Vec2::Zero()};
  Vec3 theta = Vec3::Zero(), alpha = Vec3::Zero();
  Vec2 C = Vec2::Zero();
  double phi = 0.0;
};

template <class Path>
BodyRates body_rates(const Design& design, const Path& path, double t, double h, WorkingMode mode,
                     int order) {
  const Config c0 = solve(design, path(t), mode);
  BodyRates r;
  const double scale = order == 1 ? 1.0 / h : 1.0 / (h * h);
  const auto& w = order == 1 ? kW1 : kW2;
  for (std::size_t j = 0; j < 4; ++j) {
    const Config cj = solve(design, path(t + kOff[j] * h), mode);
    for (std::size_t k = 0; k < 3; ++k) {
      // Positions relative to the centre sample: removes the constant part before weighting.
      r.crank_com[k] += w[j] * (cj.crank_com[k] - c0.crank_com[k]);
      r.coupler_com[k] += w[j] * (cj.coupler_com[k] - c0.coupler_com[k]);
      const int i = static_cast<int>(k);
      r.theta(i) += w[j] * angle_diff(cj.theta(i), c0.theta(i));
      r.alpha(i) += w[j] * angle_diff(cj.alpha(i), c0.alpha(i));
    }
    r.C += w[j] * (cj.C - c0.C);
    r.phi += w[j] * angle_diff(cj.phi, c0.phi);
  }
  for (std::size_t k = 0; k < 3; ++k) {
    r.crank_com[k] *= scale;
    r.coupler_com[k] *= scale;
  }
  r.theta *= scale;
  r.alpha *= scale;
  r.C *= scale;
  r.phi *= scale;
  return r;
}

/// Potential energy of gravity, V = -sum_b m_b g . r_b, from first principles.
double potential(const Design& d, const Config& c) {
  double V = -d.platform.mass * d.gravity.dot(c.C);
  for (std::size_t k = 0; k < 3; ++k) {
    V -= d.legs[k].crank.mass * d.gravity.dot(c.crank_com[k]);
    V -= d.legs[k].coupler.mass * d.gravity.dot(c.coupler_com[k]);
  }
  return V;
}

/// Kinetic energy sum_b 1/2 m_b v_b^2 + 1/2 I_b w_b^2 (crank: COM form plus rotor on the crank).
double kinetic(const Design& d, const BodyRates& v) {
  double T = 0.5 * d.platform.mass * v.C.squaredNorm() + 0.5 * d.platform.inertia * v.phi * v.phi;
  for (std::size_t k = 0; k < 3; ++k) {
    const Leg& leg = d.legs[k];
    const int i = static_cast<int>(k);
    T += 0.5 * leg.crank.mass * v.crank_com[k].squaredNorm() +
         0.5 * (leg.crank.inertia + leg.rotor_inertia) * v.theta(i) * v.theta(i);
    T += 0.5 * leg.coupler.mass * v.coupler_com[k].squaredNorm() +
         0.5 * leg.coupler.inertia * v.alpha(i) * v.alpha(i);
  }
  return T;
}

/// Smooth test motion p(t) = p0 + a sin(w t + ph), per component.
struct SineMotion {
  Vec3 p0, a, w, ph;
  Pose operator()(double t) const {
    Pose p;
    for (int k = 0; k < 3; ++k) p(k) = p0(k) + a(k) * std::sin(w(k) * t + ph(k));
    return p;
  }
  Vec3 dot(double t) const {
    Vec3 v;
    for (int k = 0; k < 3; ++k) v(k) = a(k) * w(k) * std::cos(w(k) * t + ph(k));
    return v;
  }
  Vec3 ddot(double t) const {
    Vec3 v;
    for (int k = 0; k < 3; ++k) v(k) = -a(k) * w(k) * w(k) * std::sin(w(k) * t + ph(k));
    return v;
  }
};

const std::array<WorkingMode, 3> kModes = {WorkingMode::from_signs(+1, +1, +1),
                                           WorkingMode::from_signs(+1, -1, +1),
                                           WorkingMode::from_signs(-1, +1, -1)};

// (1) No motion, no gravity: every term of Eq. 18 vanishes.
TEST(Lagrange, MotionlessWithoutGravityGivesZeroTorque) {
  const Design d = test_design(Vec2::Zero());
  for (const WorkingMode mode : kModes) {
    const Config c = solve(d, kP0, mode);
    const Vec3 tau = inverse_dynamics_lagrange(d, kP0, Vec3::Zero(), Vec3::Zero(), c.ik);
    EXPECT_LT(tau.cwiseAbs().maxCoeff(), 1e-12)
        << "mode " << mode.to_string() << " tau " << tau.transpose();
  }
}

// (2) Power balance along a smooth motion: tau . thetadot = dE/dt, E = T + V from first principles.
// Tolerance: 1e-6 of the peak power; FD errors (h = 1e-3 s, 5-point stencils nested twice) are
// ~h^4 w^5 + eps/h^2 ~ 1e-10 relative.
TEST(Lagrange, PowerBalanceAlongSmoothMotion) {
  const Design d = test_design(kGravity);
  const SineMotion motion{kP0, Vec3(0.08, 0.06, 0.15), Vec3(1.7, 2.3, 1.3), Vec3(0.3, -0.8, 1.1)};
  constexpr double h = 1e-3;  // velocity step
  constexpr double H = 1e-3;  // dE/dt step
  for (const WorkingMode mode : kModes) {
    auto energy = [&](double t) {
      const BodyRates v = body_rates(d, motion, t, h, mode, 1);
      return kinetic(d, v) + potential(d, solve(d, motion(t), mode));
    };
    double peak = 0.0;
    std::array<double, 12> power{}, dE{};
    for (std::size_t n = 0; n < power.size(); ++n) {
      const double t = 0.37 * static_cast<double>(n);
      const Config c = solve(d, motion(t), mode);
      const Vec3 tau = inverse_dynamics_lagrange(d, motion(t), motion.dot(t), motion.ddot(t), c.ik);
      const Vec3 theta_dot = body_rates(d, motion, t, h, mode, 1).theta;
      power[n] = tau.dot(theta_dot);
      double e = 0.0;
      for (std::size_t j = 0; j < 4; ++j) e += kW1[j] * energy(t + kOff[j] * H);
      dE[n] = e / H;
      peak = std::max(peak, std::abs(power[n]));
    }
    ASSERT_GT(peak, 0.1) << "motion too gentle to test anything";
    for (std::size_t n = 0; n < power.size(); ++n) {
      EXPECT_NEAR(power[n], dE[n], 1e-6 * peak) << "mode " << mode.to_string() << " sample " << n;
    }
  }
}

// (3) Statics with gravity: the motors' virtual work balances the virtual work of gravity,
// tau . dtheta + (-dV) = 0, i.e. tau . dtheta = dV, for small platform displacements,
// dtheta and dV from local IK by central differences with e = 1e-5 (relative error ~e^2 + eps/e).
TEST(Lagrange, StaticGravityBalancedByVirtualWork) {
  const Design d = test_design(kGravity);
  std::mt19937 rng(20130);
  std::normal_distribution<double> normal(0.0, 1.0);
  constexpr double e = 1e-5;
  for (const WorkingMode mode : kModes) {
    const Config c = solve(d, kP0, mode);
    const Vec3 tau = inverse_dynamics_lagrange(d, kP0, Vec3::Zero(), Vec3::Zero(), c.ik);
    ASSERT_GT(tau.norm(), 1.0) << "gravity should load the motors";
    for (int trial = 0; trial < 6; ++trial) {
      const Vec3 dir(normal(rng), normal(rng), normal(rng));
      const Config cp = solve(d, kP0 + e * dir, mode);
      const Config cm = solve(d, kP0 - e * dir, mode);
      Vec3 dtheta;
      for (int i = 0; i < 3; ++i) dtheta(i) = angle_diff(cp.theta(i), cm.theta(i));
      const double dV = potential(d, cp) - potential(d, cm);
      const double work = tau.dot(dtheta);
      const double scale = tau.cwiseAbs().dot(dtheta.cwiseAbs()) + std::abs(dV);
      EXPECT_NEAR(work, dV, 1e-6 * scale) << "mode " << mode.to_string() << " trial " << trial;
    }
  }
}

// (4) + (5) Full torque vector by D'Alembert / Jourdain at a moving state with gravity:
// tau . dtheta = sum_b [m_b (a_b - g) . dr_b + I_b psiddot_b dpsi_b] for three independent virtual
// displacements dp, so all three components of tau are pinned (a check of the J_q_theta
// projection of Eq. 24: a wrong projection leaves constraint forces J_eta_q^T lambda in tau).
// Accelerations: 5-point second derivative along p(t) = p0 + pdot t + pddot t^2/2, h = 1e-3 s
// (round-off ~5 eps/h^2 ~ 1e-9); displacements: central, e = 1e-5.
TEST(Lagrange, DalembertVirtualWorkAtMovingState) {
  const Design d = test_design(kGravity);
  const Vec3 pdot(0.21, -0.17, 0.45);
  const Vec3 pddot(-0.9, 1.3, 2.1);
  auto path = [&](double t) -> Pose { return kP0 + pdot * t + 0.5 * pddot * t * t; };
  constexpr double h = 1e-3;
  constexpr double e = 1e-5;
  const std::array<Vec3, 3> dirs = {Vec3(1.0, 0.2, -0.1), Vec3(-0.3, 1.0, 0.4),
                                    Vec3(0.1, -0.2, 1.0)};
  for (const WorkingMode mode : kModes) {
    const Config c = solve(d, kP0, mode);
    const Vec3 tau = inverse_dynamics_lagrange(d, kP0, pdot, pddot, c.ik);
    const BodyRates acc = body_rates(d, path, 0.0, h, mode, 2);
    for (const Vec3& dir : dirs) {
      const Config cp = solve(d, kP0 + e * dir, mode);
      const Config cm = solve(d, kP0 - e * dir, mode);
      double rhs = 0.0, scale = 0.0;
      auto add = [&](double term) {
        rhs += term;
        scale += std::abs(term);
      };
      const Vec2 g = d.gravity;
      add(d.platform.mass * (acc.C - g).dot(cp.C - cm.C));
      add(d.platform.inertia * acc.phi * angle_diff(cp.phi, cm.phi));
      Vec3 dtheta;
      for (std::size_t k = 0; k < 3; ++k) {
        const Leg& leg = d.legs[k];
        const int i = static_cast<int>(k);
        dtheta(i) = angle_diff(cp.theta(i), cm.theta(i));
        const double dalpha = angle_diff(cp.alpha(i), cm.alpha(i));
        add(leg.crank.mass * (acc.crank_com[k] - g).dot(cp.crank_com[k] - cm.crank_com[k]));
        add((leg.crank.inertia + leg.rotor_inertia) * acc.theta(i) * dtheta(i));
        add(leg.coupler.mass * (acc.coupler_com[k] - g).dot(cp.coupler_com[k] - cm.coupler_com[k]));
        add(leg.coupler.inertia * acc.alpha(i) * dalpha);
      }
      const double lhs = tau.dot(dtheta);
      EXPECT_NEAR(lhs, rhs, 1e-6 * scale)
          << "mode " << mode.to_string() << " dir " << dir.transpose();
    }
  }
}

// Velocity-product terms alone: no gravity, constant platform velocity (pddot = 0). The cranks and
// couplers still accelerate, so tau != 0; its power must equal dT/dt (a pure check of C qdot).
TEST(Lagrange, PowerBalanceAtConstantPlatformVelocity) {
  const Design d = test_design(Vec2::Zero());
  const Vec3 v(0.12, 0.09, -0.25);
  auto path = [&](double t) -> Pose { return kP0 + v * t; };
  constexpr double h = 1e-3;
  const WorkingMode mode = kModes[0];
  const Config c = solve(d, kP0, mode);
  const Vec3 tau = inverse_dynamics_lagrange(d, kP0, v, Vec3::Zero(), c.ik);
  double dT = 0.0;
  for (std::size_t j = 0; j < 4; ++j)
    dT += kW1[j] * kinetic(d, body_rates(d, path, kOff[j] * h, h, mode, 1));
  dT /= h;
  const double power = tau.dot(body_rates(d, path, 0.0, h, mode, 1).theta);
  ASSERT_GT(std::abs(dT), 1e-3);
  EXPECT_NEAR(power, dT, 1e-6 * std::abs(dT));
}

}  // namespace
}  // namespace pkmx
