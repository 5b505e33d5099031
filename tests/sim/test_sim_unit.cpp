// The MJCF writer (export/mjcf.hpp) against MuJoCo's own compiler: what mjModel holds after
// mj_loadXML is the design (masses, centres of mass, inertias, rotor inertia, gravity, strokes),
// and the closed loops close at the keyframe and along the IK of a motion whose axes move.
#include <gtest/gtest.h>
#include <unistd.h>

#include <mujoco/mujoco.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>

#include "core/kinematics.hpp"
#include "core/test_designs.hpp"
#include "engine/sweep.hpp"
#include "export/export.hpp"
#include "export/mjcf.hpp"
#include "sim/mujoco_handles.hpp"
#include "job/job.hpp"

namespace pkmx {
namespace {

namespace fs = std::filesystem;

using sim::DataPtr;
using sim::ModelPtr;

// The test design: unequal links and masses, gravity in the plane, carriages and rotors.
Design test_design() {
  Design d = test::paper_like_design();
  d.gravity = Vec2(0.7, -9.81);
  for (std::size_t i = 0; i < 3; ++i) d.legs[i].carriage_mass = 0.4 + 0.1 * static_cast<double>(i);
  return d;
}

constexpr WorkingMode kMode{5};  // "+-+"

MjcfInput input_at(const Design& d, const Pose& p, bool online) {
  const IkResult ik = inverse_kinematics(d, p, kMode);
  EXPECT_TRUE(ik.reachable) << ik.reason();
  MjcfInput in;
  in.design = d;
  in.mode = kMode;
  in.start_pose = p;
  in.start_theta = ik.theta();
  in.online = online;
  in.stroke = {1.0, 1.0, 1.0};
  in.max_torque = std::array<double, 3>{5.0, 6.0, 7.0};
  in.name = "test <design> & \"quotes\"";
  return in;
}

ModelPtr load(const std::string& xml) {
  const fs::path file = fs::temp_directory_path() / ("pkmx-test-sim-" + std::to_string(::getpid()) + ".xml");
  {
    std::ofstream out(file);
    out << xml;
  }
  char error[1000] = "";
  ModelPtr m(mj_loadXML(file.c_str(), nullptr, error, sizeof error));
  fs::remove(file);
  EXPECT_TRUE(m) << error;
  return m;
}

int id(const mjModel* m, int type, const std::string& name) {
  const int i = mj_name2id(m, type, name.c_str());
  EXPECT_GE(i, 0) << name;
  return i;
}

// Largest distance between the coupler's end B_i and the platform's joint B_i (sites placed
// from the design alone), and MuJoCo's own connect residuals (efc_pos of the equality rows).
std::pair<double, double> loop_residuals(const mjModel* m, mjData* d) {
  double sites = 0.0, efc = 0.0;
  for (int i = 1; i <= 3; ++i) {
    const mjtNum* a = d->site_xpos + 3 * id(m, mjOBJ_SITE, "B_" + std::to_string(i));
    const mjtNum* b = d->site_xpos + 3 * id(m, mjOBJ_SITE, "platform_B_" + std::to_string(i));
    sites = std::max(sites, std::sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) +
                                      (a[2] - b[2]) * (a[2] - b[2])));
  }
  for (int r = 0; r < d->nefc; ++r)
    if (d->efc_type[r] == mjCNSTR_EQUALITY) efc = std::max(efc, std::abs(d->efc_pos[r]));
  return {sites, efc};
}

