#include "core/buildable.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <bit>
#include <cmath>
#include <numbers>

namespace pkmx {
namespace {

// z of (b - a) x (c - a): > 0 when c lies left of a -> b.
double orient(const Vec2& a, const Vec2& b, const Vec2& c) { return cross2(Vec2(b - a), Vec2(c - a)); }

// c on the segment [a, b], given that the three are collinear.
bool on_segment(const Vec2& a, const Vec2& b, const Vec2& c) {
  return std::min(a.x(), b.x()) <= c.x() && c.x() <= std::max(a.x(), b.x()) && std::min(a.y(), b.y()) <= c.y() &&
         c.y() <= std::max(a.y(), b.y());
}

bool in_triangle(const Vec2& p, const std::array<Vec2, 3>& t) {
  const double d0 = orient(t[0], t[1], p), d1 = orient(t[1], t[2], p), d2 = orient(t[2], t[0], p);
  const bool negative = d0 < 0.0 || d1 < 0.0 || d2 < 0.0;
  const bool positive = d0 > 0.0 || d1 > 0.0 || d2 > 0.0;
  return !(negative && positive);
}

void offer(Clearance& c, double value, int a, int b) {
  if (value < c.value) {
    c.value = value;
    c.body_a = static_cast<std::int8_t>(a);
    c.body_b = static_cast<std::int8_t>(b);
  }
}

}  // namespace

const char* body_name(int body) {
  static constexpr const char* kNames[] = {"crank1", "crank2", "crank3", "coupler1", "coupler2", "coupler3", "platform"};
  return body >= 0 && body <= kPlatformBody ? kNames[body] : "";
}

double point_segment_distance(const Vec2& p, const Vec2& a, const Vec2& b) {
  const Vec2 ab = b - a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0.0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (p - (a + t * ab)).norm();
}

bool segments_intersect(const Vec2& a0, const Vec2& a1, const Vec2& b0, const Vec2& b1) {
  const double d1 = orient(b0, b1, a0), d2 = orient(b0, b1, a1);
  const double d3 = orient(a0, a1, b0), d4 = orient(a0, a1, b1);
  if (((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0)) && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))) {
    return true;
  }
  return (d1 == 0.0 && on_segment(b0, b1, a0)) || (d2 == 0.0 && on_segment(b0, b1, a1)) ||
         (d3 == 0.0 && on_segment(a0, a1, b0)) || (d4 == 0.0 && on_segment(a0, a1, b1));
}

double segment_distance(const Vec2& a0, const Vec2& a1, const Vec2& b0, const Vec2& b1) {
  if (segments_intersect(a0, a1, b0, b1)) return 0.0;
  // Apart in the plane: the closest pair has an end point of one of the segments.
  return std::min(std::min(point_segment_distance(a0, b0, b1), point_segment_distance(a1, b0, b1)),
                  std::min(point_segment_distance(b0, a0, a1), point_segment_distance(b1, a0, a1)));
}

double segment_triangle_distance(const Vec2& a0, const Vec2& a1, const std::array<Vec2, 3>& t) {
  if (in_triangle(a0, t) || in_triangle(a1, t)) return 0.0;
  return std::min(std::min(segment_distance(a0, a1, t[0], t[1]), segment_distance(a0, a1, t[1], t[2])),
                  segment_distance(a0, a1, t[2], t[0]));
}

double box_distance(const Vec2& lo_a, const Vec2& hi_a, const Vec2& lo_b, const Vec2& hi_b) {
  const double gx = std::max({0.0, lo_b.x() - hi_a.x(), lo_a.x() - hi_b.x()});
  const double gy = std::max({0.0, lo_b.y() - hi_a.y(), lo_a.y() - hi_b.y()});
  return std::sqrt(gx * gx + gy * gy);  // a bound, compared with a slack: no need for hypot's care
}

namespace {

// Distance between the boxes of segments [a0, a1] and [b0, b1]: a lower bound of theirs.
double box_gap(const Vec2& a0, const Vec2& a1, const Vec2& b0, const Vec2& b1) {
  return box_distance(a0.cwiseMin(a1), a0.cwiseMax(a1), b0.cwiseMin(b1), b0.cwiseMax(b1));
}

}  // namespace

PoseClearance pose_clearance(const Design& design, const IkResult& ik) {
  PoseClearance none;
  return pose_clearance(design, ik, none);
}

