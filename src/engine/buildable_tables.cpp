#include "engine/buildable_tables.hpp"

#include <oneapi/tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

#include "core/kinematics.hpp"

namespace pkmx {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
// Samples per run of the link-pair box test.
constexpr std::size_t kChunk = 32;
// Seeds: the bounds at every kStride-th sample (and the last), whose extremes are evaluated
// exactly before the pass over every sample: the values kept so are a stride's travel away from
// the extremes at most, close enough that the pass leaves a few samples only (the tightest of
// those then gives better kept values).
constexpr std::size_t kStride = 16;
// Half runs of the stride: each is bounded from its nearer strided sample (the first half's
// start, the second's end) and how far the legs' rows drift from there over the half.
constexpr std::size_t kHalf = kStride / 2;
// The strided sample a half run is bounded from (its index among them; the last is K - 1).
std::size_t half_reference(std::size_t u, std::size_t samples) {
  const std::size_t last = (samples - 1) / kStride + ((samples - 1) % kStride != 0 ? 1 : 0);
  return std::min((u + 1) / 2, last);  // u / 2 for even u
}
std::size_t strided_at(std::size_t j, std::size_t samples) { return std::min(j * kStride, samples - 1); }
// Roundings of the perturbation bounds' few positive terms: far below this.
constexpr double kIntervalSlack = 1e-12;
// The per-design bounds of the resolution error and the dexterity are computed in another
// order than the scalar route's (cross products instead of Eigen's inverse, Newton steps on
// the characteristic cubic instead of the closed form): a sample is ruled out only when its
// bound misses the kept value by more than these (relative, absolute).
constexpr double kRelativeSlack = 1e-6;
constexpr double kPositionSlack = 1e-15;   // m
constexpr double kDexteritySlack = 1e-9;   // 1

using Reach = BuildTables::Reach;

// The least (value, sample, pair) of those offered, whatever their order: pose_clearance's update
// (strictly smaller values win, so the first sample and pair stay) when offered in its order.
void offer(Reach& r, double value, std::size_t sample, int order) {
  const auto k = static_cast<std::int32_t>(sample);
  if (value < r.value || (value == r.value && (k < r.sample || (k == r.sample && order < r.order)))) {
    r.value = value;
    r.sample = k;
    r.order = static_cast<std::int8_t>(order);
  }
}

// The smaller in pose_clearance's order of visit: value, then sample, then pair.
bool before(const Reach& a, const Reach& b) {
  if (a.value != b.value) return a.value < b.value;
  if (a.sample != b.sample) return a.sample < b.sample;
  return a.order < b.order;
}

// The bodies of a pair by its place in pose_clearance's order: link pairs (i < j, crank or
// coupler of each) first, then each crank with the platform.
void bodies(int order, std::int8_t& a, std::int8_t& b) {
  if (order < 0) {
    a = b = -1;
    return;
  }
  if (order >= 12) {
    a = static_cast<std::int8_t>(kCrankBody + order - 12);
    b = static_cast<std::int8_t>(kPlatformBody);
    return;
  }
  static constexpr int kPairs[3][2] = {{0, 1}, {0, 2}, {1, 2}};
  const int pair = order / 4, ki = (order / 2) % 2, kj = order % 2;
  const int x = 3 * ki + kPairs[pair][0], y = 3 * kj + kPairs[pair][1];
  a = static_cast<std::int8_t>(std::min(x, y));
  b = static_cast<std::int8_t>(std::max(x, y));
}

Vec2 lo(const Box& b) { return {b.x_min, b.y_min}; }
Vec2 hi(const Box& b) { return {b.x_max, b.y_max}; }

}  // namespace

BuildTables::BuildTables(const Design& design, const std::array<Grid, 3>& offsets, const SampledTrajectory& traj,
                         const std::vector<WorkingMode>& modes, const std::array<bool, 3>& moving, bool parallel)
    : traj_(&traj), moving_(moving), samples_count_(traj.size()) {
  for (int i = 0; i < 3; ++i) {
    offsets_[i] = offsets[i].size();
    max_offsets_ = std::max(max_offsets_, offsets_[i]);
    crank_[i] = design.build[i].crank;
    coupler_[i] = design.build[i].coupler;
  }
  chunks_ = (samples_count_ + kChunk - 1) / kChunk;
  triangle_.resize(samples_count_);
  for (std::size_t k = 0; k < samples_count_; ++k)
    for (int i = 0; i < 3; ++i) triangle_[k][i] = platform_joint_world(design.legs[i], traj.p[k]);
  std::array<std::array<bool, 2>, 3> needed{};
  for (const WorkingMode m : modes)
    for (int i = 0; i < 3; ++i) needed[i][m.sign(i) > 0 ? 1 : 0] = true;
  const std::size_t entries = 3 * 2 * max_offsets_;
  legs_.resize(entries);
  rows_ = std::make_unique_for_overwrite<double[]>(entries * kFields * samples_count_);
  chunk_boxes_.resize(entries * chunks_);
  chunk_radius_.resize(entries * chunks_);
  halves_ = (samples_count_ + kHalf - 1) / kHalf;
  strided_count_ = samples_count_ == 0
                       ? 0
                       : (samples_count_ - 1) / kStride + 1 + ((samples_count_ - 1) % kStride != 0 ? 1 : 0);
  strided_rows_ = std::make_unique_for_overwrite<double[]>(entries * 5 * strided_count_);
  drift_.resize(entries * kDriftFields * halves_);
  struct LegJob {
    int leg, sign_index;
    std::uint32_t offset;
  };
  std::vector<LegJob> jobs;
  for (int i = 0; i < 3; ++i)
    for (int s = 0; s < 2; ++s)
      if (needed[i][s])
        for (std::uint32_t o = 0; o < offsets_[i]; ++o) jobs.push_back({i, s, o});
  auto run = [&](std::size_t n, auto&& f) {
    if (parallel) {
      oneapi::tbb::parallel_for(std::size_t{0}, n, f);
    } else {
      for (std::size_t j = 0; j < n; ++j) f(j);
    }
  };
  run(jobs.size(), [&](std::size_t j) {
    build_leg(design, jobs[j].leg, jobs[j].sign_index, jobs[j].offset, offsets[jobs[j].leg][jobs[j].offset]);
  });
  // Link pairs of two legs, for the sign pairs the modes use.
  std::array<std::array<bool, 4>, 3> pair_needed{};
  static constexpr int kPairs[3][2] = {{0, 1}, {0, 2}, {1, 2}};
  for (const WorkingMode m : modes)
    for (int p = 0; p < 3; ++p)
      pair_needed[p][(m.sign(kPairs[p][0]) > 0 ? 2 : 0) + (m.sign(kPairs[p][1]) > 0 ? 1 : 0)] = true;
  pairs_.resize(3 * 4 * max_offsets_ * max_offsets_);
  struct PairJob {
    int pair, si, sj;
    std::uint32_t oi;
  };
  std::vector<PairJob> pair_jobs;
  for (int p = 0; p < 3; ++p)
    for (int s = 0; s < 4; ++s)
      if (pair_needed[p][s])
        for (std::uint32_t oi = 0; oi < offsets_[kPairs[p][0]]; ++oi) pair_jobs.push_back({p, s / 2, s % 2, oi});
  run(pair_jobs.size(), [&](std::size_t j) {
    const PairJob& q = pair_jobs[j];
    for (std::uint32_t oj = 0; oj < offsets_[kPairs[q.pair][1]]; ++oj) build_pair(design, q.pair, q.si, q.sj, q.oi, oj);
  });
}

