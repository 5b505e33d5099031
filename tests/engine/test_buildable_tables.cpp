// The batch route of the buildable measures (engine/buildable_tables.hpp) against the scalar
// route (evaluate_build) on random designs, every mode and offset of a grid: the same bits.

#include <gtest/gtest.h>

#include <cstdio>
#include <optional>
#include <random>

#include "core/buildable.hpp"
#include "engine/buildable.hpp"
#include "engine/buildable_tables.hpp"
#include "engine/evaluate.hpp"
#include "../core/test_designs.hpp"
#include "../support/route_bits.hpp"

namespace pkmx {
namespace {

// A rest-to-rest line with a turn, quintic in time (like the job files' "quintic" profile).
SampledTrajectory line(const Pose& a, const Pose& b, int samples, double duration) {
  SampledTrajectory traj;
  for (int k = 0; k < samples; ++k) {
    const double t = duration * k / (samples - 1), u = t / duration;
    const double s = u * u * u * (10 - 15 * u + 6 * u * u);
    const double sd = 30 * u * u * (1 - u) * (1 - u) / duration;
    const double sdd = 60 * u * (1 - u) * (1 - 2 * u) / (duration * duration);
    const Vec3 d = b - a;
    traj.t.push_back(t);
    traj.p.push_back(a + s * d);
    traj.pdot.push_back(sd * d);
    traj.pddot.push_back(sdd * d);
  }
  return traj;
}


void expect_same(const BuildMetrics& a, const BuildMetrics& b, const std::string& where) {
  ASSERT_EQ(a.evaluated, b.evaluated) << where;
  std::array<double, 64> va{}, vb{};
  build_values(a, va.data());
  build_values(b, vb.data());
  for (std::size_t c = 0; c < build_columns().size(); ++c) {
    // The same bits in the portable build; under PKMX_NATIVE (Eigen contracts into FMA where the
    // two routes' plain arithmetic does not) the same to 1e-11 (tests/support/route_bits.hpp).
    const std::string name = build_columns()[c].name;
    const bool where_column = name.find("_sample") != std::string::npos || name.find("_pair") != std::string::npos ||
                              name.find("_body") != std::string::npos;
    if (!test::kRoutesBitIdentical && where_column) continue;  // where a minimum is reached can move on a near-tie
    EXPECT_TRUE(test::same_route_value(va[c], vb[c]))
        << where << " column " << build_columns()[c].name << ": " << va[c] << " vs " << vb[c];
  }
  if (!test::kRoutesBitIdentical) return;  // where a maximum is reached can move on a near-tie
  EXPECT_EQ(a.position_error_sample, b.position_error_sample) << where;
  EXPECT_EQ(a.orientation_error_sample, b.orientation_error_sample) << where;
  EXPECT_EQ(a.dexterity_sample, b.dexterity_sample) << where;
  EXPECT_EQ(a.motor_speed_sample, b.motor_speed_sample) << where;
  EXPECT_EQ(a.motor_acceleration_sample, b.motor_acceleration_sample) << where;
}

// The batch route against the scalar one on every mode and design of an offset grid (each
// axis -0.1, 0, 0.1 unless given): tables built serially, and with `both` in parallel too.
struct GridComparison {
  std::size_t designs = 0, exact = 0, samples = 0;
};
GridComparison compare_grid(const Design& d, const SampledTrajectory& traj, const std::array<bool, 3>& moving,
                            const std::string& what, const std::array<Grid, 3>& offsets = {Grid{-0.1, 0.0, 0.1},
                                                                                         Grid{-0.1, 0.0, 0.1},
                                                                                         Grid{-0.1, 0.0, 0.1}},
                            bool both = false) {
  std::vector<WorkingMode> modes;
  for (std::uint8_t m = 0; m < 8; ++m) modes.push_back(WorkingMode{m});
  const BuildTables tables(d, offsets, traj, modes, moving, false);
  std::optional<BuildTables> parallel;
  if (both) parallel.emplace(d, offsets, traj, modes, moving, true);
  BuildScratch scratch, scratch_parallel;
  GridComparison out;
  for (std::uint32_t a = 0; a < offsets[0].size(); ++a)
    for (std::uint32_t b = 0; b < offsets[1].size(); ++b)
      for (std::uint32_t c = 0; c < offsets[2].size(); ++c) {
        Design x = d;
        x.legs[0].offset = offsets[0][a];
        x.legs[1].offset = offsets[1][b];
        x.legs[2].offset = offsets[2][c];
        for (const WorkingMode m : modes) {
          const BuildMetrics ref = evaluate_build(x, traj, m, moving);
          if (!ref.evaluated) continue;
          const std::string where = what + " offsets " + std::to_string(a) + std::to_string(b) + std::to_string(c) +
                                    " mode " + std::to_string(m.bits);
          const std::size_t before = scratch.exact;
          expect_same(tables.evaluate(x, {a, b, c}, m, scratch), ref, where);
          if (parallel) expect_same(parallel->evaluate(x, {a, b, c}, m, scratch_parallel), ref, where + " (parallel tables)");
          out.exact += scratch.exact - before;
          out.samples += traj.size();
          ++out.designs;
        }
      }
  return out;
}

TEST(BuildTables, MatchTheScalarRouteOnRandomDesigns) {
  std::mt19937 rng(20);
  std::uniform_real_distribution<double> width(0.0, 0.06), res(1e-5, 1e-3), unit(0.0, 1.0);
  std::size_t designs = 0, exact = 0, samples = 0;
  for (int trial = 0; trial < 6; ++trial) {
    Design d = test::paper_like_design();
    for (int i = 0; i < 3; ++i) {
      d.build[i].crank = {width(rng), static_cast<int>(rng() % 2)};
      d.build[i].coupler = {width(rng), static_cast<int>(rng() % 2)};
      // Some designs without any resolution (errors 0) or without the carriages'.
      d.build[i].crank_resolution = trial == 1 ? 0.0 : res(rng);
      d.build[i].carriage_resolution = trial % 3 == 2 ? 0.0 : 1e-2 * res(rng);
    }
    d.platform_shape = {width(rng), static_cast<int>(rng() % 2)};
    if (trial == 0) {  // one plane, wide links: overlaps along the motion
      for (auto& b : d.build) b.crank = b.coupler = {0.08, 0};
      d.platform_shape = {0.05, 0};
    }
    const std::array<bool, 3> moving{unit(rng) < 0.5, true, unit(rng) < 0.5};
    const SampledTrajectory traj =
        line(Pose(-0.15 + 0.1 * unit(rng), -0.1, 0.0), Pose(0.15, 0.1 + 0.1 * unit(rng), 0.4 * unit(rng)), 181, 0.6);
    std::array<Grid, 3> offsets;
    for (auto& g : offsets)
      for (int o = 0; o < 5; ++o) g.push_back(-0.3 + 0.15 * o);
    const GridComparison c = compare_grid(d, traj, moving, "trial " + std::to_string(trial), offsets, true);
    designs += c.designs;
    exact += c.exact;
    samples += c.samples;
  }
  ASSERT_GT(designs, 200U);
  std::printf("%zu designs: %.2f %% of their samples evaluated by the scalar route\n", designs,
              100.0 * static_cast<double>(exact) / static_cast<double>(samples));
}

// A closed loop of poses (a circle with a rocking turn), never at rest: the extremes of the
// resolution error and the dexterity fall inside the runs of samples between the strided seeds.
SampledTrajectory loop(const Pose& centre, double radius, double turn, int samples, double duration) {
  SampledTrajectory traj;
  constexpr double two_pi = 6.283185307179586;
  for (int k = 0; k < samples; ++k) {
    const double t = duration * k / (samples - 1), w = two_pi / duration, a = w * t;
    traj.t.push_back(t);
    traj.p.push_back(centre + Pose(radius * std::cos(a), radius * std::sin(a), turn * std::sin(2.0 * a)));
    traj.pdot.push_back(Pose(-radius * w * std::sin(a), radius * w * std::cos(a), 2.0 * turn * w * std::cos(2.0 * a)));
    traj.pddot.push_back(Pose(-radius * w * w * std::cos(a), -radius * w * w * std::sin(a),
                              -4.0 * turn * w * w * std::sin(2.0 * a)));
  }
  return traj;
}

// A symmetric machine (equilateral bases and platform, equal links): near its centre the
// Jacobian is near isotropic, where the dexterity's bounds are loosest.
Design symmetric_design() {
  Design d = test::paper_like_design();
  constexpr double c30 = 0.8660254037844386;
  const Vec2 bases[3] = {{0.0, 1.3}, {1.3 * c30, -0.65}, {-1.3 * c30, -0.65}};
  const Vec2 joints[3] = {{0.0, 0.2}, {0.2 * c30, -0.1}, {-0.2 * c30, -0.1}};
  for (int i = 0; i < 3; ++i) {
    d.legs[i].base0 = bases[i];
    d.legs[i].offset = 0.0;
    d.legs[i].crank_length = 1.0;
    d.legs[i].coupler_length = 1.0;
    d.legs[i].platform_joint = joints[i];
  }
  d.characteristic_length = platform_circumradius(d);
  return d;
}


TEST(BuildTables, MatchTheScalarRouteWhereTheExtremesAreInsideARun) {
  Design d = test::paper_like_design();
  for (int i = 0; i < 3; ++i) {
    d.build[i].crank_resolution = 1e-4 * (i + 1);
    d.build[i].carriage_resolution = 2e-6 * (3 - i);
  }
  std::size_t compared = 0;
  // 211 samples: runs of the stride and a shorter last one.
  compared += compare_grid(d, loop(Pose(0.02, -0.01, 0.05), 0.12, 0.25, 211, 0.9), {true, true, true}, "loop").designs;
  compared += compare_grid(d, loop(Pose(-0.03, 0.02, -0.1), 0.07, 0.4, 97, 0.5), {false, true, false}, "small loop").designs;
  EXPECT_GT(compared, 100U);
}

TEST(BuildTables, MatchTheScalarRouteNearIsotropicJacobians) {
  Design d = symmetric_design();
  for (int i = 0; i < 3; ++i) {
    d.build[i].crank_resolution = 3e-4;
    d.build[i].carriage_resolution = 1e-5;
  }
  std::size_t compared = 0;
  compared += compare_grid(d, loop(Pose(0.0, 0.0, 0.0), 0.01, 0.02, 129, 0.4), {true, true, true}, "isotropic loop").designs;
  compared += compare_grid(d, line(Pose(-0.02, 0.0, -0.05), Pose(0.02, 0.01, 0.05), 101, 0.3), {true, true, true},
                           "isotropic line").designs;
  EXPECT_GT(compared, 50U);
}

// Every sample the same pose: every sample ties with every other, and the scalar route keeps
// the first; a pose repeated after a motion ties with the motion's first sample.
TEST(BuildTables, MatchTheScalarRouteOnTies) {
  Design d = test::paper_like_design();
  for (int i = 0; i < 3; ++i) d.build[i].crank_resolution = 2e-4;
  SampledTrajectory still;
  for (int k = 0; k < 70; ++k) {
    still.t.push_back(0.01 * k);
    still.p.push_back(test::central_pose());
    still.pdot.push_back(Pose::Zero());
    still.pddot.push_back(Pose::Zero());
  }
  std::size_t compared = compare_grid(d, still, {true, true, true}, "still").designs;
  // There and back: the samples of the way back repeat the way out's (mirrored) poses.
  SampledTrajectory back = line(Pose(-0.1, -0.05, 0.0), Pose(0.1, 0.08, 0.3), 65, 0.5);
  for (int k = 63; k >= 0; --k) {
    back.t.push_back(back.t.back() + 0.5 / 64);
    back.p.push_back(back.p[static_cast<std::size_t>(k)]);
    back.pdot.push_back(-back.pdot[static_cast<std::size_t>(k)]);
    back.pddot.push_back(back.pddot[static_cast<std::size_t>(k)]);
  }
  compared += compare_grid(d, back, {true, false, true}, "there and back").designs;
  EXPECT_GT(compared, 50U);
}

// feasible_modes of a buildable study counts the modes that keep every limit, the buildable ones
// included; the kept mode is the best of them, by either route.
TEST(BuildTables, FeasibleModesCountTheBuildableLimits) {
  Design d = test::paper_like_design();
  for (auto& b : d.build) b.crank = b.coupler = {0.03, 0};
  StudySpec study;
  for (std::uint8_t m = 0; m < 8; ++m) study.modes.push_back(WorkingMode{m});
  study.buildable = true;
  study.limits.min_clearance = 0.0;
  const SampledTrajectory traj = line(Pose(-0.1, -0.05, 0.0), Pose(0.1, 0.08, 0.3), 121, 0.5);
  std::array<Grid, 3> offsets;
  for (auto& g : offsets) g = {-0.2, 0.0, 0.2};
  const BuildTables tables(d, offsets, traj, study.modes, moving_axes(study), false);
  BuildScratch scratch;
  int fewer = 0;
  for (std::uint32_t a = 0; a < 3; ++a)
    for (std::uint32_t b = 0; b < 3; ++b)
      for (std::uint32_t c = 0; c < 3; ++c) {
        Design x = d;
        x.legs[0].offset = offsets[0][a];
        x.legs[1].offset = offsets[1][b];
        x.legs[2].offset = offsets[2][c];
        int expected = 0;
        for (const WorkingMode m : study.modes) {
          std::int32_t f = -1;
          if (evaluate_mode_direct(x, traj, m, study.limits).feasible() &&
              build_status(evaluate_build(x, traj, m, {}), study.limits, f) == DesignStatus::feasible) {
            ++expected;
          }
        }
        DesignMetrics scalar = evaluate_design_direct(x, traj, study.modes, study.limits);
        DesignMetrics batch = scalar;
        const int before = scalar.feasible_modes;
        (void)apply_build_limits(x, traj, study, scalar);
        (void)apply_build_limits(x, traj, study, batch, tables, {a, b, c}, scratch);
        EXPECT_EQ(scalar.feasible_modes, expected);
        EXPECT_EQ(batch.feasible_modes, expected);
        EXPECT_EQ(batch.mode, scalar.mode);
        EXPECT_EQ(batch.status, scalar.status);
        EXPECT_TRUE(test::same_route_value(batch.peak_torque, scalar.peak_torque));
        EXPECT_EQ(scalar.feasible(), expected > 0);
        fewer += expected < before;
      }
  EXPECT_GT(fewer, 0);  // the widths remove modes somewhere
}

}  // namespace
}  // namespace pkmx
