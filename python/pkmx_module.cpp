// The pkmx Python extension (_pkmx): conversion between NumPy/Python values and the libraries the
// CLI links. No model code here: every number comes from pkmx_core, pkmx_job or pkmx_app.
// API and error mapping: docs/python.md.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <oneapi/tbb/blocked_range.h>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/task_arena.h>

#include <array>
#include <cmath>
#include <csignal>
#include <filesystem>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "app.hpp"
#include "common.hpp"
#include "core/evaluate.hpp"
#include "core/buildable.hpp"
#include "core/kinematics.hpp"
#include "engine/buildable.hpp"
#include "job/job.hpp"
#include "optimise_app.hpp"
#include "pkmx/version.hpp"
#include "storage/h5.hpp"

namespace py = pybind11;

namespace pkmx::python {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// float64, C-contiguous: an array that already is one is used in place, anything else is converted.
using InArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

/// A Design together with the job it came from (for repr and defaults).
struct PyDesign {
  Design design;
  std::string file;
};

/// Per-sample triples: (N, 3), or (3,) for one sample that is repeated for every row.
struct Triples {
  InArray array;
  const double* data = nullptr;
  py::ssize_t rows = 1;
  bool broadcast = true;
  Vec3 at(py::ssize_t i) const {
    const double* r = data + 3 * (broadcast ? 0 : i);
    return {r[0], r[1], r[2]};
  }
};

std::string shape_text(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t k = 0; k < a.ndim(); ++k) s += (k ? ", " : "") + std::to_string(a.shape(k));
  return s + (a.ndim() == 1 ? ",)" : ")");
}

Triples triples(const py::handle& value, const char* name) {
  Triples t;
  try {
    t.array = InArray::ensure(value);
  } catch (const py::error_already_set&) {
    t.array = InArray();
  }
  if (!t.array) throw py::value_error(std::string(name) + ": expected an array of numbers with shape (N, 3) or (3,)");
  if (t.array.ndim() == 1 && t.array.shape(0) == 3) {
    t.rows = 1;
    t.broadcast = true;
  } else if (t.array.ndim() == 2 && t.array.shape(1) == 3) {
    t.rows = t.array.shape(0);
    t.broadcast = false;
  } else {
    throw py::value_error(std::string(name) + ": expected shape (N, 3) or (3,), got " + shape_text(t.array));
  }
  t.data = t.array.data();
  return t;
}

/// The common row count of several inputs: every (N, 3) input must have the same N.
py::ssize_t common_rows(std::initializer_list<std::pair<const Triples*, const char*>> inputs) {
  py::ssize_t n = -1;
  const char* first = nullptr;
  for (const auto& [t, name] : inputs) {
    if (!t || t->broadcast) continue;
    if (n < 0) {
      n = t->rows;
      first = name;
    } else if (t->rows != n) {
      throw py::value_error(std::string(name) + ": expected " + std::to_string(n) + " rows like " + first + ", got " +
                            std::to_string(t->rows));
    }
  }
  return n < 0 ? 1 : n;
}

WorkingMode parse_mode(const std::string& text) {
  const auto m = WorkingMode::parse(text);
  if (!m) throw py::value_error("mode: expected three of '+' or '-' such as +-+, got '" + text + "'");
  return *m;
}

/// Runs body(i) for i in [0, n) on oneTBB workers with the GIL released; threads limits the workers.
template <class Body>
void parallel_rows(py::ssize_t n, std::optional<int> threads, const Body& body) {
  if (threads && *threads < 1) throw py::value_error("threads: expected a number >= 1 or None, got " + std::to_string(*threads));
  py::gil_scoped_release release;
  const auto run = [&] {
    oneapi::tbb::parallel_for(oneapi::tbb::blocked_range<py::ssize_t>(0, n, 256),
                              [&](const oneapi::tbb::blocked_range<py::ssize_t>& r) {
                                for (py::ssize_t i = r.begin(); i != r.end(); ++i) body(i);
                              });
  };
  if (threads) {
    oneapi::tbb::task_arena arena(*threads);
    arena.execute(run);
  } else {
    run();
  }
}