void BuildTables::build_leg(const Design& design, int i, int sign_index, std::uint32_t offset, double value) {
  Leg leg = design.legs[i];
  leg.offset = value;
  const int sign = sign_index ? +1 : -1;
  const std::size_t e = entry(i, sign_index, offset);
  LegEntry& out = legs_[e];
  out.base = leg.base();
  double* row = rows_.get() + e * kFields * samples_count_;
  const double crank_res = design.build[i].crank_resolution > 0.0 ? design.build[i].crank_resolution : 0.0;
  const double carriage_res =
      moving_[i] && design.build[i].carriage_resolution > 0.0 ? design.build[i].carriage_resolution : 0.0;
  const BodyShape& crank = design.build[i].crank;
  const BodyShape& platform = design.platform_shape;
  const bool platform_pair = crank.layer == platform.layer;
  double elbow_raw = 0.0, joint_raw = 0.0, elbow = 0.0, joint = 0.0;
  for (std::size_t k = 0; k < samples_count_; ++k) {
    const Pose& p = traj_->p[k];
    // evaluate_build's leg: inverse_kinematics solves each leg with exactly these arguments (the
    // platform joint from the table of them: the offset does not enter it).
    const LegSolution s = solve_leg(leg, leg.base(), triangle_[k][i], sign);
    if (!s.reachable || !(std::abs(s.sin_gap) > 0.0)) return;  // out.ok stays false: the scalar route
    const double e_raw = elbow_angle(s), j_raw = platform_joint_angle(s, p);
    if (k == 0) {
      elbow = elbow_raw = e_raw;
      joint = joint_raw = j_raw;
      out.elbow = {elbow, elbow};
      out.joint = {joint, joint};
    } else {
      elbow = unwrap_angle(e_raw, elbow_raw, elbow);
      joint = unwrap_angle(j_raw, joint_raw, joint);
      out.elbow = {std::min(out.elbow[0], elbow), std::max(out.elbow[1], elbow)};
      out.joint = {std::min(out.joint[0], joint), std::max(out.joint[1], joint)};
    }
    Vec2 v_B, a_B;
    platform_joint_motion(platform_arm(s, p), traj_->pdot[k], traj_->pddot[k], v_B, a_B);
    const LegRates r = leg_rates(leg, s, v_B, a_B);
    // Per leg: the first sample of its peak; across legs the first sample of the largest
    // peak is then evaluate_build's (which keeps the first sample where the running peak rises).
    if (std::abs(r.theta_dot) > out.speed) {
      out.speed = std::abs(r.theta_dot);
      out.speed_sample = static_cast<std::int32_t>(k);
    }
    if (std::abs(r.theta_ddot) > out.accel) {
      out.accel = std::abs(r.theta_ddot);
      out.accel_sample = static_cast<std::int32_t>(k);
    }
    add_leg_footprint(out.box, design, i, s);
    if (platform_pair) {
      const std::array<Vec2, 3>& t = triangle_[k];
      const Vec2 t_lo = t[0].cwiseMin(t[1]).cwiseMin(t[2]), t_hi = t[0].cwiseMax(t[1]).cwiseMax(t[2]);
      if (box_distance(s.base_A.cwiseMin(s.elbow_M), s.base_A.cwiseMax(s.elbow_M), t_lo, t_hi) - crank.width -
              platform.width - kClearanceSlack <
          out.crank_platform.value) {
        offer(out.crank_platform, segment_triangle_distance(s.base_A, s.elbow_M, t) - crank.width - platform.width, k,
              12 + i);
      }
    }
    // The Jacobian rows (jacobians(): J_p row (n, n . e_r), J_theta = l1 n . E u_theta) and
    // the leg's weight in the resolution error, max |a_i| over the box: |J_theta| res_theta +
    // |n . u_i| res_s (resolution_map's column pair of the leg).
    const Vec2 n = s.platform_B - s.elbow_M;
    const double j_theta = leg.crank_length * n.dot(perp(s.u_theta));
    row[kMx * samples_count_ + k] = s.elbow_M.x();
    row[kMy * samples_count_ + k] = s.elbow_M.y();
    row[kRx * samples_count_ + k] = n.x();
    row[kRy * samples_count_ + k] = n.y();
    row[kRz * samples_count_ + k] = n.dot(perp(platform_arm(s, p)));
    row[kW * samples_count_ + k] = std::abs(j_theta) * crank_res + std::abs(n.dot(leg.rail)) * carriage_res;
    row[kQ * samples_count_ + k] = 1.0 / j_theta;
    std::array<Box, 2>& chunk = chunk_boxes_[e * chunks_ + k / kChunk];
    chunk[0].add(s.base_A);
    chunk[0].add(s.elbow_M);
    chunk[1].add(s.elbow_M);
    chunk[1].add(s.platform_B);
  }
  // Per run: how far the elbow and the platform joint stray from their places at the run's
  // middle sample (build_pair's Lipschitz bound).
  const double* mx = row + kMx * samples_count_;
  const double* my = row + kMy * samples_count_;
  for (std::size_t c = 0; c < chunks_; ++c) {
    const std::size_t k0 = c * kChunk, k1 = std::min(samples_count_, k0 + kChunk), kc = (k0 + k1 - 1) / 2;
    const Vec2 m_c(mx[kc], my[kc]), b_c = triangle_[kc][i];
    double r_m = 0.0, r_b = 0.0;
    for (std::size_t k = k0; k < k1; ++k) {
      r_m = std::max(r_m, (Vec2(mx[k], my[k]) - m_c).norm());
      r_b = std::max(r_b, (triangle_[k][i] - b_c).norm());
    }
    // The crank's base joint does not move: its ends stray by r_m at most, the coupler's by
    // the larger of the two.
    chunk_radius_[e * chunks_ + c] = {r_m, std::max(r_m, r_b)};
  }
  // Per half run: how far the leg's J_p row, its weight and its row of J_h (but for 1 / L)
  // drift from their values at the half's strided sample (evaluate's perturbation bounds).
  const double* rx = row + kRx * samples_count_;
  const double* ry = row + kRy * samples_count_;
  const double* rz = row + kRz * samples_count_;
  const double* rw = row + kW * samples_count_;
  const double* rq = row + kQ * samples_count_;
  for (std::size_t u = 0; u < halves_; ++u) {
    const std::size_t k0 = u * kHalf, k1 = std::min(samples_count_, k0 + kHalf);
    const std::size_t f = strided_at(half_reference(u, samples_count_), samples_count_);
    double d_row = 0.0, d_weight = 0.0, d_hxy = 0.0, d_hz = 0.0;
    for (std::size_t k = k0; k < k1; ++k) {
      const double dx = rx[k] - rx[f], dy = ry[k] - ry[f], dz = rz[k] - rz[f];
      const double hx = rq[k] * rx[k] - rq[f] * rx[f], hy = rq[k] * ry[k] - rq[f] * ry[f];
      const double hz = rq[k] * rz[k] - rq[f] * rz[f], dw = rw[k] - rw[f];
      d_row = std::max(d_row, dx * dx + dy * dy + dz * dz);
      d_weight = std::max(d_weight, dw * dw);
      d_hxy = std::max(d_hxy, hx * hx + hy * hy);
      d_hz = std::max(d_hz, hz * hz);
    }
    double* d = drift_.data() + e * kDriftFields * halves_ + u;
    d[kDriftRow * halves_] = d_row;
    d[kDriftWeight * halves_] = d_weight;
    d[kDriftHxy * halves_] = d_hxy;
    d[kDriftHz * halves_] = d_hz;
  }
  // The rows at the strided samples, contiguous (evaluate's seeds read them in lanes).
  static constexpr Field kStridedFields[5] = {kRx, kRy, kRz, kW, kQ};
  for (std::size_t f = 0; f < 5; ++f) {
    double* to = strided_rows_.get() + (e * 5 + f) * strided_count_;
    const double* from = row + kStridedFields[f] * samples_count_;
    for (std::size_t j = 0; j < strided_count_; ++j) to[j] = from[strided_at(j, samples_count_)];
  }
  out.ok = true;
}

