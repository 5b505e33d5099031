// export_design: from one row of an explore output to a verified machine configuration.
#include "export/export.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

#include "core/evaluate.hpp"
#include "engine/buildable.hpp"
#include "engine/evaluate.hpp"
#include "engine/sweep.hpp"
#include "export/files.hpp"
#include "export/mjcf.hpp"
#include "export/sha256.hpp"
#include "pkmx/version.hpp"
#include "storage/h5.hpp"
#include "storage/interrupt.hpp"
#include "optimise/design_problem.hpp"
#include "engine/online.hpp"
#include "storage/online_read.hpp"
#include "storage/optimise_output.hpp"
#include "storage/results.hpp"

namespace pkmx {
namespace {

namespace fs = std::filesystem;
using exporter::Json;

using exporter::num;

const char* kind_name(TrajectorySpec::Kind kind) {
  switch (kind) {
    case TrajectorySpec::Kind::line: return "line";
    case TrajectorySpec::Kind::waypoints: return "waypoints";
    case TrajectorySpec::Kind::csv: return "csv";
  }
  return "line";
}

/// The temporary folder an export is written into, beside DIR; renamed to DIR by commit(),
/// removed with everything in it otherwise.
class Staging {
 public:
  explicit Staging(fs::path final_dir) : final_(std::move(final_dir)) {
    throw_if_stopped();  // SIGINT/SIGTERM during the computation: nothing written at all
    const fs::path parent = final_.parent_path().empty() ? fs::path(".") : final_.parent_path();
    std::random_device seed;
    for (int attempt = 0; attempt < 100; ++attempt) {
      std::string name = ".";
      name += final_.filename().string();
      name += ".partial-" + std::to_string(::getpid()) + "-" + std::to_string(seed() % 1000000);
      const fs::path candidate = parent / name;
      std::error_code ec;
      if (fs::create_directory(candidate, ec)) {
        path_ = candidate;
        return;
      }
      if (ec) throw std::runtime_error(candidate.string() + ": cannot create folder: " + ec.message());
    }
    throw std::runtime_error(parent.string() + ": cannot create a temporary folder");
  }
  ~Staging() {
    if (!committed_ && !path_.empty()) {
      std::error_code ec;
      fs::remove_all(path_, ec);
    }
  }
  Staging(const Staging&) = delete;
  Staging& operator=(const Staging&) = delete;

  const fs::path& path() const { return path_; }

  void commit() {
    if (fs::exists(path_ / "ros2")) exporter::fsync_path(path_ / "ros2");
    if (fs::exists(path_ / "mujoco")) exporter::fsync_path(path_ / "mujoco");
    exporter::fsync_path(path_);
    throw_if_stopped();  // the last interruption point (storage/interrupt.hpp): then DIR exists
    std::error_code ec;
    // rename(2) replaces an empty folder at DIR and fails on a non-empty one, so an export that
    // appeared meanwhile is never overwritten.
    fs::rename(path_, final_, ec);
    if (ec) throw std::runtime_error("cannot rename " + path_.string() + " to " + final_.string() + ": " + ec.message());
    committed_ = true;
    exporter::fsync_path(final_.parent_path().empty() ? fs::path(".") : final_.parent_path());
  }

