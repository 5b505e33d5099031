#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <string>
#include <string_view>

#include "job/job.hpp"

namespace pkmx {
namespace {

// The smallest job the schema accepts; error tests mutate it one key at a time so that each one
// exercises exactly the rule it names.
constexpr std::string_view kMinimal = R"(
[design]
base = [[0.0, 1.33], [1.15, -0.67], [-1.15, -0.67]]
rail = [[1.0, 0.0], [-0.5, 0.866], [-0.5, -0.866]]
crank_length = 1.0
coupler_length = 1.0

[design.platform]
radius = 0.2

[[trajectory]]
name = "line"
start = [-0.15, -0.10, 0.0]
end = [0.15, 0.10, 0.39]
duration = 1.0
)";

constexpr std::string_view kStudy = R"(
[[study]]
name = "sweep"
active = [1, 2, 3]
offsets = { min = -0.5, max = 0.5, step = 0.1 }
)";

// Every section and most optional keys, with per-leg arrays where the schema allows them.
constexpr std::string_view kComplete = R"(
[design]
base = [[0.0, 1.33], [1.15, -0.67], [-1.15, -0.67]]
rail = [[2.0, 0.0], [-0.5, 0.866], [0, -3]]
offset = [0.1, 0.0, -0.25]
stroke = [1.0, 1.0, 0.5]
crank_length = [1.0, 1.2, 0.8]
coupler_length = 0.9
mode = "+-+"
gravity = [0.0, -9.81]
characteristic_length = 0.25

[design.platform]
radius = 0.2
angles_deg = [0, 120, 240]
mass = 0.4
inertia = 0.004

[design.crank]
mass = [0.3, 0.6, 1.2]
com = 0.4
rotor_inertia = 1e-5

[design.coupler]
mass = 0.5
com = [0.5, 0.25, 1]
inertia = [0.01, "bar", 0.02]

[[trajectory]]
name = "line"
start = [-0.15, -0.10, 0.0]
end = [0.15, 0.10, 0.39]
duration = 1.0
rate = 500

[[trajectory]]
name = "corner"
profile = "trapezoidal"
ramp = 0.2
waypoints = [[0, 0, 0], [0.1, 0, 0], [0.1, 0.1, 0.2]]
peak_linear_acceleration = 4.0
peak_angular_acceleration = 5

[[trajectory]]
name = "timed"
profile = "cycloidal"
waypoints = [[0, 0, 0], [0.1, 0, 0], [0.1, 0.1, 0.2]]
duration = [0.5, 0.75]

[[trajectory]]
name = "recorded"
csv = "data/path.csv"
window = 7

[[study]]
name = "3(P)RRR"
active = [1, 3]
offsets = { min = -0.25, max = 0.25, step = 0.05 }
modes = "all"
reference_max_torque = 10.55
[study.limits]
min_type1_margin = 0.01
max_torque = 100

[[study]]
name = "explicit"
active = [2]
offsets = [[-0.2, 0.0, 0.3]]
modes = ["+++", "---"]
trajectories = ["corner", "line"]
crank_length = { min = 0.8, max = 1.2, step = 0.1 }
coupler_length = [1.0, [0.9, 1.1], { min = 0.5, max = 0.7, step = 0.1 }]
platform_radius = [0.15, 0.2]

[output]
best_k = 3
torque_series = true
singularity_fields = true
field_phi = [0.0, 0.5]
field_resolution = 51
field_half_width = 1.0
)";

// Replaces the one occurrence of `from`; a test whose anchor text went missing must fail, not
// silently test the unmodified job.
std::string with(std::string_view text, std::string_view from, std::string_view to) {
  std::string out(text);
  const auto pos = out.find(from);
  if (pos == std::string::npos || out.find(from, pos + 1) != std::string::npos) {
    ADD_FAILURE() << "anchor not found exactly once: " << from;
    return out;
  }
  out.replace(pos, from.size(), to);
  return out;
}

std::string minimal_with(std::string_view from, std::string_view to) { return with(kMinimal, from, to); }

std::string with_study(std::string_view study) { return std::string(kMinimal) + std::string(study); }

/// Asserts parse_job throws a one-line JobError naming test.toml, `key` and "expected".
void expect_job_error(const std::string& text, const std::string& key, std::string_view also = "") {
  SCOPED_TRACE("key " + key);
  try {
    parse_job(text, "test.toml");
    ADD_FAILURE() << "no JobError thrown";
  } catch (const JobError& error) {
    const std::string what = error.what();
    EXPECT_EQ(what.find('\n'), std::string::npos) << what;
    EXPECT_EQ(what.rfind("test.toml: ", 0), 0U) << what;
    EXPECT_NE(what.find("key '" + key + "'"), std::string::npos) << what;
    EXPECT_NE(what.find("expected"), std::string::npos) << what;
    EXPECT_EQ(error.key(), key);
    EXPECT_EQ(error.file(), "test.toml");
    if (!also.empty()) {
      EXPECT_NE(what.find(also), std::string::npos) << what;
    }
  }
}

// ---- valid input -------------------------------------------------------------------------------

