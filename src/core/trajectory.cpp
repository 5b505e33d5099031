#include "core/trajectory.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <limits>
#include <numbers>
#include <sstream>
#include <system_error>

namespace pkmx {

// ---------------------------------------------------------------------------------------------
// Profiles

std::optional<Profile> parse_profile(std::string_view name) {
  if (name == "quintic") return Profile::quintic;
  if (name == "cycloidal") return Profile::cycloidal;
  if (name == "trapezoidal") return Profile::trapezoidal;
  return std::nullopt;
}

std::string_view to_string(Profile profile) {
  switch (profile) {
    case Profile::quintic: return "quintic";
    case Profile::cycloidal: return "cycloidal";
    case Profile::trapezoidal: return "trapezoidal";
  }
  return "unknown";
}

namespace {

constexpr double two_pi = 2.0 * std::numbers::pi;

struct Derivs {
  double s, ds, dds;
};

// Trapezoidal acceleration on the first half [0, 1/2]; the second half follows from the
// antisymmetry s''(1 - tau) = -s''(tau). The first half's acceleration is symmetric about 1/4,
// so its velocity is point-symmetric: s'(tau) = v - s'(1/2 - tau) with v = A (1/2 - r) the peak
// velocity. That gives the falling ramp from the rising one without a third set of constants,
// and s(1/2) = 1/2 (hence s(1) = 1) fixes A = 4 / (1 - 2 r).
Derivs trapezoid_first_half(double tau, double r, double a) {
  const double v = a * (0.5 - r);
  if (tau <= r) {
    return {a * tau * tau * tau / (6.0 * r), a * tau * tau / (2.0 * r), a * tau / r};
  }
  if (tau <= 0.5 - r) {
    const double u = tau - r;
    return {a * r * r / 6.0 + 0.5 * a * r * u + 0.5 * a * u * u, 0.5 * a * r + a * u, a};
  }
  const double u = 0.5 - tau;  // in [0, r]: mirror of the rising ramp
  return {v * tau - 0.5 + a * u * u * u / (6.0 * r), v - a * u * u / (2.0 * r), a * u / r};
}

Derivs evaluate(Profile profile, double r, double a, double tau) {
  // Outside [0, 1] the motion is at rest at its end points: callers may pass times a rounding
  // error past the segment end.
  if (tau <= 0.0) return {0.0, 0.0, 0.0};
  if (tau >= 1.0) return {1.0, 0.0, 0.0};
  switch (profile) {
    case Profile::quintic: {
      const double t2 = tau * tau;
      const double t3 = t2 * tau;
      return {t3 * (10.0 + tau * (-15.0 + 6.0 * tau)), 30.0 * t2 * (1.0 + tau * (-2.0 + tau)),
              60.0 * tau * (1.0 + tau * (-3.0 + 2.0 * tau))};
    }
    case Profile::cycloidal: {
      const double w = two_pi * tau;
      return {tau - std::sin(w) / two_pi, 1.0 - std::cos(w), two_pi * std::sin(w)};
    }
    case Profile::trapezoidal: {
      if (tau <= 0.5) return trapezoid_first_half(tau, r, a);
      const Derivs m = trapezoid_first_half(1.0 - tau, r, a);
      return {1.0 - m.s, m.ds, -m.dds};
    }
  }
  return {0.0, 0.0, 0.0};
}

}  // namespace

TimeScaling::TimeScaling(Profile profile, double ramp) : profile_(profile), ramp_(ramp), peak_(0.0) {
  switch (profile) {
    case Profile::quintic: peak_ = 10.0 / std::sqrt(3.0); break;
    case Profile::cycloidal: peak_ = two_pi; break;
    case Profile::trapezoidal:
      // Written so that NaN fails too.
      if (!(ramp > 0.0 && ramp <= 0.25)) {
        throw std::invalid_argument("trapezoidal profile: ramp must be in (0, 0.25], got " +
                                    std::to_string(ramp));
      }
      peak_ = 4.0 / (1.0 - 2.0 * ramp);
      break;
  }
}

double TimeScaling::s(double tau) const { return evaluate(profile_, ramp_, peak_, tau).s; }
double TimeScaling::ds(double tau) const { return evaluate(profile_, ramp_, peak_, tau).ds; }
double TimeScaling::dds(double tau) const { return evaluate(profile_, ramp_, peak_, tau).dds; }
double TimeScaling::peak_dds() const { return peak_; }
Profile TimeScaling::profile() const { return profile_; }

// ---------------------------------------------------------------------------------------------
// Lines and waypoint paths

double segment_duration(const Pose& start, const Pose& end, const TimeScaling& scaling,
                        const SegmentTiming& timing) {
  // A malformed peak is an error even when a duration overrides it: the job is wrong either way.
  for (const auto& peak : {timing.peak_linear_acceleration, timing.peak_angular_acceleration}) {
    if (peak && !(*peak > 0.0 && std::isfinite(*peak))) {
      throw std::invalid_argument("segment timing: a peak acceleration must be finite and > 0");
    }
  }
  if (timing.duration) {
    if (!(*timing.duration > 0.0 && std::isfinite(*timing.duration))) {
      throw std::invalid_argument("segment timing: duration must be finite and > 0");
    }
    return *timing.duration;
  }
  if (!timing.peak_linear_acceleration && !timing.peak_angular_acceleration) {
    throw std::invalid_argument("segment timing: give a duration or a peak acceleration");
  }
  // Peak acceleration of a scaled segment is peak_dds |delta| / T^2; solve for T per bound.
  const Pose delta = end - start;
  double duration = 0.0;
  if (timing.peak_linear_acceleration) {
    const double distance = std::hypot(delta.x(), delta.y());
    duration = std::max(duration,
                        std::sqrt(scaling.peak_dds() * distance / *timing.peak_linear_acceleration));
  }
  if (timing.peak_angular_acceleration) {
    const double angle = std::abs(delta.z());
    duration = std::max(duration,
                        std::sqrt(scaling.peak_dds() * angle / *timing.peak_angular_acceleration));
  }
  if (!(duration > 0.0 && std::isfinite(duration))) {
    throw std::invalid_argument(
        "segment timing: the bounded motion is zero, so peaks alone give no duration");
  }
  return duration;
}

namespace {

void check_rate(double rate) {
  if (!(rate > 0.0 && std::isfinite(rate))) {
    throw std::invalid_argument("trajectory sampling: rate must be finite and > 0");
  }
}

// Largest k with k / rate <= total (1 + 1e-12): the slack keeps a grid point that rounding put a
// hair past the end.
long long last_grid_index(double total, double rate) {
  const double limit = total * (1.0 + 1e-12);
  auto k = static_cast<long long>(std::floor(limit * rate));
  while (static_cast<double>(k + 1) / rate <= limit) ++k;
  while (k > 0 && static_cast<double>(k) / rate > limit) --k;
  return k;
}

void reserve_all(SampledTrajectory& traj, std::size_t n) {
  traj.t.reserve(n);
  traj.p.reserve(n);
  traj.pdot.reserve(n);
  traj.pddot.reserve(n);
}

// One sample of the segment start -> end of duration T, at local time `local`.
void push_segment_sample(SampledTrajectory& traj, double t, double local, const Pose& start,
                         const Pose& end, double duration, const TimeScaling& scaling) {
  const double tau = local / duration;
  const double s = scaling.s(tau);
  const double ds = scaling.ds(tau);
  const double dds = scaling.dds(tau);
  const Pose delta = end - start;
  traj.t.push_back(t);
  // At the end take the end pose itself, not start + delta, so waypoints are hit bit-exactly.
  traj.p.push_back(tau >= 1.0 ? end : Pose(start + s * delta));
  traj.pdot.push_back(ds / duration * delta);
  traj.pddot.push_back(dds / (duration * duration) * delta);
}

}  // namespace

SampledTrajectory sample_line(const Pose& start, const Pose& end, const TimeScaling& scaling,
                              const SegmentTiming& timing, double rate) {
  check_rate(rate);
  const double duration = segment_duration(start, end, scaling, timing);
  const long long last = last_grid_index(duration, rate);
  const double last_t = static_cast<double>(last) / rate;
  const bool end_on_grid = std::abs(last_t - duration) <= 1e-12 * duration;

  SampledTrajectory traj;
  reserve_all(traj, static_cast<std::size_t>(last) + 2);
  for (long long k = 0; k <= last; ++k) {
    // A grid point within rounding of the end becomes the end exactly, so duration() == T.
    const double t = (k == last && end_on_grid) ? duration : static_cast<double>(k) / rate;
    push_segment_sample(traj, t, t, start, end, duration, scaling);
  }
  if (!end_on_grid) push_segment_sample(traj, duration, duration, start, end, duration, scaling);
  return traj;
}

SampledTrajectory sample_waypoints(const std::vector<Pose>& waypoints, const TimeScaling& scaling,
                                   const std::vector<SegmentTiming>& timings, double rate) {
  check_rate(rate);
  if (waypoints.size() < 2) {
    throw std::invalid_argument("waypoint path: need at least 2 waypoints, got " +
                                std::to_string(waypoints.size()));
  }
  const std::size_t segments = waypoints.size() - 1;
  if (timings.size() != 1 && timings.size() != segments) {
    throw std::invalid_argument("waypoint path: need 1 timing or one per segment (" +
                                std::to_string(segments) + "), got " +
                                std::to_string(timings.size()));
  }

  std::vector<double> durations(segments);
  std::vector<double> begins(segments + 1);  // begins[i]: start time of segment i; [segments]: end
  begins[0] = 0.0;
  for (std::size_t i = 0; i < segments; ++i) {
    durations[i] = segment_duration(waypoints[i], waypoints[i + 1], scaling,
                                    timings.size() == 1 ? timings[0] : timings[i]);
    begins[i + 1] = begins[i] + durations[i];
  }
  const double total = begins[segments];
  // Absolute 1e-12 s as the merge distance, widened relatively so that a long path's rounding
  // in the summed boundaries cannot leave near-duplicate samples.
  const double tol = std::max(1e-12, 1e-12 * total);
  const long long last = last_grid_index(total, rate);

  SampledTrajectory traj;
  reserve_all(traj, static_cast<std::size_t>(last) + segments + 2);

  // Merge the grid k / rate with the segment boundaries; a boundary wins over a grid point within
  // tol so that waypoint times are exact.
  std::size_t seg = 0;
  std::size_t next_boundary = 1;
  long long k = 0;
  double prev = -1.0;
  auto emit = [&](double t, bool is_end) {
    if (!traj.t.empty() && t - prev <= tol) return;
    // The segment that starts at t owns the sample there; the last one owns the final sample.
    while (seg + 1 < segments && t >= begins[seg + 1]) ++seg;
    // The summed boundaries need not reproduce the last duration exactly; end it at tau = 1.
    const double local = is_end ? durations[seg] : t - begins[seg];
    push_segment_sample(traj, t, local, waypoints[seg], waypoints[seg + 1], durations[seg],
                        scaling);
    prev = t;
  };
  constexpr double none = std::numeric_limits<double>::infinity();
  while (k <= last || next_boundary <= segments) {
    const double grid = k <= last ? static_cast<double>(k) / rate : none;
    const double boundary = next_boundary <= segments ? begins[next_boundary] : none;
    if (boundary <= grid + tol) {
      if (std::abs(grid - boundary) <= tol) ++k;  // the grid point coincides: drop it
      emit(boundary, next_boundary == segments);
      ++next_boundary;
    } else {
      emit(grid, false);
      ++k;
    }
  }
  return traj;
}

// ---------------------------------------------------------------------------------------------
// CSV

namespace {

std::string_view trim(std::string_view s) {
  constexpr std::string_view ws = " \t\r\n\v\f";
  const auto b = s.find_first_not_of(ws);
  if (b == std::string_view::npos) return {};
  const auto e = s.find_last_not_of(ws);
  return s.substr(b, e - b + 1);
}

// Quotes text for a one-line message: long lines are cut, control characters shown as '?'.
std::string quoted(std::string_view text) {
  constexpr std::size_t max_len = 60;
  std::string out = "'";
  for (std::size_t i = 0; i < text.size() && i < max_len; ++i) {
    const auto c = static_cast<unsigned char>(text[i]);
    out += (c < 0x20 || c == 0x7f) ? '?' : static_cast<char>(c);
  }
  if (text.size() > max_len) out += "...";
  out += "'";
  return out;
}

[[noreturn]] void fail(const std::filesystem::path& path, std::size_t line, std::string_view expected,
                       std::string_view got) {
  std::ostringstream msg;
  msg << path.string() << ':' << line << ": expected " << expected << ", got " << got;
  throw TrajectoryFileError(msg.str());
}

enum class NumberStatus { ok, not_a_number, not_finite };

NumberStatus parse_number(std::string_view field, double& value) {
  // from_chars rejects a leading '+', which CSV writers do emit.
  if (field.size() > 1 && field.front() == '+' && field[1] != '-' && field[1] != '+') {
    field.remove_prefix(1);
  }
  if (field.empty()) return NumberStatus::not_a_number;
  const char* first = field.data();
  const char* last = first + field.size();
  const auto [ptr, ec] = std::from_chars(first, last, value);
  if (ec == std::errc::result_out_of_range) return NumberStatus::not_finite;
  if (ec != std::errc() || ptr != last) return NumberStatus::not_a_number;
  return std::isfinite(value) ? NumberStatus::ok : NumberStatus::not_finite;
}

constexpr std::string_view column_names[4] = {"t", "x", "y", "phi"};

// Fills pdot, pddot by a least-squares quadratic over `window` samples around each sample.
void differentiate(SampledTrajectory& traj, int window) {
  const std::size_t n = traj.size();
  const auto w = static_cast<std::size_t>(window);
  const std::size_t half = w / 2;
  traj.pdot.resize(n);
  traj.pddot.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    const std::size_t first = std::min(k > half ? k - half : 0, n - w);
    // Fit in u = (t - centre) / scale with u in [-1, 1]: raw times (large offsets, small steps)
    // would make the normal equations hopelessly ill-conditioned.
    const double t0 = traj.t[first];
    const double t1 = traj.t[first + w - 1];
    const double centre = 0.5 * (t0 + t1);
    const double scale = 0.5 * (t1 - t0);
    Mat3 normal = Mat3::Zero();
    Mat3 rhs = Mat3::Zero();  // row: basis function; column: x, y, phi
    for (std::size_t j = first; j < first + w; ++j) {
      const double u = (traj.t[j] - centre) / scale;
      const Vec3 basis(1.0, u, u * u);
      normal.noalias() += basis * basis.transpose();
      rhs.noalias() += basis * traj.p[j].transpose();
    }
    const Mat3 coef = normal.ldlt().solve(rhs);  // rows: a, b, c of p = a + b u + c u^2
    const double uk = (traj.t[k] - centre) / scale;
    traj.pdot[k] = (coef.row(1) + 2.0 * uk * coef.row(2)).transpose() / scale;
    traj.pddot[k] = 2.0 * coef.row(2).transpose() / (scale * scale);
  }
}

}  // namespace