py::array_t<double> empty(std::vector<py::ssize_t> shape) { return py::array_t<double>(shape); }

void put(double* out, const Vec3& v) {
  out[0] = v(0);
  out[1] = v(1);
  out[2] = v(2);
}
void put_nan(double* out, int count) {
  for (int k = 0; k < count; ++k) out[k] = kNaN;
}

py::dict inverse_kinematics_py(const PyDesign& d, const py::object& poses, const std::string& mode_text,
                               std::optional<int> threads) {
  const WorkingMode mode = parse_mode(mode_text);
  const Triples p = triples(poses, "poses");
  const py::ssize_t n = p.rows;
  auto theta = empty({n, 3}), alpha = empty({n, 3});
  py::array_t<bool> reachable(n);
  double* th = theta.mutable_data();
  double* al = alpha.mutable_data();
  bool* re = reachable.mutable_data();
  const Design& design = d.design;
  parallel_rows(n, threads, [&](py::ssize_t i) {
    const IkResult ik = inverse_kinematics(design, p.at(i), mode);
    re[i] = ik.reachable;
    if (ik.reachable) {
      put(th + 3 * i, ik.theta());
      put(al + 3 * i, ik.alpha());
    } else {
      put_nan(th + 3 * i, 3);
      put_nan(al + 3 * i, 3);
    }
  });
  py::dict out;
  out["theta"] = theta;
  out["alpha"] = alpha;
  out["reachable"] = reachable;
  return out;
}

py::dict evaluate_py(const PyDesign& d, const py::object& p_in, const py::object& pdot_in, const py::object& pddot_in,
                     const std::string& mode_text, const py::object& axis_vel, const py::object& axis_acc,
                     std::optional<int> threads) {
  const WorkingMode mode = parse_mode(mode_text);
  const Triples p = triples(p_in, "p");
  std::optional<Triples> pdot, pddot;
  if (!pdot_in.is_none()) pdot = triples(pdot_in, "pdot");
  if (!pddot_in.is_none()) pddot = triples(pddot_in, "pddot");
  std::optional<Triples> sdot, sddot;
  if (!axis_vel.is_none()) sdot = triples(axis_vel, "axis_vel");
  if (!axis_acc.is_none()) sddot = triples(axis_acc, "axis_acc");
  const py::ssize_t n = common_rows({{&p, "p"},
                                     {pdot ? &*pdot : nullptr, "pdot"},
                                     {pddot ? &*pddot : nullptr, "pddot"},
                                     {sdot ? &*sdot : nullptr, "axis_vel"},
                                     {sddot ? &*sddot : nullptr, "axis_acc"}});

  auto theta = empty({n, 3}), alpha = empty({n, 3}), J = empty({n, 3, 3}), det = empty({n}), m1 = empty({n}),
       m2 = empty({n}), tau = empty({n, 3}), force = empty({n, 3});
  py::array_t<bool> reachable(n);
  py::array_t<std::uint8_t> status(n);
  double *th = theta.mutable_data(), *al = alpha.mutable_data(), *jj = J.mutable_data(), *de = det.mutable_data(),
         *t1 = m1.mutable_data(), *t2 = m2.mutable_data(), *ta = tau.mutable_data(), *fo = force.mutable_data();
  bool* re = reachable.mutable_data();
  std::uint8_t* st = status.mutable_data();
  const Design& design = d.design;
  const Triples* v = pdot ? &*pdot : nullptr;
  const Triples* a = pddot ? &*pddot : nullptr;
  const Triples* sv = sdot ? &*sdot : nullptr;
  const Triples* sa = sddot ? &*sddot : nullptr;
  parallel_rows(n, threads, [&](py::ssize_t i) {
    const Vec3 vi = v ? v->at(i) : Vec3::Zero();
    const Vec3 ai = a ? a->at(i) : Vec3::Zero();
    AxisMotion axes;
    if (sv) axes.s_dot = sv->at(i);
    if (sa) axes.s_ddot = sa->at(i);
    const PoseEvaluation ev = evaluate_pose(design, p.at(i), vi, ai, mode, false, sv || sa ? &axes : nullptr);
    re[i] = ev.ik.reachable;
    st[i] = static_cast<std::uint8_t>(ev.status);
    if (ev.ik.reachable) {
      put(th + 3 * i, ev.ik.theta());
      put(al + 3 * i, ev.ik.alpha());
      de[i] = ev.jac.det_Jp;
      t1[i] = ev.jac.type1_margin;
      t2[i] = ev.jac.type2_margin;
    } else {
      put_nan(th + 3 * i, 3);
      put_nan(al + 3 * i, 3);
      de[i] = t1[i] = t2[i] = kNaN;
    }
    if (ev.ok()) {
      const Mat3 Jm = ev.jac.J();
      for (int r = 0; r < 3; ++r) put(jj + 9 * i + 3 * r, Jm.row(r).transpose());
      put(ta + 3 * i, ev.tau);
      put(fo + 3 * i, ev.force);
    } else {
      put_nan(jj + 9 * i, 9);
      put_nan(ta + 3 * i, 3);
      put_nan(fo + 3 * i, 3);
    }
  });
  py::dict out;
  out["theta"] = theta;
  out["alpha"] = alpha;
  out["J"] = J;
  out["det_Jp"] = det;
  out["type1_margin"] = m1;
  out["type2_margin"] = m2;
  out["tau"] = tau;
  out["force"] = force;
  out["reachable"] = reachable;
  out["status"] = status;
  return out;
}