TEST(ParseJob, MinimalJobGetsTheDocumentedDefaults) {
  const Job job = parse_job(std::string(kMinimal), "test.toml");
  EXPECT_EQ(job.file, "test.toml");
  EXPECT_EQ(job.text, kMinimal);
  for (const Leg& leg : job.design.legs) {
    EXPECT_EQ(leg.offset, 0.0);
    EXPECT_EQ(leg.stroke, 1.0);
    EXPECT_EQ(leg.crank.mass, 0.0);
    EXPECT_EQ(leg.crank.com, 0.5);
    EXPECT_EQ(leg.crank.inertia, 0.0);
    EXPECT_EQ(leg.rotor_inertia, 0.0);
    EXPECT_NEAR(leg.rail.norm(), 1.0, 1e-15);
    EXPECT_NEAR(leg.platform_joint.norm(), 0.2, 1e-15);
  }
  ASSERT_EQ(job.modes.size(), 1U);
  EXPECT_EQ(job.modes[0].to_string(), "+++");
  EXPECT_FALSE(job.all_modes);
  EXPECT_EQ(job.design.gravity, Vec2::Zero());
  EXPECT_NEAR(job.design.characteristic_length, 0.2, 1e-15);
  ASSERT_TRUE(job.platform.radius.has_value());
  EXPECT_EQ(job.platform.angles_deg, (std::array<double, 3>{90.0, 210.0, 330.0}));
  ASSERT_EQ(job.trajectories.size(), 1U);
  EXPECT_EQ(job.trajectories[0].kind, TrajectorySpec::Kind::line);
  EXPECT_EQ(job.trajectories[0].profile, Profile::quintic);
  EXPECT_EQ(job.trajectories[0].rate, 1000.0);
  EXPECT_TRUE(job.studies.empty());
  EXPECT_EQ(job.output.best_k, 1);
  EXPECT_FALSE(job.output.torque_series);
  EXPECT_FALSE(job.output.singularity_fields);
  EXPECT_EQ(job.output.field_phi, std::vector<double>{0.0});
  EXPECT_EQ(job.output.field_resolution, 101);
  EXPECT_EQ(job.output.field_half_width, 1.5);
}

TEST(ParseJob, CompleteJobFillsTheDesign) {
  const Job job = parse_job(std::string(kComplete), "test.toml");
  const Design& d = job.design;

  EXPECT_EQ(d.legs[1].base0, Vec2(1.15, -0.67));
  // Rails are normalised on read.
  EXPECT_EQ(d.legs[0].rail, Vec2(1.0, 0.0));
  EXPECT_EQ(d.legs[2].rail, Vec2(0.0, -1.0));
  EXPECT_NEAR(d.legs[1].rail.norm(), 1.0, 1e-15);
  EXPECT_NEAR(d.legs[1].rail.x() / d.legs[1].rail.y(), -0.5 / 0.866, 1e-15);

  // Per-leg arrays go leg by leg; scalars apply to all three.
  EXPECT_EQ(d.legs[0].offset, 0.1);
  EXPECT_EQ(d.legs[2].offset, -0.25);
  EXPECT_EQ(d.legs[2].stroke, 0.5);
  EXPECT_EQ(d.legs[1].crank_length, 1.2);
  EXPECT_EQ(d.legs[2].crank_length, 0.8);
  for (const Leg& leg : d.legs) EXPECT_EQ(leg.coupler_length, 0.9);

  // "bar" (the default) is m l^2 / 12 with that leg's own mass and length.
  EXPECT_DOUBLE_EQ(d.legs[0].crank.inertia, 0.3 * 1.0 * 1.0 / 12.0);
  EXPECT_DOUBLE_EQ(d.legs[1].crank.inertia, 0.6 * 1.2 * 1.2 / 12.0);
  EXPECT_DOUBLE_EQ(d.legs[2].crank.inertia, 1.2 * 0.8 * 0.8 / 12.0);
  EXPECT_EQ(d.legs[2].crank.mass, 1.2);
  EXPECT_EQ(d.legs[1].crank.com, 0.4);
  EXPECT_EQ(d.legs[0].rotor_inertia, 1e-5);
  EXPECT_EQ(d.legs[0].coupler.inertia, 0.01);
  EXPECT_DOUBLE_EQ(d.legs[1].coupler.inertia, 0.5 * 0.9 * 0.9 / 12.0);
  EXPECT_EQ(d.legs[2].coupler.inertia, 0.02);
  // Studies that sweep lengths need to know which inertias follow the length.
  EXPECT_EQ(job.crank_bar_inertia, (std::array<bool, 3>{true, true, true}));
  EXPECT_EQ(job.coupler_bar_inertia, (std::array<bool, 3>{false, true, false}));
  EXPECT_EQ(d.legs[1].coupler.com, 0.25);
  EXPECT_EQ(d.legs[2].coupler.com, 1.0);

  EXPECT_EQ(d.platform.mass, 0.4);
  EXPECT_EQ(d.platform.inertia, 0.004);
  EXPECT_EQ(d.gravity, Vec2(0.0, -9.81));
  EXPECT_EQ(d.characteristic_length, 0.25);

  ASSERT_TRUE(job.platform.radius.has_value());
  EXPECT_EQ(*job.platform.radius, 0.2);
  EXPECT_EQ(job.platform.angles_deg[1], 120.0);
  const double a = 120.0 * std::numbers::pi / 180.0;
  EXPECT_NEAR(d.legs[1].platform_joint.x(), 0.2 * std::cos(a), 1e-15);
  EXPECT_NEAR(d.legs[1].platform_joint.y(), 0.2 * std::sin(a), 1e-15);
  EXPECT_EQ(job.platform.joints[1], d.legs[1].platform_joint);

  ASSERT_EQ(job.modes.size(), 1U);
  EXPECT_EQ(job.modes[0].to_string(), "+-+");
  EXPECT_FALSE(job.all_modes);
}