PoseClearance pose_clearance(const Design& design, const IkResult& ik, const PoseClearance& below) {
  PoseClearance out;
  // Link k of leg i: k = 0 crank (A, M), k = 1 coupler (M, B).
  auto start = [&](int i, int k) -> const Vec2& { return k == 0 ? ik.legs[i].base_A : ik.legs[i].elbow_M; };
  auto end = [&](int i, int k) -> const Vec2& { return k == 0 ? ik.legs[i].elbow_M : ik.legs[i].platform_B; };
  auto shape = [&](int i, int k) -> const BodyShape& {
    return k == 0 ? design.build[i].crank : design.build[i].coupler;
  };
  for (int i = 0; i < 3; ++i) {
    for (int j = i + 1; j < 3; ++j) {
      for (int ki = 0; ki < 2; ++ki) {
        for (int kj = 0; kj < 2; ++kj) {
          const BodyShape& si = shape(i, ki);
          const BodyShape& sj = shape(j, kj);
          if (si.layer != sj.layer) continue;
          const double bound = si.width + sj.width;
          // A link pair matters only below the running link minimum (>= the overall one).
          if (box_gap(start(i, ki), end(i, ki), start(j, kj), end(j, kj)) - bound - kClearanceSlack >=
              below.links.value) {
            continue;
          }
          const double c = segment_distance(start(i, ki), end(i, ki), start(j, kj), end(j, kj)) - si.width - sj.width;
          const int a = 3 * ki + i, b = 3 * kj + j;
          offer(out.links, c, std::min(a, b), std::max(a, b));
        }
      }
    }
  }
  out.all = out.links;
  const std::array<Vec2, 3> triangle{ik.legs[0].platform_B, ik.legs[1].platform_B, ik.legs[2].platform_B};
  const BodyShape& platform = design.platform_shape;
  for (int i = 0; i < 3; ++i) {
    const BodyShape& crank = design.build[i].crank;
    if (crank.layer != platform.layer) continue;
    const Vec2 lo = triangle[0].cwiseMin(triangle[1]).cwiseMin(triangle[2]);
    const Vec2 hi = triangle[0].cwiseMax(triangle[1]).cwiseMax(triangle[2]);
    if (box_distance(ik.legs[i].base_A.cwiseMin(ik.legs[i].elbow_M), ik.legs[i].base_A.cwiseMax(ik.legs[i].elbow_M), lo,
                     hi) - crank.width - platform.width - kClearanceSlack >=
        below.all.value) {
      continue;
    }
    const double c = segment_triangle_distance(ik.legs[i].base_A, ik.legs[i].elbow_M, triangle) - crank.width - platform.width;
    offer(out.all, c, kCrankBody + i, kPlatformBody);
  }
  return out;
}

JointAngles joint_angles(const IkResult& ik, const Pose& p) {
  JointAngles out;
  for (int i = 0; i < 3; ++i) {
    out.elbow[i] = elbow_angle(ik.legs[i]);
    out.platform_joint[i] = platform_joint_angle(ik.legs[i], p);
  }
  return out;
}

Eigen::Matrix<double, 3, 6> resolution_map(const Design& design, const IkResult& ik, const Jacobians& jac) {
  Eigen::Matrix<double, 3, 6> D = Eigen::Matrix<double, 3, 6>::Zero();
  for (int i = 0; i < 3; ++i) {
    const LegSolution& s = ik.legs[i];
    D(i, i) = jac.J_theta[i];
    D(i, 3 + i) = Vec2(s.platform_B - s.elbow_M).dot(design.legs[i].rail);
  }
  return jac.J_p.inverse() * D;
}

namespace {

// The box's half-sides per column of K (0 for a column that does not count).
std::array<double, 6> box_sides(const Design& design, const std::array<bool, 3>& moving) {
  std::array<double, 6> r{};
  for (int i = 0; i < 3; ++i) {
    r[i] = design.build[i].crank_resolution;
    r[3 + i] = moving[i] ? design.build[i].carriage_resolution : 0.0;
  }
  return r;
}

}  // namespace