void BuildTables::build_pair(const Design& design, int pair, int si, int sj, std::uint32_t oi, std::uint32_t oj) {
  static constexpr int kPairs[3][2] = {{0, 1}, {0, 2}, {1, 2}};
  const int i = kPairs[pair][0], j = kPairs[pair][1];
  const std::size_t ei = entry(i, si, oi), ej = entry(j, sj, oj);
  Reach& out = pairs_[pair_entry(pair, si, sj, oi, oj)];
  if (!legs_[ei].ok || !legs_[ej].ok) return;
  // The link pairs on one layer, in pose_clearance's order, with their widths' sum.
  struct Link {
    int ki, kj, order;
    double wi, wj;
  };
  std::array<Link, 4> links{};
  int n_links = 0;
  for (int ki = 0; ki < 2; ++ki)
    for (int kj = 0; kj < 2; ++kj) {
      const BodyShape& a = ki == 0 ? design.build[i].crank : design.build[i].coupler;
      const BodyShape& b = kj == 0 ? design.build[j].crank : design.build[j].coupler;
      if (a.layer == b.layer) links[n_links++] = {ki, kj, pair * 4 + ki * 2 + kj, a.width, b.width};
    }
  if (n_links == 0) return;
  const double* mxi = row(ei, kMx);
  const double* myi = row(ei, kMy);
  const double* mxj = row(ej, kMx);
  const double* myj = row(ej, kMy);
  const Vec2 ai = legs_[ei].base, aj = legs_[ej].base;
  auto end_points = [&](int leg, int link, const Vec2& base, const double* mx, const double* my, std::size_t k,
                        Vec2& a, Vec2& b) {
    const Vec2 m(mx[k], my[k]);
    if (link == 0) {
      a = base;
      b = m;
    } else {
      a = m;
      b = triangle_[k][leg];
    }
  };
  // One sample, the pairs that can still come below `r` (strictly), in order.
  auto sample = [&](std::size_t k, Reach& r) {
    for (int l = 0; l < n_links; ++l) {
      const Link& x = links[l];
      Vec2 a0, a1, b0, b1;
      end_points(i, x.ki, ai, mxi, myi, k, a0, a1);
      end_points(j, x.kj, aj, mxj, myj, k, b0, b1);
      if (box_distance(a0.cwiseMin(a1), a0.cwiseMax(a1), b0.cwiseMin(b1), b0.cwiseMax(b1)) - (x.wi + x.wj) -
              kClearanceSlack >=
          r.value) {
        continue;
      }
      offer(r, segment_distance(a0, a1, b0, b1) - x.wi - x.wj, k, x.order);
    }
  };
  // A lower bound per run of samples, the tighter of two: the distance of the links' boxes over
  // the run, and the links' distance at the run's middle sample less how far their ends stray
  // from there over the run (a segment whose two ends move by r at most moves by r at most: the
  // distance of two is 1-Lipschitz in each one's displacement). The middle samples' values are
  // reached values: offered first, they start the minimum low.
  std::array<double, (4096 + kChunk - 1) / kChunk> bound_small{};
  std::array<std::uint32_t, (4096 + kChunk - 1) / kChunk> order_small{};
  std::vector<double> bound_large;
  std::vector<std::uint32_t> order_large;
  double* bound = bound_small.data();
  std::uint32_t* order = order_small.data();
  if (chunks_ > bound_small.size()) {
    bound_large.resize(chunks_);
    order_large.resize(chunks_);
    bound = bound_large.data();
    order = order_large.data();
  }
  for (std::size_t c = 0; c < chunks_; ++c) {
    const std::size_t k0 = c * kChunk, k1 = std::min(samples_count_, k0 + kChunk), kc = (k0 + k1 - 1) / 2;
    double b = kInf;
    for (int l = 0; l < n_links; ++l) {
      const Link& x = links[l];
      const Box& bx = chunk_boxes_[ei * chunks_ + c][x.ki];
      const Box& by = chunk_boxes_[ej * chunks_ + c][x.kj];
      Vec2 a0, a1, b0, b1;
      end_points(i, x.ki, ai, mxi, myi, kc, a0, a1);
      end_points(j, x.kj, aj, mxj, myj, kc, b0, b1);
      const double at_middle = segment_distance(a0, a1, b0, b1) - x.wi - x.wj;
      offer(out, at_middle, kc, x.order);
      const double stray = chunk_radius_[ei * chunks_ + c][x.ki] + chunk_radius_[ej * chunks_ + c][x.kj];
      const double boxes = box_distance(lo(bx), hi(bx), lo(by), hi(by)) - (x.wi + x.wj);
      b = std::min(b, std::max(boxes, at_middle - stray) - kClearanceSlack);
    }
    bound[c] = std::isnan(b) ? -kInf : b;  // no bound: visited first
    order[c] = static_cast<std::uint32_t>(c);
  }
  // The runs by their bounds, lowest first: once a bound reaches the minimum so far, no run left
  // can hold a smaller value. offer keeps the least (value, sample, pair) whatever the order of
  // visit, so the minimum is pose_clearance's first one.
  std::sort(order, order + chunks_, [&](std::uint32_t a, std::uint32_t b) {
    return bound[a] < bound[b] || (bound[a] == bound[b] && a < b);
  });
  for (std::size_t r = 0; r < chunks_; ++r) {
    const std::size_t c = order[r];
    if (!(bound[c] < out.value)) break;
    for (std::size_t k = c * kChunk; k < std::min(samples_count_, (c + 1) * kChunk); ++k) sample(k, out);
  }
}