 private:
  fs::path final_, path_;
  bool committed_ = false;
};

fs::path normalised_out_dir(const fs::path& dir) {
  if (dir.empty()) throw ExportInputError("-o: expected an output folder");
  fs::path out = dir;
  if (out.filename().empty()) out = out.parent_path();  // "DIR/"
  const fs::path parent = out.parent_path().empty() ? fs::path(".") : out.parent_path();
  std::error_code ec;
  if (!fs::is_directory(parent, ec)) throw ExportInputError(out.string() + ": the parent folder " + parent.string() + " does not exist");
  if (fs::exists(out, ec)) {
    if (!fs::is_directory(out, ec) || !fs::is_empty(out, ec)) {
      throw ExportInputError(out.string() + ": already exists; remove it or choose another folder (an export never overwrites)");
    }
  }
  return out;
}

// One row of a study, as stored.
struct StoredRow {
  std::uint8_t status = 0, mode = 0;
  std::int32_t trajectory = 0, fail_sample = -1;
  double peak_torque = 0, min_type1_margin = 0, min_type2_margin = 0, platform_radius = 0;
  std::array<double, 3> offsets{}, crank_length{}, coupler_length{};
};

StoredRow read_row(const h5::Group& g, std::uint64_t row) {
  StoredRow r;
  auto one_f = [&](const char* name) { return g.open_dataset(name).read_rows<double>(row, 1).at(0); };
  auto three = [&](const char* name) {
    const auto v = g.open_dataset(name).read_rows<double>(row, 1);
    return std::array<double, 3>{v.at(0), v.at(1), v.at(2)};
  };
  r.status = g.open_dataset("status").read_rows<std::uint8_t>(row, 1).at(0);
  r.mode = g.open_dataset("mode").read_rows<std::uint8_t>(row, 1).at(0);
  r.trajectory = g.open_dataset("trajectory").read_rows<std::int32_t>(row, 1).at(0);
  r.fail_sample = g.open_dataset("fail_sample").read_rows<std::int32_t>(row, 1).at(0);
  r.peak_torque = one_f("peak_torque");
  r.min_type1_margin = one_f("min_type1_margin");
  r.min_type2_margin = one_f("min_type2_margin");
  r.platform_radius = one_f("platform_radius");
  r.offsets = three("offsets");
  r.crank_length = three("crank_length");
  r.coupler_length = three("coupler_length");
  return r;
}

SampledTrajectory read_stored_trajectory(const h5::Group& root, const std::string& name) {
  const h5::Group g = root.open_group("trajectories").open_group(name);
  SampledTrajectory t;
  t.name = name;
  t.t = g.open_dataset("t").read_all<double>();
  auto rows = [&](const char* ds) {
    const auto v = g.open_dataset(ds).read_all<double>();
    std::vector<Vec3> out;
    for (std::size_t k = 0; k + 2 < v.size(); k += 3) out.emplace_back(v[k], v[k + 1], v[k + 2]);
    return out;
  };
  t.p = rows("p");
  t.pdot = rows("pdot");
  t.pddot = rows("pddot");
  if (t.p.size() != t.t.size() || t.pdot.size() != t.t.size() || t.pddot.size() != t.t.size()) {
    throw std::runtime_error("/trajectories/" + name + ": datasets of different lengths");
  }
  return t;
}

bool same(double a, double b) { return a == b || (std::isnan(a) && std::isnan(b)); }

Json arr3(const std::array<double, 3>& a) { return Json::array({a[0], a[1], a[2]}); }
Json vec3(const Vec3& v) { return Json::array({v(0), v(1), v(2)}); }
Json opt3(const std::optional<std::array<double, 3>>& a) { return a ? arr3(*a) : Json(); }
Json names3(const std::array<std::string, 3>& a) { return Json::array({a[0], a[1], a[2]}); }

// The design an export starts from, whichever kind of output it comes from.
struct ChosenDesign {
  int study = 0;
  std::uint64_t index = 0;
  std::string name;   // "'STUDY':I" for messages
  StoredRow stored;   // what the file says of it (peak torque, margins)
  DesignPoint point;
  Design design;
  WorkingMode mode;
  int trajectory = 0;
  SampledTrajectory native;  // the trajectory as the run sampled it
};

ChosenDesign choose_explored(const ExportRequest& req, const h5::Group& root, const Job& job) {
  const auto names = root.open_group("studies").read_attribute<std::vector<std::string>>("names");
  int study_index = -1;
  for (std::size_t s = 0; s < job.studies.size(); ++s)
    if (job.studies[s].name == req.study) study_index = static_cast<int>(s);
  if (study_index < 0 || std::find(names.begin(), names.end(), req.study) == names.end()) {
    std::string list;
    for (const std::string& n : names) list += (list.empty() ? "" : ", ") + n;
    throw ExportRefused("unknown design: no study '" + req.study + "' in " + req.results.string() + " (studies: " + list + ")");
  }
  const h5::Group g = root.open_group("studies").open_group(req.study);
  const std::uint64_t rows = g.open_dataset("status").rows();
  const StudyPlan plan(job, study_index);
  // Row r of the file is design point index_begin + r (a shard file holds a contiguous range).
  auto attribute = [&](const char* name, std::uint64_t fallback) {
    return g.has_attribute(name) ? static_cast<std::uint64_t>(g.read_attribute<std::int64_t>(name)) : fallback;
  };
  const std::uint64_t begin = attribute("index_begin", 0), end = attribute("index_end", begin + rows);
  if (end - begin != rows || end > plan.count() || begin > end) {
    throw ExportRefused("unknown design: study '" + req.study + "' holds " + std::to_string(rows) +
                        " rows for design points [" + std::to_string(begin) + ", " + std::to_string(end) +
                        ") in the results file, but its job has " + std::to_string(plan.count()) + " design points");
  }
  std::uint64_t index = 0;
  if (req.index) {
    index = *req.index;
    if (index < begin || index >= end) {
      throw ExportRefused("unknown design: study '" + req.study + "' holds design points " + std::to_string(begin) +
                          " to " + std::to_string(end == 0 ? 0 : end - 1) + " in " + req.results.string() +
                          ", got index " + std::to_string(index));
    }
  } else {
    const std::vector<StudySummary> summary = read_summary(req.results);
    const auto it = std::find_if(summary.begin(), summary.end(), [&](const StudySummary& s) { return s.name == req.study; });
    if (it == summary.end() || !it->best_index) {
      throw ExportRefused("infeasible design: study '" + req.study + "' has no feasible design (0 of " +
                          std::to_string(rows) + ")");
    }
    index = *it->best_index;
    if (index < begin || index >= end) throw ExportRefused("unknown design: the best index is outside the file's rows");
  }
  const std::uint64_t row = index - begin;
  const StoredRow stored = read_row(g, row);
  const std::string design_name = "'" + req.study + "':" + std::to_string(index);
  if (stored.status != 0) {
    const auto status_names = root.read_attribute<std::vector<std::string>>("status_names");
    const std::string status = stored.status < status_names.size() ? status_names[stored.status] : std::to_string(stored.status);
    std::string where;
    if (stored.fail_sample >= 0 && stored.trajectory >= 0 &&
        static_cast<std::size_t>(stored.trajectory) < job.trajectories.size()) {
      const SampledTrajectory t = read_stored_trajectory(root, job.trajectories[static_cast<std::size_t>(stored.trajectory)].name);
      if (static_cast<std::size_t>(stored.fail_sample) < t.size()) {
        where = ", first at t = " + num(t.t[static_cast<std::size_t>(stored.fail_sample)]) + " s (sample " +
                std::to_string(stored.fail_sample) + ")";
      }
    }
    throw ExportRefused("infeasible design: " + design_name + " has status " + status + where +
                        (std::isnan(stored.peak_torque) ? "" : ", peak torque " + num(stored.peak_torque) + " N m"));
  }
  if (stored.mode > 7) throw ExportRefused("unknown design: " + design_name + " has working-mode code " + std::to_string(stored.mode));
  const DesignPoint point = plan.decode(index);
  for (std::size_t i = 0; i < 3; ++i) {
    if (!same(point.offset[i], stored.offsets[i]) || !same(point.crank_length[i], stored.crank_length[i]) ||
        !same(point.coupler_length[i], stored.coupler_length[i])) {
      throw ExportRefused("unknown design: row " + design_name + " of the results file does not match its own job");
    }
  }
  if (point.trajectory != stored.trajectory || !same(point.platform_radius, stored.platform_radius)) {
    throw ExportRefused("unknown design: row " + design_name + " of the results file does not match its own job");
  }
  ChosenDesign c;
  c.study = study_index;
  c.index = index;
  c.name = design_name;
  c.stored = stored;
  c.point = point;
  c.design = plan.design(point);
  c.mode = WorkingMode{stored.mode};
  c.trajectory = point.trajectory;
  c.native = read_stored_trajectory(root, job.trajectories.at(static_cast<std::size_t>(point.trajectory)).name);
  return c;
}

// An optimise output (storage/optimise_output.hpp): --best is the optimum (for a front, the
// member with the lowest peak torque), --index STUDY:I the front member I (fronts) or the trace
// row I (one objective).
ChosenDesign choose_optimised(const ExportRequest& req, const Job& job) {
  const OptimiseFile file = read_optimise_file(req.results);
  const OptimiseStudyResult* s = nullptr;
  std::string list;
  for (const OptimiseStudyResult& r : file.studies) {
    list += (list.empty() ? "" : ", ") + r.name;
    if (r.name == req.study) s = &r;
  }
  int study_index = -1;
  for (std::size_t k = 0; k < job.studies.size(); ++k)
    if (job.studies[k].name == req.study) study_index = static_cast<int>(k);
  if (!s || study_index < 0 || !job.studies[static_cast<std::size_t>(study_index)].optimise) {
    throw ExportRefused("unknown design: no study '" + req.study + "' in " + req.results.string() + " (studies: " + list + ")");
  }
  const auto trajectories = sample_trajectories(job);
  const opt::DesignProblem problem(job, study_index, trajectories);
  std::vector<double> x;
  std::int64_t row = -1;
  std::string name;
  const bool front = s->info.objective_count() > 1;
  if (!req.index) {
    const OptimisedDesign* d = s->optimum ? &*s->optimum : nullptr;
    for (const OptimisedDesign& m : s->front)
      if (!d || m.metrics.peak_torque < d->metrics.peak_torque) d = &m;
    if (!d) {
      throw ExportRefused("infeasible design: study '" + req.study + "' has no feasible design (0 of " +
                          std::to_string(s->trace.size()) + " evaluations)");
    }
    x = d->x;
    row = d->row;
    name = "'" + req.study + "':optimum";
  } else if (front) {
    if (*req.index >= s->front.size()) {
      throw ExportRefused("unknown design: study '" + req.study + "' has " + std::to_string(s->front.size()) +
                          " front members in " + req.results.string() + ", got index " + std::to_string(*req.index));
    }
    x = s->front[*req.index].x;
    row = s->front[*req.index].row;
    name = "'" + req.study + "':front " + std::to_string(*req.index);
  } else {
    if (*req.index >= s->trace.size()) {
      throw ExportRefused("unknown design: study '" + req.study + "' has " + std::to_string(s->trace.size()) +
                          " trace rows in " + req.results.string() + ", got index " + std::to_string(*req.index));
    }
    row = static_cast<std::int64_t>(*req.index);
    x.assign(s->trace.x_row(*req.index).begin(), s->trace.x_row(*req.index).end());
    name = "'" + req.study + "':trace row " + std::to_string(*req.index);
  }
  const auto r = static_cast<std::size_t>(row);
  if (x.size() != problem.info().dimension() || r >= s->trace.size()) {
    throw ExportRefused("unknown design: " + name + " of the results file does not match its own job");
  }
  ChosenDesign c;
  c.study = study_index;
  c.index = static_cast<std::uint64_t>(row);
  c.name = name;
  using E = opt::DesignProblem::Extra;
  const auto extra = s->trace.extra_row(r);
  c.stored.status = static_cast<std::uint8_t>(s->trace.status[r]);
  c.stored.mode = static_cast<std::uint8_t>(extra[E::extra_mode]);
  c.stored.fail_sample = static_cast<std::int32_t>(extra[E::extra_fail_sample]);
  c.stored.peak_torque = extra[E::extra_peak_torque];
  c.stored.min_type1_margin = extra[E::extra_min_type1_margin];
  c.stored.min_type2_margin = extra[E::extra_min_type2_margin];
  c.point = problem.point(x);
  c.stored.trajectory = c.point.trajectory;
  if (c.stored.status != 0) {
    throw ExportRefused("infeasible design: " + name + " has status " +
                        to_string(static_cast<DesignStatus>(c.stored.status)) +
                        (std::isnan(c.stored.peak_torque) ? "" : ", peak torque " + num(c.stored.peak_torque) + " N m"));
  }
  if (c.stored.mode > 7) throw ExportRefused("unknown design: " + name + " has working-mode code " + std::to_string(c.stored.mode));
  c.design = problem.design(x);
  c.mode = WorkingMode{c.stored.mode};
  c.trajectory = c.point.trajectory;
  c.native = trajectories.at(static_cast<std::size_t>(c.trajectory));
  return c;
}

// An online study's optimum: what the file stores and its axis paths.
struct ChosenOnline {
  StoredOnlineStudy stored;
  AxisPathDefinition axes;
};

// The keys of an online export (format_version 2) beside the offline ones.
void add_online_keys(Json& config, const ChosenOnline& online, const JointTrajectory& joints, const ResolvedLimits& limits,
                     const ExpectedMetrics& expected, const Verification& v, const VerifyTolerances& tol) {
  const AxisPathDefinition& a = online.axes;
  Json active = Json::array();
  for (const int i : a.active) active.push_back(i + 1);
  Json control = Json::array();
  for (const auto& c : a.control) control.push_back(c);
  config["strategy"] = "online";
  config["axis_paths"] = {
      {"kind", "clamped B-spline"},
      {"degree", a.degree},
      {"knots", a.knots},
      {"duration", a.duration},
      {"knot_vector", a.knot_vector},
      {"control", control},
      {"control_polygon", "per axis (v0, v0, v0, v1, ..., v(k-2), v(k-1), v(k-1), v(k-1)): at rest at both ends"},
      {"active", active},
      {"carriage_mass", arr3(a.carriage_mass)},
      {"start", vec3(joints.s.front())},
      {"end", vec3(joints.s.back())},
  };
  Json& l = config["limits"];
  l["axis_max_speed"] = opt3(limits.axis_max_speed);
  l["axis_max_acceleration"] = opt3(limits.axis_max_acceleration);
  l["axis_max_force"] = opt3(limits.axis_max_force);
  Json& e = config["expected"];
  e["peak_axis_speed"] = arr3(expected.peak_axis_speed);
  e["peak_axis_acceleration"] = arr3(expected.peak_axis_acceleration);
  e["peak_force"] = arr3(expected.peak_force);
  e["min_s"] = arr3(expected.min_s);
  e["max_s"] = arr3(expected.max_s);
  const StoredOnlineStudy& o = online.stored;
  config["results_online"] = {
      {"offline_max_torque", o.offline_max_torque}, {"max_torque", o.max_torque},
      {"peak_force", o.peak_force},                 {"peak_axis_speed", o.peak_axis_speed},
      {"peak_axis_acceleration", o.peak_axis_acceleration}, {"evaluations", o.evaluations},
  };
  Json& ver = config["verification"];
  ver["id_max_force_error"] = v.force_error;
  ver["id_max_force_error_relative"] = v.force_error_relative;
  ver["axis_path_max_error_relative"] = v.axis_path_error;
  ver["axis_continuity_max_ratio"] = v.axis_continuity_ratio;
  ver["tolerances"]["axis_relative"] = tol.axis_relative;
}

// The online optimum of an online study: its stored group read by the layout's names, checked
// against the job and the offline optimum it started from, as an axis-path definition.
ChosenOnline choose_online(const ExportRequest& req, const StudySpec& spec, const ChosenDesign& c) {
  std::optional<StoredOnlineStudy> stored;
  try {
    stored = read_online_study(req.results, req.study);
  } catch (const h5::Error& e) {
    throw ExportInputError(req.results.string() + ": online study '" + req.study + "': " + e.what());
  }
  if (!stored) {
    throw ExportRefused("unknown design: online study '" + req.study + "' has no group /studies/" + req.study +
                        "/online in " + req.results.string());
  }
  const StoredOnlineStudy& o = *stored;
  if (!o.has_optimum) {
    throw ExportRefused("infeasible design: online study '" + req.study + "' has no online optimum (" +
                        (o.start_reason.empty() ? std::to_string(o.feasible_count) + " feasible of " +
                                                      std::to_string(o.evaluations) + " evaluations"
                                                : o.start_reason) + ")");
  }
  const std::string name = "'" + req.study + "':online optimum";
  auto mismatch = [&](const std::string& what) {
    throw ExportRefused("unknown design: " + name + " of the results file does not match its own job (" + what + ")");
  };
  const double T = c.native.duration();
  if (o.degree != kAxisPathDegree) mismatch("degree " + std::to_string(o.degree) + ", expected 5");
  if (!spec.online || o.knots != spec.online->knots) mismatch("knots " + std::to_string(o.knots));
  if (!(std::abs(o.duration - T) <= 1e-12 * std::max(1.0, T))) mismatch("duration " + num(o.duration) + " s, the trajectory's " + num(T) + " s");
  if (o.active != spec.active) mismatch("active axes");
  if (o.mode != c.mode.bits) mismatch("working mode " + std::to_string(o.mode) + ", the offline optimum's " + std::to_string(c.mode.bits));
  const std::vector<double> knots = AxisPathDefinition::clamped_knots(o.knots, o.duration);
  if (o.knot_vector.size() != knots.size()) mismatch("knot vector of " + std::to_string(o.knot_vector.size()) + " entries");
  for (std::size_t j = 0; j < knots.size(); ++j)
    if (!(std::abs(o.knot_vector[j] - knots[j]) <= 1e-12 * std::max(1.0, T))) mismatch("knot vector entry " + std::to_string(j));
  ChosenOnline out{o, {}};
  AxisPathDefinition& a = out.axes;
  a.degree = o.degree;
  a.knots = o.knots;
  a.duration = o.duration;
  a.knot_vector = o.knot_vector;
  a.active = o.active;
  for (std::size_t i = 0; i < 3; ++i) {
    const Leg& leg = c.design.legs[i];
    a.control[i] = o.control[i];
    a.carriage_mass[i] = leg.carriage_mass;
    if (o.carriage_mass[i] != leg.carriage_mass) mismatch("carriage mass of axis " + std::to_string(i + 1));
    for (const double v : a.control[i])
      if (!std::isfinite(v)) mismatch("a control value of axis " + std::to_string(i + 1) + " is not finite");
    const bool active = std::find(o.active.begin(), o.active.end(), static_cast<int>(i)) != o.active.end();
    if (!active) {
      for (const double v : a.control[i])
        if (v != leg.offset) mismatch("inactive axis " + std::to_string(i + 1) + " does not stay at its offset");
    }
    if (!(std::abs(o.offsets[i] - a.control[i].front()) <= 1e-12)) mismatch("optimum/design/offsets differ from the paths' start");
  }
  return out;
}

// The online optimum's stored peaks must be what this build computes along the trajectory the
// study was run on.
void check_online_metrics(const ChosenOnline& online, const ChosenDesign& c, const StudySpec& spec) {
  const StoredOnlineStudy& o = online.stored;
  const AxisPathBasis basis(online.axes.knots, online.axes.duration);
  const AxisPathTable table(basis, c.native.t);
  AxisPaths paths;
  paths.table = &table;
  for (std::size_t i = 0; i < 3; ++i) paths.values[i] = online.axes.control[i];
  AxisLimits limits;
  limits.max_speed = spec.online->max_axis_speed;
  limits.max_acceleration = spec.online->max_axis_acceleration;
  limits.max_force = spec.online->max_axis_force.value_or(HUGE_VAL);
  const OnlineMetrics m = evaluate_online(c.design, c.native, c.mode, paths, spec.limits, limits);
  auto close = [](double a, double b, double scale) { return std::abs(a - b) <= 1e-9 * std::max(scale, std::abs(b)); };
  // A file whose axis peaks are its samples' alone (written before the axis limits held between
  // the samples): everything else reproduced, the peaks now at least as large. Said as such.
  const bool older = m.design.feasible() && close(m.design.peak_torque, o.max_torque, 1.0) &&
                     close(m.peak_force, o.peak_force, 1.0) &&
                     m.peak_axis_speed >= o.peak_axis_speed * (1.0 - 1e-9) &&
                     m.peak_axis_acceleration >= o.peak_axis_acceleration * (1.0 - 1e-9) &&
                     !(close(m.peak_axis_speed, o.peak_axis_speed, 1.0) && close(m.peak_axis_acceleration, o.peak_axis_acceleration, 1.0));
  if (older) {
    throw ExportRefused("unknown design: '" + spec.name + "':online optimum's axis peaks in the file (" +
                        num(o.peak_axis_speed) + " m/s, " + num(o.peak_axis_acceleration) +
                        " m/s^2) are its samples' only; between the samples its paths reach " + num(m.peak_axis_speed) +
                        " m/s and " + num(m.peak_axis_acceleration) + " m/s^2" +
                        (m.feasible() ? std::string() : std::string(", over the study's limits (") + to_string(m.axis_status) + ")") +
                        ": the file is from a pkmx that checked the axis limits at the samples only; run pkmx optimise again");
  }
  if (!m.feasible() || !close(m.design.peak_torque, o.max_torque, 1.0) || !close(m.peak_force, o.peak_force, 1.0) ||
      !close(m.peak_axis_speed, o.peak_axis_speed, 1.0) || !close(m.peak_axis_acceleration, o.peak_axis_acceleration, 1.0)) {
    throw ExportRefused("unknown design: recomputing '" + spec.name + "':online optimum gives status " +
                        to_string(m.design.status) + "/" + to_string(m.axis_status) + ", peak torque " +
                        num(m.design.peak_torque) + " N m, peak force " + num(m.peak_force) + " N, peak axis speed " +
                        num(m.peak_axis_speed) + " m/s, acceleration " + num(m.peak_axis_acceleration) +
                        " m/s^2; the file stores " + num(o.max_torque) + " N m, " + num(o.peak_force) + " N, " +
                        num(o.peak_axis_speed) + " m/s, " + num(o.peak_axis_acceleration) + " m/s^2");
  }
}

}  // namespace


namespace {

// Refuses an interfering path (a buildable study's) or a passive joint outside the study's or the
// real machine's ranges (exit 3).
// The buildable measures along `path`; an online design with its bases where its axis paths put
// them at every sample.
BuildMetrics measure_path(const Design& design, const SampledTrajectory& path, WorkingMode mode,
                          const std::array<bool, 3>& moving, const AxisPathDefinition* axes) {
  if (!axes) return evaluate_build(design, path, mode, moving);
  const AxisPathBasis basis(axes->knots, axes->duration);
  const AxisPathTable table(basis, path.t);
  std::array<std::span<const double>, 3> values{};
  for (const int a : axes->active) values[static_cast<std::size_t>(a)] = axes->control[static_cast<std::size_t>(a)];
  return evaluate_build(design, path, mode, moving, &table, values);
}

// Refuses a leg whose passive joint leaves r along the motion (what: the limit's name).
void refuse_outside(const char* what, const std::array<double, 3>& lo, const std::array<double, 3>& hi,
                    const std::optional<Range>& r) {
  constexpr double deg = 180.0 / 3.14159265358979323846;
  if (!r) return;
  for (std::size_t i = 0; i < 3; ++i) {
    if (lo[i] < r->min || hi[i] > r->max) {
      throw ExportRefused(std::string(what) + ": leg " + std::to_string(i + 1) + " turns over [" + num(lo[i] * deg) + ", " +
                          num(hi[i] * deg) + "] deg, outside [" + num(r->min * deg) + ", " + num(r->max * deg) + "] deg");
    }
  }
}

void refuse_outside_machine(const BuildMetrics& b, const MachineLimits& machine) {
  auto machine_range = [](const std::optional<std::array<double, 2>>& r) -> std::optional<Range> {
    if (!r) return std::nullopt;
    return Range{(*r)[0], (*r)[1]};
  };
  refuse_outside("machine.elbow_range", b.elbow_min, b.elbow_max, machine_range(machine.elbow_range));
  refuse_outside("machine.platform_joint_range", b.platform_joint_min, b.platform_joint_max,
                 machine_range(machine.platform_joint_range));
}

void check_buildable(const Design& design, const SampledTrajectory& path, WorkingMode mode, const StudySpec& spec,
                     const MachineLimits& machine, const AxisPathDefinition* axes) {
  const BuildMetrics b = measure_path(design, path, mode, moving_axes(spec), axes);
  if (!b.evaluated) return;  // an unreachable or singular sample: refused by the verification
  auto at = [&](std::int32_t k) {
    return k >= 0 && static_cast<std::size_t>(k) < path.size()
               ? " at t = " + num(path.t[static_cast<std::size_t>(k)]) + " s (sample " + std::to_string(k) + ")"
               : std::string();
  };
  if (spec.buildable && b.min_clearance < spec.limits.min_clearance) {
    throw ExportRefused("interference: " + std::string(body_name(b.min_clearance_body_a)) + " and " +
                        body_name(b.min_clearance_body_b) + " clearance " + num(b.min_clearance) + " m" +
                        at(b.min_clearance_sample) + " is below the minimum " + num(spec.limits.min_clearance) + " m");
  }
  refuse_outside("elbow_range", b.elbow_min, b.elbow_max, spec.limits.elbow_range);
  refuse_outside("platform_joint_range", b.platform_joint_min, b.platform_joint_max, spec.limits.platform_joint_range);
  refuse_outside_machine(b, machine);
}

}  // namespace

void check_joint_ranges(const Design& design, const SampledTrajectory& path, WorkingMode mode,
                        const AxisPathDefinition* axes, const MachineLimits& machine) {
  if (!machine.elbow_range && !machine.platform_joint_range) return;
  std::array<bool, 3> moving{};
  if (axes)
    for (const int a : axes->active) moving[static_cast<std::size_t>(a)] = true;
  const BuildMetrics b = measure_path(design, path, mode, moving, axes);
  if (b.evaluated) refuse_outside_machine(b, machine);
}

ExportReport export_design(const ExportRequest& req) {
  const fs::path out_dir = normalised_out_dir(req.out_dir);
  if (req.rate && !(std::isfinite(*req.rate) && *req.rate > 0.0)) {
    throw ExportInputError("--rate: expected a positive number of Hz, got " + num(*req.rate));
  }

  // ---- the results file and the stored job ------------------------------------------------
  std::optional<h5::File> file;
  try {
    file.emplace(h5::File::open_read(req.results));
  } catch (const h5::Error& e) {
    throw ExportInputError(req.results.string() + ": cannot open as HDF5 (" + e.what() + ")");
  }
  const h5::Group root = file->root();
  const std::string format = root.has_attribute("format") ? root.read_attribute<std::string>("format") : "";
  const bool optimise_output = format == kOptimiseFormat;
  if (format != kResultsFormat && !optimise_output) {
    throw ExportInputError(req.results.string() + ": not a pkmx explore or optimise output (attribute 'format' is not '" +
                           std::string(kResultsFormat) + "' or '" + kOptimiseFormat + "')");
  }
  const std::string job_text = root.read_attribute<std::string>("job_text");
  const std::string job_file = root.read_attribute<std::string>("job_file");
  const std::string results_version =
      root.has_attribute("pkmx_version") ? root.read_attribute<std::string>("pkmx_version") : "";
  const Job job = parse_job(job_text, job_file);
  std::optional<MachineLimits> job_limits;
  try {
    job_limits = machine_limits_from_job_text(job_text, job_file);
  } catch (const MachineConfigError& e) {
    throw ExportInputError(job_file + " (stored in " + req.results.string() + "): " + e.what());
  }

  // ---- the design point (an explore row, or an optimise result) ---------------------------
  const ChosenDesign chosen = optimise_output ? choose_optimised(req, job) : choose_explored(req, root, job);
  const StudySpec& spec = job.studies[static_cast<std::size_t>(chosen.study)];
  const std::uint64_t index = chosen.index;
  const std::string& design_name = chosen.name;
  const StoredRow& stored = chosen.stored;
  const DesignPoint& point = chosen.point;
  const Design& design = chosen.design;
  const WorkingMode mode = chosen.mode;
  const TrajectorySpec& traj_spec = job.trajectories.at(static_cast<std::size_t>(chosen.trajectory));
  const SampledTrajectory& native = chosen.native;

  // ---- the stored metrics must be what this build computes --------------------------------
  const DesignMetrics again = evaluate_mode_direct(design, native, mode, spec.limits);
  const double torque_slack = 1e-9 * std::max(1.0, std::abs(stored.peak_torque));
  if (!again.feasible() || !(std::abs(again.peak_torque - stored.peak_torque) <= torque_slack) ||
      !(std::abs(again.min_type1_margin - stored.min_type1_margin) <= 1e-9) ||
      !(std::abs(again.min_type2_margin - stored.min_type2_margin) <= 1e-9)) {
    throw ExportRefused("unknown design: recomputing " + design_name + " gives status " + to_string(again.status) +
                        ", peak torque " + num(again.peak_torque) + " N m, margins " + num(again.min_type1_margin) +
                        "/" + num(again.min_type2_margin) + "; the file stores peak torque " +
                        num(stored.peak_torque) + " N m, margins " + num(stored.min_type1_margin) + "/" +
                        num(stored.min_type2_margin) + " (written by pkmx " + results_version + ")");
  }

  // ---- an online study's optimum: the axes move along its paths ----------------------------
  // --best of an online study exports the online optimum; --index STUDY:I a row of its offline
  // trace as for any optimise study.
  std::optional<ChosenOnline> online;
  if (optimise_output && spec.strategy == StudyStrategy::online && !req.index) {
    online = choose_online(req, spec, chosen);
    check_online_metrics(*online, chosen, spec);
  }
  const AxisPathDefinition* axis_paths = online ? &online->axes : nullptr;

  // ---- the emitted trajectory -------------------------------------------------------------
  SampledTrajectory path = native;
  if (req.rate) {
    if (traj_spec.kind == TrajectorySpec::Kind::csv) {
      throw ExportInputError("--rate: trajectory '" + traj_spec.name +
                             "' is read from a CSV file and cannot be resampled; leave --rate out to use its own samples");
    }
    // The job's own bounds on a trajectory (jobs/README.md, "Limits"): a rate that would write
    // gigabytes is refused before any work, as the job parser refuses it.
    const double duration = native.t.empty() ? 0.0 : native.t.back() - native.t.front();
    const double samples = duration * *req.rate + 1.0;
    if (*req.rate > 1e6 || samples > 1e6) {
      throw ExportInputError("--rate: expected at most 1e6 Hz and 1e6 samples (the job's limits), got " + num(duration) +
                             " s x " + num(*req.rate) + " Hz = " + num(samples) + " samples");
    }
    TrajectorySpec resampled = traj_spec;
    resampled.rate = *req.rate;
    path = resampled.sample();
  }
  PathMeasures measures;
  const JointTrajectory joints =
      axis_paths ? joint_trajectory(design, path, mode, *axis_paths, &measures) : joint_trajectory(design, path, mode, &measures);
  const ResolvedLimits limits =
      resolve_limits(job_limits, req.limits, spec.limits, design, online ? &*spec.online : nullptr);
  check_limits(design, joints, measures, limits);
  // A buildable study (docs/model.md, "Buildable designs"): along the emitted path (which --rate
  // may make finer than the study's), no two bodies may overlap beyond the study's minimum
  // clearance and every passive joint must stay in the study's ranges; and, any study, in the
  // real machine's ([machine] elbow_range, platform_joint_range, or the command line's). An
  // online design is measured with its bases moving along the axis paths.
  const MachineLimits machine = (job_limits ? *job_limits : MachineLimits{}).overridden_by(req.limits);
  if (spec.buildable || machine.elbow_range || machine.platform_joint_range) {
    check_buildable(design, path, mode, spec, machine, axis_paths);
  }
  const VerifyTolerances tol;
  const Verification verification = verify_joint_trajectory(design, mode, path, joints, tol, axis_paths);
  const ExpectedMetrics expected = expected_metrics(joints, measures);
  // The machine at t = 0: an online design's axes start at s(0).
  Design start_design = design;
  if (online) {
    for (std::size_t i = 0; i < 3; ++i) start_design.legs[i].offset = joints.s.front()(static_cast<int>(i));
  }

  ExportReport report;
  report.dir = out_dir;
  report.study = req.study;
  report.index = index;
  report.samples = joints.size();
  report.verification = verification;
  report.expected = expected;
  report.limits = limits;
  report.online = online.has_value();
  for (const auto& [name, source] : limits.sources) {
    if (source != "not given") continue;
    const char* flag = name == "max_torque"              ? "--max-torque"
                       : name == "max_speed"             ? "--max-speed"
                       : name == "max_acceleration"      ? "--max-accel"
                       : name == "axis_max_speed"        ? "--axis-max-speed"
                       : name == "axis_max_acceleration" ? "--axis-max-accel"
                                                         : "--axis-max-force";
    report.warnings.push_back(name + " not given (" + flag + " or [machine]." + name + "): not checked");
  }

  // ---- write, re-read, publish ------------------------------------------------------------
  Staging staging(out_dir);
  const fs::path dir = staging.path();
  Json files = Json::array();
  auto emit = [&](const std::string& rel, const std::string& role, const std::string& content) {
    exporter::write_file(dir / rel, content);
    const std::string hash = sha256_hex(content);
    files.push_back({{"path", rel}, {"role", role}, {"sha256", hash}});
    return hash;
  };
  const bool neutral = req.format != ExportFormat::ros2;
  const bool ros2 = req.format == ExportFormat::all || req.format == ExportFormat::ros2;
  const bool mujoco = req.format == ExportFormat::all || req.format == ExportFormat::mujoco;
  std::string traj_hash;
  if (neutral) traj_hash = emit("trajectory.csv", "joint_trajectory", exporter::joint_csv(joints));
  const std::string path_hash = emit("platform_path.csv", "platform_path", exporter::path_csv(path));
  std::array<double, 3> offsets{};
  double axes_duration = 0.1;
  for (std::size_t i = 0; i < 3; ++i) {
    offsets[i] = start_design.legs[i].offset;
    // Worst case: the axis starts at the far end of its travel.
    axes_duration = std::max(axes_duration, (std::abs(offsets[i]) + 0.5 * limits.stroke[i]) / limits.axis_speed);
  }
  axes_duration = std::ceil(axes_duration * 10.0 - 1e-9) / 10.0;
  Json ros2_json;
  if (ros2) {
    fs::create_directory(dir / "ros2");
    const std::string source = "pkmx " + std::string(kVersion) + " export of design " + design_name + " from " +
                               req.results.filename().string() + " (see docs/machine-config.md)";
    const std::string motion_hash = emit(
        "ros2/motion_goal.yaml", "ros2_motion_goal",
        online ? exporter::online_motion_goal_yaml(
                     joints, limits.axis_joints, limits.motor_joints,
                     "control_msgs/action/FollowJointTrajectory goal: the linear axes (m, N) and the rotary motors "
                     "(rad, N m) along the motion.\n" + source +
                         "\nSend it after ros2/axes_goal.yaml, with the axes and motors at the first point.")
               : exporter::motion_goal_yaml(joints, limits.motor_joints,
                                            "control_msgs/action/FollowJointTrajectory goal: the rotary motors along the motion.\n" +
                                                source + "\nSend it after ros2/axes_goal.yaml, with the motors at the first point."));
    const std::string axes_hash = emit(
        "ros2/axes_goal.yaml", "ros2_axes_goal",
        exporter::axes_goal_yaml(offsets, limits.axis_joints, axes_duration,
                                 std::string(online ? "control_msgs/action/FollowJointTrajectory goal: the linear axes to "
                                                      "their start positions s(0) "
                                                    : "control_msgs/action/FollowJointTrajectory goal: the linear axes to "
                                                      "their offsets ") +
                                     "(m, 0 = rail centre).\n" + source));
    ros2_json = {
        {"action", "control_msgs/action/FollowJointTrajectory"},
        {"motor_joints", names3(limits.motor_joints)},
        {"axis_joints", names3(limits.axis_joints)},
        {"axes_goal", {{"file", "ros2/axes_goal.yaml"}, {"sha256", axes_hash}, {"duration", axes_duration}}},
        {"motion_goal", {{"file", "ros2/motion_goal.yaml"}, {"sha256", motion_hash}}},
    };
    if (online) {
      ros2_json["motion_joints"] = Json::array({limits.axis_joints[0], limits.axis_joints[1], limits.axis_joints[2],
                                                limits.motor_joints[0], limits.motor_joints[1], limits.motor_joints[2]});
    }
  }

  if (mujoco) {
    fs::create_directory(dir / "mujoco");
    MjcfInput model;
    model.design = start_design;
    model.mode = mode;
    model.start_pose = path.p.front();
    model.start_pose_dot = path.pdot.front();
    model.start_theta = joints.theta.front();
    model.start_theta_dot = joints.theta_dot.front();
    if (online) model.start_s_dot = joints.s_dot.front();
    model.online = online.has_value();
    model.stroke = limits.stroke;
    model.max_torque = limits.max_torque;
    model.axis_max_force = limits.axis_max_force;
    model.name = "pkmx " + design_name;
    emit("mujoco/machine.xml", "mujoco_model", mjcf_model(model));
  }

  Json axes = Json::array();
  for (std::size_t i = 0; i < 3; ++i) {
    const Leg& leg = start_design.legs[i];
    axes.push_back({
        {"joint", limits.axis_joints[i]},
        {"offset", leg.offset},
        {"position", leg.offset + 0.5 * limits.stroke[i]},
        {"stroke", limits.stroke[i]},
        {"base_point", Json::array({leg.base().x(), leg.base().y()})},
    });
  }
  Json sources = Json::object();
  for (const auto& [name, source] : limits.sources) sources[name] = source;
  // The real joints' ranges (degrees), checked along the path when given.
  auto joint_range = [&](const char* name, const std::optional<std::array<double, 2>>& r,
                         const std::optional<std::array<double, 2>>& cli) {
    constexpr double deg = 180.0 / 3.14159265358979323846;
    sources[name] = cli ? "command line" : r ? "job" : "not given";
    return r ? Json::array({(*r)[0] * deg, (*r)[1] * deg}) : Json();
  };
  const Json elbow_range = joint_range("elbow_range", machine.elbow_range, req.limits.elbow_range);
  const Json platform_joint_range =
      joint_range("platform_joint_range", machine.platform_joint_range, req.limits.platform_joint_range);
  Json config = {
      {"format", kMachineConfigFormat},
      {"format_version", online ? kMachineConfigOnlineVersion : kMachineConfigVersion},
      {"pkmx_version", kVersion},
      {"units", "SI: m, rad, s, kg, N m; angles from the x axis, counter-clockwise; margins unit-free in [0, 1]"},
      {"source",
       {{"results_file", req.results.string()},
        {"results_pkmx_version", results_version},
        {"job_file", job_file},
        {"job_sha256", sha256_hex(job_text)},
        {"study", req.study},
        {"index", index},
        {"selection", req.index ? "index" : "best"}}},
      {"design", exporter::design_json(start_design,
                                       std::isnan(point.platform_radius) ? job.platform.radius.value_or(NAN)
                                                                         : point.platform_radius,
                                       online.has_value())},
      {"working_mode", {{"code", mode.bits}, {"name", mode.to_string()}}},
      {"assembly_mode",
       {{"det_Jp_sign", verification.assembly_sign},
        {"start_pose", vec3(path.p.front())},
        {"start_theta", vec3(joints.theta.front())}}},
      {"axes", axes},
      {"limits",
       {{"max_torque", opt3(limits.max_torque)},
        {"max_speed", opt3(limits.max_speed)},
        {"max_acceleration", opt3(limits.max_acceleration)},
        {"min_type1_margin", limits.min_type1_margin},
        {"min_type2_margin", limits.min_type2_margin},
        {"stroke", arr3(limits.stroke)},
        {"axis_speed", limits.axis_speed},
        {"elbow_range", elbow_range},
        {"platform_joint_range", platform_joint_range},
        {"sources", sources}}},
      {"expected",
       {{"peak_torque", expected.peak_torque},
        {"peak_torque_motor", expected.peak_torque_motor + 1},
        {"peak_torque_time", expected.peak_torque_time},
        {"peak_torque_per_motor", arr3(expected.peak_torque_per_motor)},
        {"rms_torque", arr3(expected.rms_torque)},
        {"peak_speed", arr3(expected.peak_speed)},
        {"peak_acceleration", arr3(expected.peak_acceleration)},
        {"min_type1_margin", expected.min_type1_margin},
        {"min_type2_margin", expected.min_type2_margin}}},
      {"results_row",
       {{"status", "feasible"},
        {"samples", native.size()},
        {"peak_torque", stored.peak_torque},
        {"min_type1_margin", stored.min_type1_margin},
        {"min_type2_margin", stored.min_type2_margin}}},
      {"trajectory",
       {{"name", traj_spec.name},
        {"kind", kind_name(traj_spec.kind)},
        {"rate", req.rate ? Json(*req.rate) : traj_spec.kind == TrajectorySpec::Kind::csv ? Json() : Json(traj_spec.rate)},
        {"resampled", req.rate.has_value()},
        {"samples", joints.size()},
        {"duration", path.duration()},
        {"file", neutral ? Json("trajectory.csv") : Json()},
        {"sha256", neutral ? Json(traj_hash) : Json()}}},
      {"platform_path", {{"file", "platform_path.csv"}, {"sha256", path_hash}}},
      {"ros2", ros2_json},
      {"verification",
       {{"fk_max_position_error", verification.fk_position_error},
        {"fk_max_orientation_error", verification.fk_orientation_error},
        {"velocity_max_error_relative", verification.velocity_error},
        {"acceleration_max_error_relative", verification.acceleration_error},
        {"id_max_torque_error", verification.torque_error},
        {"id_max_torque_error_relative", verification.torque_error_relative},
        {"continuity_max_ratio", verification.continuity_ratio},
        {"tolerances",
         {{"fk_position", tol.fk_position},
          {"fk_orientation", tol.fk_orientation},
          {"rates_relative", tol.rates_relative},
          {"torque_relative", tol.torque_relative}}}}},
      {"files", files},
  };
  if (online) add_online_keys(config, *online, joints, limits, expected, verification, tol);
  exporter::write_file(dir / "machine.json", config.dump(2) + "\n");
  try {
    (void)check_export(dir);
  } catch (const ExportRefused& e) {
    throw ExportRefused(std::string("the written export fails its own check: ") + e.what());
  }
  staging.commit();
  return report;
}

}  // namespace pkmx