PoseError resolution_error(const Design& design, const IkResult& ik, const Jacobians& jac,
                           const std::array<bool, 3>& moving) {
  const Eigen::Matrix<double, 3, 6> K = resolution_map(design, ik, jac);
  const std::array<double, 6> r = box_sides(design, moving);
  // The columns that count, scaled by their half-sides: dp = sum_j sigma_j c_j, sigma_j = +-1.
  std::array<Vec2, 6> c{};
  int m = 0;
  PoseError out;
  for (int j = 0; j < 6; ++j) {
    if (!(r[j] > 0.0)) continue;
    c[m++] = r[j] * Vec2(K(0, j), K(1, j));
    out.orientation += std::abs(K(2, j)) * r[j];
  }
  if (m == 0) return out;
  // |dp_xy| is convex in sigma: its maximum over the box is at a vertex; sigma and -sigma give the
  // same norm, so the first sign is fixed. The vertices in Gray-code order: one sign flips per step.
  Vec2 d = c[0];
  for (int j = 1; j < m; ++j) d += c[j];
  double best = d.squaredNorm();
  for (unsigned v = 1; v < (1U << (m - 1)); ++v) {
    const int j = 1 + std::countr_zero(v);  // the sign that flips from Gray code v - 1 to v
    const bool now_negative = ((v ^ (v >> 1)) >> (j - 1)) & 1U;
    d += now_negative ? Vec2(-2.0 * c[j]) : Vec2(2.0 * c[j]);
    best = std::max(best, d.squaredNorm());
  }
  out.position = std::sqrt(best);
  return out;
}

PoseError resolution_error_vertices(const Design& design, const IkResult& ik, const Jacobians& jac,
                                    const std::array<bool, 3>& moving) {
  const Eigen::Matrix<double, 3, 6> K = resolution_map(design, ik, jac);
  const std::array<double, 6> r = box_sides(design, moving);
  PoseError out;
  for (unsigned v = 0; v < 64U; ++v) {
    Eigen::Matrix<double, 6, 1> dq;
    for (int j = 0; j < 6; ++j) dq[j] = ((v >> j) & 1U) ? -r[j] : r[j];
    const Vec3 dp = K * dq;
    out.position = std::max(out.position, std::hypot(dp.x(), dp.y()));
    out.orientation = std::max(out.orientation, std::abs(dp.z()));
  }
  return out;
}

double dexterity(const Design& design, const Jacobians& jac) {
  Mat3 J = jac.J_theta.cwiseInverse().asDiagonal() * jac.J_p;
  J.col(2) /= design.characteristic_length;
  Eigen::SelfAdjointEigenSolver<Mat3> eig;
  eig.computeDirect(J.transpose() * J, Eigen::EigenvaluesOnly);
  const Vec3 l = eig.eigenvalues();  // ascending
  if (!(l[2] > 0.0)) return 0.0;
  return std::sqrt(std::max(l[0], 0.0) / l[2]);
}

void add_leg_footprint(Box& box, const Design& design, int leg, const LegSolution& s) {
  const double wp = design.platform_shape.width;
  const double wc = design.build[leg].crank.width;
  const double wk = design.build[leg].coupler.width;
  box.add(s.base_A, wc);
  box.add(s.elbow_M, std::max(wc, wk));
  box.add(s.platform_B, std::max(wk, wp));
}

void add_pose_footprint(Box& box, const Design& design, const IkResult& ik) {
  for (int i = 0; i < 3; ++i) add_leg_footprint(box, design, i, ik.legs[i]);
}

void add_rail_footprint(Box& box, const Design& design, const std::array<bool, 3>& moving) {
  for (int i = 0; i < 3; ++i) {
    const Leg& leg = design.legs[i];
    if (moving[i]) {
      box.add(Vec2(leg.base0 + 0.5 * leg.stroke * leg.rail));
      box.add(Vec2(leg.base0 - 0.5 * leg.stroke * leg.rail));
    } else {
      box.add(leg.base());
    }
  }
}

BuildMetrics evaluate_build(const Design& design, const SampledTrajectory& traj, WorkingMode mode,
                            const std::array<bool, 3>& moving) {
  return evaluate_build(design, traj, mode, moving, nullptr, {});
}