namespace {

// A design's three legs' tabled rows at the samples (BuildTables' fields).
struct Rows {
  const double *x1, *y1, *z1, *x2, *y2, *z2, *x3, *y3, *z3;  // J_p rows
  const double *w1, *w2, *w3;                                 // the legs' resolution weights
  const double *q1, *q2, *q3;                                 // 1 / J_theta_i
  double inv_l;                                               // 1 / characteristic length
};

// Bounds at sample k: pos2, the square of the worst position error over the resolution box
// (of its value: the bound is the value computed another way); ori, the orientation error
// (likewise); dex2, a lower bound of the squared dexterity, tightened by kNewton steps; top and
// bottom, the upper bound of the largest eigenvalue of J_h^T J_h and the lower of the smallest
// those steps reach.
template <int kNewton>
[[gnu::always_inline]] inline void bound_sample(const Rows& r, std::size_t k, double& pos2, double& ori, double& dex2,
                                               double& top, double& bottom, double& inverse) {
  const double x1 = r.x1[k], y1 = r.y1[k], z1 = r.z1[k], x2 = r.x2[k], y2 = r.y2[k], z2 = r.z2[k];
  const double x3 = r.x3[k], y3 = r.y3[k], z3 = r.z3[k];
  // J_p^-1 = [r2 x r3, r3 x r1, r1 x r2] / det: column i is leg i's direction in dp.
  const double c1x = y2 * z3 - z2 * y3, c1y = z2 * x3 - x2 * z3, c1z = x2 * y3 - y2 * x3;
  const double c2x = y3 * z1 - z3 * y1, c2y = z3 * x1 - x3 * z1, c2z = x3 * y1 - y3 * x1;
  const double c3x = y1 * z2 - z1 * y2, c3y = z1 * x2 - x1 * z2, c3z = x1 * y2 - y1 * x2;
  const double det = x1 * c1x + y1 * c1y + z1 * c1z;
  const double inv = 1.0 / std::abs(det);
  inverse = std::sqrt(c1x * c1x + c1y * c1y + c1z * c1z + c2x * c2x + c2y * c2y + c2z * c2z + c3x * c3x +
                      c3y * c3y + c3z * c3z) * inv;  // ||J_p^-1||_F
  // The box's worst vertex: |a_i| = w_i (the leg's motor and carriage steps add along one
  // column), the signs of legs 2 and 3 free, the first fixed.
  const double w1 = r.w1[k], w2 = r.w2[k], w3 = r.w3[k];
  const double ax = w1 * c1x, ay = w1 * c1y, bx = w2 * c2x, by = w2 * c2y, cx = w3 * c3x, cy = w3 * c3y;
  const double pp = (ax + bx + cx) * (ax + bx + cx) + (ay + by + cy) * (ay + by + cy);
  const double pm = (ax + bx - cx) * (ax + bx - cx) + (ay + by - cy) * (ay + by - cy);
  const double mp = (ax - bx + cx) * (ax - bx + cx) + (ay - by + cy) * (ay - by + cy);
  const double mm = (ax - bx - cx) * (ax - bx - cx) + (ay - by - cy) * (ay - by - cy);
  pos2 = std::max(std::max(pp, pm), std::max(mp, mm)) * (inv * inv);
  ori = (w1 * std::abs(c1z) + w2 * std::abs(c2z) + w3 * std::abs(c3z)) * inv;
  // Dexterity: J_h = diag(q) J_p diag(1, 1, 1/L), A = J_h^T J_h with the characteristic cubic
  // l^3 - t l^2 + c l - g. Below its smallest root the cubic is concave and increasing, above its
  // largest convex and increasing: Newton steps from g / c (the first step from 0) rise to the
  // smallest root, from t fall to the largest, so their ratio bounds lambda_min / lambda_max
  // from below at every step.
  const double q1 = r.q1[k], q2 = r.q2[k], q3 = r.q3[k];
  const double h1x = x1 * q1, h1y = y1 * q1, h1z = z1 * q1 * r.inv_l;
  const double h2x = x2 * q2, h2y = y2 * q2, h2z = z2 * q2 * r.inv_l;
  const double h3x = x3 * q3, h3y = y3 * q3, h3z = z3 * q3 * r.inv_l;
  const double a00 = h1x * h1x + h2x * h2x + h3x * h3x, a11 = h1y * h1y + h2y * h2y + h3y * h3y;
  const double a22 = h1z * h1z + h2z * h2z + h3z * h3z;
  const double a01 = h1x * h1y + h2x * h2y + h3x * h3y, a02 = h1x * h1z + h2x * h2z + h3x * h3z;
  const double a12 = h1y * h1z + h2y * h2z + h3y * h3z;
  const double t = a00 + a11 + a22;
  const double c = (a00 * a11 - a01 * a01) + (a00 * a22 - a02 * a02) + (a11 * a22 - a12 * a12);
  const double dh = det * q1 * q2 * q3 * r.inv_l;
  const double g = dh * dh;
  // Start: the Laguerre-Samuelson bounds t/3 -+ (2/3) sqrt(t^2 - 3c) (exact when the other two
  // eigenvalues are equal), and g / c (lambda_2 lambda_3 <= c), t.
  const double spread = (2.0 / 3.0) * std::sqrt(std::max(t * t - 3.0 * c, 0.0));
  double lo = std::max(g / c, t / 3.0 - spread), hi = std::min(t, t / 3.0 + spread);
  for (int it = 0; it < kNewton; ++it) {
    // Both steps with one division.
    const double d_lo = (3.0 * lo - 2.0 * t) * lo + c, d_hi = (3.0 * hi - 2.0 * t) * hi + c;
    const double inv_d = 1.0 / (d_lo * d_hi);
    lo -= (((lo - t) * lo + c) * lo - g) * d_hi * inv_d;
    hi -= (((hi - t) * hi + c) * hi - g) * d_lo * inv_d;
  }
  // A step gone astray (an overflow in the shared division) leaves the trivial bound 0.
  if (!(lo >= 0.0 && lo <= hi)) lo = 0.0;
  dex2 = lo / hi;
  top = hi;
  bottom = lo;
}

// Newton steps of the bounds (enough for top to be close to the eigenvalue, which mark's
// dexterity test needs).
constexpr int kNewtonSteps = 7;
// The pass compares cross-multiplied quantities (no division): they differ from the divided
// bound by a few roundings, far below kRelativeSlack; the thresholds are widened by this too.
constexpr double kCrossSlack = 1e-12;

// The rows at samples index[0, m), copied into buffer (15 m doubles): Rows over [0, m), so that
// bound_samples runs over contiguous lanes (a sample at a time, its Newton steps are one chain
// of divisions: latency-bound).
Rows pack(const Rows& r, const std::uint32_t* __restrict index, std::size_t m, double* __restrict buffer) {
  const std::array<const double*, 15> from{r.x1, r.y1, r.z1, r.x2, r.y2, r.z2, r.x3, r.y3,
                                           r.z3, r.w1, r.w2, r.w3, r.q1, r.q2, r.q3};
  for (std::size_t f = 0; f < from.size(); ++f)
    for (std::size_t j = 0; j < m; ++j) buffer[f * m + j] = from[f][index[j]];
  const double* b = buffer;
  return Rows{b,          b + m,      b + 2 * m,  b + 3 * m,  b + 4 * m,  b + 5 * m,  b + 6 * m, b + 7 * m,
              b + 8 * m,  b + 9 * m,  b + 10 * m, b + 11 * m, b + 12 * m, b + 13 * m, b + 14 * m, r.inv_l};
}

// bound_sample at samples [0, n) of contiguous rows (compiled for the widest vectors the machine
// has, chosen at load time).
__attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default"))) void bound_samples(
    const Rows& r, std::size_t n, double* __restrict pos2, double* __restrict ori, double* __restrict dex2,
    double* __restrict top, double* __restrict bottom, double* __restrict inverse) {
  for (std::size_t k = 0; k < n; ++k)
    bound_sample<kNewtonSteps>(r, k, pos2[k], ori[k], dex2[k], top[k], bottom[k], inverse[k]);
}

