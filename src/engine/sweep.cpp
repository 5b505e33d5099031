#include "engine/sweep.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>

namespace pkmx {

StudyPlan::StudyPlan(const Job& job, int study_index)
    : job_(&job), spec_(&job.studies.at(static_cast<std::size_t>(study_index))), study_index_(study_index) {
  const StudySpec& s = *spec_;
  std::vector<double> traj;
  for (const int t : s.trajectories) traj.push_back(t);
  axes_.push_back({"trajectory", traj});
  axes_.push_back({"platform_radius",
                   s.platform_radius.empty() ? Grid{std::numeric_limits<double>::quiet_NaN()} : s.platform_radius});
  auto add_lengths = [&](const char* name, const std::array<Grid, 3>& grids, bool shared) {
    if (shared) {
      axes_.push_back({name, grids[0]});
      return std::size_t{1};
    }
    for (int i = 0; i < 3; ++i) axes_.push_back({std::string(name) + "_" + std::to_string(i + 1), grids[static_cast<std::size_t>(i)]});
    return std::size_t{3};
  };
  n_crank_axes_ = add_lengths("crank_length", s.crank_length, s.crank_shared);
  n_coupler_axes_ = add_lengths("coupler_length", s.coupler_length, s.coupler_shared);
  for (int i = 0; i < 3; ++i) axes_.push_back({"offset_" + std::to_string(i + 1), s.offsets[static_cast<std::size_t>(i)]});

  count_ = 1;
  for (const SweepAxis& a : axes_) {
    if (a.values.empty()) throw std::invalid_argument("study '" + s.name + "': axis " + a.name + " is empty");
    radix_.push_back(a.values.size());
    if (count_ > std::numeric_limits<std::uint64_t>::max() / a.values.size()) {
      throw std::invalid_argument("study '" + s.name + "': too many design points");
    }
    count_ *= a.values.size();
  }
  inner_count_ = s.offsets[0].size() * s.offsets[1].size() * s.offsets[2].size();
  outer_count_ = count_ / inner_count_;
}

DesignPoint StudyPlan::decode(std::uint64_t index) const {
  DesignPoint p;
  p.index = index;
  p.outer = index / inner_count_;
  p.inner = index % inner_count_;
  std::array<std::uint64_t, 16> digit{};
  std::uint64_t rest = index;
  for (std::size_t a = axes_.size(); a-- > 0;) {
    digit[a] = rest % radix_[a];
    rest /= radix_[a];
  }
  std::size_t a = 0;
  p.trajectory = spec_->trajectories[digit[a++]];
  p.platform_radius = axes_[a].values[digit[a]];
  ++a;
  for (int i = 0; i < 3; ++i) {
    const std::size_t axis = n_crank_axes_ == 1 ? a : a + static_cast<std::size_t>(i);
    p.crank_length[static_cast<std::size_t>(i)] = axes_[axis].values[digit[axis]];
  }
  a += n_crank_axes_;
  for (int i = 0; i < 3; ++i) {
    const std::size_t axis = n_coupler_axes_ == 1 ? a : a + static_cast<std::size_t>(i);
    p.coupler_length[static_cast<std::size_t>(i)] = axes_[axis].values[digit[axis]];
  }
  a += n_coupler_axes_;
  for (std::size_t i = 0; i < 3; ++i, ++a) {
    p.offset_index[i] = static_cast<std::uint32_t>(digit[a]);
    p.offset[i] = axes_[a].values[digit[a]];
  }
  return p;
}

Design StudyPlan::design(const DesignPoint& point) const {
  Design d = job_->design;
  std::array<Vec2, 3> joints{};
  const bool resize = !std::isnan(point.platform_radius);
  if (resize) joints = platform_joints_from_radius(point.platform_radius, job_->platform.angles_deg);
  for (std::size_t i = 0; i < 3; ++i) {
    Leg& leg = d.legs[i];
    leg.crank_length = point.crank_length[i];
    leg.coupler_length = point.coupler_length[i];
    leg.offset = point.offset[i];
    if (job_->crank_bar_inertia[i]) leg.crank.inertia = bar_inertia(leg.crank.mass, leg.crank_length);
    if (job_->coupler_bar_inertia[i]) leg.coupler.inertia = bar_inertia(leg.coupler.mass, leg.coupler_length);
    if (resize) leg.platform_joint = joints[i];
  }
  return d;
}

IndexRange shard_range(std::uint64_t count, std::uint64_t k, std::uint64_t n) {
  if (n == 0 || k >= n) throw std::invalid_argument("shard index out of range");
  // The first (count % n) shards take one point more: sizes differ by at most one.
  const std::uint64_t base = count / n, extra = count % n;
  const std::uint64_t begin = k * base + std::min(k, extra);
  return {begin, begin + base + (k < extra ? 1 : 0)};
}

}  // namespace pkmx