TEST(ParseJob, CompleteJobFillsTrajectories) {
  const Job job = parse_job(std::string(kComplete), "/jobs/study/test.toml");
  ASSERT_EQ(job.trajectories.size(), 4U);

  const TrajectorySpec& line = job.trajectories[0];
  EXPECT_EQ(line.name, "line");
  EXPECT_EQ(line.kind, TrajectorySpec::Kind::line);
  ASSERT_EQ(line.waypoints.size(), 2U);
  EXPECT_EQ(line.waypoints[1], Pose(0.15, 0.10, 0.39));
  ASSERT_EQ(line.timings.size(), 1U);
  EXPECT_EQ(line.timings[0].duration, 1.0);
  EXPECT_FALSE(line.timings[0].peak_linear_acceleration.has_value());
  EXPECT_EQ(line.rate, 500.0);

  const TrajectorySpec& corner = job.trajectories[1];
  EXPECT_EQ(corner.kind, TrajectorySpec::Kind::waypoints);
  EXPECT_EQ(corner.profile, Profile::trapezoidal);
  EXPECT_EQ(corner.ramp, 0.2);
  ASSERT_EQ(corner.waypoints.size(), 3U);
  EXPECT_EQ(corner.waypoints[2], Pose(0.1, 0.1, 0.2));
  ASSERT_EQ(corner.timings.size(), 1U);
  EXPECT_FALSE(corner.timings[0].duration.has_value());
  EXPECT_EQ(corner.timings[0].peak_linear_acceleration, 4.0);
  EXPECT_EQ(corner.timings[0].peak_angular_acceleration, 5.0);

  const TrajectorySpec& timed = job.trajectories[2];
  EXPECT_EQ(timed.profile, Profile::cycloidal);
  ASSERT_EQ(timed.timings.size(), 2U);
  EXPECT_EQ(timed.timings[0].duration, 0.5);
  EXPECT_EQ(timed.timings[1].duration, 0.75);

  const TrajectorySpec& recorded = job.trajectories[3];
  EXPECT_EQ(recorded.kind, TrajectorySpec::Kind::csv);
  EXPECT_EQ(recorded.csv, std::filesystem::path("/jobs/study/data/path.csv"));
  EXPECT_EQ(recorded.window, 7);
}

TEST(ParseJob, CompleteJobFillsStudiesAndOutput) {
  const Job job = parse_job(std::string(kComplete), "test.toml");
  ASSERT_EQ(job.studies.size(), 2U);

  const StudySpec& first = job.studies[0];
  EXPECT_EQ(first.name, "3(P)RRR");
  EXPECT_EQ(first.active, (std::vector<int>{0, 2}));
  EXPECT_EQ(first.offsets[0].size(), 11U);
  EXPECT_EQ(first.offsets[2], first.offsets[0]);
  EXPECT_EQ(first.offsets[0].front(), -0.25);
  EXPECT_EQ(first.offsets[0].back(), 0.25);
  EXPECT_EQ(first.offsets[1], Grid{0.0});  // inactive: the design offset
  EXPECT_EQ(first.modes.size(), 8U);
  EXPECT_EQ(first.trajectories, (std::vector<int>{0, 1, 2, 3}));
  // Default lengths: the design's, per leg.
  EXPECT_FALSE(first.crank_shared);
  EXPECT_EQ(first.crank_length[1], Grid{1.2});
  EXPECT_EQ(first.coupler_length[2], Grid{0.9});
  EXPECT_TRUE(first.platform_radius.empty());
  EXPECT_EQ(first.reference_max_torque, 10.55);
  EXPECT_EQ(first.limits.min_type1_margin, 0.01);
  EXPECT_EQ(first.limits.min_type2_margin, 0.0);
  EXPECT_EQ(first.limits.max_torque, 100.0);

  const StudySpec& second = job.studies[1];
  EXPECT_EQ(second.active, std::vector<int>{1});
  EXPECT_EQ(second.offsets[1], (Grid{-0.2, 0.0, 0.3}));
  EXPECT_EQ(second.offsets[0], Grid{0.1});
  EXPECT_EQ(second.offsets[2], Grid{-0.25});
  ASSERT_EQ(second.modes.size(), 2U);
  EXPECT_EQ(second.modes[1].to_string(), "---");
  EXPECT_EQ(second.trajectories, (std::vector<int>{1, 0}));
  EXPECT_TRUE(second.crank_shared);
  ASSERT_EQ(second.crank_length[0].size(), 5U);
  EXPECT_EQ(second.crank_length[0].back(), 1.2);
  EXPECT_EQ(second.crank_length[2], second.crank_length[0]);
  EXPECT_FALSE(second.coupler_shared);
  EXPECT_EQ(second.coupler_length[0], Grid{1.0});
  EXPECT_EQ(second.coupler_length[1], (Grid{0.9, 1.1}));
  ASSERT_EQ(second.coupler_length[2].size(), 3U);
  EXPECT_EQ(second.coupler_length[2][1], 0.5 + 0.1);
  EXPECT_EQ(second.platform_radius, (Grid{0.15, 0.2}));
  EXPECT_FALSE(second.reference_max_torque.has_value());
  EXPECT_TRUE(std::isinf(second.limits.max_torque));

  EXPECT_EQ(job.output.best_k, 3);
  EXPECT_TRUE(job.output.torque_series);
  EXPECT_TRUE(job.output.singularity_fields);
  EXPECT_EQ(job.output.field_phi, (std::vector<double>{0.0, 0.5}));
  EXPECT_EQ(job.output.field_resolution, 51);
  EXPECT_EQ(job.output.field_half_width, 1.0);
}

TEST(ParseJob, GridExpandsWithoutDrift) {
  const Job job = parse_job(with_study(kStudy), "test.toml");
  const Grid& grid = job.studies.at(0).offsets[0];
  ASSERT_EQ(grid.size(), 11U);
  for (std::size_t k = 0; k + 1 < grid.size(); ++k) EXPECT_EQ(grid[k], -0.5 + static_cast<double>(k) * 0.1) << k;
  EXPECT_EQ(grid.back(), 0.5);  // -0.5 + 10 * 0.1 is 0.5000000000000001 in doubles
  EXPECT_EQ(job.studies[0].offsets[1], grid);
  EXPECT_EQ(job.studies[0].offsets[2], grid);
}

TEST(ParseJob, ModeAllGivesEveryMode) {
  const Job job = parse_job(minimal_with("coupler_length = 1.0", "coupler_length = 1.0\nmode = \"all\""), "test.toml");
  EXPECT_TRUE(job.all_modes);
  ASSERT_EQ(job.modes.size(), 8U);
  const auto all = all_working_modes();
  EXPECT_TRUE(std::equal(all.begin(), all.end(), job.modes.begin()));
}

