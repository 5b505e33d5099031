#pragma once
/// @file buildable.hpp
/// The buildable measures (core/buildable.hpp) in a batch run: their columns, their limits
/// (the statuses interference .. footprint) and the choice of the kept mode under those limits.
/// Only studies with StudySpec::buildable use any of this: the others' results are unchanged.

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "core/buildable.hpp"
#include "engine/buildable_tables.hpp"
#include "engine/metrics.hpp"
#include "job/job.hpp"

namespace pkmx {

/// A column of per-design values beside DesignMetrics (name, units, what it holds).
struct BuildColumn {
  const char* name;
  const char* units;
  const char* description;
};
/// The buildable columns in file order (docs/hdf5-layout.md).
const std::vector<BuildColumn>& build_columns();
/// Writes build_columns().size() values of m (NaN where not evaluated).
void build_values(const BuildMetrics& m, double* out);
/// Index of a column in build_columns(), -1 if none has that name.
int build_column(const std::string& name);

/// The study's moving axes (its active ones).
std::array<bool, 3> moving_axes(const StudySpec& study);

/// The first buildable limit that m breaks (DesignStatus order), feasible when none, with the
/// sample where it shows (-1 for the whole-motion measures: joint ranges and footprint).
DesignStatus build_status(const BuildMetrics& m, const StudyLimits& limits, std::int32_t& fail_sample);

/// A design's result under the buildable limits, from its result under the others (`metrics`,
/// as the SIMD kernel or the scalar route gives it). A feasible kept mode that breaks a buildable
/// limit is replaced by the best other candidate mode that keeps them all (better_candidate
/// order; evaluated by the scalar route); when none does, the kept mode stays with the broken
/// limit's status. Returns the kept mode's buildable measures (not evaluated for an infeasible
/// design). feasible_modes becomes the number of modes feasible under every limit, the buildable ones
/// included (0 when none is).
BuildMetrics apply_build_limits(const Design& design, const SampledTrajectory& traj, const StudySpec& study,
                                DesignMetrics& metrics);
/// The same with the kept mode's measures from the grid's tables (engine/buildable_tables.hpp,
/// the same bits): the batch route. design: the grid's design at offset_index.
BuildMetrics apply_build_limits(const Design& design, const SampledTrajectory& traj, const StudySpec& study,
                                DesignMetrics& metrics, const BuildTables& tables,
                                const std::array<std::uint32_t, 3>& offset_index, BuildScratch& scratch);

}  // namespace pkmx
