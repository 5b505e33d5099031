#pragma once
/// @file sweep.hpp
/// Enumeration of a study's design points. A point's index is a pure function of the job: the
/// mixed-radix number over the study's axes, slowest first:
///   trajectory, platform_radius, crank_length (1 axis if shared, else legs 1..3),
///   coupler_length (same), offset of axis 1, axis 2, axis 3 (fastest).
/// So a shard is a contiguous index range and merging shards is concatenation.

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "job/job.hpp"

namespace pkmx {

/// One design point of a study, decoded from its index.
struct DesignPoint {
  std::uint64_t index = 0;
  std::uint64_t outer = 0;              ///< index of the non-offset part (trajectory, sizes, lengths)
  std::uint64_t inner = 0;              ///< index within the offset grid
  int trajectory = 0;                   ///< index into Job::trajectories
  double platform_radius = 0.0;         ///< m; NaN when the study keeps the design's platform joints
  std::array<double, 3> crank_length{};
  std::array<double, 3> coupler_length{};
  std::array<double, 3> offset{};
  std::array<std::uint32_t, 3> offset_index{};
};

/// A named axis of the enumeration, for documentation and the output file.
struct SweepAxis {
  std::string name;   ///< e.g. "trajectory", "crank_length", "crank_length_2", "offset_1"
  std::vector<double> values;
};

class StudyPlan {
 public:
  StudyPlan(const Job& job, int study_index);

  const StudySpec& spec() const { return *spec_; }
  int study_index() const { return study_index_; }
  std::uint64_t count() const { return count_; }
  std::uint64_t outer_count() const { return outer_count_; }
  std::uint64_t inner_count() const { return inner_count_; }
  const std::vector<SweepAxis>& axes() const { return axes_; }
  /// Offsets grid of axis i (the design offset alone for an inactive axis).
  const Grid& offsets(int axis) const { return spec_->offsets[static_cast<std::size_t>(axis)]; }

  DesignPoint decode(std::uint64_t index) const;
  /// The non-offset part of an outer index (offsets left at the first grid values).
  DesignPoint decode_outer(std::uint64_t outer) const { return decode(outer * inner_count_); }
  /// The machine of a design point: the job's design with the point's lengths, platform size and
  /// offsets (bar inertias follow the lengths).
  Design design(const DesignPoint& point) const;

 private:
  const Job* job_;
  const StudySpec* spec_;
  int study_index_;
  std::vector<SweepAxis> axes_;
  std::vector<std::uint64_t> radix_;  // size of each axis, slowest first
  std::uint64_t count_ = 0, outer_count_ = 0, inner_count_ = 0;
  std::size_t n_crank_axes_ = 0, n_coupler_axes_ = 0;
};

/// Contiguous, balanced index range [begin, end) of shard k (0-based) of n over count points.
struct IndexRange {
  std::uint64_t begin = 0, end = 0;
  std::uint64_t size() const { return end - begin; }
};
IndexRange shard_range(std::uint64_t count, std::uint64_t k, std::uint64_t n);

}  // namespace pkmx
