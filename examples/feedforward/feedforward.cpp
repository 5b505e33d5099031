// The feedforward torques of an exported design in a 1 kHz loop, with pkmx's real-time API
// (core/realtime.hpp): the design is prepared once from the export's machine.json, then each
// cycle turns the platform path's sample into motor torques (and linear-motor forces) with no
// allocation, exception or lock. Prints the per-call latency: median, 99.9th percentile, max.
//
//   feedforward EXPORT_DIR [--rate HZ] [--repeat N] [--no-wait] [--print-sample K]...
//
// EXPORT_DIR is a folder written by `pkmx export` (docs/machine-config.md): machine.json, the
// platform path platform_path.csv and, for an online design (format_version 2), the axis path in
// trajectory.csv's s, sdot, sddot columns. When trajectory.csv is there, the torques are compared
// with its tau columns. Exit codes as pkmx's: 0 done, 1 a sample could not be evaluated, 2 bad
// input (the file, key and what was expected named on stderr).
#include <pkmx/version.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <sys/mman.h>

#include <nlohmann/json.hpp>

#include "core/model.hpp"
#include "core/realtime.hpp"

namespace {

using nlohmann::json;

/// Bad input: the message names the file, the key and what was expected (exit code 2).
struct BadInput : std::runtime_error {
  using std::runtime_error::runtime_error;
};

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw BadInput(path + ": cannot open (is the folder an export of `pkmx export`?)");
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

/// j[key] as a number, or BadInput naming where it was expected.
double number(const json& j, const char* key, const std::string& where) {
  if (!j.is_object() || !j.contains(key) || !j.at(key).is_number()) {
    throw BadInput(where + "." + key + ": expected a number");
  }
  return j.at(key).get<double>();
}

pkmx::Vec2 vec2(const json& j, const char* key, const std::string& where) {
  if (!j.is_object() || !j.contains(key) || !j.at(key).is_array() || j.at(key).size() != 2 ||
      !j.at(key)[0].is_number() || !j.at(key)[1].is_number()) {
    throw BadInput(where + "." + key + ": expected [x, y]");
  }
  return {j.at(key)[0].get<double>(), j.at(key)[1].get<double>()};
}

pkmx::LinkInertia link(const json& j, const char* key, const std::string& where) {
  if (!j.contains(key)) throw BadInput(where + "." + key + ": expected {mass, com, inertia}");
  const std::string w = where + "." + key;
  return {number(j.at(key), "mass", w), number(j.at(key), "com", w), number(j.at(key), "inertia", w)};
}

struct Machine {
  pkmx::Design design;
  pkmx::WorkingMode mode;
  int format_version = 1;
  std::string platform_path = "platform_path.csv";
  std::string design_name;
};

/// machine.json's design, as the exporter wrote it (docs/machine-config.md, "machine.json").
Machine read_machine(const std::string& dir) {
  const std::string path = dir + "/machine.json";
  json j;
  try {
    j = json::parse(read_file(path));
  } catch (const json::parse_error& e) {
    throw BadInput(path + ": not JSON (" + e.what() + ")");
  }
  if (!j.is_object() || j.value("format", "") != "pkmx-machine-config") {
    throw BadInput(path + ": format: expected \"pkmx-machine-config\"");
  }
  Machine m;
  const std::string where = path + ": ";
  m.format_version = static_cast<int>(number(j, "format_version", where + "machine"));
  if (m.format_version != 1 && m.format_version != 2) {
    throw BadInput(path + ": format_version: expected 1 or 2, got " + std::to_string(m.format_version));
  }
  if (!j.contains("design") || !j["design"].contains("legs") || !j["design"]["legs"].is_array() ||
      j["design"]["legs"].size() != 3) {
    throw BadInput(path + ": design.legs: expected an array of 3 legs");
  }
  const json& d = j["design"];
  for (std::size_t i = 0; i < 3; ++i) {
    const json& l = d["legs"][i];
    const std::string w = where + "design.legs[" + std::to_string(i) + "]";
    pkmx::Leg& leg = m.design.legs[i];
    leg.base0 = vec2(l, "base0", w);
    leg.rail = vec2(l, "rail", w);
    leg.offset = number(l, "offset", w);
    leg.stroke = number(l, "stroke", w);
    leg.crank_length = number(l, "crank_length", w);
    leg.coupler_length = number(l, "coupler_length", w);
    leg.platform_joint = vec2(l, "platform_joint", w);
    leg.crank = link(l, "crank", w);
    leg.coupler = link(l, "coupler", w);
    leg.rotor_inertia = number(l, "rotor_inertia", w);
    leg.carriage_mass = l.contains("carriage_mass") ? number(l, "carriage_mass", w) : 0.0;
  }
  m.design.platform = {number(d.value("platform", json::object()), "mass", where + "design.platform"),
                       number(d.value("platform", json::object()), "inertia", where + "design.platform")};
  m.design.gravity = vec2(d, "gravity", where + "design");
  m.design.characteristic_length = number(d, "characteristic_length", where + "design");
  const double code = number(j.value("working_mode", json::object()), "code", where + "working_mode");
  if (code < 0 || code > 7 || code != std::floor(code)) throw BadInput(path + ": working_mode.code: expected 0..7");
  m.mode = pkmx::WorkingMode{static_cast<std::uint8_t>(code)};
  if (j.contains("platform_path") && j["platform_path"].is_object() && j["platform_path"].contains("file")) {
    m.platform_path = j["platform_path"]["file"].get<std::string>();
  }
  const json& src = j.value("source", json::object());
  m.design_name = src.value("study", std::string("?")) + ":" + std::to_string(src.value("index", -1));
  return m;
}

/// A CSV file of numbers with a header line; the columns named in `wanted` (all must be there).
std::vector<std::vector<double>> read_columns(const std::string& path, const std::vector<std::string>& wanted) {
  std::istringstream in(read_file(path));
  std::string line;
  if (!std::getline(in, line)) throw BadInput(path + ": empty, expected a header line");
  std::vector<std::string> header;
  for (std::stringstream cells(line); std::getline(cells, line, ',');) header.push_back(line);
  std::vector<std::size_t> index;
  for (const std::string& name : wanted) {
    const auto it = std::find(header.begin(), header.end(), name);
    if (it == header.end()) throw BadInput(path + ": header: expected a column " + name);
    index.push_back(static_cast<std::size_t>(it - header.begin()));
  }
  std::vector<std::vector<double>> rows;
  std::vector<double> cells;
  for (std::size_t number = 2; std::getline(in, line); ++number) {
    cells.clear();
    for (std::stringstream s(line); std::getline(s, line, ',');) {
      char* end = nullptr;
      cells.push_back(std::strtod(line.c_str(), &end));
      if (end == line.c_str() || *end != '\0') {
        throw BadInput(path + ": line " + std::to_string(number) + ": expected a number, got '" + line + "'");
      }
    }
    if (cells.size() != header.size()) {
      throw BadInput(path + ": line " + std::to_string(number) + ": expected " + std::to_string(header.size()) +
                     " fields, got " + std::to_string(cells.size()));
    }
    std::vector<double> row;
    for (const std::size_t k : index) row.push_back(cells[k]);
    rows.push_back(std::move(row));
  }
  if (rows.empty()) throw BadInput(path + ": expected at least one sample");
  return rows;
}

bool file_exists(const std::string& path) { return std::ifstream(path).good(); }

struct Options {
  std::string dir;
  double rate = 1000.0;
  int repeat = 1;
  bool wait = true;
  std::vector<long> print;
};

Options parse_options(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&](const char* what) {
      if (i + 1 >= argc) throw BadInput(a + ": expected " + what);
      return std::string(argv[++i]);
    };
    if (a == "--rate") {
      o.rate = std::atof(value("a rate in Hz").c_str());
      if (!(o.rate > 0)) throw BadInput("--rate: expected a rate > 0 Hz");
    } else if (a == "--repeat") {
      o.repeat = std::atoi(value("a count").c_str());
      if (o.repeat < 1) throw BadInput("--repeat: expected a count >= 1");
    } else if (a == "--no-wait") {
      o.wait = false;
    } else if (a == "--print-sample") {
      o.print.push_back(std::atol(value("a sample index").c_str()));
    } else if (a == "-h" || a == "--help") {
      std::printf("usage: feedforward EXPORT_DIR [--rate HZ] [--repeat N] [--no-wait] [--print-sample K]...\n");
      std::exit(0);
    } else if (!a.empty() && a[0] == '-') {
      throw BadInput(a + ": unknown option");
    } else if (o.dir.empty()) {
      o.dir = a;
    } else {
      throw BadInput(a + ": one export folder expected");
    }
  }
  if (o.dir.empty()) throw BadInput("expected an export folder (usage: feedforward EXPORT_DIR [options])");
  return o;
}

