#include "storage/optimise_output.hpp"

#include <cmath>
#include <stdexcept>

#include "pkmx/version.hpp"
#include "storage/h5.hpp"

namespace pkmx {

namespace {

constexpr hsize_t kChunkRows = 4096;

template <class T>
void put(h5::Group& g, const char* name, const std::vector<T>& values, hsize_t rows, hsize_t width, int deflate,
         const char* units) {
  std::vector<hsize_t> dims{rows};
  if (width != 1) dims.push_back(width);
  h5::Dataset ds = g.create_dataset<T>(name, dims, kChunkRows, rows ? deflate : 0);
  if (!values.empty()) ds.write_all(values);
  if (units) ds.write_attribute("units", std::string_view(units));
}

template <class T>
std::vector<T> get(const h5::Group& g, const char* name) {
  return g.open_dataset(name).read_all<T>();
}

std::vector<std::int64_t> to_i64(const std::vector<bool>& v) {
  std::vector<std::int64_t> out;
  for (const bool b : v) out.push_back(b ? 1 : 0);
  return out;
}

void write_spec(h5::Group& g, const OptimiseSpec& o) {
  g.write_attribute("algorithm", std::string_view(to_string(o.algorithm)));
  g.write_attribute("population", o.population);
  g.write_attribute("generations", o.generations);
  g.write_attribute("budget", static_cast<std::int64_t>(o.budget));
  g.write_attribute("seed", static_cast<std::int64_t>(o.seed));
  g.write_attribute("restarts", o.restarts);
  g.write_attribute("start", std::string_view(o.grid_start ? "grid" : "random"));
  g.write_attribute("start_designs", o.start_designs);
  g.write_attribute("ftol", o.ftol);
  g.write_attribute("xtol", o.xtol);
}

OptimiseSpec read_spec(const h5::Group& g) {
  OptimiseSpec o;
  const auto algo = g.read_attribute<std::string>("algorithm");
  for (int k = 0; k <= static_cast<int>(OptimiseAlgorithm::moead); ++k)
    if (algo == to_string(static_cast<OptimiseAlgorithm>(k))) o.algorithm = static_cast<OptimiseAlgorithm>(k);
  o.population = static_cast<int>(g.read_attribute<std::int64_t>("population"));
  o.generations = static_cast<int>(g.read_attribute<std::int64_t>("generations"));
  o.budget = static_cast<std::uint64_t>(g.read_attribute<std::int64_t>("budget"));
  o.seed = static_cast<std::uint64_t>(g.read_attribute<std::int64_t>("seed"));
  o.restarts = static_cast<int>(g.read_attribute<std::int64_t>("restarts"));
  o.grid_start = g.read_attribute<std::string>("start") == "grid";
  o.start_designs = static_cast<int>(g.read_attribute<std::int64_t>("start_designs"));
  o.ftol = g.read_attribute<double>("ftol");
  o.xtol = g.read_attribute<double>("xtol");
  return o;
}

// A list of designs (optimum: one; front or grid start: several) as one group of row datasets.
void write_designs(h5::Group g, const std::vector<OptimisedDesign>& d, std::size_t dim, std::size_t nobj, int deflate) {
  const hsize_t n = d.size();
  std::vector<std::int64_t> row;
  std::vector<double> x, f, offsets, crank, coupler, radius, peak, peak_motor, rms, m1, m2;
  std::vector<std::uint8_t> mode, status;
  for (const OptimisedDesign& e : d) {
    row.push_back(e.row);
    x.insert(x.end(), e.x.begin(), e.x.end());
    f.insert(f.end(), e.objectives.begin(), e.objectives.end());
    offsets.insert(offsets.end(), e.offsets.begin(), e.offsets.end());
    crank.insert(crank.end(), e.crank_length.begin(), e.crank_length.end());
    coupler.insert(coupler.end(), e.coupler_length.begin(), e.coupler_length.end());
    radius.push_back(e.platform_radius);
    peak.push_back(e.metrics.peak_torque);
    peak_motor.insert(peak_motor.end(), e.metrics.peak_torque_motor.begin(), e.metrics.peak_torque_motor.end());
    rms.insert(rms.end(), e.metrics.rms_torque.begin(), e.metrics.rms_torque.end());
    m1.push_back(e.metrics.min_type1_margin);
    m2.push_back(e.metrics.min_type2_margin);
    mode.push_back(e.metrics.mode);
    status.push_back(static_cast<std::uint8_t>(e.metrics.status));
  }
  put(g, "row", row, n, 1, deflate, nullptr);
  put(g, "x", x, n, dim, deflate, nullptr);
  put(g, "objectives", f, n, nobj, deflate, nullptr);
  put(g, "offsets", offsets, n, 3, deflate, "m");
  put(g, "crank_length", crank, n, 3, deflate, "m");
  put(g, "coupler_length", coupler, n, 3, deflate, "m");
  put(g, "platform_radius", radius, n, 1, deflate, "m");
  put(g, "peak_torque", peak, n, 1, deflate, "N m");
  put(g, "peak_torque_motor", peak_motor, n, 3, deflate, "N m");
  put(g, "rms_torque", rms, n, 3, deflate, "N m");
  put(g, "min_type1_margin", m1, n, 1, deflate, "1");
  put(g, "min_type2_margin", m2, n, 1, deflate, "1");
  put(g, "mode", mode, n, 1, deflate, nullptr);
  put(g, "status", status, n, 1, deflate, nullptr);
}

std::vector<OptimisedDesign> read_designs(const h5::Group& g, std::size_t dim, std::size_t nobj) {
  const auto row = get<std::int64_t>(g, "row");
  const auto x = get<double>(g, "x"), f = get<double>(g, "objectives"), offsets = get<double>(g, "offsets");
  const auto crank = get<double>(g, "crank_length"), coupler = get<double>(g, "coupler_length");
  const auto radius = get<double>(g, "platform_radius"), peak = get<double>(g, "peak_torque");
  const auto peak_motor = get<double>(g, "peak_torque_motor"), rms = get<double>(g, "rms_torque");
  const auto m1 = get<double>(g, "min_type1_margin"), m2 = get<double>(g, "min_type2_margin");
  const auto mode = get<std::uint8_t>(g, "mode"), status = get<std::uint8_t>(g, "status");
  std::vector<OptimisedDesign> out(row.size());
  for (std::size_t k = 0; k < out.size(); ++k) {
    OptimisedDesign& e = out[k];
    e.row = row[k];
    e.x.assign(x.begin() + static_cast<std::ptrdiff_t>(k * dim), x.begin() + static_cast<std::ptrdiff_t>((k + 1) * dim));
    e.objectives.assign(f.begin() + static_cast<std::ptrdiff_t>(k * nobj), f.begin() + static_cast<std::ptrdiff_t>((k + 1) * nobj));
    for (std::size_t i = 0; i < 3; ++i) {
      e.offsets[i] = offsets[k * 3 + i];
      e.crank_length[i] = crank[k * 3 + i];
      e.coupler_length[i] = coupler[k * 3 + i];
      e.metrics.peak_torque_motor[i] = peak_motor[k * 3 + i];
      e.metrics.rms_torque[i] = rms[k * 3 + i];
    }
    e.platform_radius = radius[k];
    e.metrics.peak_torque = peak[k];
    e.metrics.min_type1_margin = m1[k];
    e.metrics.min_type2_margin = m2[k];
    e.metrics.mode = mode[k];
    e.metrics.status = static_cast<DesignStatus>(status[k]);
  }
  return out;
}

void write_trace(h5::Group t, const opt::Trace& trace, const opt::ProblemInfo& info, int deflate,
                 const std::vector<std::int32_t>* axis_status) {
  const hsize_t n = trace.size();
  put(t, "x", trace.x, n, info.dimension(), deflate, nullptr);
  put(t, "objectives", trace.f, n, info.objective_count(), deflate, nullptr);
  put(t, "extra", trace.extra, n, info.extra_count(), deflate, nullptr);
  put(t, "violation", trace.violation, n, 1, deflate, "1");
  if (axis_status) {
    // Online traces: the problem's combined code split into DesignStatus and AxisStatus.
    std::vector<std::int32_t> design(n);
    for (std::size_t r = 0; r < n; ++r) design[r] = trace.status[r] >= kAxisStatusCode ? 0 : trace.status[r];
    put(t, "status", design, n, 1, deflate, nullptr);
    put(t, "axis_status", *axis_status, n, 1, deflate, nullptr);
  } else {
    put(t, "status", trace.status, n, 1, deflate, nullptr);
  }
  put(t, "generation", trace.generation, n, 1, deflate, nullptr);
  put(t, "restart", trace.restart, n, 1, deflate, nullptr);
}

opt::Trace read_trace(const h5::Group& t, const opt::ProblemInfo& info, bool online) {
  opt::Trace trace(info);
  trace.x = get<double>(t, "x");
  trace.f = get<double>(t, "objectives");
  trace.extra = get<double>(t, "extra");
  trace.violation = get<double>(t, "violation");
  trace.status = get<std::int32_t>(t, "status");
  if (online) {
    const auto axis = get<std::int32_t>(t, "axis_status");
    for (std::size_t r = 0; r < trace.status.size() && r < axis.size(); ++r)
      if (trace.status[r] == 0 && axis[r] != 0) trace.status[r] = kAxisStatusCode + axis[r];
  }
  trace.generation = get<std::int32_t>(t, "generation");
  trace.restart = get<std::int32_t>(t, "restart");
  return trace;
}

void write_restarts(h5::Group r, const std::vector<opt::RestartSummary>& restarts) {
  std::vector<std::int64_t> index, seed, evals, gens, conv, first;
  for (const opt::RestartSummary& x : restarts) {
    index.push_back(x.restart);
    seed.push_back(static_cast<std::int64_t>(x.seed));
    evals.push_back(static_cast<std::int64_t>(x.evaluations));
    gens.push_back(x.generations);
    conv.push_back(x.converged ? 1 : 0);
    first.push_back(static_cast<std::int64_t>(x.first_row));
  }
  const hsize_t nr = restarts.size();
  put(r, "restart", index, nr, 1, 0, nullptr);
  put(r, "seed", seed, nr, 1, 0, nullptr);
  put(r, "evaluations", evals, nr, 1, 0, nullptr);
  put(r, "generations", gens, nr, 1, 0, nullptr);
  put(r, "converged", conv, nr, 1, 0, nullptr);
  put(r, "first_row", first, nr, 1, 0, nullptr);
}

std::vector<opt::RestartSummary> read_restarts(const h5::Group& r) {
  std::vector<opt::RestartSummary> out;
  const auto index = get<std::int64_t>(r, "restart"), seed = get<std::int64_t>(r, "seed");
  const auto evals = get<std::int64_t>(r, "evaluations"), gens = get<std::int64_t>(r, "generations");
  const auto conv = get<std::int64_t>(r, "converged"), first = get<std::int64_t>(r, "first_row");
  for (std::size_t k = 0; k < index.size(); ++k) {
    out.push_back({static_cast<int>(index[k]), static_cast<std::uint64_t>(seed[k]), static_cast<std::uint64_t>(evals[k]),
                   static_cast<int>(gens[k]), conv[k] != 0, static_cast<std::size_t>(first[k])});
  }
  return out;
}

void write_info(h5::Group& g, const opt::ProblemInfo& info) {
  g.write_attribute("variables", info.variables);
  g.write_attribute("lower", info.lower);
  g.write_attribute("upper", info.upper);
  g.write_attribute("objectives", info.objectives);
  g.write_attribute("maximise", to_i64(info.maximise));
  g.write_attribute("extras", info.extras);
}

opt::ProblemInfo read_info(const h5::Group& g) {
  opt::ProblemInfo info;
  info.variables = g.read_attribute<std::vector<std::string>>("variables");
  info.lower = g.read_attribute<std::vector<double>>("lower");
  info.upper = g.read_attribute<std::vector<double>>("upper");
  info.objectives = g.read_attribute<std::vector<std::string>>("objectives");
  for (const auto m : g.read_attribute<std::vector<std::int64_t>>("maximise")) info.maximise.push_back(m != 0);
  info.extras = g.read_attribute<std::vector<std::string>>("extras");
  return info;
}

std::vector<double> flat(const std::vector<Vec3>& v) {
  std::vector<double> out;
  out.reserve(v.size() * 3);
  for (const Vec3& e : v) out.insert(out.end(), {e.x(), e.y(), e.z()});
  return out;
}

std::vector<Vec3> unflat(const std::vector<double>& v) {
  std::vector<Vec3> out;
  for (std::size_t k = 0; k + 2 < v.size(); k += 3) out.emplace_back(v[k], v[k + 1], v[k + 2]);
  return out;
}

void write_online(h5::Group g, const OnlineStudyResult& o, int deflate) {
  g.write_attribute("knots", static_cast<std::int64_t>(o.knots));
  g.write_attribute("degree", static_cast<std::int64_t>(o.degree));
  g.write_attribute("duration", o.duration);
  g.write_attribute("active", o.active);
  g.write_attribute("max_axis_speed", o.max_axis_speed);
  g.write_attribute("max_axis_acceleration", o.max_axis_acceleration);
  g.write_attribute("max_axis_force", o.max_axis_force);
  g.write_attribute("force_weight", o.force_weight);
  g.write_attribute("carriage_mass", std::vector<double>(o.carriage_mass.begin(), o.carriage_mass.end()));
  g.write_attribute("evaluations", static_cast<std::int64_t>(o.trace.size()));
  g.write_attribute("feasible_count", static_cast<std::int64_t>(o.feasible_count));
  g.write_attribute("has_optimum", static_cast<std::int64_t>(o.optimum ? 1 : 0));
  g.write_attribute("offline_max_torque", o.offline_max_torque);
  g.write_attribute("max_torque", o.max_torque());
  g.write_attribute("peak_force", o.optimum ? o.optimum->peak_force : DesignMetrics::nan());
  g.write_attribute("peak_axis_speed", o.optimum ? o.optimum->peak_axis_speed : DesignMetrics::nan());
  g.write_attribute("peak_axis_acceleration", o.optimum ? o.optimum->peak_axis_acceleration : DesignMetrics::nan());
  g.write_attribute("mode", static_cast<std::int64_t>(o.mode));
  g.write_attribute("start_reason", std::string_view(o.start_reason));
  g.write_attribute("first_restart", static_cast<std::int64_t>(o.first_restart));
  g.write_attribute("restart_count", static_cast<std::int64_t>(o.restart_count));
  g.write_attribute("method", std::string_view(o.method));
  g.write_attribute("objective", std::string_view(o.objective));
  {
    std::vector<std::string> kind;
    std::vector<std::int64_t> knots, start, evals, grads;
    std::vector<double> cost;
    for (const auto& st : o.stages) {
      kind.push_back(st.kind);
      knots.push_back(st.knots);
      start.push_back(st.start);
      evals.push_back(st.evaluations);
      grads.push_back(st.gradient_evaluations);
      cost.push_back(st.cost);
    }
    g.write_attribute("stage_kind", kind);
    g.write_attribute("stage_knots", knots);
    g.write_attribute("stage_start", start);
    g.write_attribute("stage_evaluations", evals);
    g.write_attribute("stage_gradient_evaluations", grads);
    g.write_attribute("stage_cost", cost);
  }
  write_info(g, o.info);
  put(g, "knot_vector", o.knot_vector, o.knot_vector.size(), 1, 0, "s");

  std::vector<std::int32_t> axis_status(o.trace.size(), 0);
  for (std::size_t r = 0; r < o.trace.size(); ++r) axis_status[r] = o.trace.status[r] >= kAxisStatusCode ? o.trace.status[r] - kAxisStatusCode : 0;
  write_trace(g.create_group("trace"), o.trace, o.info, deflate, &axis_status);
  write_restarts(g.create_group("restarts"), o.restarts);
  g.write_attribute("front_size", static_cast<std::int64_t>(o.front.size()));
  if (o.codesign) {
    const OnlineStudyResult::CoDesign& c = *o.codesign;
    h5::Group cg = g.create_group("codesign");
    write_info(cg, c.info);
    cg.write_attribute("cost", c.cost);
    cg.write_attribute("baseline_cost", c.baseline_cost);
    cg.write_attribute("improved", static_cast<std::int64_t>(c.improved ? 1 : 0));
    cg.write_attribute("mode", static_cast<std::int64_t>(c.mode));
    put(cg, "x", c.x, c.x.size(), 1, 0, "the variables' units");
    put(cg, "control", c.control, 3, static_cast<hsize_t>(o.knots), 0, "m");
    write_trace(cg.create_group("trace"), c.trace, c.info, deflate, nullptr);
    write_restarts(cg.create_group("restarts"), c.restarts);
  }
  if (!o.front.empty()) put(g, "front", o.front, o.front.size(), 1, 0, "row of trace/");

  if (o.optimum) {
    const OnlineStudyResult::Optimum& m = *o.optimum;
    h5::Group og = g.create_group("optimum");
    put(og, "control", m.control, 3, static_cast<hsize_t>(o.knots), 0, "m");
    write_designs(og.create_group("design"), {m.design}, o.info.dimension(), o.info.objective_count(), 0);
    const hsize_t n = m.time.size();
    put(og, "time", m.time, n, 1, deflate, "s");
    put(og, "s", flat(m.series.s), n, 3, deflate, "m");
    put(og, "s_dot", flat(m.series.s_dot), n, 3, deflate, "m/s");
    put(og, "s_ddot", flat(m.series.s_ddot), n, 3, deflate, "m/s^2");
    put(og, "tau", flat(m.series.tau), n, 3, deflate, "N m");
    put(og, "force", flat(m.series.force), n, 3, deflate, "N");
    put(og, "theta", flat(m.series.theta), n, 3, deflate, "rad");
    put(og, "type1_margin", m.series.type1_margin, n, 1, deflate, "1");
    put(og, "type2_margin", m.series.type2_margin, n, 1, deflate, "1");
    put(og, "det_Jp", m.series.det_Jp, n, 1, deflate, "m^2 (see docs/model.md)");
  }
  if (o.offline) {
    h5::Group fg = g.create_group("offline");
    fg.write_attribute("max_torque", o.offline->max_torque);
    put(fg, "tau", flat(o.offline->tau), o.offline->tau.size(), 3, deflate, "N m");
    write_designs(fg.create_group("design"), {o.offline->design}, o.offline->design.x.size(),
                  o.offline->design.objectives.size(), 0);
  }
}

// A damaged online group: an input error (exit 2), naming the file and the group.
[[noreturn]] void bad_online(const std::string& where, const std::string& what) {
  throw h5::InputError(where + ": " + what);
}

OnlineStudyResult read_online(const h5::Group& g, const std::string& where) {
  OnlineStudyResult o;
  o.knots = static_cast<int>(g.read_attribute<std::int64_t>("knots"));
  o.degree = static_cast<int>(g.read_attribute<std::int64_t>("degree"));
  o.duration = g.read_attribute<double>("duration");
  o.active = g.read_attribute<std::vector<std::int64_t>>("active");
  o.max_axis_speed = g.read_attribute<double>("max_axis_speed");
  o.max_axis_acceleration = g.read_attribute<double>("max_axis_acceleration");
  o.max_axis_force = g.read_attribute<double>("max_axis_force");
  o.force_weight = g.read_attribute<double>("force_weight");
  const auto mass = g.read_attribute<std::vector<double>>("carriage_mass");
  for (std::size_t i = 0; i < 3 && i < mass.size(); ++i) o.carriage_mass[i] = mass[i];
  o.feasible_count = static_cast<std::uint64_t>(g.read_attribute<std::int64_t>("feasible_count"));
  o.offline_max_torque = g.read_attribute<double>("offline_max_torque");
  o.mode = static_cast<std::int32_t>(g.read_attribute<std::int64_t>("mode"));
  o.start_reason = g.read_attribute<std::string>("start_reason");
  o.first_restart = static_cast<int>(g.read_attribute<std::int64_t>("first_restart"));
  o.restart_count = static_cast<int>(g.read_attribute<std::int64_t>("restart_count"));
  if (g.has_attribute("method")) o.method = g.read_attribute<std::string>("method");
  if (g.has_attribute("objective")) o.objective = g.read_attribute<std::string>("objective");
  if (g.has_attribute("stage_kind")) {
    const auto kind = g.read_attribute<std::vector<std::string>>("stage_kind");
    const auto knots = g.read_attribute<std::vector<std::int64_t>>("stage_knots");
    const auto start = g.read_attribute<std::vector<std::int64_t>>("stage_start");
    const auto evals = g.read_attribute<std::vector<std::int64_t>>("stage_evaluations");
    const auto grads = g.read_attribute<std::vector<std::int64_t>>("stage_gradient_evaluations");
    const auto cost = g.read_attribute<std::vector<double>>("stage_cost");
    const std::size_t n = kind.size();
    if (knots.size() != n || start.size() != n || evals.size() != n || grads.size() != n || cost.size() != n)
      bad_online(where, "stage_* attributes of different lengths");
    for (std::size_t i = 0; i < n; ++i) o.stages.push_back({kind[i], knots[i], start[i], evals[i], grads[i], cost[i]});
  }
  o.info = read_info(g);
  o.knot_vector = get<double>(g, "knot_vector");
  o.trace = read_trace(g.open_group("trace"), o.info, true);
  o.restarts = read_restarts(g.open_group("restarts"));
  if (g.exists("codesign")) {
    const h5::Group cg = g.open_group("codesign");
    OnlineStudyResult::CoDesign c;
    c.info = read_info(cg);
    c.cost = cg.read_attribute<double>("cost");
    c.baseline_cost = cg.read_attribute<double>("baseline_cost");
    c.improved = cg.read_attribute<std::int64_t>("improved") != 0;
    c.mode = static_cast<std::int32_t>(cg.read_attribute<std::int64_t>("mode"));
    c.x = get<double>(cg, "x");
    c.control = get<double>(cg, "control");
    c.trace = read_trace(cg.open_group("trace"), c.info, false);
    c.restarts = read_restarts(cg.open_group("restarts"));
    if (c.x.size() != c.info.dimension() || c.control.size() != 3 * static_cast<std::size_t>(o.knots))
      bad_online(where, "codesign/: x or control of the wrong size");
    o.codesign = std::move(c);
  }
  if (g.exists("front")) {
    o.front = get<std::int64_t>(g, "front");
    for (const std::int64_t r : o.front)
      if (r < 0 || static_cast<std::uint64_t>(r) >= o.trace.size()) bad_online(where, "front: rows outside the trace");
  }
  {
    const opt::Trace& t = o.trace;
    const std::size_t n = t.violation.size();
    if (o.knots < kMinAxisKnots || o.knots > kMaxAxisKnots || o.info.dimension() % static_cast<std::size_t>(o.knots) != 0 ||
        o.info.lower.size() != o.info.dimension() || o.info.upper.size() != o.info.dimension() ||
        o.info.objective_count() < 1 || o.info.objective_count() > 2 || o.info.maximise.size() != o.info.objective_count())
      bad_online(where, "knots, variables, bounds and objectives do not agree");
    if (t.x.size() != n * t.dimension || t.f.size() != n * t.objectives || t.extra.size() != n * t.extras ||
        t.status.size() != n || t.generation.size() != n || t.restart.size() != n)
      bad_online(where, "trace/: datasets of different lengths");
    for (const opt::RestartSummary& r : o.restarts)
      if (r.first_row > n || r.evaluations > n - r.first_row) bad_online(where, "restarts/: rows outside the trace");
  }
  if (g.exists("optimum")) {
    const h5::Group og = g.open_group("optimum");
    OnlineStudyResult::Optimum m;
    m.control = get<double>(og, "control");
    auto d = read_designs(og.open_group("design"), o.info.dimension(), o.info.objective_count());
    if (d.size() != 1) bad_online(where, "optimum/design: expected one row, got " + std::to_string(d.size()));
    m.design = d[0];
    m.time = get<double>(og, "time");
    m.series.s = unflat(get<double>(og, "s"));
    m.series.s_dot = unflat(get<double>(og, "s_dot"));
    m.series.s_ddot = unflat(get<double>(og, "s_ddot"));
    m.series.tau = unflat(get<double>(og, "tau"));
    m.series.force = unflat(get<double>(og, "force"));
    m.series.theta = unflat(get<double>(og, "theta"));
    m.series.type1_margin = get<double>(og, "type1_margin");
    m.series.type2_margin = get<double>(og, "type2_margin");
    m.series.det_Jp = get<double>(og, "det_Jp");
    const std::size_t rows = m.time.size();
    const auto k = static_cast<std::size_t>(o.knots);
    if (m.control.size() != 3 * k || m.series.s.size() != rows || m.series.s_dot.size() != rows ||
        m.series.s_ddot.size() != rows || m.series.tau.size() != rows || m.series.force.size() != rows ||
        m.series.theta.size() != rows || m.series.type1_margin.size() != rows || m.series.type2_margin.size() != rows ||
        m.series.det_Jp.size() != rows)
      bad_online(where, "optimum/: control or series of the wrong size");
    m.peak_force = g.read_attribute<double>("peak_force");
    m.peak_axis_speed = g.read_attribute<double>("peak_axis_speed");
    m.peak_axis_acceleration = g.read_attribute<double>("peak_axis_acceleration");
    o.optimum = std::move(m);
  }
  if (g.exists("offline")) {
    const h5::Group fg = g.open_group("offline");
    OnlineStudyResult::Offline f;
    f.max_torque = fg.read_attribute<double>("max_torque");
    f.tau = unflat(get<double>(fg, "tau"));
    const h5::Group dg = fg.open_group("design");
    const auto xs = get<double>(dg, "x"), fs = get<double>(dg, "objectives");
    auto d = read_designs(dg, xs.size(), fs.size());
    if (d.size() != 1) bad_online(where, "offline/design: expected one row, got " + std::to_string(d.size()));
    f.design = d[0];
    o.offline = std::move(f);
  }
  return o;
}

void write_study(h5::Group g, const OptimiseStudyResult& s, int deflate) {
  const std::size_t dim = s.info.dimension(), nobj = s.info.objective_count();
  g.write_attribute("name", std::string_view(s.name));
  g.write_attribute("order", s.order);
  g.write_attribute("trajectory", std::string_view(s.trajectory));
  write_spec(g, s.spec);
  g.write_attribute("first_restart", s.first_restart);
  g.write_attribute("restart_count", s.restart_count);
  write_info(g, s.info);
  g.write_attribute("evaluations", static_cast<std::int64_t>(s.trace.size()));
  g.write_attribute("feasible_count", static_cast<std::int64_t>(s.feasible_count));
  g.write_attribute("front_size", static_cast<std::int64_t>(s.front.size()));
  g.write_attribute("has_optimum", static_cast<std::int64_t>(s.optimum ? 1 : 0));

  write_trace(g.create_group("trace"), s.trace, s.info, deflate, nullptr);
  write_restarts(g.create_group("restarts"), s.restarts);

  if (s.spec.grid_start) {
    h5::Group gs = g.create_group("grid");
    gs.write_attribute("count", static_cast<std::int64_t>(s.grid_count));
    gs.write_attribute("feasible_count", static_cast<std::int64_t>(s.grid_feasible));
    write_designs(gs.create_group("best"), s.grid_best, dim, nobj, 0);
  }
  if (s.optimum) {
    h5::Group o = g.create_group("optimum");
    write_designs(o.create_group("design"), {*s.optimum}, dim, nobj, 0);
    const TorqueSeries& ts = s.optimum->series;
    std::vector<double> tau;
    for (const Vec3& v : ts.tau) tau.insert(tau.end(), {v.x(), v.y(), v.z()});
    put(o, "tau", tau, ts.tau.size(), 3, deflate, "N m");
    put(o, "type1_margin", ts.type1_margin, ts.type1_margin.size(), 1, deflate, "1");
    put(o, "type2_margin", ts.type2_margin, ts.type2_margin.size(), 1, deflate, "1");
    put(o, "det_Jp", ts.det_Jp, ts.det_Jp.size(), 1, deflate, "m^2 (see docs/model.md)");
  }
  if (nobj > 1) write_designs(g.create_group("front"), s.front, dim, nobj, deflate);
  g.write_attribute("strategy", std::string_view(to_string(s.strategy)));
  if (s.online) write_online(g.create_group("online"), *s.online, deflate);
}

}  // namespace

void write_optimise_file(const std::filesystem::path& out, const OptimiseFile& file, int deflate) {
  h5::AtomicFile atomic(out);
  {
    h5::Group root = atomic.file().root();
    root.write_attribute("format", std::string_view(kOptimiseFormat));
    root.write_attribute("format_version", kOptimiseFormatVersion);
    root.write_attribute("pkmx_version", std::string_view(kVersion));
    root.write_attribute("job_file", std::string_view(file.job_file));
    root.write_attribute("job_text", std::string_view(file.job_text));
    root.write_attribute("job_hash", std::string_view(file.job_hash));
    if (!file.shard.empty()) root.write_attribute("shard", std::string_view(file.shard));
    root.write_attribute("units", std::string_view("SI: m, rad, s, kg, N m; margins are unit-free in [0, 1]"));
    std::vector<std::string> statuses, modes, names;
    const bool buildable = std::any_of(file.studies.begin(), file.studies.end(),
                                       [](const OptimiseStudyResult& s) { return s.buildable; });
    const int status_count = buildable ? kAllDesignStatusCount : kDesignStatusCount;
    for (int k = 0; k < status_count; ++k) statuses.push_back(to_string(static_cast<DesignStatus>(k)));
    for (const WorkingMode m : all_working_modes()) modes.push_back(m.to_string());
    root.write_attribute("status_names", statuses);
    root.write_attribute("mode_names", modes);
    h5::Group studies = root.create_group("studies");
    for (const OptimiseStudyResult& s : file.studies) names.push_back(s.name);
    studies.write_attribute("names", names);
    for (const OptimiseStudyResult& s : file.studies) write_study(studies.create_group(s.name), s, deflate);
  }
  atomic.commit();
}

bool is_optimise_file(const std::filesystem::path& path) {
  try {
    const h5::File f = h5::File::open_read(path);
    const h5::Group root = f.root();
    return root.has_attribute("format") && root.read_attribute<std::string>("format") == kOptimiseFormat;
  } catch (const h5::Error&) {
    return false;
  }
}

OptimiseFile read_optimise_file(const std::filesystem::path& path) {
  const h5::File f = h5::File::open_read(path);
  const h5::Group root = f.root();
  if (!root.has_attribute("format") || root.read_attribute<std::string>("format") != kOptimiseFormat) {
    throw std::runtime_error(path.string() + ": not a pkmx optimise output (attribute format is not \"pkmx-optimise\")");
  }
  OptimiseFile out;
  out.job_file = root.read_attribute<std::string>("job_file");
  out.job_text = root.read_attribute<std::string>("job_text");
  out.job_hash = root.read_attribute<std::string>("job_hash");
  if (root.has_attribute("shard")) out.shard = root.read_attribute<std::string>("shard");
  const h5::Group studies = root.open_group("studies");
  for (const std::string& name : studies.read_attribute<std::vector<std::string>>("names")) {
    const h5::Group g = studies.open_group(name);
    OptimiseStudyResult s;
    s.name = name;
    s.order = static_cast<int>(g.read_attribute<std::int64_t>("order"));
    s.trajectory = g.read_attribute<std::string>("trajectory");
    s.spec = read_spec(g);
    s.first_restart = static_cast<int>(g.read_attribute<std::int64_t>("first_restart"));
    s.restart_count = static_cast<int>(g.read_attribute<std::int64_t>("restart_count"));
    s.info = read_info(g);
    s.feasible_count = static_cast<std::uint64_t>(g.read_attribute<std::int64_t>("feasible_count"));
    const std::size_t dim = s.info.dimension(), nobj = s.info.objective_count();
    s.trace = read_trace(g.open_group("trace"), s.info, false);
    s.restarts = read_restarts(g.open_group("restarts"));
    if (g.exists("grid")) {
      const h5::Group gs = g.open_group("grid");
      s.grid_count = static_cast<std::uint64_t>(gs.read_attribute<std::int64_t>("count"));
      s.grid_feasible = static_cast<std::uint64_t>(gs.read_attribute<std::int64_t>("feasible_count"));
      s.grid_best = read_designs(gs.open_group("best"), dim, nobj);
    }
    if (g.exists("optimum")) {
      const h5::Group o = g.open_group("optimum");
      auto d = read_designs(o.open_group("design"), dim, nobj);
      if (d.size() == 1) {
        s.optimum = d[0];
        const auto tau = get<double>(o, "tau");
        for (std::size_t k = 0; k + 2 < tau.size(); k += 3) s.optimum->series.tau.emplace_back(tau[k], tau[k + 1], tau[k + 2]);
        s.optimum->series.type1_margin = get<double>(o, "type1_margin");
        s.optimum->series.type2_margin = get<double>(o, "type2_margin");
        s.optimum->series.det_Jp = get<double>(o, "det_Jp");
      }
    }
    if (g.exists("front")) s.front = read_designs(g.open_group("front"), dim, nobj);
    // Files written before online studies existed have no strategy attribute: offline.
    if (g.has_attribute("strategy") && g.read_attribute<std::string>("strategy") == "online") {
      s.strategy = StudyStrategy::online;
      if (g.exists("online")) s.online = read_online(g.open_group("online"), path.string() + ": /studies/" + name + "/online");
    }
    out.studies.push_back(std::move(s));
  }
  return out;
}

}  // namespace pkmx
