#pragma once
/// @file job.hpp
/// The job model: what a job file (TOML, see jobs/README.md) describes, fully validated.
/// Parsing lives in job/parse.cpp; nothing else in pkmx reads TOML.

#include <array>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/model.hpp"
#include "core/trajectory.hpp"

namespace pkmx {

/// Bad input in a job file. what() is one line: "FILE: key 'KEY': expected EXPECTED[, got GOT]".
class JobError : public std::runtime_error {
 public:
  JobError(const std::string& file, const std::string& key, const std::string& expected,
           const std::string& got = "");
  const std::string& file() const { return file_; }
  const std::string& key() const { return key_; }

 private:
  std::string file_, key_;
};

/// How the platform joints were given: by circumradius and angles, or explicitly.
struct PlatformGeometry {
  std::optional<double> radius;             ///< m, equilateral form
  std::array<double, 3> angles_deg{90.0, 210.0, 330.0};
  std::array<Vec2, 3> joints{};             ///< cb_i as given or as derived from radius/angles
};

/// cb_i = radius (cos a_i, sin a_i).
std::array<Vec2, 3> platform_joints_from_radius(double radius, const std::array<double, 3>& angles_deg);

/// One [[trajectory]] entry.
struct TrajectorySpec {
  enum class Kind { line, waypoints, csv };
  std::string name;
  Kind kind = Kind::line;
  Profile profile = Profile::quintic;
  double ramp = 0.125;                 ///< trapezoidal profile only
  std::vector<Pose> waypoints;         ///< line: {start, end}; waypoints: the list
  std::vector<SegmentTiming> timings;  ///< one for all segments, or one per segment
  double rate = 1000.0;                ///< Hz
  std::filesystem::path csv;           ///< csv: absolute, resolved against the job file's folder
  int window = 5;                      ///< csv: differentiation window (odd, >= 3)