std::string explore_py(const std::string& job, const std::string& out, std::optional<int> threads,
                       std::uint64_t block, int deflate, bool resume) {
  if (threads && *threads < 1) throw py::value_error("threads: expected a number >= 1 or None, got " + std::to_string(*threads));
  if (block < 1) throw py::value_error("block: expected a number >= 1, got 0");
  if (deflate < 0 || deflate > 9) throw py::value_error("deflate: expected 0..9, got " + std::to_string(deflate));
  cli::ExploreCommand c;
  c.job = job;
  c.out = out;
  c.threads = threads.value_or(0);
  c.block = block;
  c.deflate = deflate;
  c.resume = resume;
  c.quiet = true;
  int code = 0;
  {
    py::gil_scoped_release release;
    code = cli::run_explore(c);
  }
  if (code == 128 + SIGINT) {
    PyErr_SetNone(PyExc_KeyboardInterrupt);
    throw py::error_already_set();
  }
  if (code != 0) {
    throw std::runtime_error(out + ": explore stopped with exit code " + std::to_string(code) +
                             "; progress kept in " + out + ".ckpt (rerun with resume=True)");
  }
  return out;
}

std::string optimise_py(const std::string& job, const std::string& out, std::optional<int> threads,
                        std::optional<std::uint64_t> seed, bool resume) {
  if (threads && *threads < 1) throw py::value_error("threads: expected a number >= 1 or None, got " + std::to_string(*threads));
  app::OptimiseRunOptions o;
  o.job = job;
  o.out = out;
  o.threads = threads.value_or(0);
  o.seed = seed;
  o.quiet = true;
  o.resume = resume;
  app::OptimiseRunReport report;
  {
    py::gil_scoped_release release;
    report = app::run_optimise(o);
  }
  return report.written.string();
}