// The pass over every sample, division-free: bit 0 where the position error can reach v_pos
// (its square), bit 1 the orientation error v_ori, bit 2 where the dexterity (squared) cannot be
// shown above v_dex. The error tests are bound_sample's with both sides multiplied by the
// positive divisor (det^2, |det|). The dexterity's: with p(l) = l^3 - t l^2 + c l - g, the
// characteristic cubic of A = J_h^T J_h (eigenvalues l1 <= l2 <= l3, three real roots), p' > 0
// outside the roots r1 <= r2 of p' (r1 + r2 = 2 t / 3, l1 <= r1 <= l2 <= r2 <= l3), so
//   3 x < t, p'(x) > 0, p(x) < 0 give x < r1 with p increasing up to r1: x < l1;
//   3 y > t, p'(y) > 0, p(y) > 0 give y > r2 with p increasing from r2: y > l3;
// then l1 / l3 > x / y. y (ytop, per sample: a load, not a gather): the larger of the strided
// samples' upper bounds of l3 around the sample, a little above; x = v_dex y. Each sign is
// required by more than a bound of its evaluation's rounding (the sums of the terms' magnitudes
// times kSignSlack), so a sample is ruled out only where the tests hold for the computed t, c, g
// (whose own rounding the slack constants cover, as for bound_sample). NaN anywhere flags the
// sample.
constexpr double kSignSlack = 1e-13;
constexpr double kTopMargin = 1e-7;  // how far above the strided bounds y is taken
__attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default"))) void mark(
    const Rows& r, std::size_t k0, std::size_t k1, const double* __restrict ytop, double v_pos, double v_ori,
    double v_dex, std::uint64_t* __restrict flags) {
  const double vp = v_pos * (1.0 - kCrossSlack), vo = v_ori * (1.0 - kCrossSlack), vd = v_dex * (1.0 + kCrossSlack);
  const double inv_l = r.inv_l;
  const double *__restrict rx1 = r.x1, *__restrict ry1 = r.y1, *__restrict rz1 = r.z1, *__restrict rx2 = r.x2,
               *__restrict ry2 = r.y2, *__restrict rz2 = r.z2, *__restrict rx3 = r.x3, *__restrict ry3 = r.y3,
               *__restrict rz3 = r.z3, *__restrict rw1 = r.w1, *__restrict rw2 = r.w2, *__restrict rw3 = r.w3,
               *__restrict rq1 = r.q1, *__restrict rq2 = r.q2, *__restrict rq3 = r.q3;
  for (std::size_t k = k0; k < k1; ++k) {
    const double y = ytop[k], x = vd * y;
    const double x1 = rx1[k], y1 = ry1[k], z1 = rz1[k], x2 = rx2[k], y2 = ry2[k], z2 = rz2[k];
    const double x3 = rx3[k], y3 = ry3[k], z3 = rz3[k];
    const double c1x = y2 * z3 - z2 * y3, c1y = z2 * x3 - x2 * z3, c1z = x2 * y3 - y2 * x3;
    const double c2x = y3 * z1 - z3 * y1, c2y = z3 * x1 - x3 * z1, c2z = x3 * y1 - y3 * x1;
    const double c3x = y1 * z2 - z1 * y2, c3y = z1 * x2 - x1 * z2, c3z = x1 * y2 - y1 * x2;
    const double det = x1 * c1x + y1 * c1y + z1 * c1z;
    const double w1 = rw1[k], w2 = rw2[k], w3 = rw3[k];
    const double ax = w1 * c1x, ay = w1 * c1y, bx = w2 * c2x, by = w2 * c2y, cx = w3 * c3x, cy = w3 * c3y;
    const double pp = (ax + bx + cx) * (ax + bx + cx) + (ay + by + cy) * (ay + by + cy);
    const double pm = (ax + bx - cx) * (ax + bx - cx) + (ay + by - cy) * (ay + by - cy);
    const double mp = (ax - bx + cx) * (ax - bx + cx) + (ay - by + cy) * (ay - by + cy);
    const double mm = (ax - bx - cx) * (ax - bx - cx) + (ay - by - cy) * (ay - by - cy);
    const double vertex = std::max(std::max(pp, pm), std::max(mp, mm));
    const double o = w1 * std::abs(c1z) + w2 * std::abs(c2z) + w3 * std::abs(c3z);
    const bool pos_out = vertex < vp * (det * det), ori_out = o < vo * std::abs(det);
    // t, c, g of A = H^T H, H = diag(q) J_p diag(1, 1, 1 / L) (rows h_i = q_i r_i'), from
    // the cofactors already at hand, without forming A: t = sum |h_i|^2, c = sum over pairs
    // |h_j x h_k|^2 (Cauchy-Binet), h_j x h_k = q_j q_k (c_ix / L, c_iy / L, c_iz), and
    // g = det(H)^2. Sums of squares: no cancellation.
    const double q1 = rq1[k], q2 = rq2[k], q3 = rq3[k];
    const double il2 = inv_l * inv_l;
    const double t = q1 * q1 * (x1 * x1 + y1 * y1 + z1 * z1 * il2) + q2 * q2 * (x2 * x2 + y2 * y2 + z2 * z2 * il2) +
                     q3 * q3 * (x3 * x3 + y3 * y3 + z3 * z3 * il2);
    const double q23 = q2 * q3, q31 = q3 * q1, q12 = q1 * q2;
    const double c = q23 * q23 * ((c1x * c1x + c1y * c1y) * il2 + c1z * c1z) +
                     q31 * q31 * ((c2x * c2x + c2y * c2y) * il2 + c2z * c2z) +
                     q12 * q12 * ((c3x * c3x + c3y * c3y) * il2 + c3z * c3z);
    const double dh = det * q1 * q23 * inv_l;
    const double g = dh * dh;
    // p and p' at x and y, with the sums of their terms' magnitudes (t, c, g, x, y >= 0).
    const double px = ((x - t) * x + c) * x - g, px_abs = ((x + t) * x + c) * x + g;
    const double dx = (3.0 * x - 2.0 * t) * x + c, dx_abs = (3.0 * x + 2.0 * t) * x + c;
    const double py = ((y - t) * y + c) * y - g, py_abs = ((y + t) * y + c) * y + g;
    const double dy = (3.0 * y - 2.0 * t) * y + c, dy_abs = (3.0 * y + 2.0 * t) * y + c;
    const bool below = (3.0 * x < t) & (dx > kSignSlack * dx_abs) & (px < -kSignSlack * px_abs);
    const bool above = (3.0 * y > t) & (dy > kSignSlack * dy_abs) & (py > kSignSlack * py_abs);
    const bool dex_out = below & above;  // & not &&: no branch, so that the loop vectorises
    // 64-bit flags: lanes as wide as the doubles', so that the vectors stay 8 lanes wide.
    flags[k] = static_cast<std::uint64_t>((pos_out ? 0 : 1) | (ori_out ? 0 : 2) | (dex_out ? 0 : 4));
  }
}

