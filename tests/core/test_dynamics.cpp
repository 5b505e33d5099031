#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core/dynamics.hpp"
#include "core/evaluate.hpp"
#include "test_designs.hpp"

namespace pkmx {
namespace {

// A smooth test motion p(t) = p0 + a sin(w t + c) with analytic derivatives.
struct SineMotion {
  Pose p0 = test::central_pose();
  Vec3 a{0.06, -0.05, 0.12}, w{2.0, 3.0, 4.0}, c{0.3, 0.1, 0.7};
  Pose p(double t) const { return p0 + a.cwiseProduct((w * t + c).array().sin().matrix()); }
  Vec3 v(double t) const { return a.cwiseProduct(w).cwiseProduct((w * t + c).array().cos().matrix()); }
  Vec3 acc(double t) const {
    return -a.cwiseProduct(w).cwiseProduct(w).cwiseProduct((w * t + c).array().sin().matrix());
  }
};

TEST(InverseDynamics, MotionlessPlatformWithoutGravityNeedsNoTorque) {
  const Design d = test::paper_like_design();
  for (const WorkingMode mode : all_working_modes()) {
    const PoseEvaluation ev = evaluate_pose(d, test::central_pose(), Vec3::Zero(), Vec3::Zero(), mode);
    ASSERT_TRUE(ev.ok()) << ev.reason();
    EXPECT_EQ(ev.tau, Vec3::Zero()) << mode.to_string();
  }
}

TEST(InverseDynamics, PowerBalanceAlongAMotion) {
  // sum_i tau_i thetadot_i = dT/dt + dV/dt: the motors' power goes into kinetic and potential energy.
  Design d = test::paper_like_design();
  for (const Vec2 g : {Vec2(0.0, 0.0), Vec2(0.0, -9.81), Vec2(3.0, -4.0)}) {
    d.gravity = g;
    const SineMotion m;
    const WorkingMode mode{6};
    const double h = 1e-5;
    auto energy = [&](double t) {
      const IkResult ik = inverse_kinematics(d, m.p(t), mode);
      return kinetic_energy(d, m.p(t), m.v(t), ik) + potential_energy(d, m.p(t), ik);
    };
    for (double t = 0.0; t < 2.0; t += 0.17) {
      const PoseEvaluation ev = evaluate_pose(d, m.p(t), m.v(t), m.acc(t), mode);
      ASSERT_TRUE(ev.ok()) << ev.reason();
      const double power = ev.tau.dot(ev.rates.theta_dot);
      const double dEdt = (energy(t + h) - energy(t - h)) / (2 * h);
      // Central difference error O(h^2 E''') ~ 1e-10 relative; 1e-6 leaves room for rounding.
      EXPECT_NEAR(power, dEdt, 1e-6 * (std::abs(power) + 1e-3)) << "t=" << t << " g=" << g.transpose();
    }
  }
}

TEST(InverseDynamics, StaticGravityTorquesDoTheWorkOfLifting) {
  // Quasi-static: tau . dtheta = dV for any small platform displacement dp.
  Design d = test::paper_like_design();
  d.gravity = Vec2(1.0, -9.81);
  const WorkingMode mode{2};
  const Pose p = test::central_pose();
  const PoseEvaluation ev = evaluate_pose(d, p, Vec3::Zero(), Vec3::Zero(), mode);
  ASSERT_TRUE(ev.ok());
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0.0, 1.0);
  const double h = 1e-6;
  for (int k = 0; k < 10; ++k) {
    const Vec3 dp = Vec3(n(rng), n(rng), n(rng)).normalized();
    const IkResult ip = inverse_kinematics(d, p + h * dp, mode), im = inverse_kinematics(d, p - h * dp, mode);
    Vec3 dtheta;
    for (int i = 0; i < 3; ++i) dtheta(i) = std::remainder(ip.theta()(i) - im.theta()(i), 2 * M_PI);
    const double dV = potential_energy(d, p + h * dp, ip) - potential_energy(d, p - h * dp, im);
    EXPECT_NEAR(ev.tau.dot(dtheta), dV, 1e-7 * std::abs(dV) + 1e-12);
  }
}

TEST(InverseDynamics, VirtualWorkAndLagrangeRoutesAgree) {
  Design d = test::paper_like_design();
  const SineMotion m;
  double worst = 0.0;
  int n = 0;
  for (const Vec2 g : {Vec2(0.0, 0.0), Vec2(0.5, -9.81)}) {
    d.gravity = g;
    for (const WorkingMode mode : all_working_modes()) {
      for (double t = 0.0; t < 2.0; t += 0.1) {
        const IkResult ik = inverse_kinematics(d, m.p(t), mode);
        if (!ik.reachable || jacobians(d, m.p(t), ik).type1_margin < 1e-3) continue;
        const Vec3 vw = inverse_dynamics_virtual_work(d, m.p(t), m.v(t), m.acc(t), ik);
        const Vec3 lg = inverse_dynamics_lagrange(d, m.p(t), m.v(t), m.acc(t), ik);
        const double rel = (vw - lg).norm() / std::max(vw.norm(), 1e-12);
        worst = std::max(worst, rel);
        EXPECT_LT(rel, 1e-9) << mode.to_string() << " t=" << t << "\nvw=" << vw.transpose() << "\nlg=" << lg.transpose();
        ++n;
      }
    }
  }
  EXPECT_GT(n, 100);
  RecordProperty("worst_relative_difference", std::to_string(worst));
}

TEST(InverseDynamics, EvaluatePoseMatchesVirtualWorkRoute) {
  Design d = test::paper_like_design();
  d.gravity = Vec2(0.0, -9.81);
  const SineMotion m;
  for (double t = 0.0; t < 1.0; t += 0.25) {
    const PoseEvaluation ev = evaluate_pose(d, m.p(t), m.v(t), m.acc(t), WorkingMode{7});
    ASSERT_TRUE(ev.ok());
    EXPECT_TRUE(ev.tau.isApprox(inverse_dynamics_virtual_work(d, m.p(t), m.v(t), m.acc(t), ev.ik), 1e-14));
  }
}

TEST(InverseDynamics, PlatformOnlyMachineReducesToNewtonEuler) {
  // Massless legs: the legs are two-force members along the couplers, so J^T tau must equal
  // the platform's m a and I phidd exactly.
  Design d = test::paper_like_design();
  for (Leg& leg : d.legs) {
    leg.crank = {};
    leg.coupler = {};
    leg.rotor_inertia = 0;
  }
  const SineMotion m;
  const PoseEvaluation ev = evaluate_pose(d, m.p(0.4), m.v(0.4), m.acc(0.4), WorkingMode{1});
  ASSERT_TRUE(ev.ok());
  const Vec3 wrench = ev.jac.J().transpose() * ev.tau;
  const Vec3 a = m.acc(0.4);
  EXPECT_TRUE(wrench.isApprox(Vec3(d.platform.mass * a.x(), d.platform.mass * a.y(), d.platform.inertia * a.z()), 1e-12));
}

}  // namespace
}  // namespace pkmx