TEST(Mjcf, MujocoReadsTheDesignsMassesAndInertias) {
  const Design d = test_design();
  const auto m = load(mjcf_model(input_at(d, test::central_pose(), true)));
  ASSERT_TRUE(m);
  EXPECT_EQ(m->nq, 12);
  EXPECT_EQ(m->nu, 6);
  EXPECT_EQ(m->neq, 6);
  EXPECT_EQ(m->nkey, 1);
  EXPECT_DOUBLE_EQ(m->opt.gravity[0], 0.7);
  EXPECT_DOUBLE_EQ(m->opt.gravity[1], -9.81);
  EXPECT_EQ(m->opt.gravity[2], 0.0);
  EXPECT_EQ(m->opt.integrator, mjINT_RK4);
  EXPECT_TRUE(m->opt.disableflags & mjDSBL_CONTACT);
  EXPECT_EQ(std::string(m->names), "test <design> & \"quotes\"");
  for (std::size_t i = 0; i < 3; ++i) {
    const Leg& leg = d.legs[i];
    const std::string n = std::to_string(i + 1);
    const int crank = id(m.get(), mjOBJ_BODY, "crank_" + n), coupler = id(m.get(), mjOBJ_BODY, "coupler_" + n);
    const int carriage = id(m.get(), mjOBJ_BODY, "carriage_" + n);
    EXPECT_DOUBLE_EQ(m->body_mass[crank], leg.crank.mass);
    EXPECT_DOUBLE_EQ(m->body_mass[coupler], leg.coupler.mass);
    EXPECT_DOUBLE_EQ(m->body_mass[carriage], leg.carriage_mass);
    // The planar inertia about the centre of mass (z; x and y equal to it: a valid inertia).
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(m->body_inertia[3 * crank + k], leg.crank.inertia, 1e-15);
      EXPECT_NEAR(m->body_inertia[3 * coupler + k], leg.coupler.inertia, 1e-15);
    }
    // Centres of mass along the links, in the links' frames.
    EXPECT_NEAR(m->body_ipos[3 * crank], leg.crank.com * leg.crank_length, 1e-15);
    EXPECT_NEAR(m->body_ipos[3 * crank + 1], 0.0, 1e-15);
    EXPECT_NEAR(m->body_ipos[3 * coupler], leg.coupler.com * leg.coupler_length, 1e-15);
    // The crank about its motor axis, rotor included, as pkmx's model has it.
    const int motor = id(m.get(), mjOBJ_JOINT, "motor_" + n);
    const double r = m->body_ipos[3 * crank];
    EXPECT_NEAR(m->body_inertia[3 * crank + 2] + m->body_mass[crank] * r * r + m->dof_armature[m->jnt_dofadr[motor]],
                leg.crank_inertia_about_base(), 1e-15);
    // The slide's stroke and the motors' control ranges.
    const int axis = id(m.get(), mjOBJ_JOINT, "axis_" + n);
    EXPECT_TRUE(m->jnt_limited[axis]);
    EXPECT_DOUBLE_EQ(m->jnt_range[2 * axis], -0.5);
    EXPECT_DOUBLE_EQ(m->jnt_range[2 * axis + 1], 0.5);
    const int act = id(m.get(), mjOBJ_ACTUATOR, "motor_" + n);
    EXPECT_DOUBLE_EQ(m->actuator_ctrlrange[2 * act + 1], 5.0 + static_cast<double>(i));
    EXPECT_FALSE(m->actuator_ctrllimited[id(m.get(), mjOBJ_ACTUATOR, "axis_" + n)]);
    // Online: the axis holds are off.
    EXPECT_EQ(m->eq_active[id(m.get(), mjOBJ_EQUALITY, "hold_axis_" + n)], 0);
  }
  const int platform = id(m.get(), mjOBJ_BODY, "platform");
  EXPECT_DOUBLE_EQ(m->body_mass[platform], d.platform.mass);
  EXPECT_NEAR(m->body_inertia[3 * platform + 2], d.platform.inertia, 1e-15);
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(m->body_ipos[3 * platform + k], 0.0, 1e-15);
}

// The job's own numbers, as the job file states them: tests/export/online_job.toml gives 0.4 kg
// links (inertia by default the uniform bar's, m l^2 / 12 with l = 1 m), a 0.4 kg platform of
// 0.008 kg m^2 and 0.4 kg carriages, strokes of 1 m.
Job online_job() {
  const fs::path file = fs::path(PKMX_SOURCE_DIR) / "tests" / "export" / "online_job.toml";
  std::ifstream in(file);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return parse_job(text, file);
}

