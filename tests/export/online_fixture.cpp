// Test fixture: turns a `pkmx optimise` output of an offline study into one of the same study run
// online, by writing the group /studies/<name>/online/ exactly as docs/hdf5-layout.md lays it out
// (the contract the export reads), with axis paths chosen here instead of searched. It lets the
// export tests exercise online designs whose paths are known, including ones that break a limit.
//
//   online_fixture IN.h5 ONLINE_JOB.toml STUDY OUT.h5 AMPLITUDE [END_SHIFT]
//
// IN.h5: `pkmx optimise` of ONLINE_JOB.toml with the study's strategy set to offline. Each active
// axis path starts at the offline optimum's offset o, bulges to o + AMPLITUDE sin(pi j / (k-1))
// at control value j, and ends at o + END_SHIFT (default 0), clamped inside the stroke.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <sstream>

#include "core/axis_path.hpp"
#include "engine/explore.hpp"
#include "engine/online.hpp"
#include "job/job.hpp"
#include "optimise/design_problem.hpp"
#include "storage/h5.hpp"
#include "storage/optimise_output.hpp"

namespace {

using namespace pkmx;

void put(h5::Group& g, const char* name, const std::vector<double>& v, std::vector<hsize_t> dims) {
  g.create_dataset<double>(name, dims, dims[0] == 0 ? 1 : dims[0], 0).write_all(v);
}

std::vector<double> flat(const std::vector<Vec3>& rows) {
  std::vector<double> out;
  for (const Vec3& r : rows) out.insert(out.end(), {r(0), r(1), r(2)});
  return out;
}

int run(int argc, char** argv) {
  if (argc < 6) {
    std::fprintf(stderr, "usage: online_fixture IN.h5 ONLINE_JOB.toml STUDY OUT.h5 AMPLITUDE [END_SHIFT]\n");
    return 2;
  }
  const std::filesystem::path in = argv[1], job_path = argv[2], out = argv[4];
  const std::string study = argv[3];
  const double amplitude = std::stod(argv[5]), end_shift = argc > 6 ? std::stod(argv[6]) : 0.0;
  std::ifstream job_file(job_path);
  std::stringstream text;
  text << job_file.rdbuf();
  const Job job = parse_job(text.str(), job_path);
  int s = -1;
  for (std::size_t k = 0; k < job.studies.size(); ++k)
    if (job.studies[k].name == study) s = static_cast<int>(k);
  if (s < 0 || !job.studies[static_cast<std::size_t>(s)].online) {
    std::fprintf(stderr, "online_fixture: no online study '%s'\n", study.c_str());
    return 2;
  }
  const StudySpec& spec = job.studies[static_cast<std::size_t>(s)];
  const OptimiseFile file = read_optimise_file(in);
  const auto result = std::find_if(file.studies.begin(), file.studies.end(), [&](const auto& r) { return r.name == study; });
  if (result == file.studies.end() || !result->optimum) {
    std::fprintf(stderr, "online_fixture: '%s' has no offline optimum in %s\n", study.c_str(), in.c_str());
    return 2;
  }
  const auto trajectories = sample_trajectories(job);
  const opt::DesignProblem problem(job, s, trajectories);
  const std::vector<double>& x = result->optimum->x;
  const Design design = problem.design(x);
  const SampledTrajectory& traj = trajectories.at(static_cast<std::size_t>(problem.point(x).trajectory));
  const WorkingMode mode{result->optimum->metrics.mode};

  const int k = spec.online->knots;
  const AxisPathBasis basis(k, traj.duration());
  const AxisPathTable table(basis, traj.t);
  std::array<std::vector<double>, 3> control;
  for (std::size_t i = 0; i < 3; ++i) {
    const double o = design.legs[i].offset, half = 0.5 * design.legs[i].stroke - 1e-3;
    const bool active = std::find(spec.active.begin(), spec.active.end(), static_cast<int>(i)) != spec.active.end();
    for (int j = 0; j < k; ++j) {
      double v = o;
      if (active) v += amplitude * std::sin(std::numbers::pi * j / (k - 1)) + end_shift * j / (k - 1);
      control[i].push_back(active ? std::clamp(v, -half, half) : o);
    }
  }
  AxisPaths paths;
  paths.table = &table;
  for (std::size_t i = 0; i < 3; ++i) paths.values[i] = control[i];
  AxisLimits limits;
  limits.max_speed = spec.online->max_axis_speed;
  limits.max_acceleration = spec.online->max_axis_acceleration;
  limits.max_force = spec.online->max_axis_force.value_or(HUGE_VAL);
  OnlineSeries series;
  const OnlineMetrics m = evaluate_online(design, traj, mode, paths, spec.limits, limits, &series);
  OnlineSeries offline_series;
  AxisPaths constant;  // every axis at its offset
  const OnlineMetrics offline = evaluate_online(design, traj, mode, constant, spec.limits, AxisLimits{}, &offline_series);

  std::filesystem::copy_file(in, out, std::filesystem::copy_options::overwrite_existing);
  h5::File f = h5::File::open_rw(out);
  h5::Group root = f.root();
  root.write_attribute("job_text", std::string_view(text.str()));
  h5::Group sg = root.open_group("studies").open_group(study);
  sg.write_attribute("strategy", std::string_view("online"));
  h5::Group g = sg.create_group("online");
  g.write_attribute("knots", k);
  g.write_attribute("degree", kAxisPathDegree);
  g.write_attribute("duration", traj.duration());
  std::vector<std::int64_t> active;
  for (const int a : spec.active) active.push_back(a + 1);
  g.write_attribute("active", active);
  g.write_attribute("max_axis_speed", limits.max_speed);
  g.write_attribute("max_axis_acceleration", limits.max_acceleration);
  g.write_attribute("max_axis_force", limits.max_force);
  g.write_attribute("force_weight", spec.online->force_weight);
  g.write_attribute("carriage_mass", std::vector<double>{design.legs[0].carriage_mass, design.legs[1].carriage_mass,
                                                         design.legs[2].carriage_mass});
  g.write_attribute("evaluations", 1);
  g.write_attribute("feasible_count", m.feasible() ? 1 : 0);
  g.write_attribute("has_optimum", 1);
  g.write_attribute("offline_max_torque", offline.design.peak_torque);
  g.write_attribute("max_torque", m.design.peak_torque);
  g.write_attribute("peak_force", m.peak_force);
  g.write_attribute("peak_axis_speed", m.peak_axis_speed);
  g.write_attribute("peak_axis_acceleration", m.peak_axis_acceleration);
  g.write_attribute("mode", static_cast<int>(mode.bits));
  g.write_attribute("start_reason", std::string_view(""));
  std::vector<double> knots;
  for (int j = 0; j <= kAxisPathDegree; ++j) knots.push_back(0.0);
  for (int j = 1; j <= k - 2; ++j) knots.push_back(traj.duration() * j / (k - 1));
  for (int j = 0; j <= kAxisPathDegree; ++j) knots.push_back(traj.duration());
  put(g, "knot_vector", knots, {knots.size()});
  h5::Group o = g.create_group("optimum");
  std::vector<double> c;
  for (const auto& row : control) c.insert(c.end(), row.begin(), row.end());
  put(o, "control", c, {3, static_cast<hsize_t>(k)});
  h5::Group d = o.create_group("design");
  put(d, "offsets", {control[0][0], control[1][0], control[2][0]}, {1, 3});
  const hsize_t n = series.s.size();
  put(o, "time", std::vector<double>(traj.t.begin(), traj.t.begin() + static_cast<std::ptrdiff_t>(n)), {n});
  put(o, "s", flat(series.s), {n, 3});
  put(o, "s_dot", flat(series.s_dot), {n, 3});
  put(o, "s_ddot", flat(series.s_ddot), {n, 3});
  put(o, "tau", flat(series.tau), {n, 3});
  put(o, "force", flat(series.force), {n, 3});
  put(o, "theta", flat(series.theta), {n, 3});
  put(o, "type1_margin", series.type1_margin, {n});
  put(o, "type2_margin", series.type2_margin, {n});
  h5::Group off = g.create_group("offline");
  off.write_attribute("max_torque", offline.design.peak_torque);
  put(off, "tau", flat(offline_series.tau), {offline_series.tau.size(), 3});
  h5::Group od = off.create_group("design");
  put(od, "offsets", {design.legs[0].offset, design.legs[1].offset, design.legs[2].offset}, {1, 3});
  f.close();
  std::printf("online fixture: %s, status %s/%s, peak torque %.6g N m (offline %.6g), peak force %.6g N, "
              "peak axis speed %.6g m/s, acceleration %.6g m/s^2\n",
              out.c_str(), to_string(m.design.status), to_string(m.axis_status), m.design.peak_torque,
              offline.design.peak_torque, m.peak_force, m.peak_axis_speed, m.peak_axis_acceleration);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "online_fixture: %s\n", e.what());
    return 1;
  }
}