BuildMetrics evaluate_build(const Design& design, const SampledTrajectory& traj, WorkingMode mode,
                            const std::array<bool, 3>& moving, const AxisPathTable* table,
                            const std::array<std::span<const double>, 3>& values) {
  constexpr double inf = std::numeric_limits<double>::infinity();
  BuildMetrics out;
  Clearance all, links;
  std::int32_t all_k = -1, links_k = -1;
  Vec3 elbow_prev = Vec3::Zero(), joint_prev = Vec3::Zero(), elbow_raw = Vec3::Zero(), joint_raw = Vec3::Zero();
  Vec3 elbow_lo = Vec3::Constant(inf), elbow_hi = Vec3::Constant(-inf);
  Vec3 joint_lo = Vec3::Constant(inf), joint_hi = Vec3::Constant(-inf);
  double position = 0.0, orientation = 0.0, dex = inf, speed = 0.0, accel = 0.0;
  Box box;
  add_rail_footprint(box, design, moving);
  // The design with the axes where they are at the sample (a fixed-size copy), and the bases'
  // velocity and acceleration (exact zeros at rest: leg_rates' moving-base form is then the
  // fixed-base one bit for bit).
  Design at = design;
  std::array<Vec2, 3> v_A{Vec2::Zero(), Vec2::Zero(), Vec2::Zero()}, a_A = v_A;
  for (std::size_t k = 0; k < traj.size(); ++k) {
    const Pose& p = traj.p[k];
    for (std::size_t i = 0; i < 3; ++i) {
      if (table == nullptr || values[i].empty()) continue;
      const AxisState a = table->at(k, values[i]);
      Leg& leg = at.legs[i];
      leg.offset = a.s;
      v_A[i] = a.s_dot * leg.rail;
      a_A[i] = a.s_ddot * leg.rail;
    }
    const IkResult ik = inverse_kinematics(at, p, mode);
    if (!ik.reachable) return BuildMetrics{};
    const Jacobians jac = jacobians(at, p, ik);
    if (!(jac.type1_margin > 0.0) || jac.det_Jp == 0.0) return BuildMetrics{};

    const PoseClearance c = pose_clearance(at, ik, PoseClearance{all, links});
    if (c.all.value < all.value) {
      all = c.all;
      all_k = static_cast<std::int32_t>(k);
    }
    if (c.links.value < links.value) {
      links = c.links;
      links_k = static_cast<std::int32_t>(k);
    }

    // Continuous along the motion: each sample's angle is the previous one plus the wrapped step.
    const JointAngles a = joint_angles(ik, p);
    for (int i = 0; i < 3; ++i) {
      const double e = k == 0 ? (elbow_raw[i] = a.elbow[i]) : unwrap_angle(a.elbow[i], elbow_raw[i], elbow_prev[i]);
      const double j = k == 0 ? (joint_raw[i] = a.platform_joint[i])
                              : unwrap_angle(a.platform_joint[i], joint_raw[i], joint_prev[i]);
      elbow_prev[i] = e;
      joint_prev[i] = j;
      elbow_lo[i] = std::min(elbow_lo[i], e);
      elbow_hi[i] = std::max(elbow_hi[i], e);
      joint_lo[i] = std::min(joint_lo[i], j);
      joint_hi[i] = std::max(joint_hi[i], j);
    }

    const auto ks = static_cast<std::int32_t>(k);
    const PoseError err = resolution_error(at, ik, jac, moving);
    if (err.position > position || k == 0) {
      position = err.position;
      out.position_error_sample = ks;
    }
    if (err.orientation > orientation || k == 0) {
      orientation = err.orientation;
      out.orientation_error_sample = ks;
    }
    const double d = dexterity(at, jac);
    if (d < dex) {
      dex = d;
      out.dexterity_sample = ks;
    }

    for (int i = 0; i < 3; ++i) {
      Vec2 v_B, a_B;
      platform_joint_motion(platform_arm(ik.legs[i], p), traj.pdot[k], traj.pddot[k], v_B, a_B);
      const LegRates r = leg_rates(at.legs[i], ik.legs[i], v_B, a_B, v_A[static_cast<std::size_t>(i)],
                                   a_A[static_cast<std::size_t>(i)]);
      if (std::abs(r.theta_dot) > speed || out.motor_speed_sample < 0) {
        speed = std::max(speed, std::abs(r.theta_dot));
        out.motor_speed_sample = ks;
      }
      if (std::abs(r.theta_ddot) > accel || out.motor_acceleration_sample < 0) {
        accel = std::max(accel, std::abs(r.theta_ddot));
        out.motor_acceleration_sample = ks;
      }
    }
    add_pose_footprint(box, at, ik);
  }
  if (traj.size() == 0) return out;
  out.evaluated = true;
  out.min_clearance = all.value;
  out.min_clearance_sample = all_k;
  out.min_clearance_body_a = all.body_a;
  out.min_clearance_body_b = all.body_b;
  out.min_link_clearance = links.value;
  out.min_link_clearance_sample = links_k;
  out.min_link_clearance_body_a = links.body_a;
  out.min_link_clearance_body_b = links.body_b;
  for (int i = 0; i < 3; ++i) {
    out.elbow_min[i] = elbow_lo[i];
    out.elbow_max[i] = elbow_hi[i];
    out.platform_joint_min[i] = joint_lo[i];
    out.platform_joint_max[i] = joint_hi[i];
  }
  out.max_position_error = position;
  out.max_orientation_error = orientation;
  out.min_dexterity = dex;
  out.max_motor_speed = speed;
  out.max_motor_acceleration = accel;
  out.footprint_width = box.width();
  out.footprint_height = box.height();
  out.footprint_area = box.area();
  return out;
}

}  // namespace pkmx
