/// @file test_export_unit.cpp
/// Unit tests of the machine-config emitter: SHA-256 against FIPS 180-2, angle unwrapping,
/// number formatting, the [machine] section, the joint trajectory and its verification, the
/// limit refusals, and one export written and checked through the library (the CLI and the
/// independent Python round trip are in test_export.py).
#include <gtest/gtest.h>
#include <unistd.h>

#include <charconv>
#include <cmath>
#include <filesystem>
#include <numbers>
#include <random>

#include "../support/route_bits.hpp"
#include "core/axis_path.hpp"
#include "core/kinematics.hpp"
#include "engine/explore.hpp"
#include "engine/sweep.hpp"
#include "export/export.hpp"
#include "export/files.hpp"
#include "export/machine_limits.hpp"
#include "export/sha256.hpp"
#include "job/job.hpp"
#include "storage/results.hpp"

namespace pkmx {
namespace {

namespace fs = std::filesystem;
constexpr double kPi = std::numbers::pi;
const std::string kJob = std::string(PKMX_SOURCE_DIR) + "/tests/export/small_job.toml";

// ---- SHA-256 ----------------------------------------------------------------------------------

// FIPS 180-2, Appendix B.1 to B.3.
TEST(ExportSha256, Fips180_2Vectors) {
  EXPECT_EQ(sha256_hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(sha256_hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  const std::string million(1000000, 'a');
  EXPECT_EQ(sha256_hex(million), "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

TEST(ExportSha256, MillionAInOddChunks) {
  Sha256 h;
  const std::string chunk(997, 'a');
  std::size_t left = 1000000;
  while (left > 0) {
    const std::size_t n = std::min(left, chunk.size());
    h.update(chunk.data(), n);
    left -= n;
  }
  EXPECT_EQ(h.hex_digest(), "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

// Padding boundaries (55/56 bytes: the length still fits in the block or not; 64: a whole block).
// Reference digests from Python's hashlib.
TEST(ExportSha256, PaddingBoundaries) {
  EXPECT_EQ(sha256_hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  const std::pair<std::size_t, const char*> cases[] = {
      {55, "9f4390f8d30c2dd92ec9f095b65e2b9ae9b0a925a5258e241c9f1e910f734318"},
      {56, "b35439a4ac6f0948b6d6f9e3c6af0f5f590ce20f1bde7090ef7970686ec6738a"},
      {63, "7d3e74a05d7db15bce4ad9ec0658ea98e3f06eeecf16b4c6fff2da457ddc2f34"},
      {64, "ffe054fe7ae0cb6dc65c3af9b61d5209f439851db43d0ba5997337df154668eb"},
      {65, "635361c48bb9eab14198e76ea8ab7f1a41685d6ad62aa9146d301d4f17eb0ae0"},
      {119, "31eba51c313a5c08226adf18d4a359cfdfd8d2e816b13f4af952f7ea6584dcfb"},
      {120, "2f3d335432c70b580af0e8e1b3674a7c020d683aa5f73aaaedfdc55af904c21c"},
  };
  for (const auto& [n, hex] : cases) {
    EXPECT_EQ(sha256_hex(std::string(n, 'a')), hex) << n;
    Sha256 h;  // byte by byte
    for (std::size_t i = 0; i < n; ++i) h.update("a", 1);
    EXPECT_EQ(h.hex_digest(), hex) << n;
  }
}

TEST(ExportSha256, FileMatchesString) {
  const fs::path f = fs::temp_directory_path() / ("pkmx_sha_" + std::to_string(::getpid()));
  exporter::write_file(f, "abc");
  EXPECT_EQ(sha256_file_hex(f), sha256_hex("abc"));
  fs::remove(f);
  EXPECT_THROW(sha256_file_hex(f), std::runtime_error);
}

// ---- small helpers ----------------------------------------------------------------------------

TEST(ExportUnwrap, NearestBranch) {
  EXPECT_NEAR(unwrap_near(-3.1, 3.1), -3.1 + 2 * kPi, 1e-15);
  EXPECT_NEAR(unwrap_near(3.1, -3.1), 3.1 - 2 * kPi, 1e-15);
  EXPECT_EQ(unwrap_near(0.5, 0.4), 0.5);
  EXPECT_NEAR(unwrap_near(0.1, 20.0), 0.1 + 6 * kPi, 1e-14);
  // A crank turning steadily through +-pi three times stays continuous.
  double prev = 0.0, unwrapped = 0.0;
  for (int k = 0; k <= 3000; ++k) {
    const double truth = 0.01 * k;
    const double raw = std::atan2(std::sin(truth), std::cos(truth));
    unwrapped = k == 0 ? raw : unwrap_near(raw, prev);
    EXPECT_NEAR(unwrapped, truth, 1e-12) << k;
    prev = unwrapped;
  }
}

TEST(ExportFormatFloat, YamlFloatsThatRoundTrip) {
  EXPECT_EQ(format_float(0.0), "0.0");
  EXPECT_EQ(format_float(-0.0), "0.0");
  EXPECT_EQ(format_float(1.5), "1.5");
  EXPECT_EQ(format_float(2.0), "2.0");
  EXPECT_EQ(format_float(1e-5), "1.0e-05");
  EXPECT_EQ(format_float(-2.5e20), "-2.5e+20");
  EXPECT_THROW(format_float(std::nan("")), std::invalid_argument);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> mantissa(-1.0, 1.0);
  std::uniform_int_distribution<int> exponent(-30, 30);
  for (int i = 0; i < 10000; ++i) {
    const double v = std::ldexp(mantissa(rng), exponent(rng));
    const std::string s = format_float(v);
    double back = 0.0;
    std::from_chars(s.data(), s.data() + s.size(), back);
    ASSERT_EQ(back, v) << s;
    ASSERT_NE(s.find('.'), std::string::npos) << s;
  }
}

TEST(ExportRosDuration, RoundsToNanoseconds) {
  EXPECT_EQ(exporter::ros_duration(1.25).sec, 1);
  EXPECT_EQ(exporter::ros_duration(1.25).nanosec, 250000000);
  EXPECT_EQ(exporter::ros_duration(0.999999999999).sec, 1);
  EXPECT_EQ(exporter::ros_duration(0.999999999999).nanosec, 0);
}

// ---- [machine] --------------------------------------------------------------------------------

MachineLimits parse(const std::string& text) { return parse_machine_limits(*toml::parse(text)["machine"].as_table()); }

std::string error_key(const std::string& text) {
  try {
    parse(text);
  } catch (const MachineConfigError& e) {
    return e.key();
  }
  return "(no error)";
}

TEST(ExportMachineLimits, Parses) {
  const MachineLimits m = parse(R"([machine]
max_torque = 5
max_speed = [3.0, 3.5, 4.0]
max_acceleration = 40.0
min_margin = 0.1
stroke = [0.8, 1, 1]
axis_speed = 0.02
motor_joints = ["m1", "m2", "m3"]
axis_joints = ["s1", "s2", "s3"]
)");
  EXPECT_EQ(*m.max_torque, (std::array<double, 3>{5, 5, 5}));
  EXPECT_EQ(*m.max_speed, (std::array<double, 3>{3.0, 3.5, 4.0}));
  EXPECT_EQ((*m.max_acceleration)[2], 40.0);
  EXPECT_EQ(*m.min_margin, 0.1);
  EXPECT_EQ((*m.stroke)[0], 0.8);
  EXPECT_EQ(*m.axis_speed, 0.02);
  EXPECT_EQ((*m.motor_joints)[1], "m2");
  EXPECT_EQ((*m.axis_joints)[2], "s3");
  const MachineLimits empty = parse("[machine]\n");
  EXPECT_FALSE(empty.max_torque || empty.max_speed || empty.min_margin || empty.stroke || empty.motor_joints);
}

TEST(ExportMachineLimits, RejectsBadValuesWithTheirKey) {
  EXPECT_EQ(error_key("[machine]\ncolour = 1\n"), "machine.colour");
  EXPECT_EQ(error_key("[machine]\nmax_torque = -1\n"), "machine.max_torque");
  EXPECT_EQ(error_key("[machine]\nmax_torque = 0\n"), "machine.max_torque");
  EXPECT_EQ(error_key("[machine]\nmax_torque = inf\n"), "machine.max_torque");
  EXPECT_EQ(error_key("[machine]\nmax_torque = [1, -2, 3]\n"), "machine.max_torque[1]");
  EXPECT_EQ(error_key("[machine]\nmax_speed = [1, 2]\n"), "machine.max_speed");
  EXPECT_EQ(error_key("[machine]\nmax_speed = \"fast\"\n"), "machine.max_speed");
  EXPECT_EQ(error_key("[machine]\nmin_margin = 1.5\n"), "machine.min_margin");
  EXPECT_EQ(error_key("[machine]\nstroke = -0.1\n"), "machine.stroke");
  try {
    parse("[machine]\nmin_margin = 1.1\n");
  } catch (const MachineConfigError& e) {
    EXPECT_EQ(e.got(), "1.1");  // as written, not 1.1000000000000001
  }
  EXPECT_EQ(error_key("[machine]\naxis_speed = 0\n"), "machine.axis_speed");
  EXPECT_EQ(error_key("[machine]\nmotor_joints = [\"a\", \"a\", \"b\"]\n"), "machine.motor_joints[1]");
  EXPECT_EQ(error_key("[machine]\naxis_joints = [\"a\", \"\", \"b\"]\n"), "machine.axis_joints[1]");
  try {
    parse("[machine]\nmax_torque = -1\n");
  } catch (const MachineConfigError& e) {
    EXPECT_EQ(e.expected(), "a positive number or an array of 3 of them");
    EXPECT_EQ(e.got(), "-1");
    EXPECT_STREQ(e.what(), "key 'machine.max_torque': expected a positive number or an array of 3 of them, got -1");
  }
}

TEST(ExportMachineLimits, PassiveJointRangesInDegrees) {
  const MachineLimits m = parse("[machine]\nelbow_range = [-150, 150.0]\nplatform_joint_range = [-90, 45]\n");
  ASSERT_TRUE(m.elbow_range && m.platform_joint_range);
  EXPECT_DOUBLE_EQ((*m.elbow_range)[0], -150.0 * std::numbers::pi / 180.0);
  EXPECT_DOUBLE_EQ((*m.elbow_range)[1], 150.0 * std::numbers::pi / 180.0);
  EXPECT_DOUBLE_EQ((*m.platform_joint_range)[1], 45.0 * std::numbers::pi / 180.0);
  EXPECT_EQ(error_key("[machine]\nelbow_range = [10, -10]\n"), "machine.elbow_range");
  EXPECT_EQ(error_key("[machine]\nelbow_range = 10\n"), "machine.elbow_range");
  EXPECT_EQ(error_key("[machine]\nplatform_joint_range = [0, \"a\"]\n"), "machine.platform_joint_range[1]");
  EXPECT_EQ(error_key("[machine]\nplatform_joint_range = [0, 1, 2]\n"), "machine.platform_joint_range");
}

TEST(ExportMachineLimits, AxisLimitsOfOnlineMotions) {
  const toml::table t = toml::parse("axis_max_speed = 2\naxis_max_acceleration = [10.0, 20.0, 30.0]\naxis_max_force = 50.0\n");
  const MachineLimits m = parse_machine_limits(t);
  ASSERT_TRUE(m.axis_max_speed && m.axis_max_acceleration && m.axis_max_force);
  EXPECT_EQ((*m.axis_max_speed)[2], 2.0);
  EXPECT_EQ((*m.axis_max_acceleration)[1], 20.0);
  EXPECT_EQ((*m.axis_max_force)[0], 50.0);
  try {
    (void)parse_machine_limits(toml::parse("axis_max_force = [1.0, -2.0, 3.0]\n"));
    ADD_FAILURE() << "negative force accepted";
  } catch (const MachineConfigError& e) {
    EXPECT_EQ(e.key(), "machine.axis_max_force[1]");
  }
  MachineLimits cli;
  cli.axis_max_speed = std::array<double, 3>{1.0, 1.0, 1.0};
  EXPECT_EQ((*m.overridden_by(cli).axis_max_speed)[0], 1.0);
  EXPECT_EQ((*m.overridden_by(cli).axis_max_force)[0], 50.0);
}

TEST(ExportMachineLimits, FromJobTextAndOverride) {
  EXPECT_FALSE(machine_limits_from_job_text("[design]\nx = 1\n", "job.toml"));
  const auto m = machine_limits_from_job_text("[design]\n[machine]\nmax_torque = 4\nmin_margin = 0.2\n", "job.toml");
  ASSERT_TRUE(m);
  MachineLimits cli;
  cli.max_torque = std::array<double, 3>{2, 2, 2};
  const MachineLimits merged = m->overridden_by(cli);
  EXPECT_EQ((*merged.max_torque)[0], 2.0);
  EXPECT_EQ(*merged.min_margin, 0.2);
  EXPECT_THROW(machine_limits_from_job_text("machine = 3\n", "job.toml"), MachineConfigError);
  EXPECT_THROW(machine_limits_from_job_text("[machine\n", "job.toml"), MachineConfigError);
}

// ---- joint trajectory, verification, limits ----------------------------------------------------

struct ExportTrajectory : ::testing::Test {
  Job job = load_job(kJob);
  StudyPlan plan{job, 0};
  // Row 4 of study axis1: offset 0.5 on axis 1, best mode "-++" (code 6), feasible.
  Design design = plan.design(plan.decode(4));
  WorkingMode mode{6};
  SampledTrajectory path = job.trajectories[0].sample();
  PathMeasures measures;
  JointTrajectory joints = joint_trajectory(design, path, mode, &measures);

  ResolvedLimits limits() const { return resolve_limits(std::nullopt, MachineLimits{}, job.studies[0].limits, design); }
  std::string refusal(const ResolvedLimits& l) const {
    try {
      check_limits(design, joints, measures, l);
    } catch (const ExportRefused& e) {
      return e.what();
    }
    return "(not refused)";
  }
};

TEST_F(ExportTrajectory, VerifiesToMachinePrecision) {
  ASSERT_EQ(joints.size(), 201u);
  const Verification v = verify_joint_trajectory(design, mode, path, joints);
  EXPECT_LT(v.fk_position_error, 1e-12);
  EXPECT_LT(v.fk_orientation_error, 1e-12);
  EXPECT_LT(v.velocity_error, 1e-12);
  EXPECT_LT(v.acceleration_error, 1e-11);
  EXPECT_LT(v.torque_error_relative, 1e-11);
  EXPECT_LT(v.continuity_ratio, 1e-4);
  EXPECT_EQ(v.assembly_sign, -1);
}

TEST_F(ExportTrajectory, DetectsJumpsAndSlips) {
  for (const double jump : {0.3, 0.05, 2 * kPi}) {
    JointTrajectory bad = joints;
    for (std::size_t k = 120; k < bad.size(); ++k) bad.theta[k](1) += jump;  // a step at sample 120
    try {
      (void)verify_joint_trajectory(design, mode, path, bad);
      ADD_FAILURE() << "jump " << jump << " not detected";
    } catch (const ExportRefused& e) {
      // 2 pi passes FK (same crank direction) and is caught by continuity; others fail FK first.
      EXPECT_NE(std::string(e.what()).find("t = 0.6 s"), std::string::npos) << e.what();
    }
  }
  JointTrajectory bad = joints;
  bad.tau[50](2) *= 1.001;
  EXPECT_THROW((void)verify_joint_trajectory(design, mode, path, bad), ExportRefused);
  bad = joints;
  bad.theta_dot[50](0) += 1e-3;
  EXPECT_THROW((void)verify_joint_trajectory(design, mode, path, bad), ExportRefused);
}

// The same machine turned by beta about the origin: every crank angle shifts by beta, the torques
// stay. With beta chosen so that crank 2 passes through +-pi mid-motion, the raw IK angle wraps;
// the export's stays continuous and verifies.
TEST_F(ExportTrajectory, UnwrapsThroughPi) {
  const double theta2_mid = joints.theta[100](1);
  const double beta = kPi - theta2_mid;
  Design turned = design;
  for (Leg& leg : turned.legs) {
    leg.base0 = rotate(beta, leg.base0);
    leg.rail = rotate(beta, leg.rail);
    leg.platform_joint = rotate(beta, leg.platform_joint);
  }
  SampledTrajectory p = path;
  for (std::size_t k = 0; k < p.size(); ++k) {
    auto turn = [&](Vec3& v) {
      const Vec2 xy = rotate(beta, Vec2(v.x(), v.y()));
      v.x() = xy.x();
      v.y() = xy.y();
    };
    turn(p.p[k]);
    turn(p.pdot[k]);
    turn(p.pddot[k]);
  }
  const JointTrajectory j = joint_trajectory(turned, p, mode);
  bool wrapped = false;
  for (std::size_t k = 1; k < j.size(); ++k) {
    const Vec3 raw0 = inverse_kinematics(turned, p.p[k - 1], mode).theta();
    const Vec3 raw1 = inverse_kinematics(turned, p.p[k], mode).theta();
    wrapped |= std::abs(raw1(1) - raw0(1)) > kPi;
    EXPECT_LT((j.theta[k] - j.theta[k - 1]).cwiseAbs().maxCoeff(), 0.05) << k;
    // Continuous from the first sample, which may differ from theta + beta by 2 pi.
    EXPECT_NEAR(j.theta[k](1) - j.theta[0](1), joints.theta[k](1) - joints.theta[0](1), 1e-9) << k;
    EXPECT_LT((j.tau[k] - joints.tau[k]).cwiseAbs().maxCoeff(), 1e-9) << k;
  }
  EXPECT_NEAR(std::remainder(j.theta[0](1) - joints.theta[0](1) - beta, 2 * kPi), 0.0, 1e-9);
  EXPECT_TRUE(wrapped) << "the test path should make the raw IK angle wrap";
  (void)verify_joint_trajectory(turned, mode, p, j);
}

TEST_F(ExportTrajectory, ResolvesLimits) {
  const ResolvedLimits l = limits();
  EXPECT_FALSE(l.max_torque);
  EXPECT_EQ(l.min_type1_margin, 0.05);
  EXPECT_EQ(l.stroke[0], 1.0);
  EXPECT_EQ(l.axis_speed, kDefaultAxisSpeed);
  MachineLimits from_job, cli;
  from_job.max_torque = std::array<double, 3>{4, 4, 4};
  from_job.min_margin = 0.1;
  cli.max_torque = std::array<double, 3>{3, 3, 3};
  const ResolvedLimits r = resolve_limits(from_job, cli, job.studies[0].limits, design);
  EXPECT_EQ((*r.max_torque)[0], 3.0);
  EXPECT_EQ(r.min_type2_margin, 0.1);
  EXPECT_EQ(r.sources[0], (std::pair<std::string, std::string>{"max_torque", "command line"}));
  EXPECT_EQ(r.sources[3], (std::pair<std::string, std::string>{"min_type1_margin", "job"}));
  EXPECT_EQ(refusal(r), "(not refused)");
}

TEST_F(ExportTrajectory, RefusesEachLimit) {
  const ExpectedMetrics e = expected_metrics(joints, measures);
  EXPECT_NEAR(e.peak_torque, 2.623995504128152, 1e-9);
  ResolvedLimits l = limits();
  l.max_torque = std::array<double, 3>{5, 2, 5};
  EXPECT_NE(refusal(l).find("max_torque: motor 2 torque"), std::string::npos) << refusal(l);
  EXPECT_NE(refusal(l).find("exceeds the limit 2 N m; peak 2.624 N m at t = 0.21 s"), std::string::npos) << refusal(l);
  l = limits();
  l.max_speed = std::array<double, 3>{10, 10, 1.2};
  EXPECT_NE(refusal(l).find("max_speed: motor 3 speed"), std::string::npos) << refusal(l);
  l = limits();
  l.max_acceleration = std::array<double, 3>{1, 10, 10};
  EXPECT_NE(refusal(l).find("max_acceleration: motor 1"), std::string::npos) << refusal(l);
  l = limits();
  l.min_type1_margin = 0.8;
  EXPECT_NE(refusal(l).find("min_type1_margin: Type I margin 0.799189 at t = 0.9 s (sample 180) is below the minimum 0.8; "
                           "lowest 0.792248 at t = 1 s"),
            std::string::npos)
      << refusal(l);
  l = limits();
  l.min_type2_margin = 0.5;
  EXPECT_NE(refusal(l).find("min_type2_margin"), std::string::npos) << refusal(l);
  EXPECT_NE(refusal(l).find("lowest 0.453"), std::string::npos) << refusal(l);
  l = limits();
  l.stroke = {0.99, 1, 1};
  EXPECT_NE(refusal(l).find("stroke: axis 1 offset 0.5 m"), std::string::npos) << refusal(l);
  l.stroke = {1.0, 1, 1};  // exactly at the end of the stroke is allowed
  EXPECT_EQ(refusal(l), "(not refused)");
}

TEST_F(ExportTrajectory, RefusesAnUnreachablePath) {
  SampledTrajectory far = path;
  far.p[30].x() += 5.0;
  try {
    (void)joint_trajectory(design, far, mode);
    ADD_FAILURE() << "not refused";
  } catch (const ExportRefused& e) {
    EXPECT_NE(std::string(e.what()).find("out of reach"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("t = 0.15 s (sample 30)"), std::string::npos) << e.what();
  }
}

// ---- online: the axes move during the motion -------------------------------------------------

AxisPathDefinition paths_for(const Design& d, int knots, double duration, double amplitude) {
  AxisPathDefinition a;
  a.knots = knots;
  a.duration = duration;
  a.knot_vector = AxisPathDefinition::clamped_knots(knots, duration);
  a.active = {0, 1, 2};
  for (std::size_t i = 0; i < 3; ++i) {
    a.carriage_mass[i] = d.legs[i].carriage_mass;
    for (int j = 0; j < knots; ++j) {
      const double sign = i == 1 ? -1.0 : 1.0;
      a.control[i].push_back(d.legs[i].offset + sign * amplitude * std::sin(kPi * j / (knots - 1)) + 0.01 * j * (i + 1.0));
    }
  }
  return a;
}

TEST(ExportAxisPaths, DeBoorAgreesWithTheCoreBasisAndEndsAtRest) {
  Design d;
  const AxisPathDefinition a = paths_for(d, 7, 1.3, 0.2);
  const AxisPathBasis basis(7, 1.3);
  for (std::size_t i = 0; i < 3; ++i) {
    const double jerk = a.jerk_bound(i);
    std::array<double, 3> last{};
    for (int m = 0; m <= 1300; ++m) {
      const double t = 1.3 * m / 1300.0;
      const std::array<double, 3> x = a.state(i, t);
      const AxisState y = basis.evaluate(a.control[i], t);
      EXPECT_NEAR(x[0], y.s, 1e-14);
      EXPECT_NEAR(x[1], y.s_dot, 1e-12);
      EXPECT_NEAR(x[2], y.s_ddot, 1e-11);
      if (m > 0) {
        EXPECT_LE(std::abs(x[2] - last[2]), jerk * 0.001 * (1 + 1e-9));  // |d sddot/dt| <= the bound
      }
      last = x;
    }
    EXPECT_EQ(a.state(i, 0.0)[0], a.control[i].front());
    EXPECT_NEAR(a.state(i, 1.3)[0], a.control[i].back(), 1e-15);
    for (const double t : {0.0, 1.3}) {
      EXPECT_NEAR(a.state(i, t)[1], 0.0, 1e-13);
      EXPECT_NEAR(a.state(i, t)[2], 0.0, 1e-12);
    }
  }
}

struct ExportOnline : ExportTrajectory {
  ExportOnline() {
    design.legs[0].offset = 0.1;
    for (Leg& leg : design.legs) leg.carriage_mass = 0.4;
    design.gravity = Vec2(0.0, -9.81);  // gravity acts on the carriages too
  }
};

TEST_F(ExportOnline, ConstantPathsGiveTheOfflineTrajectory) {
  const JointTrajectory offline = joint_trajectory(design, path, mode);
  AxisPathDefinition constant = paths_for(design, 6, path.duration(), 0.0);
  for (std::size_t i = 0; i < 3; ++i) constant.control[i].assign(6, design.legs[i].offset);
  const JointTrajectory j = joint_trajectory(design, path, mode, constant);
  ASSERT_TRUE(j.online());
  for (std::size_t k = 0; k < j.size(); ++k) {
    EXPECT_TRUE(test::same_route_value(j.theta[k], offline.theta[k])) << k;
    EXPECT_TRUE(test::same_route_value(j.tau[k], offline.tau[k])) << k;
    EXPECT_EQ(j.s_dot[k], Vec3::Zero());
  }
  const Verification v = verify_joint_trajectory(design, mode, path, j, {}, &constant);
  EXPECT_LT(v.torque_error_relative, 1e-11);
  EXPECT_LT(v.force_error_relative, 1e-11);
}

TEST_F(ExportOnline, MovingAxesVerifyAndCorruptionsAreRefused) {
  const AxisPathDefinition a = paths_for(design, 6, path.duration(), 0.08);
  PathMeasures m;
  const JointTrajectory j = joint_trajectory(design, path, mode, a, &m);
  const Verification v = verify_joint_trajectory(design, mode, path, j, {}, &a);
  EXPECT_LT(v.fk_position_error, 1e-12);
  EXPECT_LT(v.torque_error_relative, 1e-11);
  EXPECT_LT(v.force_error_relative, 1e-11);
  EXPECT_LT(v.axis_path_error, 1e-13);
  EXPECT_LE(v.axis_continuity_ratio, 1.0);
  double peak_force = 0.0;
  for (const Vec3& f : j.force) peak_force = std::max(peak_force, f.cwiseAbs().maxCoeff());
  EXPECT_GT(peak_force, 1.0);  // gravity and the carriages' inertia
  auto refused = [&](JointTrajectory bad, const char* needle) {
    try {
      (void)verify_joint_trajectory(design, mode, path, bad, {}, &a);
      ADD_FAILURE() << needle << ": not refused";
    } catch (const ExportRefused& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  JointTrajectory bad = j;
  for (std::size_t k = 120; k < bad.size(); ++k) bad.s[k](1) += 1e-4;
  refused(bad, "axis 2 position");
  bad = j;
  bad.s_ddot[80](0) += 1e-3;
  refused(bad, "axis 1 acceleration");
  bad = j;
  bad.force[50](2) *= 1.001;
  refused(bad, "linear-motor forces");
  bad = j;
  bad.tau[50](0) *= 1.001;
  refused(bad, "torques");
  // The offline verification of the same angles fails: the bases have moved.
  JointTrajectory fixed = j;
  fixed.s.clear();
  EXPECT_THROW((void)verify_joint_trajectory(design, mode, path, fixed), ExportRefused);
}

TEST_F(ExportOnline, RefusesEachAxisLimit) {
  const AxisPathDefinition a = paths_for(design, 6, path.duration(), 0.08);
  PathMeasures m;
  const JointTrajectory j = joint_trajectory(design, path, mode, a, &m);
  const OnlineSpec online{6, 2.0, 20.0, std::nullopt, 0.0};
  auto refusal = [&](const MachineLimits& cli) -> std::string {
    try {
      check_limits(design, j, m, resolve_limits(std::nullopt, cli, job.studies[0].limits, design, &online));
    } catch (const ExportRefused& e) {
      return e.what();
    }
    return "(not refused)";
  };
  EXPECT_EQ(refusal(MachineLimits{}), "(not refused)");
  MachineLimits l;
  l.axis_max_speed = std::array<double, 3>{1.0, 0.05, 1.0};
  EXPECT_NE(refusal(l).find("axis_max_speed: axis 2 speed"), std::string::npos) << refusal(l);
  l = {};
  l.axis_max_acceleration = std::array<double, 3>{0.1, 0.1, 0.1};
  EXPECT_NE(refusal(l).find("axis_max_acceleration: axis "), std::string::npos) << refusal(l);
  l = {};
  l.axis_max_force = std::array<double, 3>{0.5, 0.5, 0.5};
  EXPECT_NE(refusal(l).find("axis_max_force: axis "), std::string::npos) << refusal(l);
  l = {};
  l.stroke = std::array<double, 3>{0.3, 1.0, 1.0};
  EXPECT_NE(refusal(l).find("stroke: axis 1 position"), std::string::npos) << refusal(l);
  const ResolvedLimits r = resolve_limits(std::nullopt, MachineLimits{}, job.studies[0].limits, design, &online);
  ASSERT_TRUE(r.axis_max_speed.has_value());
  EXPECT_EQ((*r.axis_max_speed)[0], 2.0);
  EXPECT_FALSE(r.axis_max_force.has_value());  // the study gives none: not checked
}

TEST_F(ExportTrajectory, CsvAndYamlRoundTrip) {
  const fs::path dir = fs::temp_directory_path() / ("pkmx_files_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  exporter::write_file(dir / "j.csv", exporter::joint_csv(joints));
  exporter::write_file(dir / "p.csv", exporter::path_csv(path));
  exporter::write_file(dir / "g.yaml", exporter::motion_goal_yaml(joints, {"a", "b", "c"}, "two\nlines"));
  const JointTrajectory j = exporter::read_joint_csv(dir / "j.csv");
  const SampledTrajectory p = exporter::read_path_csv(dir / "p.csv");
  const exporter::Goal g = exporter::read_goal_yaml(dir / "g.yaml");
  ASSERT_EQ(j.size(), joints.size());
  ASSERT_EQ(g.points.size(), joints.size());
  EXPECT_EQ(g.joint_names, (std::vector<std::string>{"a", "b", "c"}));
  for (std::size_t k = 0; k < j.size(); ++k) {
    EXPECT_EQ(j.t[k], joints.t[k]);
    EXPECT_EQ(j.theta[k], joints.theta[k]);  // bitwise: shortest round-trip text
    EXPECT_EQ(j.tau[k], joints.tau[k]);
    EXPECT_EQ(p.pddot[k], path.pddot[k]);
    EXPECT_EQ(g.points[k].effort[2], joints.tau[k](2));
  }
  const std::string text = exporter::read_file(dir / "j.csv");
  exporter::write_file(dir / "j.csv", text.substr(0, text.size() - 5));  // cut mid-line
  EXPECT_THROW(exporter::read_joint_csv(dir / "j.csv"), ExportRefused);
  fs::remove_all(dir);
}

// ---- through the library: explore, export, check -------------------------------------------------

struct ExportEndToEnd : ::testing::Test {
  fs::path dir = fs::temp_directory_path() / ("pkmx_export_" + std::to_string(::getpid()));
  fs::path results = dir / "out.h5";
  void SetUp() override {
    fs::remove_all(dir);
    fs::create_directories(dir);
    const Job job = load_job(kJob);
    ResultsWriter writer(results, 64);
    explore(job, writer);
    writer.commit();
  }
  void TearDown() override { fs::remove_all(dir); }
  std::size_t entries() const { return static_cast<std::size_t>(std::distance(fs::directory_iterator(dir), {})); }
};

TEST_F(ExportEndToEnd, ExportsAndChecks) {
  ExportRequest req;
  req.results = results;
  req.study = "axis1";
  req.out_dir = dir / "cfg";
  req.limits.max_torque = std::array<double, 3>{5, 5, 5};
  const ExportReport r = export_design(req);
  EXPECT_EQ(r.index, 4u);
  EXPECT_EQ(r.samples, 201u);
  EXPECT_EQ(r.warnings.size(), 2u);  // speed and acceleration not given
  EXPECT_TRUE(fs::exists(dir / "cfg" / "ros2" / "motion_goal.yaml"));
  EXPECT_TRUE(fs::exists(dir / "cfg" / "mujoco" / "machine.xml"));
  const CheckReport c = check_export(dir / "cfg");
  EXPECT_EQ(c.files.size(), 5u);  // trajectory.csv, platform_path.csv, two ROS 2 goals, the MuJoCo model
  EXPECT_EQ(c.expected.peak_torque, r.expected.peak_torque);
  EXPECT_EQ(entries(), 2u);  // out.h5 and cfg, no temporary folder
}

TEST_F(ExportEndToEnd, RefusalLeavesNothing) {
  ExportRequest req;
  req.results = results;
  req.study = "axis1";
  req.out_dir = dir / "cfg";
  req.limits.max_torque = std::array<double, 3>{1, 1, 1};
  EXPECT_THROW(export_design(req), ExportRefused);
  req.limits = {};
  req.index = 1;  // torque_limit in the study
  EXPECT_THROW(export_design(req), ExportRefused);
  req.index = 99;
  EXPECT_THROW(export_design(req), ExportRefused);
  req.index.reset();
  req.study = "recorded";
  req.rate = 100.0;
  EXPECT_THROW(export_design(req), ExportInputError);
  EXPECT_EQ(entries(), 1u);
}

// A [machine] section in the job: its limits are used, and the command line wins. The job parser
// accepts [machine] only once it lists the section (see docs/machine-config.md); until then the
// stored job would not parse, so the test skips.
TEST_F(ExportEndToEnd, LimitsFromTheJobsMachineSection) {
  Job job = load_job(kJob);
  const std::string text = job.text + "\n[machine]\nmax_torque = 2.5\nmotor_joints = [\"m1\", \"m2\", \"m3\"]\n";
  try {
    (void)parse_job(text, job.file);
  } catch (const JobError&) {
    GTEST_SKIP() << "the job parser does not accept [machine] yet";
  }
  job.text = text;
  const fs::path with_machine = dir / "machine.h5";
  {
    ResultsWriter writer(with_machine, 64);
    explore(job, writer);
    writer.commit();
  }
  ExportRequest req;
  req.results = with_machine;
  req.study = "axis1";
  req.out_dir = dir / "cfg";
  try {
    (void)export_design(req);
    ADD_FAILURE() << "max_torque from [machine] not applied";
  } catch (const ExportRefused& e) {
    EXPECT_NE(std::string(e.what()).find("exceeds the limit 2.5 N m"), std::string::npos) << e.what();
  }
  req.limits.max_torque = std::array<double, 3>{3, 3, 3};
  const ExportReport r = export_design(req);
  EXPECT_EQ(r.limits.sources[0].second, "command line");
  EXPECT_EQ(r.limits.motor_joints[0], "m1");
}

}  // namespace
}  // namespace pkmx
