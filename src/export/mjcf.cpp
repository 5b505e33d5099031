// mjcf_model: the design as MuJoCo's MJCF text (export/mjcf.hpp, docs/simulation.md).
#include "export/mjcf.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

#include "core/kinematics.hpp"
#include "export/export.hpp"

namespace pkmx {
namespace {

std::string f(double v) { return format_float(v); }

std::string f3(double a, double b, double c) { return f(a) + " " + f(b) + " " + f(c); }

// Rotation by `angle` about z as MJCF's quat (w x y z).
std::string quat_z(double angle) { return f(std::cos(0.5 * angle)) + " 0 0 " + f(std::sin(0.5 * angle)); }

// A planar body's inertia: only the z term acts (every hinge is about z, no body turns about x
// or y, and a diagonal inertia gives no gyroscopic coupling). MuJoCo wants a valid 3-D inertia,
// so x and y get the z value as well: (I, I, I) satisfies the triangle inequality.
std::string inertial(double x, double mass, double inertia) {
  const double i = mjcf_inertia(inertia);
  return "<inertial pos=\"" + f3(x, 0.0, 0.0) + "\" mass=\"" + f(mjcf_mass(mass)) + "\" diaginertia=\"" + f3(i, i, i) +
         "\"/>";
}

// Text inside an XML attribute.
std::string attribute_text(const std::string& text) {
  std::string out;
  for (const char ch : text) {
    switch (ch) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&apos;"; break;
      default: out += ch;
    }
  }
  return out;
}

std::string range(double half) { return f(-half) + " " + f(half); }

}  // namespace

double mjcf_mass(double job_mass) { return job_mass > kMjcfMinMass ? job_mass : kMjcfMinMass; }
double mjcf_inertia(double job_inertia) { return job_inertia > kMjcfMinInertia ? job_inertia : kMjcfMinInertia; }

