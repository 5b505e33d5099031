#pragma once
/// @file online_read.hpp
/// Reader of an online study's group `/studies/<name>/online/` in a `pkmx optimise` output
/// (docs/hdf5-layout.md, "Online studies"), for `pkmx export`: the names are the layout's and
/// nothing else. The writer lives with the optimise output (storage/optimise_output.*).

#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace pkmx {

/// What an online study's group holds that an export needs (SI units, as stored).
struct StoredOnlineStudy {
  int knots = 0, degree = 0;
  double duration = 0.0;                 ///< s
  std::vector<int> active;               ///< 0-based axes (the file stores them 1-based)
  double max_axis_speed = 0.0, max_axis_acceleration = 0.0, max_axis_force = 0.0;  ///< +inf: none
  double force_weight = 0.0;
  std::array<double, 3> carriage_mass{};  ///< kg
  std::int64_t evaluations = 0, feasible_count = 0;
  bool has_optimum = false;
  double offline_max_torque = 0.0;       ///< N m
  double max_torque = 0.0;               ///< N m, the online optimum's peak |tau| (NaN if none)
  double peak_force = 0.0, peak_axis_speed = 0.0, peak_axis_acceleration = 0.0;
  int mode = 0;
  std::string start_reason;
  std::vector<double> knot_vector;       ///< s
  // optimum/ (when has_optimum)
  std::array<std::vector<double>, 3> control;  ///< m, knots values per axis
  std::array<double, 3> offsets{};             ///< optimum/design/offsets: s at t = 0
  std::vector<double> time;                    ///< s
  std::vector<std::array<double, 3>> s, tau, force;
};

/// The online group of `study` in `file`, nullopt when the study has none. Throws h5::Error
/// (h5::InputError: file, object path, what was expected) for a group that does not follow the layout.
std::optional<StoredOnlineStudy> read_online_study(const std::filesystem::path& file, const std::string& study);

}  // namespace pkmx