  /// Samples it (reads the CSV for Kind::csv).
  SampledTrajectory sample() const;
};

/// A grid of values: expanded, in order. {min, max, step} expands to min + k step, k = 0..n,
/// n = round((max - min) / step), with max reached to within 1e-9 step (else an error).
using Grid = std::vector<double>;

/// A closed range [min, max].
struct Range {
  double min = 0.0, max = 0.0;
};

struct StudyLimits {
  double min_type1_margin = 0.0;
  double min_type2_margin = 0.0;
  double max_torque = std::numeric_limits<double>::infinity();  ///< N m
  // The buildable limits (docs/model.md, "Buildable designs"); checked when the study is buildable.
  double min_clearance = 0.0;                         ///< m: a smaller min_clearance is an interference
  std::optional<Range> elbow_range;                   ///< rad (degrees in the job file), per leg
  std::optional<Range> platform_joint_range;          ///< rad (degrees in the job file), per leg
  double max_motor_speed = std::numeric_limits<double>::infinity();         ///< rad/s
  double max_motor_acceleration = std::numeric_limits<double>::infinity();  ///< rad/s^2
  double max_position_error = std::numeric_limits<double>::infinity();      ///< m
  double max_orientation_error = std::numeric_limits<double>::infinity();   ///< rad
  double min_dexterity = 0.0;                                               ///< 1
  std::optional<std::array<double, 2>> max_footprint;                       ///< m: [width, height]
  /// True when the job file set any of the buildable limits above.
  bool buildable = false;
};

/// A closed interval of a continuous variable.
struct Bounds {
  double min = 0.0, max = 0.0;
};

/// What `pkmx optimise` can minimise or maximise (see jobs/README.md, [study.optimise]).
enum class OptimiseObjective : std::uint8_t {
  peak_torque,            ///< N m, minimised: max over motors and samples of |tau|
  rms_torque,             ///< N m, minimised: max over motors of the RMS of tau over the samples
  workspace_area,         ///< m^2, maximised: exact constant-orientation workspace at the start orientation
  singularity_free_area,  ///< m^2, maximised: singularity-free area around the trajectory's start
  min_type1_margin,       ///< 1, maximised: min Type I margin along the trajectory
  min_type2_margin,       ///< 1, maximised: min Type II margin along the trajectory
  min_clearance,          ///< m, maximised: smallest body clearance along the trajectory
  max_position_error,     ///< m, minimised: worst platform position error from the motors' resolution
  footprint_area,         ///< m^2, minimised: bounding box of everything the machine sweeps
  min_dexterity,          ///< 1, maximised: min 1/cond of the homogeneous Jacobian
  energy,                 ///< J, minimised: integral of sum |tau_i thetadot_i| + sum |F_i sdot_i| (moving axes)
  peak_force,             ///< N, minimised: max over axes and samples of the linear-motor force |F_i|
  peak_axis_acceleration, ///< m/s^2, minimised: max over moving axes and samples of |sddot_i| (0 at rest)
};
/// True for the objectives that need the buildable measures (core/buildable.hpp).
bool needs_build(OptimiseObjective objective);
/// Its job-file name, e.g. "peak_torque".
const char* to_string(OptimiseObjective objective);
/// True for the objectives that are maximised (areas, margins).
bool maximised(OptimiseObjective objective);
/// True for the objectives that need the exact workspace (pkmx_geometry).
bool needs_workspace(OptimiseObjective objective);

enum class OptimiseAlgorithm : std::uint8_t { cmaes, xnes, sade, pso, nelder_mead, nsga2, moead };
/// Its job-file name, e.g. "nelder-mead".
const char* to_string(OptimiseAlgorithm algorithm);
/// True for the algorithms that produce a Pareto front (two or more objectives).
bool multi_objective(OptimiseAlgorithm algorithm);
/// The smallest population the algorithm takes (pagmo's own checks; nsga2 also wants a multiple of 4).
int minimum_population(OptimiseAlgorithm algorithm);

/// A [study.optimise] table: continuous optimisation around a study's grid.
struct OptimiseSpec {
  bool offsets = false;          ///< the study's active axes are variables (bounds: their grids' min/max)
  bool crank_length = false;     ///< variables (bounds below), one shared or one per leg
  bool coupler_length = false;
  bool platform_radius = false;
  Bounds crank_bounds, coupler_bounds, platform_radius_bounds;
  bool crank_per_leg = false, coupler_per_leg = false;
  std::vector<OptimiseObjective> objectives{OptimiseObjective::peak_torque};
  OptimiseAlgorithm algorithm = OptimiseAlgorithm::cmaes;
  int population = 32;
  int generations = 100;
  std::uint64_t budget = 0;       ///< evaluations per restart; 0: generations alone bound the run
  std::uint64_t seed = 1;
  int restarts = 1;               ///< independent runs (seeds derived from seed), best/front kept
  bool grid_start = true;         ///< start = "grid" (else "random")
  int start_designs = 0;          ///< grid designs seeded into each population; 0: population / 4
  double ftol = 1e-9;             ///< single objective: stop when the population's objective range is below
  double xtol = 1e-7;             ///< ... and its range in every variable below xtol x (bound width)
};

/// How `pkmx optimise` runs a study: offline (the axes stay at their offsets during the motion)
/// or online (the active axes move along axis paths, core/axis_path.hpp).
enum class StudyStrategy : std::uint8_t { offline, online };

const char* to_string(StudyStrategy strategy);

/// Fewest control values per axis path an online study takes: two interior values beyond the
/// start and end positions, so a path can leave its start and come back (core/axis_path.hpp).
inline constexpr int kMinOnlineKnots = 4;
/// Most control values per axis path (core/axis_path.hpp kMaxAxisKnots).
inline constexpr int kMaxOnlineKnots = 64;

/// A [study.online] table: the axis paths and their limits (strategy = "online").
/// How an online study searches its axis paths.
enum class OnlineMethod : std::uint8_t {
  hybrid,  ///< global stage (CMA-ES) then SLSQP from the best distinct points (the default)
  cmaes,   ///< CMA-ES alone
  nlp,     ///< SLSQP from the offline optimum and the offline stage's best designs alone
};
const char* to_string(OnlineMethod method);

struct OnlineSpec {
  int knots = 6;                        ///< control values per active axis (the finest with refine)
  double max_axis_speed = 0.0;          ///< m/s, |sdot_i|
  double max_axis_acceleration = 0.0;   ///< m/s^2, |sddot_i|
  std::optional<double> max_axis_force; ///< N, |F_i|; none: no force limit
  double force_weight = 0.0;            ///< objective = peak |tau| + force_weight * peak |F| (N m / N)
  OnlineMethod method = OnlineMethod::hybrid;
  bool refine = false;                  ///< solve at coarse_knots, then 2k - 1, ... up to knots
  int coarse_knots = 6;                 ///< first level with refine (<= knots)
  /// With refine: how many of each global restart's SLSQP starts go on past the first level
  /// (the best at it); the others stop there.
  int refine_starts = 1;
  int starts = 4;                       ///< SLSQP starts from the global stage's best distinct points
  int nlp_evaluations = 150;            ///< SLSQP evaluations per round and start
  /// SLSQP's relative tolerance on the objective per round (NLopt's ftol_rel): a round ends
  /// once a step gains less. The rounds themselves end on round gains below 0.1 %, so polishing
  /// each round to 1e-10 bought nothing but evaluations (docs/performance.md).
  double nlp_tolerance = 1e-8;
  /// The online search's objectives ([study.optimise] objectives): one, or two for a front. The
  /// offline stage before it takes the first (the parser leaves only that one in the study's
  /// OptimiseSpec).
  std::vector<OptimiseObjective> objectives{OptimiseObjective::peak_torque};
  int front_points = 8;                 ///< two objectives: epsilon-constraint solves between the ends
  /// Online co-design: the dimensions searched for the best online cost (an outer CMA-ES whose
  /// evaluations each run SLSQP on the axis paths); needs dimension variables in [study.optimise].
  bool codesign = false;
  int codesign_population = 8;
  int codesign_generations = 6;
};

/// One [[study]] entry.
struct StudySpec {
  std::string name;
  std::vector<int> active;                 ///< 0-based linear axes that move
  std::array<Grid, 3> offsets;             ///< per axis; inactive axes: {design offset}
  std::vector<WorkingMode> modes;          ///< candidate modes; best feasible kept per point
  std::vector<int> trajectories;           ///< indices into Job::trajectories
  std::array<Grid, 3> crank_length;        ///< per leg (identical when shared)
  std::array<Grid, 3> coupler_length;
  bool crank_shared = true;                ///< one grid for all legs (values move together)
  bool coupler_shared = true;
  Grid platform_radius;                    ///< empty: the design's platform joints as given
  StudyLimits limits;
  std::optional<double> reference_max_torque;  ///< N m, printed beside the result (e.g. the paper's)
  /// Design-point indices whose details (torque series, singularity fields, arcs, as [output]
  /// asks) are stored beside the best designs'; sorted, distinct, each below the study's count.
  std::vector<std::uint64_t> detail_indices;
  bool workspace = false;         ///< add exact workspace metrics per design point (pkmx_geometry)
  int workspace_resolution = 64;  ///< grid cells along the workspace for the singularity-free area
  std::optional<OptimiseSpec> optimise;  ///< [study.optimise]: `pkmx optimise` runs this study
  StudyStrategy strategy = StudyStrategy::offline;  ///< strategy = "offline" | "online"
  std::optional<OnlineSpec> online;      ///< [study.online]: present iff strategy is online
  /// Evaluate the buildable measures (core/buildable.hpp), store them as columns and check their
  /// limits: the job gives a body width, layer or resolution, a buildable limit or objective.
  bool buildable = false;
};

/// Optional outputs of a batch run.
struct OutputSpec {
  int best_k = 1;                   ///< designs per study whose series/fields are stored
  bool torque_series = false;       ///< tau(t) of the best-k designs
  bool singularity_fields = false;  ///< det J_p and margins on an (x, y) grid for best-k designs
  std::vector<double> field_phi;    ///< rad, orientations of the singularity fields
  int field_resolution = 101;       ///< grid points per axis
  double field_half_width = 1.5;    ///< m, grid spans [-w, w]^2 around the origin
};

struct Job {
  std::filesystem::path file;   ///< as given
  std::string text;             ///< the file's text, stored in outputs
  Design design;
  PlatformGeometry platform;
  /// Per leg: the link inertia was given as "bar" (m l^2 / 12), so it follows the length when a
  /// study sweeps link lengths. Explicit inertia values stay as given.
  std::array<bool, 3> crank_bar_inertia{true, true, true};
  std::array<bool, 3> coupler_bar_inertia{true, true, true};
  /// The job gives a body width or layer ([design.crank], [design.coupler], [design.platform]) or
  /// a resolution ([design.crank], [design.carriage]): every study is buildable.
  bool buildable = false;
  std::vector<WorkingMode> modes;   ///< [design].mode: one, or all 8 for "all"
  bool all_modes = false;
  std::vector<TrajectorySpec> trajectories;
  std::vector<StudySpec> studies;
  OutputSpec output;
};

/// Identity of a job text ("fnv1a64:<16 hex digits>"): shards and checkpoints of one job carry it.
std::string job_hash(const std::string& text);

/// Reads and validates a whole job file; throws JobError (file, key, expected) on bad input.
Job load_job(const std::filesystem::path& file);
/// Same, from text (file is used in messages and to resolve relative CSV paths).
Job parse_job(const std::string& text, const std::filesystem::path& file);

}  // namespace pkmx