TEST(ParseJob, StudyWithoutModesInheritsTheDesignModes) {
  const std::string all = with(with_study(kStudy), "coupler_length = 1.0", "coupler_length = 1.0\nmode = \"all\"");
  EXPECT_EQ(parse_job(all, "test.toml").studies.at(0).modes.size(), 8U);
  const std::string one = with(with_study(kStudy), "coupler_length = 1.0", "coupler_length = 1.0\nmode = \"-+-\"");
  const auto modes = parse_job(one, "test.toml").studies.at(0).modes;
  ASSERT_EQ(modes.size(), 1U);
  EXPECT_EQ(modes[0].to_string(), "-+-");
}

TEST(ParseJob, InactiveAxesKeepTheDesignOffset) {
  const std::string text = with(with_study(R"(
[[study]]
name = "one axis"
active = [2]
offsets = [{ min = -0.1, max = 0.1, step = 0.1 }]
)"),
                                "crank_length = 1.0", "crank_length = 1.0\noffset = [0.3, -0.2, -0.4]");
  const Job job = parse_job(text, "test.toml");
  const StudySpec& study = job.studies.at(0);
  EXPECT_EQ(study.offsets[0], Grid{0.3});
  EXPECT_EQ(study.offsets[1], (Grid{-0.1, 0.0, 0.1}));
  EXPECT_EQ(study.offsets[2], Grid{-0.4});
}

TEST(ParseJob, EmptyActiveNeedsNoOffsets) {
  const Job job = parse_job(with_study("[[study]]\nname = \"fixed\"\nactive = []\n"), "test.toml");
  EXPECT_TRUE(job.studies.at(0).active.empty());
  for (const Grid& g : job.studies[0].offsets) EXPECT_EQ(g, Grid{0.0});
}

TEST(ParseJob, ExplicitPlatformJoints) {
  const Job job = parse_job(minimal_with("radius = 0.2", "joints = [[0.1, 0.0], [0.0, 0.3], [-0.2, 0.0]]"), "test.toml");
  EXPECT_FALSE(job.platform.radius.has_value());
  EXPECT_EQ(job.design.legs[1].platform_joint, Vec2(0.0, 0.3));
  EXPECT_DOUBLE_EQ(job.design.characteristic_length, (0.1 + 0.3 + 0.2) / 3.0);
}

TEST(ParseJob, JointsAtTheCentreFallBackToUnitCharacteristicLength) {
  const Job job = parse_job(minimal_with("radius = 0.2", "joints = [[0, 0], [0, 0], [0, 0]]"), "test.toml");
  EXPECT_EQ(job.design.characteristic_length, 1.0);
}

TEST(PlatformJoints, FromRadiusAndAngles) {
  const auto joints = platform_joints_from_radius(2.0, {0.0, 90.0, 180.0});
  EXPECT_NEAR(joints[0].x(), 2.0, 1e-15);
  EXPECT_NEAR(joints[0].y(), 0.0, 1e-15);
  EXPECT_NEAR(joints[1].x(), 0.0, 1e-15);
  EXPECT_NEAR(joints[1].y(), 2.0, 1e-15);
  EXPECT_NEAR(joints[2].x(), -2.0, 1e-15);
}

TEST(TrajectorySpec, SamplesALine) {
  const Job job = parse_job(minimal_with("duration = 1.0", "duration = 1.0\nrate = 100"), "test.toml");
  const SampledTrajectory sampled = job.trajectories.at(0).sample();
  EXPECT_EQ(sampled.name, "line");
  EXPECT_EQ(sampled.size(), 101U);
  EXPECT_DOUBLE_EQ(sampled.duration(), 1.0);
  EXPECT_NEAR((sampled.p.back() - Pose(0.15, 0.10, 0.39)).norm(), 0.0, 1e-12);
}

TEST(TrajectorySpec, SamplesWaypointsWithPerSegmentDurations) {
  const Job job = parse_job(std::string(kComplete), "test.toml");
  const SampledTrajectory sampled = job.trajectories.at(2).sample();
  EXPECT_EQ(sampled.name, "timed");
  EXPECT_NEAR(sampled.duration(), 1.25, 1e-12);
  EXPECT_NEAR((sampled.p.back() - Pose(0.1, 0.1, 0.2)).norm(), 0.0, 1e-12);
}

// ---- JobError and load_job --------------------------------------------------------------------

TEST(JobError, MessageFormat) {
  EXPECT_STREQ(JobError("a.toml", "design.base", "an array", "a string").what(),
               "a.toml: key 'design.base': expected an array, got a string");
  EXPECT_STREQ(JobError("a.toml", "x", "a number").what(), "a.toml: key 'x': expected a number");
  EXPECT_STREQ(JobError("a.toml", "", "valid TOML", "junk").what(), "a.toml: expected valid TOML, got junk");
  EXPECT_STREQ(JobError("a.toml", "", "", "cannot read file").what(), "a.toml: cannot read file");
  // File contents never break the message onto a second line.
  EXPECT_STREQ(JobError("a.toml", "k", "x", "\"a\nb\"").what(), "a.toml: key 'k': expected x, got \"a\\nb\"");
}

TEST(LoadJob, MissingFile) {
  const std::filesystem::path file = std::filesystem::temp_directory_path() / "pkmx-no-such-dir" / "missing.toml";
  try {
    load_job(file);
    ADD_FAILURE() << "no JobError thrown";
  } catch (const JobError& error) {
    const std::string what = error.what();
    EXPECT_EQ(what.rfind(file.string() + ": cannot read file", 0), 0U) << what;
    EXPECT_EQ(what.find('\n'), std::string::npos);
    EXPECT_EQ(error.key(), "");
  }
}