TEST(Mjcf, MujocoReadsTheJobsValues) {
  const Job job = online_job();
  const StudyPlan plan(job, 0);
  const Design d = plan.design(plan.decode(0));
  MjcfInput input = input_at(d, Pose(-0.2, -0.2, 0.0), true);
  input.mode = WorkingMode{6};  // "-++", the study's kept mode
  input.start_theta = inverse_kinematics(d, input.start_pose, input.mode).theta();
  for (std::size_t i = 0; i < 3; ++i) input.stroke[i] = d.legs[i].stroke;
  const auto m = load(mjcf_model(input));
  ASSERT_TRUE(m);
  for (int i = 1; i <= 3; ++i) {
    const std::string n = std::to_string(i);
    for (const char* body : {"crank_", "coupler_"}) {
      const int b = id(m.get(), mjOBJ_BODY, body + n);
      EXPECT_DOUBLE_EQ(m->body_mass[b], 0.4);
      EXPECT_DOUBLE_EQ(m->body_inertia[3 * b + 2], 0.4 / 12.0);
      EXPECT_DOUBLE_EQ(m->body_ipos[3 * b], 0.5);
    }
    EXPECT_DOUBLE_EQ(m->body_mass[id(m.get(), mjOBJ_BODY, "carriage_" + n)], 0.4);
    const int axis = id(m.get(), mjOBJ_JOINT, "axis_" + n);
    EXPECT_DOUBLE_EQ(m->jnt_range[2 * axis + 1], 0.5);
  }
  const int platform = id(m.get(), mjOBJ_BODY, "platform");
  EXPECT_DOUBLE_EQ(m->body_mass[platform], 0.4);
  EXPECT_DOUBLE_EQ(m->body_inertia[3 * platform + 2], 0.008);
  EXPECT_EQ(m->opt.gravity[0], 0.0);
  EXPECT_EQ(m->opt.gravity[1], 0.0);
  // The platform joints at 0.2 m from C, 120 degrees apart, as the job's radius says.
  for (int i = 1; i <= 3; ++i) {
    const mjtNum* p = m->site_pos + 3 * id(m.get(), mjOBJ_SITE, "platform_B_" + std::to_string(i));
    EXPECT_NEAR(std::hypot(p[0], p[1]), 0.2, 1e-15);
  }
}

TEST(Mjcf, MasslessCarriagesGetMujocosSmallestMass) {
  Design d = test_design();
  d.legs[1].carriage_mass = 0.0;
  const auto m = load(mjcf_model(input_at(d, test::central_pose(), false)));
  ASSERT_TRUE(m);
  EXPECT_DOUBLE_EQ(m->body_mass[id(m.get(), mjOBJ_BODY, "carriage_2")], kMjcfMinMass);
  EXPECT_EQ(m->eq_active[id(m.get(), mjOBJ_EQUALITY, "hold_axis_2")], 1);  // offline: held
}

TEST(Mjcf, LoopsCloseAtTheKeyframe) {
  const Design d = test_design();
  const Pose p = test::central_pose();
  const auto m = load(mjcf_model(input_at(d, p, true)));
  ASSERT_TRUE(m);
  DataPtr data(mj_makeData(m.get()));
  mj_resetDataKeyframe(m.get(), data.get(), id(m.get(), mjOBJ_KEY, "start"));
  mj_forward(m.get(), data.get());
  const auto [sites, efc] = loop_residuals(m.get(), data.get());
  EXPECT_LE(sites, 1e-9);
  EXPECT_LE(efc, 1e-9);
  // The keyframe is the IK of the start pose in the mode, and the platform stands at it.
  const IkResult ik = inverse_kinematics(d, p, kMode);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(data->qpos[m->jnt_qposadr[id(m.get(), mjOBJ_JOINT, "motor_" + std::to_string(i + 1))]], ik.theta()(i), 1e-15);
    EXPECT_NEAR(data->qpos[m->jnt_qposadr[id(m.get(), mjOBJ_JOINT, "axis_" + std::to_string(i + 1))]],
                d.legs[static_cast<std::size_t>(i)].offset, 1e-15);
  }
  const int platform = id(m.get(), mjOBJ_BODY, "platform");
  EXPECT_NEAR(data->xpos[3 * platform], p.x(), 1e-15);
  EXPECT_NEAR(data->xpos[3 * platform + 1], p.y(), 1e-15);
}

