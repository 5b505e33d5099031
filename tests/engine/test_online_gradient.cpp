/// @file test_online_gradient.cpp
/// The per-sample partials of the moving-axis evaluation (engine/online_gradient.hpp): values
/// against evaluate_pose (an independent code path through core/dynamics.hxx), partials against
/// central finite differences of evaluate_pose, on random designs, modes, axis states, gravity
/// and carriage masses.

#include <gtest/gtest.h>

#include <hwy/targets.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>
#include <set>
#include <string>

#include "../core/test_designs.hpp"
#include "core/evaluate.hpp"
#include "core/pose_kernel.hpp"
#include "engine/online_gradient.hpp"

namespace pkmx {
namespace {

struct Case {
  Design design;
  Pose p;
  Vec3 pdot, pddot;
  WorkingMode mode;
  AxisMotion axes;
};

/// A random design, pose and motion that evaluates away from singularities.
Case random_case(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (;;) {
    Case c;
    c.design = test::paper_like_design();
    c.design.gravity = Vec2(2.0 * u(rng), -9.81 * (0.5 + 0.5 * u(rng)));
    for (Leg& leg : c.design.legs) {
      leg.offset = 0.3 * u(rng);
      leg.carriage_mass = 0.5 + 0.4 * u(rng);
      leg.crank_length *= 1.0 + 0.1 * u(rng);
      leg.coupler_length *= 1.0 + 0.1 * u(rng);
    }
    c.p = Pose(0.15 * u(rng), 0.15 * u(rng), 0.3 * u(rng));
    c.pdot = Vec3(u(rng), u(rng), 2.0 * u(rng));
    c.pddot = Vec3(4.0 * u(rng), 4.0 * u(rng), 6.0 * u(rng));
    c.mode = WorkingMode{static_cast<std::uint8_t>(rng() % 8)};
    c.axes.s_dot = Vec3(u(rng), u(rng), u(rng));
    c.axes.s_ddot = Vec3(10.0 * u(rng), 10.0 * u(rng), 10.0 * u(rng));
    const PoseEvaluation ev = evaluate_pose(c.design, c.p, c.pdot, c.pddot, c.mode, false, &c.axes);
    if (ev.status == PoseStatus::ok && ev.jac.type1_margin > 0.1 && ev.jac.type2_margin > 0.1) return c;
  }
}

/// The state q (s, sdot, sddot per axis) of a case, and the case with q changed.
double& state(Case& c, int col) {
  const int axis = col / 3, d = col % 3;
  if (d == 0) return c.design.legs[static_cast<std::size_t>(axis)].offset;
  return d == 1 ? c.axes.s_dot(axis) : c.axes.s_ddot(axis);
}

TEST(OnlineGradient, ValuesAgreeWithEvaluatePose) {
  std::mt19937_64 rng(11);
  for (int n = 0; n < 200; ++n) {
    const Case c = random_case(rng);
    const PoseEvaluation ev = evaluate_pose(c.design, c.p, c.pdot, c.pddot, c.mode, false, &c.axes);
    SampleSensitivity s;
    ASSERT_TRUE(sample_sensitivity(c.design, c.p, c.pdot, c.pddot, c.mode, c.axes, s));
    const double scale = 1.0 + ev.tau.cwiseAbs().maxCoeff() + ev.force.cwiseAbs().maxCoeff();
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR(s.tau(i), ev.tau(i), 1e-11 * scale);
      EXPECT_NEAR(s.force(i), ev.force(i), 1e-11 * scale);
      EXPECT_NEAR(s.theta_dot(i), ev.rates.theta_dot(i), 1e-11 * (1.0 + ev.rates.theta_dot.cwiseAbs().maxCoeff()));
    }
    EXPECT_NEAR(s.sin_gap.cwiseAbs().minCoeff(), ev.jac.type1_margin, 1e-12);
    EXPECT_NEAR(std::min(1.0, std::abs(s.type2)), ev.jac.type2_margin, 1e-12);
    EXPECT_NEAR(s.det_Jp, ev.jac.det_Jp, 1e-12 * (1.0 + std::abs(ev.jac.det_Jp)));
  }
}

TEST(OnlineGradient, PartialsMatchCentralDifferences) {
  std::mt19937_64 rng(5);
  double worst = 0.0;
  for (int n = 0; n < 60; ++n) {
    const Case c = random_case(rng);
    SampleSensitivity s;
    ASSERT_TRUE(sample_sensitivity(c.design, c.p, c.pdot, c.pddot, c.mode, c.axes, s));
    for (int col = 0; col < 9; ++col) {
      const double h = col % 3 == 0 ? 1e-6 : 1e-4;
      Case plus = c, minus = c;
      state(plus, col) += h;
      state(minus, col) -= h;
      const PoseEvaluation ep = evaluate_pose(plus.design, plus.p, plus.pdot, plus.pddot, plus.mode, false, &plus.axes);
      const PoseEvaluation em = evaluate_pose(minus.design, minus.p, minus.pdot, minus.pddot, minus.mode, false, &minus.axes);
      SampleSensitivity sp, sm;
      ASSERT_TRUE(sample_sensitivity(plus.design, plus.p, plus.pdot, plus.pddot, plus.mode, plus.axes, sp));
      ASSERT_TRUE(sample_sensitivity(minus.design, minus.p, minus.pdot, minus.pddot, minus.mode, minus.axes, sm));
      const int axis = col / 3;
      for (int i = 0; i < 3; ++i) {
        const double fd_tau = (ep.tau(i) - em.tau(i)) / (2.0 * h);
        const double fd_force = (ep.force(i) - em.force(i)) / (2.0 * h);
        const double scale_tau = 1.0 + s.dtau.row(i).cwiseAbs().maxCoeff();
        const double scale_force = 1.0 + s.dforce.row(i).cwiseAbs().maxCoeff();
        EXPECT_NEAR(s.dtau(i, col), fd_tau, 1e-6 * scale_tau) << "case " << n << " motor " << i << " direction " << col;
        EXPECT_NEAR(s.dforce(i, col), fd_force, 1e-6 * scale_force) << "case " << n << " axis " << i << " direction " << col;
        worst = std::max(worst, std::abs(s.dtau(i, col) - fd_tau) / scale_tau);
      }
      const double fd_type2 = (sp.type2 - sm.type2) / (2.0 * h);
      EXPECT_NEAR(s.dtype2(col), fd_type2, 1e-6 * (1.0 + std::abs(fd_type2)));
      const double fd_gap = (ep.ik.legs[static_cast<std::size_t>(axis)].sin_gap - em.ik.legs[static_cast<std::size_t>(axis)].sin_gap) / (2.0 * h);
      EXPECT_NEAR(s.dsin_gap(axis, col % 3), fd_gap, 1e-7);
      const double fd_rate = (ep.rates.theta_dot(axis) - em.rates.theta_dot(axis)) / (2.0 * h);
      EXPECT_NEAR(s.dtheta_dot(axis, col % 3), fd_rate, 1e-6 * (1.0 + std::abs(fd_rate)));
      // A leg's own rates and gap do not depend on another axis: the other rows' partials are exact zeros.
      for (int other = 0; other < 3; ++other) {
        if (other == axis) continue;
        EXPECT_EQ(ep.ik.legs[static_cast<std::size_t>(other)].sin_gap, em.ik.legs[static_cast<std::size_t>(other)].sin_gap);
      }
    }
  }
  RecordProperty("worst_relative_error", std::to_string(worst));
}

TEST(OnlineGradient, TorquesAreAffineInTheAxisAccelerations) {
  // tau is affine in sddot: the partial is the same wherever it is taken.
  std::mt19937_64 rng(9);
  const Case c = random_case(rng);
  SampleSensitivity a, b;
  ASSERT_TRUE(sample_sensitivity(c.design, c.p, c.pdot, c.pddot, c.mode, c.axes, a));
  Case moved = c;
  moved.axes.s_ddot += Vec3(3.0, -2.0, 1.5);
  ASSERT_TRUE(sample_sensitivity(moved.design, moved.p, moved.pdot, moved.pddot, moved.mode, moved.axes, b));
  for (int i = 0; i < 3; ++i)
    for (int axis = 0; axis < 3; ++axis) EXPECT_NEAR(a.dtau(i, 3 * axis + 2), b.dtau(i, 3 * axis + 2), 1e-12);
  // ... and the change is exactly that partial times the step.
  for (int i = 0; i < 3; ++i) {
    const double predicted = a.tau(i) + 3.0 * a.dtau(i, 2) - 2.0 * a.dtau(i, 5) + 1.5 * a.dtau(i, 8);
    EXPECT_NEAR(b.tau(i), predicted, 1e-10 * (1.0 + std::abs(b.tau(i))));
  }
}

TEST(OnlineGradient, AxesLeftOutHaveZeroColumnsAndTheSameValues) {
  std::mt19937_64 rng(21);
  for (int n = 0; n < 20; ++n) {
    const Case c = random_case(rng);
    SampleSensitivity all, some;
    ASSERT_TRUE(sample_sensitivity(c.design, c.p, c.pdot, c.pddot, c.mode, c.axes, all));
    const unsigned moving = 1U + static_cast<unsigned>(n % 6);  // 1 .. 6: every proper subset pattern
    ASSERT_TRUE(sample_sensitivity(c.design, c.p, c.pdot, c.pddot, c.mode, c.axes, some, moving));
    // The same values to rounding (a leg without duals divides where a dual multiplies by an
    // inverse); the columns of the axes left out exactly zero.
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR(some.tau(i), all.tau(i), 1e-12 * (1.0 + std::abs(all.tau(i))));
      EXPECT_NEAR(some.force(i), all.force(i), 1e-12 * (1.0 + std::abs(all.force(i))));
    }
    EXPECT_NEAR(some.type2, all.type2, 1e-13);
    for (int col = 0; col < 9; ++col) {
      const bool on = (moving >> (col / 3)) & 1U;
      for (int i = 0; i < 3; ++i) {
        if (on) {
          EXPECT_NEAR(some.dtau(i, col), all.dtau(i, col), 1e-10 * (1.0 + std::abs(all.dtau(i, col))));
          EXPECT_NEAR(some.dforce(i, col), all.dforce(i, col), 1e-10 * (1.0 + std::abs(all.dforce(i, col))));
        } else {
          EXPECT_EQ(some.dtau(i, col), 0.0);
          EXPECT_EQ(some.dforce(i, col), 0.0);
        }
      }
      if (!on) EXPECT_EQ(some.dtype2(col), 0.0);
    }
  }
}