TEST(LoadJob, ReadsAFileAndKeepsItsText) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "pkmx-test-load-job";
  std::filesystem::create_directories(dir);
  const std::filesystem::path file = dir / "job.toml";
  std::ofstream(file) << kMinimal << "[[trajectory]]\nname = \"csv\"\ncsv = \"path.csv\"\n";
  const Job job = load_job(file);
  EXPECT_EQ(job.file, file);
  EXPECT_EQ(job.text.substr(0, kMinimal.size()), kMinimal);
  EXPECT_EQ(job.trajectories.at(1).csv, (std::filesystem::absolute(dir) / "path.csv").lexically_normal());
  std::filesystem::remove_all(dir);
}

// ---- malformed input --------------------------------------------------------------------------

TEST(ParseJobErrors, NotToml) {
  try {
    parse_job("[design\nbase = 1\n", "test.toml");
    ADD_FAILURE() << "no JobError thrown";
  } catch (const JobError& error) {
    const std::string what = error.what();
    EXPECT_EQ(what.find('\n'), std::string::npos) << what;
    EXPECT_EQ(what.rfind("test.toml: expected valid TOML, got a syntax error at line 1, column ", 0), 0U) << what;
  }
}

TEST(ParseJobErrors, MissingRequiredKey) {
  expect_job_error(minimal_with("crank_length = 1.0\n", ""), "design.crank_length", "nothing");
  expect_job_error(minimal_with("[design.platform]\nradius = 0.2\n", ""), "design.platform");
  expect_job_error(minimal_with("name = \"line\"\n", ""), "trajectory[0].name");
  expect_job_error(minimal_with("duration = 1.0\n", ""), "trajectory[0]", "duration");
  expect_job_error(std::string(kMinimal.substr(0, kMinimal.find("[[trajectory]]"))), "trajectory");
  expect_job_error(with_study("[[study]]\nname = \"s\"\nactive = [1]\n"), "study[0].offsets");
}

TEST(ParseJobErrors, WrongType) {
  expect_job_error(minimal_with("coupler_length = 1.0", "coupler_length = \"long\""), "design.coupler_length",
                   "expected a positive number or an array of 3 positive numbers, got the string \"long\"");
  expect_job_error(minimal_with("coupler_length = 1.0", "coupler_length = 1.0\n[design.crank]\nmass = \"heavy\""),
                   "design.crank.mass");
  expect_job_error(minimal_with("[[0.0, 1.33],", "[[0.0, true],"), "design.base[0][1]", "got true");
  expect_job_error(minimal_with("duration = 1.0", "duration = 1.0\nrate = [1000]"), "trajectory[0].rate");
  expect_job_error(minimal_with("[[trajectory]]", "[output]\nbest_k = 1.0\n[[trajectory]]"), "output.best_k",
                   "expected an integer from 1 to 10000, got 1.0");
  expect_job_error(with_study("[[study]]\nname = \"s\"\nactive = 1\n"), "study[0].active");
}

TEST(ParseJobErrors, NegativeOrZeroLength) {
  expect_job_error(minimal_with("crank_length = 1.0", "crank_length = -1"), "design.crank_length",
                   "expected a positive number or an array of 3 positive numbers, got -1");
  expect_job_error(minimal_with("coupler_length = 1.0", "coupler_length = [1.0, 0.0, 1.0]"),
                   "design.coupler_length[1]", "got 0.0");
  expect_job_error(with_study(std::string(kStudy) + "crank_length = { min = -0.5, max = 0.5, step = 0.5 }\n"),
                   "study[0].crank_length", "positive");
}

TEST(ParseJobErrors, UnknownKey) {
  expect_job_error("colour = 1\n" + std::string(kMinimal), "colour", "expected one of: design, trajectory, study, output");
  expect_job_error(minimal_with("crank_length = 1.0", "crank_length = 1.0\ncolour = 1"), "design.colour");
  expect_job_error(minimal_with("radius = 0.2", "radius = 0.2\nradius_mm = 200"), "design.platform.radius_mm");
  expect_job_error(minimal_with("duration = 1.0", "duration = 1.0\nspeed = 2"), "trajectory[0].speed");
  expect_job_error(with_study(std::string(kStudy) + "colour = 1\n"), "study[0].colour");
  expect_job_error(with_study(std::string(kStudy) + "[study.limits]\nmax_force = 1\n"), "study[0].limits.max_force",
                   "expected one of: min_type1_margin, min_type2_margin, max_torque");
  expect_job_error(with_study(with(kStudy, "step = 0.1", "step = 0.1, count = 3")), "study[0].offsets.count");
}

TEST(ParseJobErrors, OffsetBeyondStroke) {
  expect_job_error(minimal_with("crank_length = 1.0", "crank_length = 1.0\noffset = [0.0, 0.6, 0.0]"), "design.offset",
                   "axis 2");
  expect_job_error(with_study(with(kStudy, "max = 0.5", "max = 0.6")), "study[0].offsets", "got 0.6");
  expect_job_error(with_study(with(kStudy, "offsets = { min = -0.5, max = 0.5, step = 0.1 }",
                                   "offsets = [[0.0], [0.0], [0.0, 0.7]]")),
                   "study[0].offsets[2]", "axis 3");
}

TEST(ParseJobErrors, UnknownTrajectoryName) {
  expect_job_error(with_study(std::string(kStudy) + "trajectories = [\"line\", \"circle\"]\n"),
                   "study[0].trajectories[1]", "got \"circle\"");
}

TEST(ParseJobErrors, DuplicateNames) {
  const std::string trajectory(kMinimal.substr(kMinimal.find("[[trajectory]]")));
  expect_job_error(std::string(kMinimal) + trajectory, "trajectory[1].name", "\"line\"");
  expect_job_error(with_study(std::string(kStudy) + std::string(kStudy)), "study[1].name", "\"sweep\"");
}