SampledTrajectory load_csv_trajectory(const std::filesystem::path& path, int window) {
  // Line 0 stands for the file as a whole.
  if (window < 3 || window % 2 == 0 || window > kMaxCsvWindow) {
    fail(path, 0, "an odd differentiation window from 3 to " + std::to_string(kMaxCsvWindow), std::to_string(window));
  }
  // A bounded input, checked before reading: only a regular file has a size to check (a FIFO or
  // a device such as /dev/zero could feed a line without end).
  std::error_code ec;
  const auto file_status = std::filesystem::status(path, ec);
  if (!ec && std::filesystem::exists(file_status) && !std::filesystem::is_regular_file(file_status)) {
    fail(path, 0, "a regular file", std::filesystem::is_directory(file_status) ? "a directory" : "a special file");
  }
  const auto bytes = std::filesystem::file_size(path, ec);
  if (!ec && bytes > kMaxCsvBytes) {
    fail(path, 0, "a file of at most " + std::to_string(kMaxCsvBytes >> 20) + " MiB", std::to_string(bytes) + " bytes");
  }
  std::ifstream in(path);
  if (!in) fail(path, 0, "a readable file", "none (cannot open)");

  SampledTrajectory traj;
  traj.name = path.stem().string();

  std::string line_buf;
  std::size_t line_no = 0;
  std::size_t blank_line = 0;  // first blank line seen after the header; 0: none yet
  bool header_seen = false;
  while (std::getline(in, line_buf)) {
    ++line_no;
    std::string_view line = line_buf;
    if (line_no == 1 && line.starts_with("\xEF\xBB\xBF")) line.remove_prefix(3);  // UTF-8 BOM
    line = trim(line);
    if (line.empty()) {
      if (blank_line == 0) blank_line = line_no;
      continue;
    }
    if (line.front() == '#') continue;
    if (blank_line != 0) {
      fail(path, blank_line, "no blank lines before the last data row", "a blank line");
    }
    if (!header_seen) {
      if (line != "t,x,y,phi") fail(path, line_no, "header 't,x,y,phi'", quoted(line));
      header_seen = true;
      continue;
    }

    double values[4];
    std::size_t column = 0;
    std::string_view rest = line;
    while (true) {
      const auto comma = rest.find(',');
      const std::string_view field = trim(rest.substr(0, comma));
      if (column < 4) {
        const NumberStatus status = parse_number(field, values[column]);
        if (status == NumberStatus::not_a_number) {
          fail(path, line_no, "a number in column '" + std::string(column_names[column]) + "'",
               quoted(field));
        }
        if (status == NumberStatus::not_finite) {
          fail(path, line_no,
               "a finite number in column '" + std::string(column_names[column]) + "'",
               quoted(field));
        }
        // The job's bound on any number (jobs/README.md, "Limits"): no overflowing or denormal
        // derived quantities.
        const double a = std::abs(values[column]);
        if (a > kMaxCsvMagnitude || (a != 0.0 && a < std::numeric_limits<double>::min())) {
          fail(path, line_no,
               "a number of magnitude at most 1e9 (and not denormal) in column '" + std::string(column_names[column]) +
                   "'",
               quoted(field));
        }
      }
      ++column;
      if (comma == std::string_view::npos) break;
      rest.remove_prefix(comma + 1);
    }
    if (column != 4) {
      fail(path, line_no, "4 columns (t,x,y,phi)", std::to_string(column) + " columns");
    }
    if (!traj.t.empty() && !(values[0] >= traj.t.back() + kMinCsvStep)) {
      // Strictly increasing, at most 1e6 samples per second (the job's rate limit): closer
      // samples would make the fitted derivatives overflow.
      std::ostringstream expected;
      expected.precision(17);
      expected << "t >= " << traj.t.back() << " + 1e-6 (strictly increasing, at most 1e6 samples per second)";
      fail(path, line_no, expected.str(), quoted(trim(line.substr(0, line.find(',')))));
    }
    if (!traj.t.empty() && values[0] - traj.t.front() > kMaxCsvDuration) {
      fail(path, line_no, "a trajectory of at most 1e6 s", quoted(trim(line.substr(0, line.find(',')))));
    }
    if (traj.t.size() >= kMaxCsvSamples) {
      fail(path, line_no, "at most " + std::to_string(kMaxCsvSamples) + " data rows (the job's limit per trajectory)",
           "more");
    }
    traj.t.push_back(values[0]);
    traj.p.emplace_back(values[1], values[2], values[3]);
  }
  if (in.bad()) fail(path, line_no, "a readable file", "a read error");
  if (!header_seen) fail(path, std::max<std::size_t>(line_no, 1), "header 't,x,y,phi'", "end of file");
  if (traj.size() < static_cast<std::size_t>(window)) {
    fail(path, std::max<std::size_t>(line_no, 1),
         "at least " + std::to_string(window) + " data rows (the differentiation window)",
         std::to_string(traj.size()));
  }
  differentiate(traj, window);
  return traj;
}

}  // namespace pkmx
