#include "engine/buildable.hpp"

#include <cmath>
#include <numbers>

#include "engine/evaluate.hpp"

namespace pkmx {

const std::vector<BuildColumn>& build_columns() {
  static const std::vector<BuildColumn> columns{
      {"min_clearance", "m", "min over samples and body pairs of distance minus half-widths (negative: overlap)"},
      {"min_clearance_sample", "1", "sample of min_clearance; -1 if not evaluated"},
      {"min_clearance_body_a", "1", "first body of the min_clearance pair (0-2 cranks, 3-5 couplers, 6 platform)"},
      {"min_clearance_body_b", "1", "second body of the min_clearance pair"},
      {"min_link_clearance", "m", "min_clearance over link-link pairs only"},
      {"min_link_clearance_sample", "1", "sample of min_link_clearance"},
      {"min_link_clearance_body_a", "1", "first body of the min_link_clearance pair"},
      {"min_link_clearance_body_b", "1", "second body of the min_link_clearance pair"},
      {"elbow_min_1", "deg", "min over samples of the elbow angle alpha_1 - theta_1 (continuous)"},
      {"elbow_min_2", "deg", "min over samples of the elbow angle of leg 2"},
      {"elbow_min_3", "deg", "min over samples of the elbow angle of leg 3"},
      {"elbow_max_1", "deg", "max over samples of the elbow angle of leg 1"},
      {"elbow_max_2", "deg", "max over samples of the elbow angle of leg 2"},
      {"elbow_max_3", "deg", "max over samples of the elbow angle of leg 3"},
      {"platform_joint_min_1", "deg", "min over samples of alpha_1 - angle of -R(phi) cb_1 (0: coupler at the centre; continuous)"},
      {"platform_joint_min_2", "deg", "min over samples of the platform-joint angle of leg 2"},
      {"platform_joint_min_3", "deg", "min over samples of the platform-joint angle of leg 3"},
      {"platform_joint_max_1", "deg", "max over samples of the platform-joint angle of leg 1"},
      {"platform_joint_max_2", "deg", "max over samples of the platform-joint angle of leg 2"},
      {"platform_joint_max_3", "deg", "max over samples of the platform-joint angle of leg 3"},
      {"max_position_error", "m", "max over samples of the worst |(dx, dy)| over the resolution box"},
      {"max_orientation_error", "rad", "max over samples of the worst |dphi| over the resolution box"},
      {"min_dexterity", "1", "min over samples of 1/cond of the homogeneous Jacobian"},
      {"max_motor_speed", "rad/s", "max over motors and samples of |thetadot_i|"},
      {"max_motor_acceleration", "rad/s^2", "max over motors and samples of |thetaddot_i|"},
      {"footprint_width", "m", "x extent of the box around everything swept (rails, links, platform)"},
      {"footprint_height", "m", "y extent of that box"},
      {"footprint_area", "m^2", "footprint_width x footprint_height"},
  };
  return columns;
}

void build_values(const BuildMetrics& m, double* out) {
  constexpr double deg = 180.0 / std::numbers::pi;
  auto code = [&](auto v) { return m.evaluated ? static_cast<double>(v) : BuildMetrics::nan(); };
  std::size_t c = 0;
  out[c++] = m.min_clearance;
  out[c++] = code(m.min_clearance_sample);
  out[c++] = code(m.min_clearance_body_a);
  out[c++] = code(m.min_clearance_body_b);
  out[c++] = m.min_link_clearance;
  out[c++] = code(m.min_link_clearance_sample);
  out[c++] = code(m.min_link_clearance_body_a);
  out[c++] = code(m.min_link_clearance_body_b);
  for (const auto* v : {&m.elbow_min, &m.elbow_max, &m.platform_joint_min, &m.platform_joint_max}) {
    for (int i = 0; i < 3; ++i) out[c++] = (*v)[static_cast<std::size_t>(i)] * deg;
  }
  out[c++] = m.max_position_error;
  out[c++] = m.max_orientation_error;
  out[c++] = m.min_dexterity;
  out[c++] = m.max_motor_speed;
  out[c++] = m.max_motor_acceleration;
  out[c++] = m.footprint_width;
  out[c++] = m.footprint_height;
  out[c++] = m.footprint_area;
}

int build_column(const std::string& name) {
  const auto& columns = build_columns();
  for (std::size_t c = 0; c < columns.size(); ++c) {
    if (name == columns[c].name) return static_cast<int>(c);
  }
  return -1;
}

std::array<bool, 3> moving_axes(const StudySpec& study) {
  std::array<bool, 3> moving{};
  for (const int a : study.active) moving[static_cast<std::size_t>(a)] = true;
  return moving;
}

DesignStatus build_status(const BuildMetrics& m, const StudyLimits& limits, std::int32_t& fail_sample) {
  fail_sample = -1;
  if (!m.evaluated) return DesignStatus::feasible;
  auto outside = [](const std::array<double, 3>& lo, const std::array<double, 3>& hi, const std::optional<Range>& r) {
    if (!r) return false;
    for (int i = 0; i < 3; ++i) {
      if (lo[static_cast<std::size_t>(i)] < r->min || hi[static_cast<std::size_t>(i)] > r->max) return true;
    }
    return false;
  };
  if (m.min_clearance < limits.min_clearance) {
    fail_sample = m.min_clearance_sample;
    return DesignStatus::interference;
  }
  if (outside(m.elbow_min, m.elbow_max, limits.elbow_range)) return DesignStatus::elbow_range;
  if (outside(m.platform_joint_min, m.platform_joint_max, limits.platform_joint_range)) {
    return DesignStatus::platform_joint_range;
  }
  if (m.max_motor_speed > limits.max_motor_speed) {
    fail_sample = m.motor_speed_sample;
    return DesignStatus::motor_speed;
  }
  if (m.max_motor_acceleration > limits.max_motor_acceleration) {
    fail_sample = m.motor_acceleration_sample;
    return DesignStatus::motor_acceleration;
  }
  if (m.max_position_error > limits.max_position_error) {
    fail_sample = m.position_error_sample;
    return DesignStatus::position_error;
  }
  if (m.max_orientation_error > limits.max_orientation_error) {
    fail_sample = m.orientation_error_sample;
    return DesignStatus::orientation_error;
  }
  if (m.min_dexterity < limits.min_dexterity) {
    fail_sample = m.dexterity_sample;
    return DesignStatus::dexterity;
  }
  if (limits.max_footprint && (m.footprint_width > (*limits.max_footprint)[0] ||
                               m.footprint_height > (*limits.max_footprint)[1])) {
    return DesignStatus::footprint;
  }
  return DesignStatus::feasible;
}

namespace {

// kept: the kept mode's measures; build(mode): another mode's (evaluate_build's bits).
template <class Build>
BuildMetrics apply_limits(const Design& design, const SampledTrajectory& traj, const StudySpec& study,
                          DesignMetrics& metrics, BuildMetrics kept, Build&& build) {
  std::int32_t fail = -1;
  const DesignStatus status = build_status(kept, study.limits, fail);
  // The modes feasible under the per-sample limits that also keep the buildable ones: counted,
  // and where the kept mode breaks one, the best of them (better_candidate order) replaces it.
  const std::uint8_t mask = metrics.feasible_mask;
  std::uint8_t count = status == DesignStatus::feasible ? 1 : 0;
  bool found = false;
  DesignMetrics best;
  BuildMetrics best_build;
  for (const WorkingMode mode : study.modes) {
    if (mode.bits == metrics.mode || !(mask & (1U << mode.bits))) continue;
    BuildMetrics b = build(mode);
    std::int32_t f = -1;
    if (build_status(b, study.limits, f) != DesignStatus::feasible) continue;
    ++count;
    if (status == DesignStatus::feasible) continue;  // the kept mode stays: only counted
    DesignMetrics m = evaluate_mode_direct(design, traj, mode, study.limits);
    if (!m.feasible()) continue;  // not reached: the mask holds the feasible modes
    if (!found || better_candidate(m, best)) {
      best = m;
      best_build = b;
      found = true;
    }
  }
  if (found) {
    best.feasible_modes = count;
    best.feasible_mask = mask;
    metrics = best;
    return best_build;
  }
  metrics.feasible_modes = count;
  if (status == DesignStatus::feasible) return kept;
  metrics.status = status;
  metrics.fail_sample = fail;
  return kept;
}

}  // namespace

BuildMetrics apply_build_limits(const Design& design, const SampledTrajectory& traj, const StudySpec& study,
                                DesignMetrics& metrics) {
  if (!metrics.feasible()) return BuildMetrics{};
  const std::array<bool, 3> moving = moving_axes(study);
  return apply_limits(design, traj, study, metrics, evaluate_build(design, traj, WorkingMode{metrics.mode}, moving),
                      [&](WorkingMode mode) { return evaluate_build(design, traj, mode, moving); });
}

BuildMetrics apply_build_limits(const Design& design, const SampledTrajectory& traj, const StudySpec& study,
                                DesignMetrics& metrics, const BuildTables& tables,
                                const std::array<std::uint32_t, 3>& offset_index, BuildScratch& scratch) {
  if (!metrics.feasible()) return BuildMetrics{};
  return apply_limits(design, traj, study, metrics, tables.evaluate(design, offset_index, WorkingMode{metrics.mode}, scratch),
                      [&](WorkingMode mode) { return tables.evaluate(design, offset_index, mode, scratch); });
}

}  // namespace pkmx