TEST(ParseJobErrors, BadModeString) {
  expect_job_error(minimal_with("coupler_length = 1.0", "coupler_length = 1.0\nmode = \"++x\""), "design.mode",
                   "got \"++x\"");
  expect_job_error(with_study(std::string(kStudy) + "modes = [\"+++\", \"+-\"]\n"), "study[0].modes[1]");
  expect_job_error(with_study(std::string(kStudy) + "modes = [\"+++\", \"+++\"]\n"), "study[0].modes[1]");
  expect_job_error(with_study(std::string(kStudy) + "modes = []\n"), "study[0].modes");
}

TEST(ParseJobErrors, GridThatDoesNotLandOnMax) {
  expect_job_error(with_study(with(kStudy, "step = 0.1", "step = 0.3")), "study[0].offsets",
                   "expected max - min to be a whole number of steps");
  expect_job_error(with_study(with(kStudy, "step = 0.1", "step = 0")), "study[0].offsets.step");
  expect_job_error(with_study(with(kStudy, "min = -0.5", "min = 0.6")), "study[0].offsets.max");
  expect_job_error(with_study(with(kStudy, "step = 0.1", "step = 1e-9")), "study[0].offsets", "at most");
}

TEST(ParseJobErrors, DurationTogetherWithPeak) {
  expect_job_error(minimal_with("duration = 1.0", "duration = 1.0\npeak_angular_acceleration = 5.0"),
                   "trajectory[0].duration", "expected either duration or peak accelerations");
}

TEST(ParseJobErrors, OtherRules) {
  // Platform: exactly one of radius / joints.
  expect_job_error(minimal_with("radius = 0.2", "radius = 0.2\njoints = [[0, 0], [0, 0], [0, 0]]"), "design.platform",
                   "got both");
  expect_job_error(minimal_with("[1.0, 0.0], [-0.5", "[1.0, 0.0], [0.0, 0.0], [-0.5"), "design.rail",
                   "an array of 3");
  expect_job_error(minimal_with("[-0.5, 0.866]", "[0, 0]"), "design.rail[1]", "non-zero");
  expect_job_error(minimal_with("duration = 1.0", "duration = 1.0\nramp = 0.1"), "trajectory[0].ramp", "trapezoidal");
  expect_job_error(minimal_with("duration = 1.0", "duration = 1.0\ncsv = \"x.csv\""), "trajectory[0]",
                   "exactly one of");
  // A peak alone cannot time a segment that does not move along that peak's axes.
  expect_job_error(minimal_with("end = [0.15, 0.10, 0.39]\nduration = 1.0",
                                "end = [0.15, 0.10, 0.0]\npeak_angular_acceleration = 5.0"),
                   "trajectory[0]", "segment 1");
  expect_job_error(with_study(with(kStudy, "name = \"sweep\"", "name = \"a/b\"")), "study[0].name");
  expect_job_error(with_study(with(kStudy, "active = [1, 2, 3]", "active = [1, 4]")), "study[0].active[1]");
  expect_job_error(with_study(with(kStudy, "active = [1, 2, 3]", "active = [1, 1]")), "study[0].active[1]");
  expect_job_error(with_study(std::string(kStudy) + "[study.limits]\nmin_type2_margin = 1.5\n"),
                   "study[0].limits.min_type2_margin", "got 1.5");
}

// ---- [study.optimise] ----------------------------------------------------------------------------

std::string with_optimise(const std::string& body) {
  return with_study(std::string(kStudy) + "[study.optimise]\n" + body);
}

TEST(ParseOptimise, DefaultsAndKeys) {
  const Job none = parse_job(with_study(std::string(kStudy)), "test.toml");
  EXPECT_FALSE(none.studies[0].optimise);
  const Job job = parse_job(with_optimise("variables = [\"offsets\", \"crank_length\"]\n"
                                          "crank_length = { min = 0.8, max = 1.2, per_leg = true }\n"
                                          "objectives = [\"peak_torque\", \"workspace_area\"]\n"
                                          "population = 24\nbudget = 500\nseed = 9\nstart = \"random\"\nrestarts = 3\n"),
                            "test.toml");
  const OptimiseSpec& o = *job.studies[0].optimise;
  EXPECT_TRUE(o.offsets);
  EXPECT_TRUE(o.crank_length);
  EXPECT_TRUE(o.crank_per_leg);
  EXPECT_FALSE(o.coupler_length);
  EXPECT_EQ(o.crank_bounds.min, 0.8);
  EXPECT_EQ(o.crank_bounds.max, 1.2);
  ASSERT_EQ(o.objectives.size(), 2u);
  EXPECT_EQ(o.objectives[1], OptimiseObjective::workspace_area);
  EXPECT_EQ(o.algorithm, OptimiseAlgorithm::nsga2);  // the default for fronts
  EXPECT_EQ(o.population, 24);
  EXPECT_EQ(o.budget, 500u);
  EXPECT_EQ(o.seed, 9u);
  EXPECT_FALSE(o.grid_start);
  EXPECT_EQ(o.restarts, 3);
  const Job single = parse_job(with_optimise("variables = [\"offsets\"]\n"), "test.toml");
  EXPECT_EQ(single.studies[0].optimise->algorithm, OptimiseAlgorithm::cmaes);
  EXPECT_EQ(single.studies[0].optimise->objectives, std::vector<OptimiseObjective>{OptimiseObjective::peak_torque});
  EXPECT_TRUE(single.studies[0].optimise->grid_start);
}