// Per strided sample (contiguous; sr: their packed rows): the values the perturbation bounds
// start from: sqrt(pos2), s1 >= sigma_min(J_h), s3 >= sigma_max(J_h) and mu >= ||J_p^-1||, the
// smaller of ||J_p^-1||_F and max(1, 1 / L) max |q_i| / s1 (J_p^-1 = diag(1, 1, 1 / L) J_h^-1
// diag(q)).
__attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default"))) void references(
    const Rows& sr, std::size_t m, const double* __restrict pos2, const double* __restrict top,
    const double* __restrict bottom, const double* __restrict inverse, double* __restrict sp, double* __restrict s1,
    double* __restrict s3, double* __restrict mu) {
  const double scale = std::max(1.0, sr.inv_l);
  const double *__restrict q1 = sr.q1, *__restrict q2 = sr.q2, *__restrict q3 = sr.q3;
  for (std::size_t j = 0; j < m; ++j) {
    sp[j] = std::sqrt(pos2[j]);
    s1[j] = std::sqrt(std::max(bottom[j], 0.0));
    s3[j] = std::sqrt(top[j]);
    const double q = std::max(std::max(std::abs(q1[j]), std::abs(q2[j])), std::abs(q3[j]));
    mu[j] = std::min(scale * q / s1[j], inverse[j] * (1.0 + kIntervalSlack));
  }
}

// 1 for each half run of samples that the perturbation bounds from its strided sample j rule out
// for all three measures. With J_p = J_f + E (||E|| <= ||E||_F <= eps, from the legs' row
// drifts), M = J_p^-1, ||M_f|| <= mu and mu eps < 1: ||M|| <= mu / (1 - mu eps) and
// M - M_f = -M E M_f, so for each error (the worst |P M D sigma| over the signs, D = diag(w), P
// the rows of x, y or of phi), with |M_f D sigma| <= |M_f D_f sigma| + mu |w - w_f| and
// |M_f D_f sigma| <= hypot(position, orientation error at f): it is at most its value at f plus
// mu |w - w_f| + mu eps / (1 - mu eps) (hypot(...) + mu |w - w_f|). J_h's singular
// values move by ||J_h - J_h,f||_F <= delta at most (Weyl), so l1 / l3 >= ((s1 - delta) /
// (s3 + delta))^2. drift: per leg, its kDriftFields rows over the halves.
__attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default"))) void rule_out(
    const std::array<const double*, 3>& drift, std::size_t halves, std::size_t last, const double* __restrict sp,
    const double* __restrict ori, const double* __restrict s1, const double* __restrict s3,
    const double* __restrict mu, double il2, double v_pos, double v_ori, double v_dex, std::uint64_t* __restrict out) {
  const double *__restrict a = drift[0], *__restrict b = drift[1], *__restrict c = drift[2];
  const std::size_t h = halves;
  for (std::size_t u = 0; u < halves; ++u) {
    const std::size_t j = std::min((u + 1) / 2, last);
    const double eps = std::sqrt(a[u] + b[u] + c[u]);
    const double dw = std::sqrt(a[h + u] + b[h + u] + c[h + u]);
    const double delta =
        std::sqrt(a[2 * h + u] + b[2 * h + u] + c[2 * h + u] + (a[3 * h + u] + b[3 * h + u] + c[3 * h + u]) * il2);
    const double m = mu[j], me = m * eps;
    const double at_f = std::sqrt(sp[j] * sp[j] + ori[j] * ori[j]);  // hypot (no libm call: lanes)
    const double drift_error = (m * dw + m * eps / (1.0 - me) * (at_f + m * dw)) * (1.0 + kIntervalSlack);
    const double p = (sp[j] + drift_error) * (1.0 + kIntervalSlack);
    const double r = (s1[j] - delta) / (s3[j] + delta);
    const bool ruled = (me < 1.0) & (s1[j] > delta) & (p * p < v_pos) &
                       ((ori[j] + drift_error) * (1.0 + kIntervalSlack) < v_ori) &
                       (r * r * (1.0 - kIntervalSlack) > v_dex);  // & not &&: lanes
    out[u] = ruled ? 1 : 0;
  }
}

// The first sample of the largest pos2, of the largest ori and of the smallest dex2 over
// [0, n) (sample 0 where every value is NaN), in lanes of 8: a select per lane, which
// vectorises where a reduction of doubles to their extreme may not; each lane keeps its first
// extreme, and the first sample overall is the least of those lanes' that reach the extreme.
__attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default"))) void extrema(
    const double* __restrict pos2, const double* __restrict ori, const double* __restrict dex2, std::size_t n,
    std::size_t& kp, std::size_t& ko, std::size_t& kd) {
  double mp[8], mo[8], md[8], ip[8], io[8], id[8];
  for (int j = 0; j < 8; ++j) {
    mp[j] = mo[j] = -kInf;
    md[j] = kInf;
    ip[j] = io[j] = id[j] = 0.0;
  }
  auto step = [&](std::size_t k, std::size_t j) {
    const double x = static_cast<double>(k);
    const bool p = pos2[k] > mp[j], o = ori[k] > mo[j], d = dex2[k] < md[j];
    mp[j] = p ? pos2[k] : mp[j];
    ip[j] = p ? x : ip[j];
    mo[j] = o ? ori[k] : mo[j];
    io[j] = o ? x : io[j];
    md[j] = d ? dex2[k] : md[j];
    id[j] = d ? x : id[j];
  };
  std::size_t k = 0;
  for (; k + 8 <= n; k += 8)
    for (std::size_t j = 0; j < 8; ++j) step(k + j, j);
  for (std::size_t j = 0; k + j < n; ++j) step(k + j, j);
  auto first = [](const double* m, const double* i, bool largest) {
    double best = m[0], at = i[0];
    for (int j = 1; j < 8; ++j) {
      if ((largest ? m[j] > best : m[j] < best) || (m[j] == best && i[j] < at)) {
        best = m[j];
        at = i[j];
      }
    }
    return static_cast<std::size_t>(at);
  };
  kp = first(mp, ip, true);
  ko = first(mo, io, true);
  kd = first(md, id, false);
}

