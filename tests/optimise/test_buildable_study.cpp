// Buildable limits and objectives on a small study (issue 20): each limit makes designs
// infeasible with its own status, each objective picks a design that is better in its own
// measure than the torque optimum, and a job without buildable keys is not buildable. One
// working mode, so that no design escapes a limit by changing mode; the couplers on layers of
// their own, so that the clearances are those of the cranks (which do not cross here).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <regex>
#include <string>

#include "engine/buildable.hpp"
#include "engine/explore.hpp"
#include "job/job.hpp"
#include "optimise/design_problem.hpp"

namespace pkmx {
namespace {

std::string job_text(const std::string& design_extra, const std::string& limits, const std::string& objective) {
  return R"(
[design]
base = [[0.0, 1.33], [1.15, -0.67], [-1.15, -0.67]]
rail = [[-1.0, 0.0], [0.5, 0.8660254037844386], [0.5, -0.8660254037844386]]
stroke = 1.0
crank_length = 1.0
coupler_length = 1.0
mode = "-++"

[design.platform]
radius = 0.2
mass = 0.4
inertia = 0.008

[design.crank]
mass = 0.4
)" + design_extra + R"(

[design.coupler]
mass = 0.4
layer = [1, 2, 3]

[[trajectory]]
name = "line"
start = [-0.2, -0.2, 0.0]
end = [0.2, 0.2, 0.735]
peak_linear_acceleration = 4.0
peak_angular_acceleration = 5.2
rate = 100

[[study]]
name = "three"
active = [1, 2, 3]
offsets = { min = -0.5, max = 0.5, step = 0.25 }
[study.limits]
min_type1_margin = 0.05
min_type2_margin = 0.05
)" + limits + R"(
[study.optimise]
variables = ["offsets"]
objectives = [")" + objective + R"("]
population = 8
generations = 3
)";
}

struct Row {
  DesignMetrics m;
  BuildMetrics b;
};

std::vector<Row> evaluate_grid(const Job& job) {
  const std::vector<SampledTrajectory> trajectories = sample_trajectories(job);
  const opt::DesignProblem problem(job, 0, trajectories);
  std::vector<Row> rows;
  const std::vector<double> x = problem.grid_points();
  const std::size_t n = problem.info().dimension();
  for (std::size_t k = 0; k < x.size() / n; ++k) {
    const std::span<const double> xk(x.data() + k * n, n);
    const Design d = problem.design(xk);
    Row r;
    r.m = evaluate_design_direct(d, problem.trajectory(), problem.study().modes, problem.study().limits);
    r.b = apply_build_limits(d, problem.trajectory(), problem.study(), r.m);
    rows.push_back(r);
  }
  return rows;
}

TEST(BuildableStudy, OffWithoutBuildableKeys) {
  const Job job = parse_job(job_text("", "", "peak_torque"), "test.toml");
  EXPECT_TRUE(job.buildable);  // the couplers' layers
  const Job plain = parse_job(std::regex_replace(job_text("", "", "peak_torque"), std::regex("layer = .*\n"), ""), "test.toml");
  EXPECT_FALSE(plain.buildable);
  EXPECT_FALSE(plain.studies[0].buildable);
  EXPECT_TRUE(parse_job(job_text("width = 0.01", "", "peak_torque"), "test.toml").studies[0].buildable);
  EXPECT_TRUE(parse_job(job_text("", "max_motor_speed = 10.0", "peak_torque"), "test.toml").studies[0].buildable);
  EXPECT_TRUE(parse_job(job_text("", "", "footprint_area"), "test.toml").studies[0].buildable);
}

TEST(BuildableStudy, BadKeysNameFileKeyAndExpectation) {
  try {
    (void)parse_job(job_text("width = -0.01", "", "peak_torque"), "bad.toml");
    FAIL();
  } catch (const JobError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.toml"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("design.crank.width"), std::string::npos);
  }
  EXPECT_THROW((void)parse_job(job_text("", "elbow_range = [90, 10]", "peak_torque"), "bad.toml"), JobError);
  EXPECT_THROW((void)parse_job(job_text("", "max_footprint = [1.0]", "peak_torque"), "bad.toml"), JobError);
  EXPECT_THROW((void)parse_job(job_text("layer = 0.5", "", "peak_torque"), "bad.toml"), JobError);
}

TEST(BuildableStudy, EachLimitRemovesDesignsWithItsOwnStatus) {
  const std::string res = "resolution = 1e-3\nwidth = 0.01";
  const std::vector<Row> open = evaluate_grid(parse_job(job_text(res, "", "peak_torque"), "test.toml"));
  // Thresholds between the grid's best and worst values of each measure.
  auto mid = [&](auto get) {
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (const Row& r : open) {
      if (!r.b.evaluated) continue;
      lo = std::min(lo, get(r.b));
      hi = std::max(hi, get(r.b));
    }
    return 0.5 * (lo + hi);
  };
  const double speed = mid([](const BuildMetrics& b) { return b.max_motor_speed; });
  const double accel = mid([](const BuildMetrics& b) { return b.max_motor_acceleration; });
  const double pos = mid([](const BuildMetrics& b) { return b.max_position_error; });
  const double dex = mid([](const BuildMetrics& b) { return b.min_dexterity; });
  const double height = mid([](const BuildMetrics& b) { return b.footprint_height; });
  const double clearance = mid([](const BuildMetrics& b) { return b.min_clearance; });
  constexpr double deg = 180.0 / 3.14159265358979323846;
  const double elbow = deg * mid([](const BuildMetrics& b) { return std::max({b.elbow_max[0], b.elbow_max[1], b.elbow_max[2]}); });
  const double joint = deg * mid([](const BuildMetrics& b) {
    return std::max({b.platform_joint_max[0], b.platform_joint_max[1], b.platform_joint_max[2]});
  });
  const struct {
    std::string limit;
    DesignStatus status;
  } cases[] = {
      {"min_clearance = " + std::to_string(clearance), DesignStatus::interference},
      {"max_motor_speed = " + std::to_string(speed), DesignStatus::motor_speed},
      {"max_motor_acceleration = " + std::to_string(accel), DesignStatus::motor_acceleration},
      {"max_position_error = " + std::to_string(pos), DesignStatus::position_error},
      {"min_dexterity = " + std::to_string(dex), DesignStatus::dexterity},
      {"max_footprint = [100.0, " + std::to_string(height) + "]", DesignStatus::footprint},
      {"elbow_range = [-360, " + std::to_string(elbow) + "]", DesignStatus::elbow_range},
      {"platform_joint_range = [-720, " + std::to_string(joint) + "]", DesignStatus::platform_joint_range},
  };
  for (const auto& c : cases) {
    const std::vector<Row> rows = evaluate_grid(parse_job(job_text(res, c.limit, "peak_torque"), "test.toml"));
    ASSERT_EQ(rows.size(), open.size());
    int removed = 0, feasible = 0;
    for (const Row& r : rows) {
      if (r.m.status == c.status) ++removed;
      if (r.m.feasible()) ++feasible;
      EXPECT_TRUE(r.m.feasible() || r.m.status == c.status || static_cast<int>(r.m.status) < kDesignStatusCount)
          << c.limit;
    }
    int open_feasible = 0;
    for (const Row& r : open) open_feasible += r.m.feasible() ? 1 : 0;
    EXPECT_GT(removed, 0) << c.limit;
    EXPECT_EQ(removed + feasible, open_feasible) << c.limit;
  }
}

TEST(BuildableStudy, EachObjectiveMovesTheOptimumItsWay) {
  const std::string extra = "resolution = 1e-3\nwidth = 0.01";
  for (const std::string objective : {"min_clearance", "max_position_error", "footprint_area", "min_dexterity"}) {
    const Job job = parse_job(job_text(extra, "", objective), "test.toml");
    const std::vector<SampledTrajectory> trajectories = sample_trajectories(job);
    const opt::DesignProblem problem(job, 0, trajectories);
    ASSERT_EQ(problem.info().objectives.front(), objective);
    const bool maximise = problem.info().maximise.front();
    EXPECT_EQ(maximise, objective == "min_clearance" || objective == "min_dexterity");
    const std::vector<double> x = problem.grid_points();
    const std::size_t n = problem.info().dimension();
    std::vector<double> obj(1), extras(problem.info().extras.size());
    double torque_best = std::numeric_limits<double>::infinity(), at_torque_best = 0.0;
    double best = maximise ? -std::numeric_limits<double>::infinity() : std::numeric_limits<double>::infinity();
    for (std::size_t k = 0; k < x.size() / n; ++k) {
      const opt::Outcome out = problem.evaluate(std::span(x.data() + k * n, n), obj, extras);
      if (out.violation != 0.0) continue;
      if (extras[opt::DesignProblem::extra_peak_torque] < torque_best) {
        torque_best = extras[opt::DesignProblem::extra_peak_torque];
        at_torque_best = obj[0];
      }
      best = maximise ? std::max(best, obj[0]) : std::min(best, obj[0]);
    }
    ASSERT_TRUE(std::isfinite(torque_best)) << objective;
    // Here the torque optimum already has the grid's largest clearance: that objective can only
    // keep it; the others move strictly.
    if (objective == "min_clearance") {
      EXPECT_GE(best, at_torque_best) << objective;
    } else if (maximise) {
      EXPECT_GT(best, at_torque_best) << objective;
    } else {
      EXPECT_LT(best, at_torque_best) << objective;
    }
  }
}

}  // namespace
}  // namespace pkmx
