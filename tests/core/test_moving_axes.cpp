/// @file test_moving_axes.cpp
/// Moving linear axes (online redundancy): velocity and acceleration IK with moving bases
/// against finite differences, locked axes against the offline torques (bitwise), the
/// virtual-work and Lagrangian routes against each other with gravity and carriages in all 8
/// modes, the power balance tau . thetadot + F . sdot = d(T + V)/dt along a trajectory, and an
/// external reference computed by an independent symbolic implementation
/// (tests/data/moving-axes-dynamics.json).
///
/// Finite-difference budget: 5-point stencils with h = 1e-3 s on motions of frequency <= 3 rad/s
/// have truncation ~ h^4 w^5 ~ 1e-10 and round-off ~ eps / h ~ 1e-13 (first derivative) or
/// eps / h^2 ~ 1e-10 (second): the 1e-6 tolerances leave >= 1000x margin, while a missing term
/// (the base acceleration on a crank, a carriage's gravity) changes results at >= 1e-2.

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>

#include "../support/route_bits.hpp"
#include "core/dynamics.hpp"
#include "core/evaluate.hpp"
#include "core/kinematics.hpp"
#include "test_designs.hpp"

namespace pkmx {
namespace {

constexpr double kPi = 3.14159265358979323846;

/// A smooth motion of the platform and the three axes: x(t) = x0 + a sin(w t + ph).
struct Motion {
  Vec3 p0{0.05, -0.03, 0.12}, pa{0.04, 0.03, 0.08}, pw{1.3, 2.1, 1.7}, pph{0.2, 1.1, -0.4};
  Vec3 s0{0.05, -0.04, 0.02}, sa{0.06, 0.05, 0.07}, sw{2.3, 1.9, 2.9}, sph{0.7, -0.3, 1.6};