void print_vec(const char* key, const pkmx::Vec3& v, bool last = false) {
  std::printf("\"%s\": [%.17g, %.17g, %.17g]%s", key, v.x(), v.y(), v.z(), last ? "" : ", ");
}

int run(const Options& o) {
  const Machine m = read_machine(o.dir);
  const auto path = read_columns(o.dir + "/" + m.platform_path,
                                 {"t", "x", "y", "phi", "xdot", "ydot", "phidot", "xddot", "yddot", "phiddot"});
  const std::string traj_file = o.dir + "/trajectory.csv";
  std::vector<std::vector<double>> axes, expected_tau;
  if (m.format_version == 2) {  // online: the axes move along trajectory.csv's s columns
    axes = read_columns(traj_file, {"s1", "s2", "s3", "sdot1", "sdot2", "sdot3", "sddot1", "sddot2", "sddot3"});
    if (axes.size() != path.size()) throw BadInput(traj_file + ": expected as many samples as " + m.platform_path);
  }
  if (file_exists(traj_file)) {
    expected_tau = read_columns(traj_file, {"tau1", "tau2", "tau3"});
    if (expected_tau.size() != path.size()) throw BadInput(traj_file + ": expected as many samples as " + m.platform_path);
  }

  pkmx::rt::PreparedDesign prepared;
  if (pkmx::rt::prepare(m.design, m.mode, prepared) != pkmx::rt::Status::ok) {
    throw BadInput(o.dir + "/machine.json: design: not a valid machine (lengths, masses, unit rails)");
  }

  // Everything the loop touches is allocated (and, where allowed, locked in memory) before it.
  const std::size_t n = path.size();
  std::vector<pkmx::Pose> p(n);
  std::vector<pkmx::Vec3> v(n), a(n);
  std::vector<pkmx::rt::AxisState> s(axes.empty() ? 0 : n);
  for (std::size_t k = 0; k < n; ++k) {
    p[k] = {path[k][1], path[k][2], path[k][3]};
    v[k] = {path[k][4], path[k][5], path[k][6]};
    a[k] = {path[k][7], path[k][8], path[k][9]};
    if (!axes.empty()) {
      s[k] = {{axes[k][0], axes[k][1], axes[k][2]}, {axes[k][3], axes[k][4], axes[k][5]}, {axes[k][6], axes[k][7], axes[k][8]}};
    }
  }
  const std::size_t calls = n * static_cast<std::size_t>(o.repeat);
  std::vector<double> latency_ns(calls);
  std::vector<pkmx::rt::Result> result(n);
  const bool locked = mlockall(MCL_CURRENT | MCL_FUTURE) == 0;

  // The loop: wake at every period (absolute deadlines: no drift), evaluate, time the call.
  const long period_ns = std::lround(1e9 / o.rate);
  timespec next{};
  clock_gettime(CLOCK_MONOTONIC, &next);
  long overruns = 0;
  for (std::size_t c = 0; c < calls; ++c) {
    if (o.wait) {
      next.tv_nsec += period_ns;
      while (next.tv_nsec >= 1000000000L) {
        next.tv_nsec -= 1000000000L;
        ++next.tv_sec;
      }
      clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, nullptr);
    }
    const std::size_t k = c % n;
    const auto t0 = std::chrono::steady_clock::now();
    result[k] = s.empty() ? pkmx::rt::inverse_dynamics(prepared, p[k], v[k], a[k])
                          : pkmx::rt::inverse_dynamics(prepared, p[k], v[k], a[k], s[k]);
    const auto t1 = std::chrono::steady_clock::now();
    latency_ns[c] = std::chrono::duration<double, std::nano>(t1 - t0).count();
    if (o.wait) {
      timespec now{};
      clock_gettime(CLOCK_MONOTONIC, &now);
      if (now.tv_sec > next.tv_sec || (now.tv_sec == next.tv_sec && now.tv_nsec > next.tv_nsec + period_ns)) ++overruns;
    }
  }

  long failed = 0;
  double max_dev = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    if (!result[k].ok()) {
      if (failed++ == 0) {
        std::fprintf(stderr, "feedforward: error: sample %zu (t = %g s): %s\n", k, path[k][0],
                     pkmx::rt::to_string(result[k].status));
      }
      continue;
    }
    if (!expected_tau.empty()) {
      for (int i = 0; i < 3; ++i) max_dev = std::max(max_dev, std::abs(result[k].tau(i) - expected_tau[k][static_cast<std::size_t>(i)]));
    }
  }
  for (const long k : o.print) {
    if (k < 0 || static_cast<std::size_t>(k) >= n) throw BadInput("--print-sample: expected 0.." + std::to_string(n - 1));
    const pkmx::rt::Result& r = result[static_cast<std::size_t>(k)];
    std::printf("{\"sample\": %ld, \"t\": %.17g, \"status\": \"%s\", ", k, path[static_cast<std::size_t>(k)][0],
                pkmx::rt::to_string(r.status));
    print_vec("pose", p[static_cast<std::size_t>(k)]);
    print_vec("vel", v[static_cast<std::size_t>(k)]);
    print_vec("acc", a[static_cast<std::size_t>(k)]);
    print_vec("theta", r.theta);
    print_vec("tau", r.tau);
    print_vec("force", r.force, true);
    std::printf("}\n");
  }

  std::vector<double> sorted = latency_ns;
  std::sort(sorted.begin(), sorted.end());
  const auto quantile = [&](double q) {  // the smallest value with at least q of the calls at or below it
    const auto rank = static_cast<std::size_t>(std::ceil(q * static_cast<double>(sorted.size())));
    return sorted[std::min(sorted.size(), std::max<std::size_t>(rank, 1)) - 1];
  };
  std::printf("feedforward: pkmx %s, design %s, mode %s, %zu samples x %d at %g Hz%s%s\n", pkmx::kVersion,
              m.design_name.c_str(), m.mode.to_string().c_str(), n, o.repeat, o.rate, o.wait ? "" : " (no wait)",
              locked ? ", memory locked" : "");
  std::printf("latency per call: median %.0f ns, 99.9%% %.0f ns, max %.0f ns (%zu calls", quantile(0.5),
              quantile(0.999), sorted.back(), calls);
  if (o.wait) std::printf(", %ld missed periods", overruns);
  std::printf(")\n");
  if (!expected_tau.empty()) std::printf("max |tau - trajectory.csv tau| = %.3g N m\n", max_dev);
  if (failed > 0) {
    std::fprintf(stderr, "feedforward: error: %ld of %zu samples could not be evaluated\n", failed, n);
    return 1;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(parse_options(argc, argv));
  } catch (const BadInput& e) {
    std::fprintf(stderr, "feedforward: error: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "feedforward: error: %s\n", e.what());
    return 1;
  }
}
