#pragma once
/// @file metrics.hpp
/// What a design point reduces to along its trajectory.

#include <array>
#include <cstdint>
#include <limits>

namespace pkmx {

/// Feasibility of a design point, in order of precedence (the first that applies is reported).
enum class DesignStatus : std::uint8_t {
  feasible = 0,
  unreachable = 1,    ///< a leg cannot reach its platform joint at some sample
  type1 = 2,          ///< Type I margin below the study's minimum (or exactly singular)
  type2 = 3,          ///< Type II margin below the study's minimum (or exactly singular)
  type2_crossed = 4,  ///< det J_p changes sign between two samples: a Type II singularity is crossed
  torque_limit = 5,   ///< peak |tau| above the study's max_torque
  // The buildable limits (engine/buildable.hpp), decided after the ones above, in this order; only
  // buildable studies have them.
  interference = 6,          ///< min_clearance below the study's min_clearance (bodies overlap)
  elbow_range = 7,           ///< an elbow angle leaves [study.limits] elbow_range
  platform_joint_range = 8,  ///< a platform-joint angle leaves platform_joint_range
  motor_speed = 9,           ///< peak |thetadot| above max_motor_speed
  motor_acceleration = 10,   ///< peak |thetaddot| above max_motor_acceleration
  position_error = 11,       ///< max_position_error above the study's limit
  orientation_error = 12,    ///< max_orientation_error above the study's limit
  dexterity = 13,            ///< min_dexterity below the study's limit
  footprint = 14,            ///< footprint wider or higher than max_footprint
};
/// Statuses the per-sample evaluation (scalar route and SIMD kernel) decides: 0..5.
inline constexpr int kDesignStatusCount = 6;
/// Every status, the buildable ones included; the names a buildable run's files list.
inline constexpr int kAllDesignStatusCount = 15;
const char* to_string(DesignStatus status);

/// Metrics of one design point in its kept working mode. Torque metrics are NaN when some
/// sample could not be evaluated (unreachable or exactly singular): the status says why.
struct DesignMetrics {
  DesignStatus status = DesignStatus::unreachable;
  std::uint8_t mode = 0;            ///< WorkingMode code 0..7 of the kept mode
  std::int32_t fail_sample = -1;    ///< first sample where the status's condition holds; -1 if feasible
  std::int32_t peak_sample = -1;    ///< sample of the peak |tau|
  std::int8_t peak_motor = -1;      ///< motor (0-based) of the peak |tau|
  double peak_torque = std::numeric_limits<double>::quiet_NaN();  ///< N m, max over motors and samples
  std::array<double, 3> peak_torque_motor{nan(), nan(), nan()};   ///< N m
  std::array<double, 3> rms_torque{nan(), nan(), nan()};          ///< N m, over samples
  double min_type1_margin = std::numeric_limits<double>::quiet_NaN();
  double min_type2_margin = std::numeric_limits<double>::quiet_NaN();
  std::uint8_t feasible_modes = 0;  ///< how many candidate modes were feasible
  /// Bit mode.bits set for each feasible candidate mode (the modes feasible_modes counts before
  /// the buildable limits); not stored in files.
  std::uint8_t feasible_mask = 0;

  bool feasible() const { return status == DesignStatus::feasible; }
  static constexpr double nan() { return std::numeric_limits<double>::quiet_NaN(); }
};

}  // namespace pkmx
