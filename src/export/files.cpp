#include "export/files.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

#include "storage/interrupt.hpp"

namespace pkmx::exporter {
namespace {

void append_row(std::string& out, std::initializer_list<double> first, std::initializer_list<const Vec3*> rest) {
  bool comma = false;
  for (const double v : first) {
    if (comma) out += ',';
    out += format_float(v);
    comma = true;
  }
  for (const Vec3* v : rest) {
    for (int i = 0; i < 3; ++i) {
      out += ',';
      out += format_float((*v)(i));
    }
  }
  out += '\n';
}

[[noreturn]] void corrupt(const std::filesystem::path& file, std::size_t line, const std::string& what) {
  throw ExportRefused(file.string() + ": line " + std::to_string(line) + ": " + what + " (corrupted export?)");
}

// Splits a CSV line of numbers; every field must be a whole finite number.
std::vector<double> parse_numbers(const std::string& text, const std::filesystem::path& file, std::size_t line,
                                  std::size_t expected) {
  std::vector<double> out;
  const char* p = text.data();
  const char* end = text.data() + text.size();
  while (true) {
    double v = 0.0;
    const auto [next, ec] = std::from_chars(p, end, v);
    if (ec != std::errc() || !std::isfinite(v)) corrupt(file, line, "expected a number in field " + std::to_string(out.size() + 1));
    out.push_back(v);
    p = next;
    if (p == end) break;
    if (*p != ',') corrupt(file, line, "expected ',' after field " + std::to_string(out.size()));
    ++p;
  }
  if (out.size() != expected) {
    corrupt(file, line, "expected " + std::to_string(expected) + " numbers, got " + std::to_string(out.size()));
  }
  return out;
}

// Lines of a text file that must end with a newline (a file cut mid-line is corrupt).
std::vector<std::string> lines_of(const std::filesystem::path& file) {
  const std::string text = read_file(file);
  if (!text.empty() && text.back() != '\n') corrupt(file, 0, "the file does not end with a newline (truncated?)");
  std::vector<std::string> lines;
  std::size_t pos = 0;
  while (pos < text.size()) {
    const std::size_t nl = text.find('\n', pos);
    lines.push_back(text.substr(pos, nl - pos));
    pos = nl + 1;
  }
  return lines;
}

std::string yaml_list(const double* v, std::size_t n) {
  std::string out = "[";
  for (std::size_t i = 0; i < n; ++i) {
    if (i) out += ", ";
    out += format_float(v[i]);
  }
  return out + "]";
}

std::string yaml_names(const std::array<std::string, 3>& names) {
  // JSON strings are valid YAML double-quoted scalars.
  return Json(std::vector<std::string>(names.begin(), names.end())).dump();
}

std::string comment_lines(const std::string& comment) {
  std::string out;
  std::istringstream in(comment);
  for (std::string line; std::getline(in, line);) out += "# " + line + "\n";
  return out;
}

std::vector<double> json_numbers(const std::string& text, const std::filesystem::path& file, std::size_t line) {
  try {
    const Json j = Json::parse(text);
    if (!j.is_array()) corrupt(file, line, "expected a list of numbers");
    std::vector<double> out;
    for (const Json& v : j) {
      if (!v.is_number()) corrupt(file, line, "expected a list of numbers");
      out.push_back(v.get<double>());
    }
    return out;
  } catch (const Json::exception&) {
    corrupt(file, line, "expected a list of numbers");
  }
}

// "  key: value" with exactly this indentation and key; returns value.
std::string field(const std::vector<std::string>& lines, std::size_t& i, const std::string& prefix,
                  const std::filesystem::path& file) {
  while (i < lines.size() && (lines[i].empty() || lines[i][0] == '#')) ++i;
  if (i >= lines.size()) corrupt(file, i, "expected '" + prefix + "', got the end of the file");
  if (lines[i].rfind(prefix, 0) != 0) corrupt(file, i + 1, "expected '" + prefix + "'");
  return lines[i++].substr(prefix.size());
}

Json vec2(const Vec2& v) { return Json::array({v.x(), v.y()}); }
Vec2 to_vec2(const Json& j) { return {j.at(0).get<double>(), j.at(1).get<double>()}; }
Json link(const LinkInertia& l) { return {{"mass", l.mass}, {"com", l.com}, {"inertia", l.inertia}}; }
LinkInertia to_link(const Json& j) {
  return {j.at("mass").get<double>(), j.at("com").get<double>(), j.at("inertia").get<double>()};
}

}  // namespace

std::string joint_csv(const JointTrajectory& j) {
  if (j.online()) {
    std::string out = std::string(kOnlineJointCsvHeader) + "\n";
    out.reserve(j.size() * 25 * 24);
    for (std::size_t k = 0; k < j.size(); ++k) {
      append_row(out, {j.t[k]},
                 {&j.theta[k], &j.theta_dot[k], &j.theta_ddot[k], &j.tau[k], &j.s[k], &j.s_dot[k], &j.s_ddot[k], &j.force[k]});
    }
    return out;
  }
  std::string out = std::string(kJointCsvHeader) + "\n";
  out.reserve(j.size() * 13 * 24);
  for (std::size_t k = 0; k < j.size(); ++k) append_row(out, {j.t[k]}, {&j.theta[k], &j.theta_dot[k], &j.theta_ddot[k], &j.tau[k]});
  return out;
}

std::string path_csv(const SampledTrajectory& p) {
  std::string out = std::string(kPathCsvHeader) + "\n";
  for (std::size_t k = 0; k < p.size(); ++k) append_row(out, {p.t[k]}, {&p.p[k], &p.pdot[k], &p.pddot[k]});
  return out;
}

JointTrajectory read_joint_csv(const std::filesystem::path& file) {
  const std::vector<std::string> lines = lines_of(file);
  const bool online = !lines.empty() && lines[0] == kOnlineJointCsvHeader;
  if (lines.empty() || (lines[0] != kJointCsvHeader && !online)) {
    corrupt(file, 1, std::string("expected the header ") + kJointCsvHeader + " (or the online export's, with s1..force3)");
  }
  JointTrajectory j;
  for (std::size_t l = 1; l < lines.size(); ++l) {
    const std::vector<double> v = parse_numbers(lines[l], file, l + 1, online ? 25 : 13);
    j.t.push_back(v[0]);
    j.theta.emplace_back(v[1], v[2], v[3]);
    j.theta_dot.emplace_back(v[4], v[5], v[6]);
    j.theta_ddot.emplace_back(v[7], v[8], v[9]);
    j.tau.emplace_back(v[10], v[11], v[12]);
    if (online) {
      j.s.emplace_back(v[13], v[14], v[15]);
      j.s_dot.emplace_back(v[16], v[17], v[18]);
      j.s_ddot.emplace_back(v[19], v[20], v[21]);
      j.force.emplace_back(v[22], v[23], v[24]);
    }
  }
  return j;
}

SampledTrajectory read_path_csv(const std::filesystem::path& file) {
  const std::vector<std::string> lines = lines_of(file);
  if (lines.empty() || lines[0] != kPathCsvHeader) corrupt(file, 1, std::string("expected the header ") + kPathCsvHeader);
  SampledTrajectory p;
  for (std::size_t l = 1; l < lines.size(); ++l) {
    const std::vector<double> v = parse_numbers(lines[l], file, l + 1, 10);
    p.t.push_back(v[0]);
    p.p.emplace_back(v[1], v[2], v[3]);
    p.pdot.emplace_back(v[4], v[5], v[6]);
    p.pddot.emplace_back(v[7], v[8], v[9]);
  }
  return p;
}

RosDuration ros_duration(double t) {
  RosDuration d;
  d.sec = static_cast<long long>(std::floor(t));
  d.nanosec = std::llround((t - static_cast<double>(d.sec)) * 1e9);
  if (d.nanosec >= 1'000'000'000) {
    d.sec += 1;
    d.nanosec -= 1'000'000'000;
  }
  return d;
}

std::string motion_goal_yaml(const JointTrajectory& j, const std::array<std::string, 3>& names,
                             const std::string& comment) {
  std::string out = comment_lines(comment);
  out += "trajectory:\n  joint_names: " + yaml_names(names) + "\n  points:\n";
  for (std::size_t k = 0; k < j.size(); ++k) {
    const RosDuration d = ros_duration(j.t[k]);
    out += "    - positions: " + yaml_list(j.theta[k].data(), 3) + "\n";
    out += "      velocities: " + yaml_list(j.theta_dot[k].data(), 3) + "\n";
    out += "      accelerations: " + yaml_list(j.theta_ddot[k].data(), 3) + "\n";
    out += "      effort: " + yaml_list(j.tau[k].data(), 3) + "\n";
    out += "      time_from_start: {sec: " + std::to_string(d.sec) + ", nanosec: " + std::to_string(d.nanosec) + "}\n";
  }
  return out;
}

std::string online_motion_goal_yaml(const JointTrajectory& j, const std::array<std::string, 3>& axis_names,
                                    const std::array<std::string, 3>& motor_names, const std::string& comment) {
  std::string out = comment_lines(comment);
  const std::vector<std::string> names{axis_names[0], axis_names[1], axis_names[2],
                                       motor_names[0], motor_names[1], motor_names[2]};
  out += "trajectory:\n  joint_names: " + Json(names).dump() + "\n  points:\n";
  auto six = [](const Vec3& axis, const Vec3& motor) {
    const double v[6] = {axis(0), axis(1), axis(2), motor(0), motor(1), motor(2)};
    return yaml_list(v, 6);
  };
  for (std::size_t k = 0; k < j.size(); ++k) {
    const RosDuration d = ros_duration(j.t[k]);
    out += "    - positions: " + six(j.s[k], j.theta[k]) + "\n";
    out += "      velocities: " + six(j.s_dot[k], j.theta_dot[k]) + "\n";
    out += "      accelerations: " + six(j.s_ddot[k], j.theta_ddot[k]) + "\n";
    out += "      effort: " + six(j.force[k], j.tau[k]) + "\n";
    out += "      time_from_start: {sec: " + std::to_string(d.sec) + ", nanosec: " + std::to_string(d.nanosec) + "}\n";
  }
  return out;
}

std::string axes_goal_yaml(const std::array<double, 3>& offsets, const std::array<std::string, 3>& names,
                           double duration, const std::string& comment) {
  const RosDuration d = ros_duration(duration);
  const double zero[3] = {0.0, 0.0, 0.0};
  std::string out = comment_lines(comment);
  out += "trajectory:\n  joint_names: " + yaml_names(names) + "\n  points:\n";
  out += "    - positions: " + yaml_list(offsets.data(), 3) + "\n";
  out += "      velocities: " + yaml_list(zero, 3) + "\n";
  out += "      accelerations: " + yaml_list(zero, 3) + "\n";
  out += "      effort: []\n";
  out += "      time_from_start: {sec: " + std::to_string(d.sec) + ", nanosec: " + std::to_string(d.nanosec) + "}\n";
  return out;
}

Goal read_goal_yaml(const std::filesystem::path& file) {
  const std::vector<std::string> lines = lines_of(file);
  Goal g;
  std::size_t i = 0;
  field(lines, i, "trajectory:", file);
  {
    const std::string names = field(lines, i, "  joint_names: ", file);
    try {
      for (const Json& n : Json::parse(names)) g.joint_names.push_back(n.get<std::string>());
    } catch (const Json::exception&) {
      corrupt(file, i, "expected a list of joint names");
    }
  }
  field(lines, i, "  points:", file);
  while (true) {
    while (i < lines.size() && (lines[i].empty() || lines[i][0] == '#')) ++i;
    if (i >= lines.size()) break;
    GoalPoint p;
    p.positions = json_numbers(field(lines, i, "    - positions: ", file), file, i);
    p.velocities = json_numbers(field(lines, i, "      velocities: ", file), file, i);
    p.accelerations = json_numbers(field(lines, i, "      accelerations: ", file), file, i);
    p.effort = json_numbers(field(lines, i, "      effort: ", file), file, i);
    const std::string t = field(lines, i, "      time_from_start: ", file);
    char tail = 0;
    if (std::sscanf(t.c_str(), "{sec: %lld, nanosec: %lld%c", &p.time_from_start.sec, &p.time_from_start.nanosec, &tail) != 3 ||
        tail != '}' || p.time_from_start.nanosec < 0 || p.time_from_start.nanosec >= 1'000'000'000) {
      corrupt(file, i, "expected time_from_start: {sec: S, nanosec: N}");
    }
    g.points.push_back(std::move(p));
  }
  return g;
}

Json design_json(const Design& d, double platform_radius, bool with_carriage) {
  Json legs = Json::array();
  for (const Leg& l : d.legs) {
    Json& leg = legs.emplace_back(Json{
        {"base0", vec2(l.base0)},
        {"rail", vec2(l.rail)},
        {"offset", l.offset},
        {"stroke", l.stroke},
        {"base", vec2(l.base())},
        {"crank_length", l.crank_length},
        {"coupler_length", l.coupler_length},
        {"platform_joint", vec2(l.platform_joint)},
        {"crank", link(l.crank)},
        {"coupler", link(l.coupler)},
        {"rotor_inertia", l.rotor_inertia},
    });
    if (with_carriage) leg["carriage_mass"] = l.carriage_mass;
  }
  return {
      {"legs", legs},
      {"platform",
       {{"radius", std::isnan(platform_radius) ? Json() : Json(platform_radius)},
        {"mass", d.platform.mass},
        {"inertia", d.platform.inertia}}},
      {"gravity", vec2(d.gravity)},
      {"characteristic_length", d.characteristic_length},
  };
}

Design design_from_json(const Json& j) {
  Design d;
  const Json& legs = j.at("legs");
  if (!legs.is_array() || legs.size() != 3) throw std::invalid_argument("design.legs: expected 3 legs");
  for (std::size_t i = 0; i < 3; ++i) {
    const Json& l = legs.at(i);
    Leg& leg = d.legs[i];
    leg.base0 = to_vec2(l.at("base0"));
    leg.rail = to_vec2(l.at("rail"));
    leg.offset = l.at("offset").get<double>();
    leg.stroke = l.at("stroke").get<double>();
    leg.crank_length = l.at("crank_length").get<double>();
    leg.coupler_length = l.at("coupler_length").get<double>();
    leg.platform_joint = to_vec2(l.at("platform_joint"));
    leg.crank = to_link(l.at("crank"));
    leg.coupler = to_link(l.at("coupler"));
    leg.rotor_inertia = l.at("rotor_inertia").get<double>();
    if (l.contains("carriage_mass")) leg.carriage_mass = l.at("carriage_mass").get<double>();
  }
  d.platform.mass = j.at("platform").at("mass").get<double>();
  d.platform.inertia = j.at("platform").at("inertia").get<double>();
  d.gravity = to_vec2(j.at("gravity"));
  d.characteristic_length = j.at("characteristic_length").get<double>();
  return d;
}

std::string read_file(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw std::runtime_error(file.string() + ": cannot open for reading");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw std::runtime_error(file.string() + ": read error");
  return text.str();
}

void fsync_path(const std::filesystem::path& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw std::runtime_error(path.string() + ": cannot open to sync: " + std::strerror(errno));
  const int rc = ::fsync(fd);
  const int err = errno;
  ::close(fd);
  if (rc != 0) throw std::runtime_error(path.string() + ": fsync failed: " + std::strerror(err));
}

void write_file(const std::filesystem::path& file, const std::string& content) {
  throw_if_stopped();  // an interruption point (storage/interrupt.hpp)
  // POSIX calls rather than a stream, so a failure says why (a full disk, a quota).
  const int fd = ::open(file.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw std::runtime_error(file.string() + ": cannot open for writing: " + std::strerror(errno));
  const char* p = content.data();
  std::size_t left = content.size();
  while (left > 0) {
    const ssize_t n = ::write(fd, p, left);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      const int err = errno;
      ::close(fd);
      throw std::runtime_error(file.string() + ": write failed: " + std::strerror(err));
    }
    p += n;
    left -= static_cast<std::size_t>(n);
  }
  if (::close(fd) != 0) throw std::runtime_error(file.string() + ": write failed: " + std::strerror(errno));
  fsync_path(file);
}

std::string num(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

}  // namespace pkmx::exporter