// The first sample at or after k with a flag (n if none), eight flags at a time.
std::size_t next_flagged(const std::uint64_t* flags, std::size_t k, std::size_t n) {
  while (k + 8 <= n && (flags[k] | flags[k + 1] | flags[k + 2] | flags[k + 3] | flags[k + 4] | flags[k + 5] |
                        flags[k + 6] | flags[k + 7]) == 0) {
    k += 8;
  }
  while (k < n && flags[k] == 0) ++k;
  return k;
}

}  // namespace

BuildMetrics BuildTables::evaluate(const Design& design, const std::array<std::uint32_t, 3>& offset_index,
                                   WorkingMode mode, BuildScratch& scratch) const {
  std::array<std::size_t, 3> e{};
  std::array<int, 3> sign_index{};
  for (int i = 0; i < 3; ++i) {
    sign_index[i] = mode.sign(i) > 0 ? 1 : 0;
    e[i] = entry(i, sign_index[i], offset_index[i]);
    if (!legs_[e[i]].ok) return evaluate_build(design, *traj_, mode, moving_);
  }
  const std::size_t K = samples_count_;
  if (K == 0) return evaluate_build(design, *traj_, mode, moving_);
  BuildMetrics out;
  out.evaluated = true;

  // Clearances: the link pairs' minima, then with the cranks against the platform.
  Reach links;
  static constexpr int kPairs[3][2] = {{0, 1}, {0, 2}, {1, 2}};
  for (int p = 0; p < 3; ++p) {
    const int i = kPairs[p][0], j = kPairs[p][1];
    const Reach& r = pairs_[pair_entry(p, sign_index[i], sign_index[j], offset_index[i], offset_index[j])];
    if (before(r, links)) links = r;
  }
  Reach all = links;
  for (int i = 0; i < 3; ++i)
    if (before(legs_[e[i]].crank_platform, all)) all = legs_[e[i]].crank_platform;
  out.min_clearance = all.value;
  out.min_clearance_sample = all.sample;
  bodies(all.order, out.min_clearance_body_a, out.min_clearance_body_b);
  out.min_link_clearance = links.value;
  out.min_link_clearance_sample = links.sample;
  bodies(links.order, out.min_link_clearance_body_a, out.min_link_clearance_body_b);

  // Joint ranges, motor rates and footprint: per leg.
  Box box;
  add_rail_footprint(box, design, moving_);
  double speed = 0.0, accel = 0.0;
  std::int32_t speed_k = 0, accel_k = 0;
  for (int i = 0; i < 3; ++i) {
    const LegEntry& l = legs_[e[i]];
    out.elbow_min[i] = l.elbow[0];
    out.elbow_max[i] = l.elbow[1];
    out.platform_joint_min[i] = l.joint[0];
    out.platform_joint_max[i] = l.joint[1];
    if (l.speed > speed || (l.speed == speed && l.speed_sample < speed_k)) {
      speed = l.speed;
      speed_k = l.speed_sample;
    }
    if (l.accel > accel || (l.accel == accel && l.accel_sample < accel_k)) {
      accel = l.accel;
      accel_k = l.accel_sample;
    }
    box.add(lo(l.box));
    box.add(hi(l.box));
  }
  out.max_motor_speed = speed;
  out.motor_speed_sample = speed_k;
  out.max_motor_acceleration = accel;
  out.motor_acceleration_sample = accel_k;
  out.footprint_width = box.width();
  out.footprint_height = box.height();
  out.footprint_area = box.area();

  // Resolution error and dexterity: values kept from a stride of samples, a division-free pass
  // over every sample against them, bounds at the samples it leaves, then the scalar route at
  // the samples those leave.
  const std::size_t strided = (K + kStride - 1) / kStride + 1;
  scratch.position.resize(std::max(K, strided));
  scratch.orientation.resize(std::max(K, strided));
  scratch.dexterity.resize(std::max(K, strided));
  double* pos2 = scratch.position.data();
  double* ori = scratch.orientation.data();
  double* dex2 = scratch.dexterity.data();
  const Rows rows{row(e[0], kRx), row(e[0], kRy), row(e[0], kRz), row(e[1], kRx), row(e[1], kRy), row(e[1], kRz),
                  row(e[2], kRx), row(e[2], kRy), row(e[2], kRz), row(e[0], kW),  row(e[1], kW),  row(e[2], kW),
                  row(e[0], kQ),  row(e[1], kQ),  row(e[2], kQ),  1.0 / design.characteristic_length};
  std::size_t kp = 0, ko = 0, kd = 0;
  // The strided samples' upper bounds of l3, lower of l1 and ||J_p^-1||_F, mark's y per sample,
  // the packed samples' bounds (their lower bounds of l1 over mark's y, dead by then).
  scratch.top.resize(3 * strided + 3 * K);
  double* top = scratch.top.data();
  double* bottom = top + strided;
  double* inverse = top + 2 * strided;
  scratch.index.resize(K);
  scratch.packed.resize(15 * K);
  std::uint32_t* index = scratch.index.data();
  const std::size_t m = strided_count_;
  auto srow = [&](std::size_t leg_entry, std::size_t f) { return strided_rows_.get() + (leg_entry * 5 + f) * m; };
  const Rows strided_rows{srow(e[0], 0), srow(e[0], 1), srow(e[0], 2), srow(e[1], 0), srow(e[1], 1), srow(e[1], 2),
                          srow(e[2], 0), srow(e[2], 1), srow(e[2], 2), srow(e[0], 3), srow(e[1], 3), srow(e[2], 3),
                          srow(e[0], 4), srow(e[1], 4), srow(e[2], 4), rows.inv_l};
  bound_samples(strided_rows, m, pos2, ori, dex2, top, bottom, inverse);
  extrema(pos2, ori, dex2, m, kp, ko, kd);
  kp = strided_at(kp, K);
  ko = strided_at(ko, K);
  kd = strided_at(kd, K);
  struct Exact {
    PoseError err;
    double dex = 0.0;
    bool ok = false, has_err = false, has_dex = false;
  };
  // The scalar route at sample k: the resolution error and (or) the dexterity. The samples
  // evaluated before the last pass are kept, so that it does not evaluate them again.
  struct Kept {
    std::size_t k;
    Exact x;
  };
  std::array<Kept, 6> kept{};
  std::size_t n_kept = 0;
  auto exact = [&](std::size_t k, bool error, bool dex) {
    Kept* slot = nullptr;
    for (std::size_t j = 0; j < n_kept; ++j) {
      if (kept[j].k != k) continue;
      const Exact& x = kept[j].x;
      if (!x.ok || ((!error || x.has_err) && (!dex || x.has_dex))) return x;
      slot = &kept[j];
    }
    ++scratch.exact;
    Exact x = slot ? slot->x : Exact{};
    const Pose& p = traj_->p[k];
    const IkResult ik = inverse_kinematics(design, p, mode);
    if (ik.reachable) {
      const Jacobians jac = jacobians(design, p, ik);
      if (jac.type1_margin > 0.0 && jac.det_Jp != 0.0) {
        if (error && !x.has_err) x.err = resolution_error(design, ik, jac, moving_);
        if (dex && !x.has_dex) x.dex = dexterity(design, jac);
        x.has_err |= error;
        x.has_dex |= dex;
        x.ok = true;
      }
    }
    if (slot) {
      slot->x = x;
    } else if (n_kept < kept.size()) {
      kept[n_kept++] = {k, x};
    }
    return x;
  };
  const bool any_resolution = [&] {
    for (int i = 0; i < 3; ++i)
      if (design.build[i].crank_resolution > 0.0 || (moving_[i] && design.build[i].carriage_resolution > 0.0)) return true;
    return false;
  }();
  const Exact xp = exact(kp, true, false), xo = exact(ko, true, false), xd = exact(kd, false, true);
  if (!xp.ok || !xo.ok || !xd.ok) return evaluate_build(design, *traj_, mode, moving_);
  // A sample can matter only where its bound, widened by the slack, reaches a value reached.
  auto pos_threshold = [](double value) {
    const double u = (value - kPositionSlack) / (1.0 + kRelativeSlack);
    return u > 0.0 ? u * u : -1.0;
  };
  auto ori_threshold = [](double value) { return (value - kPositionSlack) / (1.0 + kRelativeSlack); };
  auto dex_threshold = [](double u) {
    const double v = (u + kDexteritySlack) / (1.0 - kRelativeSlack);
    return v * v;
  };
  double v_pos = any_resolution ? pos_threshold(xp.err.position) : kInf;
  double v_ori = any_resolution ? ori_threshold(xo.err.orientation) : kInf;
  double v_dex = dex_threshold(xd.dex);
  scratch.candidate.resize(K);
  std::uint64_t* flags = scratch.candidate.data();
  // y for mark per sample: the larger of its run's ends' upper bounds of l3, widened.
  double* ytop = top + 3 * strided;
  const std::size_t last = (K - 1) / kStride + ((K - 1) % kStride != 0 ? 1 : 0);
  for (std::size_t j = 0; j <= last; ++j) {
    const double y = std::max(top[j], top[std::min(j + 1, last)]) * (1.0 + kTopMargin);
    for (std::size_t k = j * kStride; k < std::min(K, (j + 1) * kStride); ++k) ytop[k] = y;
  }
  // Half runs of samples ruled out whole by perturbation bounds from their strided sample
  // (rule_out); in the others, the division-free pass over each sample. Then bound_sample's
  // bounds at the samples the pass leaves, packed.
  scratch.reference.resize(4 * strided);
  scratch.ruled_out.resize(halves_);
  double* sp = scratch.reference.data();
  references(strided_rows, m, pos2, top, bottom, inverse, sp, sp + strided, sp + 2 * strided, sp + 3 * strided);
  const std::size_t drift_entry = kDriftFields * halves_;
  rule_out({drift_.data() + e[0] * drift_entry, drift_.data() + e[1] * drift_entry, drift_.data() + e[2] * drift_entry},
           halves_, m - 1, sp, ori, sp + strided, sp + 2 * strided, sp + 3 * strided, rows.inv_l * rows.inv_l, v_pos,
           v_ori, v_dex, scratch.ruled_out.data());
  std::size_t n = 0;
  for (std::size_t u = 0; u < halves_; ++u) {
    if (scratch.ruled_out[u]) continue;
    // Consecutive half runs left in one call: the pass's vectors stay full.
    const std::size_t k0 = u * kHalf;
    while (u + 1 < halves_ && !scratch.ruled_out[u + 1]) ++u;
    const std::size_t k1 = std::min(K, (u + 1) * kHalf);
    mark(rows, k0, k1, ytop, v_pos, v_ori, v_dex, flags);
    for (std::size_t k = next_flagged(flags, k0, k1); k < k1; k = next_flagged(flags, k + 1, k1)) {
      index[n++] = static_cast<std::uint32_t>(k);
    }
  }
  bound_samples(pack(rows, index, n, scratch.packed.data()), n, pos2, ori, dex2, ytop + K, ytop, ytop + 2 * K);
  // The tightest of those bounds, where it is not a seed's, gives a better kept value.
  std::size_t jp = n, jo = n, jd = n;
  for (std::size_t j = 0; j < n; ++j) {
    if (jp == n || pos2[j] > pos2[jp]) jp = j;
    if (jo == n || ori[j] > ori[jo]) jo = j;
    if (jd == n || dex2[j] < dex2[jd]) jd = j;
  }
  if (any_resolution && jp < n && index[jp] != kp && pos2[jp] >= v_pos) {
    const Exact x = exact(index[jp], true, false);
    if (!x.ok) return evaluate_build(design, *traj_, mode, moving_);
    v_pos = std::max(v_pos, pos_threshold(x.err.position));
  }
  if (any_resolution && jo < n && index[jo] != ko && ori[jo] >= v_ori) {
    const Exact x = exact(index[jo], true, false);
    if (!x.ok) return evaluate_build(design, *traj_, mode, moving_);
    v_ori = std::max(v_ori, ori_threshold(x.err.orientation));
  }
  if (jd < n && index[jd] != kd && dex2[jd] <= v_dex) {
    const Exact x = exact(index[jd], false, true);
    if (!x.ok) return evaluate_build(design, *traj_, mode, moving_);
    v_dex = std::min(v_dex, dex_threshold(x.dex));
  }
  // evaluate_build's updates: the first sample counts whatever its value, then strictly better.
  // Samples whose bounds miss the kept values (NaN bounds miss nothing) cannot be the first
  // extreme; the others are evaluated in sample order.
  double position = 0.0, orientation = 0.0, dexterity_min = kInf;
  out.position_error_sample = out.orientation_error_sample = 0;
  for (std::size_t j = 0; j < n; ++j) {
    const bool need_pos = !(pos2[j] < v_pos), need_ori = !(ori[j] < v_ori), need_dex = !(dex2[j] > v_dex);
    if (!need_pos && !need_ori && !need_dex) continue;
    const std::size_t k = index[j];
    const Exact x = exact(k, need_pos || need_ori, need_dex);
    if (!x.ok) return evaluate_build(design, *traj_, mode, moving_);
    const auto ks = static_cast<std::int32_t>(k);
    if (need_pos && (x.err.position > position || k == 0)) {
      position = x.err.position;
      out.position_error_sample = ks;
    }
    if (need_ori && (x.err.orientation > orientation || k == 0)) {
      orientation = x.err.orientation;
      out.orientation_error_sample = ks;
    }
    if (need_dex && x.dex < dexterity_min) {
      dexterity_min = x.dex;
      out.dexterity_sample = ks;
    }
  }
  out.max_position_error = position;
  out.max_orientation_error = orientation;
  out.min_dexterity = dexterity_min;
  return out;
}

}  // namespace pkmx
