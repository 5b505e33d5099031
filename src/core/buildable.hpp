#pragma once
/// @file buildable.hpp
/// What a drawing-board check asks of a design beyond torque and singularities (docs/model.md,
/// "Buildable designs"): link interference (capsule clearances), passive-joint angles, the
/// platform error that the motors' resolution allows, dexterity, motor rates and the footprint.
/// Pure functions of (design, pose, IK solution); fixed-size Eigen, no allocation.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>

#include "core/axis_path.hpp"
#include "core/kinematics.hpp"
#include "core/model.hpp"
#include "core/trajectory.hpp"
#include "core/types.hpp"

namespace pkmx {

/// Bodies of the interference check: 0..2 the cranks of legs 1..3, 3..5 the couplers, 6 the
/// platform.
inline constexpr int kCrankBody = 0;
inline constexpr int kCouplerBody = 3;
inline constexpr int kPlatformBody = 6;
/// "crank1", "coupler3", "platform"; "" for an unknown code.
const char* body_name(int body);

/// Distance from point p to segment [a, b], m.
double point_segment_distance(const Vec2& p, const Vec2& a, const Vec2& b);
/// True when the closed segments [a0, a1] and [b0, b1] share a point.
bool segments_intersect(const Vec2& a0, const Vec2& a1, const Vec2& b0, const Vec2& b1);
/// Distance between two segments (0 when they intersect), m.
double segment_distance(const Vec2& a0, const Vec2& a1, const Vec2& b0, const Vec2& b1);
/// Distance from segment [a0, a1] to the solid triangle t (0 when they overlap), m.
double segment_triangle_distance(const Vec2& a0, const Vec2& a1, const std::array<Vec2, 3>& t);
/// Distance between the axis-aligned boxes [lo_a, hi_a] and [lo_b, hi_b]: a lower bound of the
/// distance between anything inside them, m.
double box_distance(const Vec2& lo_a, const Vec2& hi_a, const Vec2& lo_b, const Vec2& hi_b);
/// What a pair is skipped by: its bound minus this must reach the running minimum. Rounding
/// makes a computed distance differ from its box's by ulps of metres; the slack (1 nm) keeps
/// skipping exact, so the result is the one of checking every pair.
inline constexpr double kClearanceSlack = 1e-9;

/// The smallest clearance of a set of body pairs: distance minus both half-widths (negative: an
/// overlap, its depth when the cores are apart, minus the half-widths' sum when they cross).
struct Clearance {
  double value = std::numeric_limits<double>::infinity();  ///< m; +inf when no pair is checked
  std::int8_t body_a = -1, body_b = -1;                    ///< the pair (body_a < body_b)
};
struct PoseClearance {
  Clearance all;    ///< link-link and crank-platform pairs
  Clearance links;  ///< link-link pairs only
};
/// Pairs checked: every link of leg i with every link of leg j != i, and each crank with the
/// platform (a coupler is jointed to the platform, so it is not checked against it); only pairs
/// on the same layer.
PoseClearance pose_clearance(const Design& design, const IkResult& ik);
/// The same, skipping the pairs that cannot come below `below` (their boxes' distance minus the
/// half-widths is no smaller): exact wherever the result is below `below`. Used along a motion,
/// where only the running minimum matters.
PoseClearance pose_clearance(const Design& design, const IkResult& ik, const PoseClearance& below);

/// Passive-joint angles of one pose, rad in (-pi, pi].
struct JointAngles {
  Vec3 elbow = Vec3::Zero();           ///< alpha_i - theta_i: the coupler relative to the crank
  /// alpha_i - angle of -R(phi) cb_i: the coupler relative to the platform joint's direction
  /// towards the centre (0: the coupler points at C; +-pi: folded back over the platform)
  Vec3 platform_joint = Vec3::Zero();
};
JointAngles joint_angles(const IkResult& ik, const Pose& p);
/// One leg's entries of JointAngles (the same bits).
inline double elbow_angle(const LegSolution& s) {
  // The angle from a to b is atan2(a x b, a . b): one atan2, already in (-pi, pi].
  return std::atan2(cross2(s.u_theta, s.u_alpha), s.u_theta.dot(s.u_alpha));
}
inline double platform_joint_angle(const LegSolution& s, const Pose& p) {
  // From the direction B_i -> C (-arm) to the coupler's: 0 when the coupler points at the
  // platform centre, +-pi when it is folded back over the platform.
  const Vec2 arm = platform_arm(s, p);
  return std::atan2(cross2(Vec2(-arm), s.u_alpha), Vec2(-arm).dot(s.u_alpha));
}
/// One step of a joint angle made continuous along a motion: the previous continuous value plus
/// the step from the previous raw angle wrapped into (-pi, pi] (one 2 pi at most: the step
/// between two samples is small). prev_raw becomes raw.
inline double unwrap_angle(double raw, double& prev_raw, double prev) {
  constexpr double pi = 3.141592653589793238462643383279502884;
  double step = raw - prev_raw;
  if (step > pi) step -= 2.0 * pi;
  if (step < -pi) step += 2.0 * pi;
  prev_raw = raw;
  return prev + step;
}

/// The worst platform error of one pose over the resolution box |dtheta_i| <= crank_resolution_i,
/// |ds_i| <= carriage_resolution_i (moving axes only): dp = J_p^-1 (J_theta dtheta + diag(n_i . u_i) ds)
/// (the velocity constraint of docs/model.md with the base moving along u_i).
struct PoseError {
  double position = 0.0;     ///< m: max |(dp_x, dp_y)|, reached at a vertex of the box
  double orientation = 0.0;  ///< rad: max |dp_phi| = sum_j |K_phi,j| res_j
};
/// K = dp/dq, columns (dtheta_1..3, ds_1..3).
Eigen::Matrix<double, 3, 6> resolution_map(const Design& design, const IkResult& ik, const Jacobians& jac);
PoseError resolution_error(const Design& design, const IkResult& ik, const Jacobians& jac,
                           const std::array<bool, 3>& moving);
/// The same by enumerating every vertex of the box (the reference of resolution_error).
PoseError resolution_error_vertices(const Design& design, const IkResult& ik, const Jacobians& jac,
                                    const std::array<bool, 3>& moving);

/// 1 / cond of the dimensionally homogeneous Jacobian J_h = J_theta^-1 J_p diag(1, 1, 1/L)
/// (thetadot = J_h (xdot, ydot, L phidot)), L the characteristic length; in [0, 1].
double dexterity(const Design& design, const Jacobians& jac);

/// An axis-aligned box, grown point by point.
struct Box {
  double x_min = std::numeric_limits<double>::infinity(), x_max = -std::numeric_limits<double>::infinity();
  double y_min = std::numeric_limits<double>::infinity(), y_max = -std::numeric_limits<double>::infinity();
  /// Adds the disc of radius r around p.
  void add(const Vec2& p, double r = 0.0) {
    x_min = std::min(x_min, p.x() - r);
    x_max = std::max(x_max, p.x() + r);
    y_min = std::min(y_min, p.y() - r);
    y_max = std::max(y_max, p.y() + r);
  }
  double width() const { return x_max - x_min; }
  double height() const { return y_max - y_min; }
  double area() const { return width() * height(); }
};
/// Adds what the machine occupies at one pose: cranks and couplers as capsules, the platform's
/// triangle grown by its width (a capsule's box is its end discs' box).
void add_pose_footprint(Box& box, const Design& design, const IkResult& ik);
/// One leg's part of add_pose_footprint.
void add_leg_footprint(Box& box, const Design& design, int leg, const LegSolution& s);
/// Adds the rails of the moving axes over their strokes (A0_i +- stroke_i / 2 u_i); a fixed
/// axis adds its base joint only.
void add_rail_footprint(Box& box, const Design& design, const std::array<bool, 3>& moving);

/// The buildable measures of a design in one mode along a motion (docs/model.md).
struct BuildMetrics {
  bool evaluated = false;  ///< false: some sample unreachable or singular (values NaN)
  double min_clearance = nan();
  std::int32_t min_clearance_sample = -1;
  std::int8_t min_clearance_body_a = -1, min_clearance_body_b = -1;
  double min_link_clearance = nan();
  std::int32_t min_link_clearance_sample = -1;
  std::int8_t min_link_clearance_body_a = -1, min_link_clearance_body_b = -1;
  std::array<double, 3> elbow_min{nan(), nan(), nan()}, elbow_max{nan(), nan(), nan()};  ///< rad, continuous along the motion
  std::array<double, 3> platform_joint_min{nan(), nan(), nan()}, platform_joint_max{nan(), nan(), nan()};
  double max_position_error = nan();     ///< m
  double max_orientation_error = nan();  ///< rad
  double min_dexterity = nan();
  double max_motor_speed = nan();         ///< rad/s, max over motors and samples of |thetadot_i|
  double max_motor_acceleration = nan();  ///< rad/s^2, of |thetaddot_i|
  double footprint_width = nan(), footprint_height = nan(), footprint_area = nan();  ///< m, m, m^2
  /// Samples where max_position_error, max_orientation_error, min_dexterity, max_motor_speed and
  /// max_motor_acceleration are reached (first such sample), -1 when not evaluated.
  std::int32_t position_error_sample = -1, orientation_error_sample = -1, dexterity_sample = -1;
  std::int32_t motor_speed_sample = -1, motor_acceleration_sample = -1;

  static constexpr double nan() { return std::numeric_limits<double>::quiet_NaN(); }
};

/// Evaluates the measures along a sampled trajectory in one mode, the axes held at the design's
/// offsets; `moving` marks the study's active axes (their rails and carriage resolution count).
BuildMetrics evaluate_build(const Design& design, const SampledTrajectory& traj, WorkingMode mode,
                            const std::array<bool, 3>& moving);
/// The same with the axes moving during the motion (an online design): axis i follows the path
/// with control values values[i] on `table` (table samples == traj samples; an empty span, or a
/// null table, keeps it at its design offset). Per sample the legs' bases sit at s_i(t_k), the
/// motor rates are the moving-base ones (leg_rates with v_A = sdot_i u_i, a_A = sddot_i u_i) and
/// the rails of `moving` count over their whole strokes. With every axis at rest it is the
/// overload above, bit for bit.
BuildMetrics evaluate_build(const Design& design, const SampledTrajectory& traj, WorkingMode mode,
                            const std::array<bool, 3>& moving, const AxisPathTable* table,
                            const std::array<std::span<const double>, 3>& values);

}  // namespace pkmx