/// The buildable measures (core/buildable.hpp, evaluate_build) of a design along sampled poses:
/// the explore output's buildable columns (the same names and units, angles in degrees) plus
/// `evaluated` and the samples of the worst values.
py::dict buildable_py(const PyDesign& d, const py::object& p_in, const py::object& pdot_in, const py::object& pddot_in,
                      const std::string& mode_text, const std::array<bool, 3>& moving) {
  const WorkingMode mode = parse_mode(mode_text);
  const Triples p = triples(p_in, "p");
  std::optional<Triples> pdot, pddot;
  if (!pdot_in.is_none()) pdot = triples(pdot_in, "pdot");
  if (!pddot_in.is_none()) pddot = triples(pddot_in, "pddot");
  const py::ssize_t n = common_rows({{&p, "p"}, {pdot ? &*pdot : nullptr, "pdot"}, {pddot ? &*pddot : nullptr, "pddot"}});
  SampledTrajectory traj;
  for (py::ssize_t i = 0; i < n; ++i) {
    traj.t.push_back(static_cast<double>(i));
    traj.p.push_back(p.at(i));
    traj.pdot.push_back(pdot ? pdot->at(i) : Vec3::Zero());
    traj.pddot.push_back(pddot ? pddot->at(i) : Vec3::Zero());
  }
  BuildMetrics b;
  {
    py::gil_scoped_release release;
    b = evaluate_build(d.design, traj, mode, moving);
  }
  std::vector<double> values(build_columns().size());
  build_values(b, values.data());
  py::dict out;
  out["evaluated"] = b.evaluated;
  for (std::size_t c = 0; c < values.size(); ++c) out[build_columns()[c].name] = values[c];
  out["position_error_sample"] = b.position_error_sample;
  out["orientation_error_sample"] = b.orientation_error_sample;
  out["dexterity_sample"] = b.dexterity_sample;
  out["motor_speed_sample"] = b.motor_speed_sample;
  out["motor_acceleration_sample"] = b.motor_acceleration_sample;
  return out;
}

}  // namespace
}  // namespace pkmx::python