/// The same bits (signed zeros included).
bool same(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

// sample_sensitivities (a sample per SIMD lane) against sample_sensitivity (one sample, the
// static target) on every Highway target compiled in and supported, each forced in turn: random
// designs, modes, moving sets and sample subsets (runs and scattered samples, partial groups),
// some samples unreachable; every value and partial bit for bit, the same samples irregular.
TEST(OnlineGradient, LanesGiveOneSampleAtATimeBits) {
  std::set<std::string> targets;
  for (const std::int64_t target : hwy::SupportedAndGeneratedTargets()) {
    hwy::SetSupportedTargetsForTest(target);
    targets.insert(pose_kernel::dispatch_target_name());
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    int irregular = 0, compared = 0;
    for (int trial = 0; trial < 24; ++trial) {
      const Case base = random_case(rng);
      const std::size_t n = 37 + static_cast<std::size_t>(trial);
      SampledTrajectory traj;
      AxisSeries axes(n);
      for (std::size_t k = 0; k < n; ++k) {
        Case c = random_case(rng);
        if (k % 11 == 5) c.p = Pose(2.5, 0.0, 0.0);  // out of reach
        traj.t.push_back(static_cast<double>(k));
        traj.p.push_back(c.p);
        traj.pdot.push_back(c.pdot);
        traj.pddot.push_back(c.pddot);
        for (int i = 0; i < 3; ++i) {
          axes.column(3 * i)[k] = 0.3 * u(rng);
          axes.column(3 * i + 1)[k] = u(rng);
          axes.column(3 * i + 2)[k] = 10.0 * u(rng);
        }
      }
      const unsigned moving = 1U + static_cast<unsigned>(trial % 7);
      std::vector<std::uint32_t> where;
      if (trial % 3 == 1)
        for (std::uint32_t k = 0; k < n; ++k)
          if (k % 4 != 1) where.push_back(k);  // runs of three and gaps
      if (trial % 3 == 2)
        for (std::uint32_t k = 2; k < n; k += 3) where.push_back(k);
      const SensitivityPath path(base.design, traj);
      SensitivityTable table(n);
      std::vector<std::uint8_t> ok(n, 2);
      sample_sensitivities(base.design, base.mode, path, axes, where, table, ok, moving);
      for (std::size_t k = 0; k < n; ++k) {
        const bool wanted = where.empty() || std::find(where.begin(), where.end(), k) != where.end();
        if (!wanted) {
          EXPECT_EQ(ok[k], 2) << "sample " << k << " not asked for";
          continue;
        }
        Design d = base.design;
        AxisMotion motion;
        for (int i = 0; i < 3; ++i) {
          d.legs[static_cast<std::size_t>(i)].offset = axes.column(3 * i)[k];
          motion.s_dot(i) = axes.column(3 * i + 1)[k];
          motion.s_ddot(i) = axes.column(3 * i + 2)[k];
        }
        SampleSensitivity one;
        const bool regular = sample_sensitivity(d, traj.p[k], traj.pdot[k], traj.pddot[k], base.mode, motion, one, moving);
        const std::string at = std::string(pose_kernel::dispatch_target_name()) + " trial " + std::to_string(trial) + " sample " +
                               std::to_string(k);
        ASSERT_EQ(ok[k], regular ? 1 : 0) << at;
        if (!regular) {
          ++irregular;
          continue;
        }
        ++compared;
        for (int i = 0; i < 3; ++i) {
          EXPECT_TRUE(same(table.tau(k, i), one.tau(i))) << at;
          EXPECT_TRUE(same(table.force(k, i), one.force(i))) << at;
          EXPECT_TRUE(same(table.theta_dot(k, i), one.theta_dot(i))) << at;
          EXPECT_TRUE(same(table.sin_gap(k, i), one.sin_gap(i))) << at;
          for (int c = 0; c < 9; ++c) {
            EXPECT_TRUE(same(table.dtau(k, i, c), one.dtau(i, c))) << at << " dtau " << i << " " << c;
            EXPECT_TRUE(same(table.dforce(k, i, c), one.dforce(i, c))) << at << " dforce " << i << " " << c;
          }
          for (int c = 0; c < 3; ++c) {
            EXPECT_TRUE(same(table.dtheta_dot(k, i, c), one.dtheta_dot(i, c))) << at;
            EXPECT_TRUE(same(table.dsin_gap(k, i, c), one.dsin_gap(i, c))) << at;
          }
        }
        EXPECT_TRUE(same(table.type2(k), one.type2)) << at;
        EXPECT_TRUE(same(table.det_Jp(k), one.det_Jp)) << at;
        for (int c = 0; c < 9; ++c) EXPECT_TRUE(same(table.dtype2(k, c), one.dtype2(c))) << at;
      }
    }
    EXPECT_GT(irregular, 10);
    EXPECT_GT(compared, 500);
  }
  hwy::SetSupportedTargetsForTest(0);
  // Each target forced was the one dispatched to (PKMX_NATIVE builds its own target alone).
  EXPECT_EQ(targets.size(), hwy::SupportedAndGeneratedTargets().size());
}

TEST(OnlineGradient, UnreachableSampleIsReported) {
  Design d = test::paper_like_design();
  SampleSensitivity s;
  EXPECT_FALSE(sample_sensitivity(d, Pose(3.0, 0.0, 0.0), Vec3::Zero(), Vec3::Zero(), WorkingMode{7}, AxisMotion{}, s));
}

}  // namespace
}  // namespace pkmx