std::string mjcf_model(const MjcfInput& in) {
  const Design& d = in.design;
  const Pose p0 = in.start_pose;
  const IkResult ik = inverse_kinematics(d, p0, in.mode);
  if (!ik.reachable) throw std::invalid_argument("mjcf_model: the start pose is not reachable: " + ik.reason());
  const MjcfSolver& sv = in.solver;
  const std::string solref = "solref=\"" + f(sv.closure_timeconst) + " 1.0\"";
  const std::string solimp =
      "solimp=\"" + f3(sv.closure_solimp[0], sv.closure_solimp[1], sv.closure_solimp[2]) + " 0.5 2.0\"";

  // Keyframe: qpos in the model's joint order (per leg: axis, motor, elbow; then the platform).
  std::array<double, 3> elbow0{}, elbow_rate0{};
  for (std::size_t i = 0; i < 3; ++i) {
    const LegSolution& s = ik.legs[i];
    elbow0[i] = std::atan2(cross2(s.u_theta, s.u_alpha), s.u_theta.dot(s.u_alpha));  // alpha - theta
    // Coupler rate from the velocity IK (docs/model.md): alphadot = -(v_B - v_A) . u(theta) / (l2 sin(alpha - theta)).
    const Leg& leg = d.legs[i];
    const Vec2 arm = s.platform_B - Vec2(p0.x(), p0.y());
    const Vec2 v_B = Vec2(in.start_pose_dot.x(), in.start_pose_dot.y()) + in.start_pose_dot.z() * perp(arm);
    const Vec2 v_A = in.start_s_dot(static_cast<int>(i)) * leg.rail;
    const double alpha_dot = -(v_B - v_A).dot(s.u_theta) / (leg.coupler_length * s.sin_gap);
    elbow_rate0[i] = alpha_dot - in.start_theta_dot(static_cast<int>(i));
  }

  std::ostringstream x;
  x << "<!-- pkmx: the designed machine as a MuJoCo model (docs/simulation.md), assembled at the motion's first\n"
       "     sample. Joint values are the export's coordinates: axis_i = s_i (m from the rail centre),\n"
       "     motor_i = theta_i (absolute), elbow_i = alpha_i - theta_i, platform_x/y/phi = the pose. -->\n";
  x << "<mujoco model=\"" << attribute_text(in.name) << "\">\n";
  x << "  <compiler angle=\"radian\" inertiafromgeom=\"false\"/>\n";
  x << "  <option timestep=\"" << f(sv.timestep) << "\" integrator=\"RK4\" gravity=\""
    << f3(d.gravity.x(), d.gravity.y(), 0.0) << "\" solver=\"Newton\" iterations=\"100\" tolerance=\"1.0e-12\">\n";
  x << "    <flag contact=\"disable\" energy=\"enable\"/>\n";
  x << "  </option>\n";
  x << "  <custom>\n";
  x << "    <text name=\"pkmx\" data=\"" << kMjcfTag << (in.online ? " online" : " offline") << "\"/>\n";
  x << "  </custom>\n";
  x << "  <worldbody>\n";
  for (std::size_t i = 0; i < 3; ++i) {
    const Leg& leg = d.legs[i];
    const std::string n = std::to_string(i + 1);
    const Vec2 A = leg.base();
    const double theta0 = in.start_theta(static_cast<int>(i));
    const double half = 0.5 * in.stroke[i];
    x << "    <body name=\"carriage_" << n << "\" pos=\"" << f3(A.x(), A.y(), 0.0) << "\">\n";
    x << "      <joint name=\"axis_" << n << "\" type=\"slide\" axis=\"" << f3(leg.rail.x(), leg.rail.y(), 0.0)
      << "\" ref=\"" << f(leg.offset) << "\"";
    if (half > 0.0) x << " limited=\"true\" range=\"" << range(half) << "\"";
    x << " damping=\"0.0\" armature=\"0.0\"/>\n";
    // The carriage: a point mass translating along the rail; its inertia never acts.
    x << "      <inertial pos=\"0.0 0.0 0.0\" mass=\"" << f(mjcf_mass(leg.carriage_mass)) << "\" diaginertia=\""
      << f3(kMjcfMinInertia, kMjcfMinInertia, kMjcfMinInertia) << "\"/>\n";
    x << "      <body name=\"crank_" << n << "\" pos=\"0.0 0.0 0.0\" quat=\"" << quat_z(theta0) << "\">\n";
    // The rotor turns with the crank about A_i: its inertia as the hinge's armature.
    x << "        <joint name=\"motor_" << n << "\" type=\"hinge\" axis=\"0.0 0.0 1.0\" ref=\"" << f(theta0)
      << "\" damping=\"0.0\" armature=\"" << f(leg.rotor_inertia) << "\"/>\n";
    x << "        " << inertial(leg.crank.com * leg.crank_length, leg.crank.mass, leg.crank.inertia) << "\n";
    x << "        <site name=\"M_" << n << "\" pos=\"" << f3(leg.crank_length, 0.0, 0.0) << "\"/>\n";
    x << "        <body name=\"coupler_" << n << "\" pos=\"" << f3(leg.crank_length, 0.0, 0.0) << "\" quat=\""
      << quat_z(elbow0[i]) << "\">\n";
    x << "          <joint name=\"elbow_" << n << "\" type=\"hinge\" axis=\"0.0 0.0 1.0\" ref=\"" << f(elbow0[i])
      << "\" damping=\"0.0\" armature=\"0.0\"/>\n";
    x << "          " << inertial(leg.coupler.com * leg.coupler_length, leg.coupler.mass, leg.coupler.inertia) << "\n";
    x << "          <site name=\"B_" << n << "\" pos=\"" << f3(leg.coupler_length, 0.0, 0.0) << "\"/>\n";
    x << "        </body>\n";
    x << "      </body>\n";
    x << "    </body>\n";
  }
  // The platform: slides along the world's x and y (their axes are given in the body's frame,
  // which stands at phi0), then the hinge about C.
  const double c = std::cos(p0.z()), sn = std::sin(p0.z());
  x << "    <body name=\"platform\" pos=\"" << f3(p0.x(), p0.y(), 0.0) << "\" quat=\"" << quat_z(p0.z()) << "\">\n";
  x << "      <joint name=\"platform_x\" type=\"slide\" axis=\"" << f3(c, -sn, 0.0) << "\" ref=\"" << f(p0.x())
    << "\" damping=\"0.0\" armature=\"0.0\"/>\n";
  x << "      <joint name=\"platform_y\" type=\"slide\" axis=\"" << f3(sn, c, 0.0) << "\" ref=\"" << f(p0.y())
    << "\" damping=\"0.0\" armature=\"0.0\"/>\n";
  x << "      <joint name=\"platform_phi\" type=\"hinge\" axis=\"0.0 0.0 1.0\" ref=\"" << f(p0.z())
    << "\" damping=\"0.0\" armature=\"0.0\"/>\n";
  x << "      " << inertial(0.0, d.platform.mass, d.platform.inertia) << "\n";
  for (std::size_t i = 0; i < 3; ++i) {
    const Vec2& cb = d.legs[i].platform_joint;
    x << "      <site name=\"platform_B_" << i + 1 << "\" pos=\"" << f3(cb.x(), cb.y(), 0.0) << "\"/>\n";
  }
  x << "    </body>\n";
  x << "  </worldbody>\n";
  x << "  <equality>\n";
  for (std::size_t i = 0; i < 3; ++i) {
    const std::string n = std::to_string(i + 1);
    x << "    <connect name=\"loop_" << n << "\" body1=\"coupler_" << n << "\" body2=\"platform\" anchor=\""
      << f3(d.legs[i].coupler_length, 0.0, 0.0) << "\" " << solref << " " << solimp << "/>\n";
  }
  // The axes' holds: active for an offline design (its axes stay at their offsets during the
  // motion), inactive for an online one (its linear motors drive the carriages). MuJoCo's joint
  // equality holds q - qpos0 = polycoef[0], and qpos0 is the offset (the slide's ref).
  for (std::size_t i = 0; i < 3; ++i) {
    const std::string n = std::to_string(i + 1);
    x << "    <joint name=\"hold_axis_" << n << "\" joint1=\"axis_" << n << "\" polycoef=\"0.0 0.0 0.0 0.0 0.0\" active=\"" << (in.online ? "false" : "true") << "\" " << solref
      << " " << solimp << "/>\n";
  }
  x << "  </equality>\n";
  x << "  <actuator>\n";
  for (std::size_t i = 0; i < 3; ++i) {
    const std::string n = std::to_string(i + 1);
    x << "    <motor name=\"motor_" << n << "\" joint=\"motor_" << n << "\" gear=\"1.0\"";
    if (in.max_torque) x << " ctrllimited=\"true\" ctrlrange=\"" << range((*in.max_torque)[i]) << "\"";
    x << "/>\n";
  }
  for (std::size_t i = 0; i < 3; ++i) {
    const std::string n = std::to_string(i + 1);
    x << "    <motor name=\"axis_" << n << "\" joint=\"axis_" << n << "\" gear=\"1.0\"";
    if (in.axis_max_force) x << " ctrllimited=\"true\" ctrlrange=\"" << range((*in.axis_max_force)[i]) << "\"";
    x << "/>\n";
  }
  x << "  </actuator>\n";
  x << "  <keyframe>\n";
  x << "    <key name=\"start\" time=\"0.0\" qpos=\"";
  for (std::size_t i = 0; i < 3; ++i) {
    x << f(d.legs[i].offset) << " " << f(in.start_theta(static_cast<int>(i))) << " " << f(elbow0[i]) << " ";
  }
  x << f3(p0.x(), p0.y(), p0.z()) << "\" qvel=\"";
  for (std::size_t i = 0; i < 3; ++i) {
    x << f(in.start_s_dot(static_cast<int>(i))) << " " << f(in.start_theta_dot(static_cast<int>(i))) << " "
      << f(elbow_rate0[i]) << " ";
  }
  x << f3(in.start_pose_dot.x(), in.start_pose_dot.y(), in.start_pose_dot.z()) << "\"/>\n";
  x << "  </keyframe>\n";
  x << "</mujoco>\n";
  return x.str();
}

}  // namespace pkmx