// Along a motion with moving axes, the IK's joint values put into qpos close every loop: the
// model's kinematics is pkmx's (bases A0 + s u, cranks at theta, couplers at alpha).
TEST(Mjcf, LoopsCloseAlongTheIkOfAMotion) {
  const Design d = test_design();
  const Pose p0 = test::central_pose();
  const auto m = load(mjcf_model(input_at(d, p0, true)));
  ASSERT_TRUE(m);
  DataPtr data(mj_makeData(m.get()));
  auto qadr = [&](const std::string& name) { return m->jnt_qposadr[id(m.get(), mjOBJ_JOINT, name)]; };
  double worst_sites = 0.0, worst_efc = 0.0;
  const int samples = 200;
  for (int k = 0; k <= samples; ++k) {
    const double u = static_cast<double>(k) / samples;
    const Pose p = p0 + u * Pose(0.15, 0.12, 0.3);
    Design moved = d;
    for (std::size_t i = 0; i < 3; ++i) moved.legs[i].offset += 0.2 * std::sin(3.0 * u + static_cast<double>(i));
    const IkResult ik = inverse_kinematics(moved, p, kMode);
    ASSERT_TRUE(ik.reachable) << ik.reason();
    for (std::size_t i = 0; i < 3; ++i) {
      const std::string n = std::to_string(i + 1);
      data->qpos[qadr("axis_" + n)] = moved.legs[i].offset;
      data->qpos[qadr("motor_" + n)] = ik.legs[i].theta();
      data->qpos[qadr("elbow_" + n)] = ik.legs[i].alpha() - ik.legs[i].theta();
    }
    data->qpos[qadr("platform_x")] = p.x();
    data->qpos[qadr("platform_y")] = p.y();
    data->qpos[qadr("platform_phi")] = p.z();
    mj_forward(m.get(), data.get());
    const auto [sites, efc] = loop_residuals(m.get(), data.get());
    worst_sites = std::max(worst_sites, sites);
    worst_efc = std::max(worst_efc, efc);
  }
  EXPECT_LE(worst_sites, 1e-9);
  EXPECT_LE(worst_efc, 1e-9);
  // And a pose that is not the IK's opens them: the check can fail.
  data->qpos[qadr("motor_1")] += 1e-3;
  mj_forward(m.get(), data.get());
  EXPECT_GT(loop_residuals(m.get(), data.get()).first, 1e-4);
}

// The whole trajectory of the job, as the export computes it (joint_trajectory: IK per sample,
// theta unwrapped), with the model built at its first sample as the export builds it.
TEST(Mjcf, LoopsCloseAlongTheJobsTrajectory) {
  const Job job = online_job();
  const StudyPlan plan(job, 0);
  Design d = plan.design(plan.decode(0));
  for (std::size_t i = 0; i < 3; ++i) d.legs[i].offset = 0.1 * (static_cast<double>(i) - 1.0);
  const SampledTrajectory path = job.trajectories.at(0).sample();
  const WorkingMode mode{6};
  const JointTrajectory joints = joint_trajectory(d, path, mode);
  MjcfInput input = input_at(d, path.p.front(), false);
  input.mode = mode;
  input.start_theta = joints.theta.front();
  const auto m = load(mjcf_model(input));
  ASSERT_TRUE(m);
  DataPtr data(mj_makeData(m.get()));
  auto qadr = [&](const std::string& name) { return m->jnt_qposadr[id(m.get(), mjOBJ_JOINT, name)]; };
  mj_resetDataKeyframe(m.get(), data.get(), 0);
  double worst = 0.0;
  for (std::size_t k = 0; k < path.size(); ++k) {
    const IkResult ik = inverse_kinematics(d, path.p[k], mode);
    ASSERT_TRUE(ik.reachable);
    for (std::size_t i = 0; i < 3; ++i) {
      const std::string n = std::to_string(i + 1);
      data->qpos[qadr("motor_" + n)] = joints.theta[k](static_cast<int>(i));  // unwrapped, as exported
      data->qpos[qadr("elbow_" + n)] = ik.legs[i].alpha() - ik.legs[i].theta();
    }
    data->qpos[qadr("platform_x")] = path.p[k].x();
    data->qpos[qadr("platform_y")] = path.p[k].y();
    data->qpos[qadr("platform_phi")] = path.p[k].z();
    mj_forward(m.get(), data.get());
    const auto [sites, efc] = loop_residuals(m.get(), data.get());
    worst = std::max({worst, sites, efc});
  }
  EXPECT_EQ(path.size(), 201U);
  EXPECT_LE(worst, 1e-9);
}

TEST(Mjcf, UnreachableStartIsRefused) {
  const Design d = test_design();
  MjcfInput in = input_at(d, test::central_pose(), true);
  in.start_pose = Pose(5.0, 5.0, 0.0);
  EXPECT_THROW(mjcf_model(in), std::invalid_argument);
}

}  // namespace
}  // namespace pkmx