TEST(ParseOptimise, BadKeysGiveOneLineErrors) {
  const std::string k = "study[0].optimise";
  expect_job_error(with_optimise("variables = [\"offsets\"]\ncolour = 1\n"), k + ".colour", "expected one of: variables");
  expect_job_error(with_optimise("algorithm = \"cmaes\"\n"), k + ".variables", "nothing");
  expect_job_error(with_optimise("variables = []\n"), k + ".variables");
  expect_job_error(with_optimise("variables = [\"offset\"]\n"), k + ".variables[0]", "got \"offset\"");
  expect_job_error(with_optimise("variables = [\"offsets\", \"offsets\"]\n"), k + ".variables[1]", "not already listed");
  expect_job_error(with_optimise("variables = [\"offsets\", \"crank_length\"]\n"), k + ".crank_length", "nothing");
  expect_job_error(with_optimise("variables = [\"offsets\"]\ncrank_length = { min = 0.8, max = 1.2 }\n"),
                   k + ".crank_length", "only when variables lists crank_length");
  expect_job_error(with_optimise("variables = [\"offsets\", \"crank_length\"]\ncrank_length = { min = 1.2, max = 0.8 }\n"),
                   k + ".crank_length.max", "above min");
  expect_job_error(with_optimise("variables = [\"crank_length\"]\ncrank_length = { min = 0.8, max = 1.2 }\n"),
                   k + ".variables", "includes offsets");
  expect_job_error(with_optimise("variables = [\"offsets\"]\nobjectives = [\"speed\"]\n"), k + ".objectives[0]",
                   "got \"speed\"");
  expect_job_error(with_optimise("variables = [\"offsets\"]\nalgorithm = \"nsga2\"\n"), k + ".algorithm", "one objective");
  expect_job_error(with_optimise("variables = [\"offsets\"]\nobjectives = [\"peak_torque\", \"rms_torque\"]\n"
                                 "algorithm = \"cmaes\"\n"),
                   k + ".algorithm", "Pareto front");
  expect_job_error(with_optimise("variables = [\"offsets\"]\nalgorithm = \"simplex\"\n"), k + ".algorithm");
  expect_job_error(with_optimise("variables = [\"offsets\"]\npopulation = 3\n"), k + ".population", "from 5");
  expect_job_error(with_optimise("variables = [\"offsets\"]\nobjectives = [\"peak_torque\", \"rms_torque\"]\n"
                                 "population = 10\n"),
                   k + ".population", "multiple of 4");
  expect_job_error(with_optimise("variables = [\"offsets\"]\ngenerations = 0\n"), k + ".generations");
  expect_job_error(with_optimise("variables = [\"offsets\"]\nbudget = -1\n"), k + ".budget");
  expect_job_error(with_optimise("variables = [\"offsets\"]\nseed = 1.5\n"), k + ".seed");
  expect_job_error(with_optimise("variables = [\"offsets\"]\nstart = \"best\"\n"), k + ".start", "got \"best\"");
  expect_job_error(with_optimise("variables = [\"offsets\"]\nstart = \"random\"\nstart_designs = 2\n"),
                   k + ".start_designs");
  expect_job_error(with_study("[[study]]\nname = \"s\"\nactive = []\n[study.optimise]\nvariables = [\"offsets\"]\n"),
                   "study[0].optimise.variables", "active axes");
  expect_job_error(with_study("[[study]]\nname = \"s\"\nactive = [1]\noffsets = { min = -0.5, max = 0.5, step = 0.5 }\n"
                              "optimise = 3\n"),
                   "study[0].optimise", "a [study.optimise] table");
}

// ---- strategy = "online", [study.online] ---------------------------------------------------------

std::string with_online(const std::string& online, const std::string& study_extra = "strategy = \"online\"\n",
                        bool optimise = true) {
  return with_study(std::string(kStudy) + study_extra + (optimise ? "[study.optimise]\nvariables = [\"offsets\"]\n" : "") +
                    "[study.online]\n" + online);
}

TEST(ParseOnline, DefaultsAndKeys) {
  const Job offline = parse_job(with_study(std::string(kStudy)), "test.toml");
  EXPECT_EQ(offline.studies[0].strategy, StudyStrategy::offline);
  EXPECT_FALSE(offline.studies[0].online);
  const Job job = parse_job(with_online("max_axis_speed = 2.0\nmax_axis_acceleration = 20.0\n"), "test.toml");
  EXPECT_EQ(job.studies[0].strategy, StudyStrategy::online);
  ASSERT_TRUE(job.studies[0].online);
  const OnlineSpec& o = *job.studies[0].online;
  EXPECT_EQ(o.knots, 6);
  EXPECT_EQ(o.max_axis_speed, 2.0);
  EXPECT_EQ(o.max_axis_acceleration, 20.0);
  EXPECT_FALSE(o.max_axis_force);
  EXPECT_EQ(o.force_weight, 0.0);
  const Job full = parse_job(with_online("knots = 4\nmax_axis_speed = 1.5\nmax_axis_acceleration = 10\n"
                                         "max_axis_force = 80\nforce_weight = 0.01\n"),
                             "test.toml");
  const OnlineSpec& f = *full.studies[0].online;
  EXPECT_EQ(f.knots, 4);
  EXPECT_EQ(f.max_axis_force, 80.0);
  EXPECT_EQ(f.force_weight, 0.01);
  const Job explicit_offline = parse_job(with_study(std::string(kStudy) + "strategy = \"offline\"\n"), "test.toml");
  EXPECT_EQ(explicit_offline.studies[0].strategy, StudyStrategy::offline);
  EXPECT_STREQ(to_string(StudyStrategy::online), "online");
}