  static Vec3 val(const Vec3& x0, const Vec3& a, const Vec3& w, const Vec3& ph, double t) {
    Vec3 v;
    for (int k = 0; k < 3; ++k) v(k) = x0(k) + a(k) * std::sin(w(k) * t + ph(k));
    return v;
  }
  static Vec3 d1(const Vec3& a, const Vec3& w, const Vec3& ph, double t) {
    Vec3 v;
    for (int k = 0; k < 3; ++k) v(k) = a(k) * w(k) * std::cos(w(k) * t + ph(k));
    return v;
  }
  static Vec3 d2(const Vec3& a, const Vec3& w, const Vec3& ph, double t) {
    Vec3 v;
    for (int k = 0; k < 3; ++k) v(k) = -a(k) * w(k) * w(k) * std::sin(w(k) * t + ph(k));
    return v;
  }
  Pose p(double t) const { return val(p0, pa, pw, pph, t); }
  Vec3 pd(double t) const { return d1(pa, pw, pph, t); }
  Vec3 pdd(double t) const { return d2(pa, pw, pph, t); }
  Vec3 s(double t) const { return val(s0, sa, sw, sph, t); }
  AxisMotion axes(double t) const { return {d1(sa, sw, sph, t), d2(sa, sw, sph, t)}; }
};

Design with_offsets(Design d, const Vec3& s) {
  for (int i = 0; i < 3; ++i) d.legs[static_cast<std::size_t>(i)].offset = s(i);
  return d;
}

Design moving_design() {
  Design d = test::paper_like_design();
  d.gravity = Vec2(0.6, -9.81);
  for (int i = 0; i < 3; ++i) d.legs[static_cast<std::size_t>(i)].carriage_mass = 0.4 + 0.05 * i;
  return d;
}

constexpr double kH = 1e-3;
constexpr int kOff[4] = {-2, -1, 1, 2};
constexpr double kW1[4] = {1.0 / 12.0, -8.0 / 12.0, 8.0 / 12.0, -1.0 / 12.0};
constexpr double kW2[4] = {-1.0 / 12.0, 16.0 / 12.0, 16.0 / 12.0, -1.0 / 12.0};

double angle_diff(double a, double b) { return std::remainder(a - b, 2.0 * kPi); }

TEST(MovingAxes, VelocityAndAccelerationIkMatchFiniteDifferences) {
  const Design base = moving_design();
  const Motion m;
  for (const WorkingMode mode : all_working_modes()) {
    for (const double t : {0.0, 0.37, 1.21}) {
      const Design d = with_offsets(base, m.s(t));
      const IkResult ik = inverse_kinematics(d, m.p(t), mode);
      ASSERT_TRUE(ik.reachable);
      const JointRates r = joint_rates(d, m.p(t), m.pd(t), m.pdd(t), ik, m.axes(t));
      Vec3 td = Vec3::Zero(), tdd = Vec3::Zero(), ad = Vec3::Zero(), add = Vec3::Zero();
      for (int j = 0; j < 4; ++j) {
        const double tj = t + kOff[j] * kH;
        const IkResult kj = inverse_kinematics(with_offsets(base, m.s(tj)), m.p(tj), mode);
        ASSERT_TRUE(kj.reachable);
        for (int i = 0; i < 3; ++i) {
          const double dth = angle_diff(kj.theta()(i), ik.theta()(i));
          const double dal = angle_diff(kj.alpha()(i), ik.alpha()(i));
          td(i) += kW1[j] * dth / kH;
          tdd(i) += kW2[j] * dth / (kH * kH);
          ad(i) += kW1[j] * dal / kH;
          add(i) += kW2[j] * dal / (kH * kH);
        }
      }
      EXPECT_LT((r.theta_dot - td).norm(), 1e-8 * (1.0 + td.norm())) << mode.to_string() << " t=" << t;
      EXPECT_LT((r.alpha_dot - ad).norm(), 1e-8 * (1.0 + ad.norm()));
      EXPECT_LT((r.theta_ddot - tdd).norm(), 1e-6 * (1.0 + tdd.norm()));
      EXPECT_LT((r.alpha_ddot - add).norm(), 1e-6 * (1.0 + add.norm()));
      // The axis motion matters: at rest the rates differ.
      const JointRates rest = joint_rates(d, m.p(t), m.pd(t), m.pdd(t), ik);
      EXPECT_GT((rest.theta_dot - r.theta_dot).norm(), 1e-3);
    }
  }
}

TEST(MovingAxes, LockedAxesGiveTheOfflineTorquesBitForBit) {
  Design d = moving_design();
  const Motion m;
  for (const WorkingMode mode : all_working_modes()) {
    for (const double t : {0.0, 0.5, 1.3}) {
      d = with_offsets(d, m.s(t));
      const IkResult ik = inverse_kinematics(d, m.p(t), mode);
      ASSERT_TRUE(ik.reachable);
      // The offline route (untouched fixed-base arithmetic) ...
      const Vec3 offline = inverse_dynamics_virtual_work(d, m.p(t), m.pd(t), m.pdd(t), ik);
      // ... against the moving-base routes with the axes at rest.
      const PoseEvaluation rest = evaluate_pose(d, m.p(t), m.pd(t), m.pdd(t), mode);
      const AxisMotion zero{};
      const PoseEvaluation locked = evaluate_pose(d, m.p(t), m.pd(t), m.pdd(t), mode, false, &zero);
      Vec3 force;
      const Vec3 vw = inverse_dynamics_virtual_work(d, m.p(t), m.pd(t), m.pdd(t), ik, zero, force);
      ASSERT_TRUE(rest.ok());
      for (int i = 0; i < 3; ++i) {
        EXPECT_TRUE(test::same_route_value(rest.tau(i), offline(i)));
        EXPECT_TRUE(test::same_route_value(locked.tau(i), offline(i)));
        EXPECT_TRUE(test::same_route_value(vw(i), offline(i)));
        EXPECT_TRUE(test::same_route_value(locked.force(i), force(i)));
      }
      // Carriage mass does not change the rotary torques of locked axes, only the axis forces
      // (by its weight along the rail).
      Design heavier = d;
      for (Leg& leg : heavier.legs) leg.carriage_mass += 1.0;
      const PoseEvaluation h = evaluate_pose(heavier, m.p(t), m.pd(t), m.pdd(t), mode);
      for (int i = 0; i < 3; ++i) {
        EXPECT_TRUE(test::same_route_value(h.tau(i), offline(i)));
        const double weight = -1.0 * d.gravity.dot(d.legs[static_cast<std::size_t>(i)].rail);
        EXPECT_NEAR(h.force(i) - rest.force(i), weight, 1e-12);
      }
    }
  }
}

TEST(MovingAxes, VirtualWorkAndLagrangeAgreeInAllModes) {
  const Design base = moving_design();
  const Motion m;
  for (const WorkingMode mode : all_working_modes()) {
    for (const double t : {0.0, 0.29, 0.83, 1.7}) {
      const Design d = with_offsets(base, m.s(t));
      const IkResult ik = inverse_kinematics(d, m.p(t), mode);
      ASSERT_TRUE(ik.reachable);
      const AxisMotion ax = m.axes(t);
      Vec3 f_vw, f_lg;
      const Vec3 tau_vw = inverse_dynamics_virtual_work(d, m.p(t), m.pd(t), m.pdd(t), ik, ax, f_vw);
      const Vec3 tau_lg = inverse_dynamics_lagrange(d, m.p(t), m.pd(t), m.pdd(t), ik, ax, f_lg);
      const double scale = 1.0 + tau_vw.norm() + f_vw.norm();
      EXPECT_LT((tau_vw - tau_lg).norm(), 1e-9 * scale) << mode.to_string() << " t=" << t;
      EXPECT_LT((f_vw - f_lg).norm(), 1e-9 * scale) << mode.to_string() << " t=" << t;
      const PoseEvaluation ev = evaluate_pose(d, m.p(t), m.pd(t), m.pdd(t), mode, false, &ax);
      ASSERT_TRUE(ev.ok());
      EXPECT_LT((ev.tau - tau_vw).norm(), 1e-12 * scale);
      EXPECT_LT((ev.force - f_vw).norm(), 1e-12 * scale);
      // The axes' motion changes the torques (the test would not see a missing term otherwise).
      const Vec3 rest = inverse_dynamics_virtual_work(d, m.p(t), m.pd(t), m.pdd(t), ik);
      EXPECT_GT((rest - tau_vw).norm(), 1e-3);
    }
  }
}

TEST(MovingAxes, PowerBalanceAlongATrajectory) {
  const Design base = moving_design();
  const Motion m;
  const WorkingMode mode{5};
  auto energy = [&](double t) {
    const Design d = with_offsets(base, m.s(t));
    const IkResult ik = inverse_kinematics(d, m.p(t), mode);
    EXPECT_TRUE(ik.reachable);
    return kinetic_energy(d, m.p(t), m.pd(t), ik, m.axes(t)) + potential_energy(d, m.p(t), ik);
  };
  for (int k = 0; k <= 20; ++k) {
    const double t = 0.1 * k;
    const Design d = with_offsets(base, m.s(t));
    const AxisMotion ax = m.axes(t);
    const PoseEvaluation ev = evaluate_pose(d, m.p(t), m.pd(t), m.pdd(t), mode, false, &ax);
    ASSERT_TRUE(ev.ok());
    const double power = ev.tau.dot(ev.rates.theta_dot) + ev.force.dot(ax.s_dot);
    const double e0 = energy(t);
    double dE = 0.0;
    for (int j = 0; j < 4; ++j) dE += kW1[j] * (energy(t + kOff[j] * kH) - e0) / kH;
    EXPECT_NEAR(power, dE, 1e-6 * (1.0 + std::abs(power))) << "t=" << t;
    // Same for the Lagrangian route.
    Vec3 f;
    const Vec3 tau = inverse_dynamics_lagrange(d, m.p(t), m.pd(t), m.pdd(t), ev.ik, ax, f);
    EXPECT_NEAR(tau.dot(ev.rates.theta_dot) + f.dot(ax.s_dot), dE, 1e-6 * (1.0 + std::abs(power)));
  }
}

TEST(MovingAxes, KineticEnergyAtRestIsTheOfflineOne) {
  const Design d = moving_design();
  const IkResult ik = inverse_kinematics(d, test::central_pose(), WorkingMode{3});
  ASSERT_TRUE(ik.reachable);
  const Vec3 pd(0.3, -0.2, 0.5);
  EXPECT_NEAR(kinetic_energy(d, test::central_pose(), pd, ik, AxisMotion{}),
              kinetic_energy(d, test::central_pose(), pd, ik), 1e-14);
}

Vec2 vec2(const nlohmann::json& j) { return {j.at(0).get<double>(), j.at(1).get<double>()}; }
Vec3 vec3(const nlohmann::json& j) { return {j.at(0).get<double>(), j.at(1).get<double>(), j.at(2).get<double>()}; }

TEST(MovingAxes, ExternalReference) {
  std::ifstream in(std::string(PKMX_TEST_DATA) + "/moving-axes-dynamics.json");
  ASSERT_TRUE(in) << "missing tests/data/moving-axes-dynamics.json";
  const nlohmann::json doc = nlohmann::json::parse(in);
  int cases = 0;
  for (const auto& c : doc.at("cases")) {
    const auto& j = c.at("design");
    Design d;
    for (std::size_t i = 0; i < 3; ++i) {
      Leg& leg = d.legs[i];
      leg.base0 = vec2(j.at("base").at(i));
      leg.rail = vec2(j.at("rail").at(i)).normalized();
      leg.offset = c.at("axis").at(i).get<double>();
      leg.stroke = 10.0;
      leg.crank_length = j.at("crank_length").at(i).get<double>();
      leg.coupler_length = j.at("coupler_length").at(i).get<double>();
      leg.platform_joint = vec2(j.at("platform_joints").at(i));
      leg.crank = {j.at("crank_mass").at(i).get<double>(), 0.5, j.at("crank_inertia").at(i).get<double>()};
      leg.coupler = {j.at("coupler_mass").at(i).get<double>(), 0.5, j.at("coupler_inertia").at(i).get<double>()};
      leg.carriage_mass = j.at("carriage_mass").get<double>();
    }
    d.platform = {j.at("platform_mass").get<double>(), j.at("platform_inertia").get<double>()};
    d.gravity = vec2(j.at("gravity"));
    d.characteristic_length = platform_circumradius(d);
    const auto mode = WorkingMode::parse(c.at("mode").get<std::string>());
    ASSERT_TRUE(mode);
    const Pose p = vec3(c.at("pose"));
    const AxisMotion ax{vec3(c.at("axis_vel")), vec3(c.at("axis_acc"))};
    const PoseEvaluation ev = evaluate_pose(d, p, vec3(c.at("pose_vel")), vec3(c.at("pose_acc")), *mode, false, &ax);
    ASSERT_TRUE(ev.ok()) << c.at("id") << ": " << ev.reason();
    const Vec3 theta = vec3(c.at("theta"));
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(angle_diff(ev.ik.theta()(i), theta(i)), 0.0, 1e-9) << c.at("id");
    const Vec3 tau = vec3(c.at("tau")), force = vec3(c.at("force")), rest = vec3(c.at("tau_with_axes_at_rest"));
    EXPECT_LT((ev.tau - tau).norm(), 1e-8 * (1.0 + tau.norm())) << c.at("id");
    EXPECT_LT((ev.force - force).norm(), 1e-8 * (1.0 + force.norm())) << c.at("id");
    const PoseEvaluation at_rest = evaluate_pose(d, p, vec3(c.at("pose_vel")), vec3(c.at("pose_acc")), *mode);
    EXPECT_LT((at_rest.tau - rest).norm(), 1e-8 * (1.0 + rest.norm())) << c.at("id");
    Vec3 f_lg;
    const Vec3 tau_lg = inverse_dynamics_lagrange(d, p, vec3(c.at("pose_vel")), vec3(c.at("pose_acc")), ev.ik, ax, f_lg);
    EXPECT_LT((tau_lg - tau).norm(), 1e-8 * (1.0 + tau.norm())) << c.at("id");
    EXPECT_LT((f_lg - force).norm(), 1e-8 * (1.0 + force.norm())) << c.at("id");
    ++cases;
  }
  EXPECT_EQ(cases, 6);
}

}  // namespace
}  // namespace pkmx