PYBIND11_MODULE(_pkmx, m) {
  using namespace pkmx;
  using namespace pkmx::python;
  m.doc() = "pkmx: the planar 3RRR / (P)RRR model of the pkmx CLI (docs/python.md)";
  m.attr("__version__") = kVersion;

  // Errors (docs/python.md): bad input -> ValueError, files -> OSError, the rest -> RuntimeError.
  py::register_exception_translator([](std::exception_ptr e) {
    try {
      if (e) std::rethrow_exception(e);
    } catch (const JobError& x) {
      PyErr_SetString(PyExc_ValueError, x.what());
    } catch (const cli::UsageError& x) {
      PyErr_SetString(PyExc_ValueError, x.what());
    } catch (const app::OptimiseUsageError& x) {
      PyErr_SetString(PyExc_ValueError, x.what());
    } catch (const h5::Error& x) {
      PyErr_SetString(PyExc_OSError, x.what());
    } catch (const std::filesystem::filesystem_error& x) {
      PyErr_SetString(PyExc_OSError, x.what());
    }
  });

  py::class_<PyDesign>(m, "Design", "A machine: three legs with their linear-axis offsets, platform, gravity")
      .def_property_readonly("offsets",
                             [](const PyDesign& d) {
                               return py::make_tuple(d.design.legs[0].offset, d.design.legs[1].offset,
                                                     d.design.legs[2].offset);
                             },
                             "Linear-axis offsets s_i (m)")
      .def_property_readonly("strokes",
                             [](const PyDesign& d) {
                               return py::make_tuple(d.design.legs[0].stroke, d.design.legs[1].stroke,
                                                     d.design.legs[2].stroke);
                             },
                             "Linear-axis strokes (m): |s_i| <= stroke_i / 2")
      .def_property_readonly("crank_lengths",
                             [](const PyDesign& d) {
                               return py::make_tuple(d.design.legs[0].crank_length, d.design.legs[1].crank_length,
                                                     d.design.legs[2].crank_length);
                             },
                             "l1_i (m)")
      .def_property_readonly("coupler_lengths",
                             [](const PyDesign& d) {
                               return py::make_tuple(d.design.legs[0].coupler_length, d.design.legs[1].coupler_length,
                                                     d.design.legs[2].coupler_length);
                             },
                             "l2_i (m)")
      .def_property_readonly("bases",
                             [](const PyDesign& d) {
                               py::array_t<double> out({3, 2});
                               double* o = out.mutable_data();
                               for (int i = 0; i < 3; ++i) {
                                 const Vec2 a = d.design.legs[static_cast<std::size_t>(i)].base();
                                 o[2 * i] = a.x();
                                 o[2 * i + 1] = a.y();
                               }
                               return out;
                             },
                             "Base joints A_i at the offsets, (3, 2) m")
      .def_property_readonly("platform_joints",
                             [](const PyDesign& d) {
                               py::array_t<double> out({3, 2});
                               double* o = out.mutable_data();
                               for (int i = 0; i < 3; ++i) {
                                 const Vec2& c = d.design.legs[static_cast<std::size_t>(i)].platform_joint;
                                 o[2 * i] = c.x();
                                 o[2 * i + 1] = c.y();
                               }
                               return out;
                             },
                             "Platform joints cb_i in the platform frame, (3, 2) m")
      .def("__repr__", [](const PyDesign& d) {
        char buf[160];
        std::snprintf(buf, sizeof buf, "<pkmx.Design of %s, offsets (%g, %g, %g) m>", d.file.c_str(),
                      d.design.legs[0].offset, d.design.legs[1].offset, d.design.legs[2].offset);
        return std::string(buf);
      });

  py::class_<Job, std::shared_ptr<Job>>(m, "Job", "A validated job file (jobs/README.md)")
      .def_property_readonly("file", [](const Job& j) { return j.file.string(); })
      .def_property_readonly("modes",
                             [](const Job& j) {
                               std::vector<std::string> out;
                               for (const WorkingMode w : j.modes) out.push_back(w.to_string());
                               return out;
                             },
                             "[design].mode: one working mode, or all 8 for \"all\"")
      .def_property_readonly("studies",
                             [](const Job& j) {
                               std::vector<std::string> out;
                               for (const StudySpec& s : j.studies) out.push_back(s.name);
                               return out;
                             },
                             "Study names in the job's order")
      .def_property_readonly("text", [](const Job& j) { return j.text; }, "The job file's text")
      .def(
          "design",
          [](const Job& j, std::optional<std::array<double, 3>> offsets) {
            PyDesign d{offsets ? cli::design_with_offsets(j, *offsets, "offsets") : j.design, j.file.string()};
            return d;
          },
          py::arg("offsets") = py::none(),
          "The job's design, with linear-axis offsets (s1, s2, s3) in m if given (|s_i| <= stroke/2)")
      .def("__repr__", [](const Job& j) { return "<pkmx.Job " + j.file.string() + ">"; });

  m.def(
      "load_job", [](const std::filesystem::path& path) { return std::make_shared<Job>(load_job(path)); },
      py::arg("path"), "Reads and validates a job file; a bad file raises ValueError with the CLI's one-line message");

  m.def("inverse_kinematics", &inverse_kinematics_py, py::arg("design"), py::arg("poses"), py::arg("mode") = "-++",
        py::kw_only(), py::arg("threads") = py::none(),
        "Inverse kinematics of poses (N, 3) in one working mode: theta, alpha (N, 3), reachable (N,)");

  m.def("evaluate", &evaluate_py, py::arg("design"), py::arg("p"), py::arg("pdot") = py::none(),
        py::arg("pddot") = py::none(), py::arg("mode") = "-++", py::arg("axis_vel") = py::none(),
        py::arg("axis_acc") = py::none(), py::kw_only(), py::arg("threads") = py::none(),
        "Full pose evaluation (pkmx inspect) of N samples in parallel; see docs/python.md");

  m.def("buildable", &buildable_py, py::arg("design"), py::arg("p"), py::arg("pdot") = py::none(),
        py::arg("pddot") = py::none(), py::arg("mode") = "-++",
        py::arg("moving") = std::array<bool, 3>{false, false, false},
        "The buildable measures along N samples (the explore columns of a buildable study); see docs/python.md");

  m.def("_explore", &explore_py, py::arg("job"), py::arg("out"), py::arg("threads") = py::none(),
        py::arg("block") = 4096, py::arg("deflate") = 1, py::arg("resume") = false);

  m.def("_optimise", &optimise_py, py::arg("job"), py::arg("out"), py::arg("threads") = py::none(),
        py::arg("seed") = py::none(), py::arg("resume") = false);

  m.def("_summary_json", [](const std::filesystem::path& file) { return cli::summary_json(file).dump(); },
        py::arg("path"));
}