TEST(ParseOnline, BadKeysGiveOneLineErrors) {
  const std::string k = "study[0].online";
  const std::string limits = "max_axis_speed = 2.0\nmax_axis_acceleration = 20.0\n";
  expect_job_error(with_online(limits + "colour = 1\n"), k + ".colour", "expected one of: knots");
  expect_job_error(with_online(limits + "knots = 3\n"), k + ".knots", "from 4 to 64");
  expect_job_error(with_online(limits + "knots = 65\n"), k + ".knots", "from 4 to 64");
  expect_job_error(with_online(limits + "knots = 5.5\n"), k + ".knots");
  expect_job_error(with_online("max_axis_acceleration = 20.0\n"), k + ".max_axis_speed", "nothing");
  expect_job_error(with_online("max_axis_speed = 2.0\n"), k + ".max_axis_acceleration", "nothing");
  expect_job_error(with_online("max_axis_speed = 0\nmax_axis_acceleration = 20.0\n"), k + ".max_axis_speed", "positive");
  expect_job_error(with_online(limits + "max_axis_force = -1\n"), k + ".max_axis_force", "positive");
  expect_job_error(with_online(limits + "force_weight = -0.1\n"), k + ".force_weight", ">= 0");
  expect_job_error(with_online(limits, "strategy = \"fast\"\n"), "study[0].strategy", "got \"fast\"");
  expect_job_error(with_online(limits, "strategy = 1\n"), "study[0].strategy");
  // [study.online] only with strategy = "online".
  expect_job_error(with_online(limits, ""), k, "only with strategy");
  expect_job_error(with_online(limits, "strategy = \"offline\"\n"), k, "only with strategy");
  // An online study needs [study.online], [study.optimise] and an active axis.
  expect_job_error(with_study(std::string(kStudy) + "strategy = \"online\"\n[study.optimise]\nvariables = [\"offsets\"]\n"),
                   k, "[study.online]");
  expect_job_error(with_online(limits, "strategy = \"online\"\n", false), "study[0].optimise", "[study.optimise]");
  expect_job_error(with_study("[[study]]\nname = \"fixed\"\nactive = []\nstrategy = \"online\"\n[study.online]\n" + limits),
                   "study[0].active", "at least one active axis");
}

TEST(ParseJob, CarriageMassScalarOrPerAxis) {
  const Job none = parse_job(std::string(kMinimal), "test.toml");
  for (const Leg& leg : none.design.legs) EXPECT_EQ(leg.carriage_mass, 0.0);
  const Job one = parse_job(minimal_with("coupler_length = 1.0", "coupler_length = 1.0\n[design.carriage]\nmass = 0.4"),
                            "test.toml");
  for (const Leg& leg : one.design.legs) EXPECT_EQ(leg.carriage_mass, 0.4);
  const Job each = parse_job(
      minimal_with("coupler_length = 1.0", "coupler_length = 1.0\n[design.carriage]\nmass = [0.1, 0.2, 0.3]"),
      "test.toml");
  EXPECT_EQ(each.design.legs[0].carriage_mass, 0.1);
  EXPECT_EQ(each.design.legs[1].carriage_mass, 0.2);
  EXPECT_EQ(each.design.legs[2].carriage_mass, 0.3);
}

TEST(ParseJobErrors, CarriageMass) {
  expect_job_error(minimal_with("coupler_length = 1.0", "coupler_length = 1.0\n[design.carriage]\nmass = -0.4"),
                   "design.carriage.mass", "got -0.4");
  expect_job_error(minimal_with("coupler_length = 1.0", "coupler_length = 1.0\n[design.carriage]\nmass = [0.4, 0.4]"),
                   "design.carriage.mass");
  expect_job_error(minimal_with("coupler_length = 1.0", "coupler_length = 1.0\n[design.carriage]\nweight = 0.4"),
                   "design.carriage.weight", "expected one of: mass");
  expect_job_error(minimal_with("coupler_length = 1.0", "coupler_length = 1.0\ncarriage = 0.4"), "design.carriage");
}

}  // namespace
}  // namespace pkmx

namespace pkmx {
namespace {

// Values that make the work absurd (jobs/README.md, Limits) are refused with the key named.
TEST(ParseJobLimits, AbsurdValuesAreRefusedAtTheirKey) {
  expect_job_error(minimal_with("duration = 1.0", "duration = 1.0\nrate = 1e308"), "trajectory[0].rate", "1e+308");
  expect_job_error(minimal_with("duration = 1.0", "duration = 1.0\nrate = 2e6"), "trajectory[0].rate", "up to 1e6");
  expect_job_error(minimal_with("duration = 1.0", "duration = 2000.0\nrate = 1000"), "trajectory[0].rate",
                   "at most 1e6 samples");
  expect_job_error(minimal_with("duration = 1.0", "peak_linear_acceleration = 1e-320"),
                   "trajectory[0].peak_linear_acceleration", "not denormal");
  expect_job_error(minimal_with("duration = 1.0", "peak_linear_acceleration = 1e-12"),
                   "trajectory[0].peak_linear_acceleration", "at most 1e6 s");
  expect_job_error(minimal_with("duration = 1.0", "duration = 1e-7"), "trajectory[0].duration", "1e-6 s");
  expect_job_error(minimal_with("duration = 1.0", "duration = 2e9"), "trajectory[0].duration", "magnitude");
  expect_job_error(minimal_with("crank_length = 1.0", "crank_length = 4e-310"), "design.crank_length", "denormal");
  expect_job_error(minimal_with("radius = 0.2", "radius = 1e12"), "design.platform.radius", "magnitude");
  expect_job_error(with_study("[[study]]\nname = \"s\"\nactive = [1, 2, 3]\n"
                              "offsets = { min = -0.5, max = 0.5, step = 1e-4 }\n"),
                   "study[0]", "at most 1e12 design points");
  expect_job_error(minimal_with("[[trajectory]]", "[output]\nbest_k = 100\nsingularity_fields = true\n"
                                                  "field_resolution = 2000\n[[trajectory]]"),
                   "output", "at most 1e8");
  // Within the bounds, large but sane values still parse.
  EXPECT_NO_THROW(parse_job(minimal_with("duration = 1.0", "duration = 900.0\nrate = 1000"), "test.toml"));
  EXPECT_NO_THROW(parse_job(minimal_with("duration = 1.0", "peak_linear_acceleration = 1e-3"), "test.toml"));
}

}  // namespace
}  // namespace pkmx
