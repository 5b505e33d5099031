/// @file parse.cpp
/// The job-file parser: TOML text -> a fully validated Job. The schema is documented for users in
/// jobs/README.md; keep the two in step.
///
/// Every check reports through JobError with the dotted key path of the offending value
/// ("study[0].offsets[2].step"), so the reader classes below carry that path with each node.

#include <toml++/toml.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <initializer_list>
#include <limits>
#include <numbers>
#include <optional>
#include <span>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include "job/job.hpp"
#include "core/axis_path.hpp"
#include "job/toml_text.hpp"

#include "export/machine_limits.hpp"

namespace pkmx {

namespace {

using toml_text::describe;
using toml_text::format_float;
using toml_text::format_number;
using toml_text::in_quotes;

// Slack for offsets that sit exactly on the end of the stroke after decimal rounding.
constexpr double kStrokeTolerance = 1e-12;
// Relative slack (in steps) for max to count as reached by min + n step.
constexpr double kGridTolerance = 1e-9;
// A grid beyond this is almost certainly a typo in step, and would exhaust memory long before
// the batch engine got to it.
constexpr std::size_t kMaxGridValues = 10'000'000;

// Bounds that keep every job computable and storable (jobs/README.md, "Limits"): values beyond
// them make the work absurd (a run of years, a file no disk holds) or the arithmetic meaningless
// (overflow, denormals), so they are refused here, where the message can name the key.
constexpr double kMaxMagnitude = 1e9;                   // any number in a job
constexpr double kMaxRate = 1e6;                        // Hz
constexpr double kMinDuration = 1e-6;                   // s, a trajectory or a segment
constexpr double kMaxDuration = 1e6;                    // s, a whole trajectory (11.6 days)
constexpr double kMaxSamplesPerTrajectory = 1e6;        // rate x duration
constexpr double kMaxSamplesPerJob = 1e7;               // over all trajectories
constexpr double kMaxDesignsPerStudy = 1e12;            // rows of one study
constexpr int kMaxBestK = 10'000;
constexpr std::size_t kMaxFieldPhi = 1'000;
constexpr int kMaxFieldResolution = 4'096;
constexpr double kMaxFieldValues = 1e8;                 // best_k x field_phi x resolution^2
constexpr std::size_t kMaxJobBytes = 16u << 20;         // a job file's text (16 MiB)

// ---- message text --------------------------------------------------------------------------------

// what() must stay on one line whatever the file holds (quoted keys and strings may contain
// newlines), so control characters become escapes.
std::string one_line(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (const char c : text) {
    const auto u = static_cast<unsigned char>(c);
    if (c == '\n') {
      out += "\\n";
    } else if (c == '\r') {
      out += "\\r";
    } else if (c == '\t') {
      out += "\\t";
    } else if (u < 0x20 || u == 0x7f) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02x", u);
      out += buf;
    } else {
      out += c;
    }
  }
  return out;
}

std::string format_pose(const Pose& p) {
  return "[" + format_number(p.x()) + ", " + format_number(p.y()) + ", " + format_number(p.z()) + "]";
}

std::string join_path(const std::string& parent, std::string_view key) {
  return parent.empty() ? std::string(key) : parent + "." + std::string(key);
}

std::string join_list(std::span<const std::string_view> items) {
  std::string out;
  for (const std::string_view item : items) {
    if (!out.empty()) out += ", ";
    out += item;
  }
  return out;
}

std::string job_error_message(const std::string& file, const std::string& key,
                              const std::string& expected, const std::string& got) {
  std::string message = one_line(file) + ": ";
  // An empty key means the file as a whole (unreadable, not TOML).
  if (!key.empty()) message += "key '" + one_line(key) + "': ";
  if (expected.empty()) {
    // Nothing in particular was expected: `got` is the whole statement ("cannot read file").
    message += one_line(got);
  } else {
    message += "expected " + one_line(expected);
    if (!got.empty()) message += ", got " + one_line(got);
  }
  return message;
}

// ---- number rules ----------------------------------------------------------------------------

/// What a number must satisfy, with its description in the singular and plural for messages.
struct NumberRule {
  std::string_view one;   // "a positive number"
  std::string_view many;  // "positive numbers"
  bool (*ok)(double);
};

const NumberRule kAnyNumber{"a number", "numbers", [](double x) { return std::isfinite(x); }};
const NumberRule kPositive{"a positive number", "positive numbers",
                           [](double x) { return std::isfinite(x) && x > 0.0; }};
const NumberRule kNonNegative{"a number >= 0", "numbers >= 0",
                              [](double x) { return std::isfinite(x) && x >= 0.0; }};
const NumberRule kFraction{"a number in [0, 1]", "numbers in [0, 1]",
                           [](double x) { return x >= 0.0 && x <= 1.0; }};
const NumberRule kNlpTolerance{"a number in [1e-14, 0.01]", "numbers in [1e-14, 0.01]",
                               [](double x) { return x >= 1e-14 && x <= 0.01; }};
// A torque limit of inf is meaningful (no limit), so only NaN and non-positive values are out.
const NumberRule kPositiveOrInf{"a positive number", "positive numbers", [](double x) { return x > 0.0; }};

std::string per_leg_expected(const NumberRule& rule) {
  return std::string(rule.one) + " or an array of 3 " + std::string(rule.many);
}

// ---- key-path-aware readers ------------------------------------------------------------------

class Table;

/// One TOML node together with its dotted key path, so any check can report where it failed.
class Value {
 public:
  Value(const toml::node& node, std::string path, const std::string& file)
      : node_(&node), path_(std::move(path)), file_(&file) {}

  const std::string& path() const { return path_; }
  const std::string& file() const { return *file_; }

  [[noreturn]] void fail(std::string_view expected) const { fail(expected, describe(*node_)); }
  [[noreturn]] void fail(std::string_view expected, std::string_view got) const {
    throw JobError(*file_, path_, std::string(expected), std::string(got));
  }

  bool is_table() const { return node_->is_table(); }
  bool is_array() const { return node_->is_array(); }
  bool is_string() const { return node_->is_string(); }
  bool is_number() const { return node_->is_integer() || node_->is_floating_point(); }

  /// Integers count as numbers: "mass = 1" must not be an error.
  std::optional<double> maybe_number() const {
    if (const auto* i = node_->as_integer()) return static_cast<double>(i->get());
    if (const auto* f = node_->as_floating_point()) return f->get();
    return std::nullopt;
  }

  double number(const NumberRule& rule) const { return number(rule, rule.one); }
  double number(const NumberRule& rule, std::string_view expected) const {
    const auto x = maybe_number();
    if (!x || !rule.ok(*x)) fail(expected);
    // Infinity passes only where the rule allows it (no torque limit); every finite value must
    // be normal and of a sane magnitude, so no later product overflows or underflows.
    const double a = std::abs(*x);
    if (std::isfinite(*x) && (a > kMaxMagnitude || (a != 0.0 && a < std::numeric_limits<double>::min()))) {
      fail(std::string(expected) + " of magnitude at most 1e9 (and not denormal)");
    }
    return *x;
  }

  std::int64_t integer(std::int64_t min, std::int64_t max, std::string_view expected) const {
    const auto* i = node_->as_integer();
    if (i == nullptr || i->get() < min || i->get() > max) fail(expected);
    return i->get();
  }

  std::string string(std::string_view expected) const {
    const auto* s = node_->as_string();
    if (s == nullptr) fail(expected);
    return s->get();
  }

  bool boolean() const {
    const auto* b = node_->as_boolean();
    if (b == nullptr) fail("true or false");
    return b->get();
  }

  std::vector<Value> array(std::string_view expected) const {
    const auto* a = node_->as_array();
    if (a == nullptr) fail(expected);
    std::vector<Value> items;
    items.reserve(a->size());
    for (std::size_t i = 0; i < a->size(); ++i) {
      items.emplace_back(*a->get(i), path_ + "[" + std::to_string(i) + "]", *file_);
    }
    return items;
  }

  std::vector<Value> array_of(std::size_t n, std::string_view expected) const {
    const auto* a = node_->as_array();
    if (a == nullptr || a->size() != n) fail(expected);
    return array(expected);
  }

  Table table(std::string_view expected, std::initializer_list<std::string_view> allowed) const;

 private:
  const toml::node* node_;
  std::string path_;
  const std::string* file_;
};

/// A TOML table whose keys have been checked against the allowed set on construction, so callers
/// only ever look up keys they know.
class Table {
 public:
  Table(const toml::table& table, std::string path, const std::string& file,
        std::span<const std::string_view> allowed)
      : table_(&table), path_(std::move(path)), file_(&file) {
    for (const auto& [key, node] : table) {
      if (std::find(allowed.begin(), allowed.end(), key.str()) == allowed.end()) {
        throw JobError(file, join_path(path_, key.str()), "one of: " + join_list(allowed), "an unknown key");
      }
    }
  }

  const std::string& path() const { return path_; }

  bool has(std::string_view key) const { return table_->contains(key); }

  std::optional<Value> find(std::string_view key) const {
    const toml::node* node = table_->get(key);
    if (node == nullptr) return std::nullopt;
    return Value(*node, join_path(path_, key), *file_);
  }

  Value require(std::string_view key, std::string_view expected) const {
    if (auto value = find(key)) return *value;
    throw JobError(*file_, join_path(path_, key), std::string(expected), "nothing (the key is required)");
  }

  /// For rules that involve several keys of this table.
  [[noreturn]] void fail(std::string_view expected, std::string_view got) const {
    throw JobError(*file_, path_, std::string(expected), std::string(got));
  }

 private:
  const toml::table* table_;
  std::string path_;
  const std::string* file_;
};

Table Value::table(std::string_view expected, std::initializer_list<std::string_view> allowed) const {
  const auto* t = node_->as_table();
  if (t == nullptr) fail(expected);
  return Table(*t, path_, *file_, std::span(allowed.begin(), allowed.size()));
}

// A key that only makes sense beside another setting.
[[noreturn]] void only_with(const Value& value, std::string_view condition, std::string_view got) {
  value.fail("to be given only " + std::string(condition), got);
}

// ---- composite values ------------------------------------------------------------------------

/// A scalar for all three legs or an array of three, one per leg.
std::array<double, 3> per_leg(const Value& value, const NumberRule& rule) {
  const std::string expected = per_leg_expected(rule);
  std::array<double, 3> out{};
  if (value.is_array()) {
    const auto items = value.array_of(3, expected);
    for (std::size_t i = 0; i < 3; ++i) out[i] = items[i].number(rule);
  } else {
    out.fill(value.number(rule, expected));
  }
  return out;
}

std::array<double, 3> per_leg_or(const Table& table, std::string_view key, const NumberRule& rule,
                                 double fallback) {
  if (auto value = table.find(key)) return per_leg(*value, rule);
  return {fallback, fallback, fallback};
}

std::array<double, 3> per_leg_required(const Table& table, std::string_view key, const NumberRule& rule) {
  return per_leg(table.require(key, per_leg_expected(rule)), rule);
}

double number_or(const Table& table, std::string_view key, const NumberRule& rule, double fallback) {
  if (auto value = table.find(key)) return value->number(rule);
  return fallback;
}

constexpr std::string_view kPointExpected = "an [x, y] pair of numbers";
constexpr std::string_view kPoints3Expected = "an array of 3 [x, y] points";
constexpr std::string_view kPoseExpected = "an [x, y, phi] array of 3 numbers";

Vec2 read_point(const Value& value) {
  const auto items = value.array_of(2, kPointExpected);
  return {items[0].number(kAnyNumber), items[1].number(kAnyNumber)};
}

std::array<Vec2, 3> read_points3(const Value& value) {
  const auto items = value.array_of(3, kPoints3Expected);
  return {read_point(items[0]), read_point(items[1]), read_point(items[2])};
}

Pose read_pose(const Value& value) {
  const auto items = value.array_of(3, kPoseExpected);
  return {items[0].number(kAnyNumber), items[1].number(kAnyNumber), items[2].number(kAnyNumber)};
}

std::string read_name(const Value& value) {
  constexpr std::string_view expected = "a non-empty string";
  const std::string name = value.string(expected);
  if (name.empty()) value.fail(expected);
  return name;
}

constexpr std::string_view kModeExpected = "\"all\" or 3 characters of + and - (e.g. \"+-+\")";

std::vector<WorkingMode> every_mode() {
  const auto all = all_working_modes();
  return {all.begin(), all.end()};
}

// ---- grids -----------------------------------------------------------------------------------

constexpr std::string_view kRangeExpected = "a {min, max, step} table";

/// {min, max, step}: every value is min + k step computed afresh (no accumulated drift), and the
/// last is max exactly so that a bound such as the end of a stroke is hit, not missed by an ulp.
Grid expand_range(const Value& value) {
  const Table table = value.table(kRangeExpected, {"min", "max", "step"});
  const double min = table.require("min", kAnyNumber.one).number(kAnyNumber);
  const Value max_value = table.require("max", kAnyNumber.one);
  const double max = max_value.number(kAnyNumber);
  const double step = table.require("step", kPositive.one).number(kPositive);
  if (max < min) max_value.fail("a number >= min (" + format_number(min) + ")");

  const double steps = (max - min) / step;
  // Checked before rounding: llround of a huge value is undefined.
  if (!(steps + 1.0 <= static_cast<double>(kMaxGridValues))) {
    table.fail("at most " + std::to_string(kMaxGridValues) + " values", "(max - min) / step = " + format_number(steps));
  }
  const long long n = std::llround(steps);
  if (std::abs(min + static_cast<double>(n) * step - max) > kGridTolerance * step) {
    table.fail("max - min to be a whole number of steps", "(max - min) / step = " + format_number(steps));
  }
  Grid grid(static_cast<std::size_t>(n) + 1);
  for (long long k = 0; k <= n; ++k) grid[static_cast<std::size_t>(k)] = min + static_cast<double>(k) * step;
  grid.back() = max;
  return grid;
}

/// A grid: a {min, max, step} table, an explicit non-empty array of numbers, or (where
/// allow_number) one number.
Grid read_grid(const Value& value, bool allow_number, std::string_view expected) {
  if (value.is_table()) return expand_range(value);
  if (value.is_array()) {
    const auto items = value.array(expected);
    if (items.empty()) value.fail(expected);
    if (items.size() > kMaxGridValues) value.fail("at most " + std::to_string(kMaxGridValues) + " values");
    Grid grid;
    grid.reserve(items.size());
    for (const Value& item : items) grid.push_back(item.number(kAnyNumber));
    return grid;
  }
  if (allow_number && value.is_number()) return {value.number(kAnyNumber)};
  value.fail(expected);
}

void require_positive(const Value& value, const Grid& grid, std::string_view what) {
  for (const double x : grid) {
    if (!(x > 0.0)) value.fail("positive " + std::string(what), format_number(x));
  }
}

// ---- [design] --------------------------------------------------------------------------------

/// Per-leg mass properties of the cranks or the couplers as written; inertia nullopt = "bar".
struct LinkSpec {
  std::array<double, 3> mass{};
  std::array<double, 3> com{0.5, 0.5, 0.5};
  std::array<std::optional<double>, 3> inertia{};
  std::array<double, 3> rotor_inertia{};
  std::array<double, 3> width{};       ///< m, half-width of the capsule (core/buildable.hpp)
  std::array<int, 3> layer{};
  std::array<double, 3> resolution{};  ///< rad, cranks only
  bool buildable = false;              ///< width, layer or resolution given
};

constexpr std::string_view kLayerExpected = "an integer or an array of 3 integers";

int read_layer(const Value& value) {
  return static_cast<int>(value.integer(-1000000, 1000000, kLayerExpected));
}

/// [design.X] layer: one integer for all legs or one per leg; 0 when not given.
std::array<int, 3> per_leg_layer(const Table& table) {
  std::array<int, 3> out{};
  const auto value = table.find("layer");
  if (!value) return out;
  if (value->is_array()) {
    const auto items = value->array_of(3, kLayerExpected);
    for (std::size_t i = 0; i < 3; ++i) out[i] = read_layer(items[i]);
  } else {
    out.fill(read_layer(*value));
  }
  return out;
}

constexpr std::string_view kInertiaOne = "\"bar\" or a number >= 0";
constexpr std::string_view kInertiaExpected = "\"bar\" or a number >= 0, or an array of 3 of those";

std::optional<double> read_inertia(const Value& value, std::string_view expected) {
  if (value.is_string()) {
    if (value.string(expected) != "bar") value.fail(expected);
    return std::nullopt;
  }
  return value.number(kNonNegative, expected);
}

LinkSpec read_link(const Table& design, std::string_view key, bool has_rotor) {
  LinkSpec spec;
  const auto value = design.find(key);
  if (!value) return spec;
  const std::string expected = "a [design." + std::string(key) + "] table";
  const Table table = has_rotor ? value->table(expected, {"mass", "com", "inertia", "rotor_inertia", "width", "layer", "resolution"})
                                : value->table(expected, {"mass", "com", "inertia", "width", "layer"});
  spec.width = per_leg_or(table, "width", kNonNegative, 0.0);
  spec.layer = per_leg_layer(table);
  if (has_rotor) spec.resolution = per_leg_or(table, "resolution", kNonNegative, 0.0);
  spec.buildable = table.find("width") || table.find("layer") || table.find("resolution");
  spec.mass = per_leg_or(table, "mass", kNonNegative, 0.0);
  spec.com = per_leg_or(table, "com", kFraction, 0.5);
  if (const auto inertia = table.find("inertia")) {
    if (inertia->is_array()) {
      const auto items = inertia->array_of(3, kInertiaExpected);
      for (std::size_t i = 0; i < 3; ++i) spec.inertia[i] = read_inertia(items[i], kInertiaOne);
    } else {
      spec.inertia.fill(read_inertia(*inertia, kInertiaExpected));
    }
  }
  if (has_rotor) spec.rotor_inertia = per_leg_or(table, "rotor_inertia", kNonNegative, 0.0);
  return spec;
}

LinkInertia link_inertia(const LinkSpec& spec, std::size_t leg, double length) {
  // "bar" follows this leg's own length: legs may differ.
  return {spec.mass[leg], spec.com[leg], spec.inertia[leg].value_or(bar_inertia(spec.mass[leg], length))};
}

PlatformGeometry read_platform(const Value& value, PlatformInertia& inertia, BodyShape& shape, bool& buildable) {
  const Table table = value.table("a [design.platform] table",
                                  {"radius", "angles_deg", "joints", "mass", "inertia", "width", "layer"});
  const auto radius = table.find("radius");
  const auto joints = table.find("joints");
  const auto angles = table.find("angles_deg");
  constexpr std::string_view exactly_one = "exactly one of radius or joints";
  if (radius && joints) table.fail(exactly_one, "both");
  if (!radius && !joints) table.fail(exactly_one, "neither");

  PlatformGeometry geometry;
  if (radius) {
    geometry.radius = radius->number(kPositive);
    if (angles) {
      const auto items = angles->array_of(3, "an array of 3 angles in degrees");
      for (std::size_t i = 0; i < 3; ++i) geometry.angles_deg[i] = items[i].number(kAnyNumber);
    }
    geometry.joints = platform_joints_from_radius(*geometry.radius, geometry.angles_deg);
  } else {
    if (angles) only_with(*angles, "with radius", "joints");
    geometry.joints = read_points3(*joints);
  }
  inertia.mass = number_or(table, "mass", kNonNegative, 0.0);
  inertia.inertia = number_or(table, "inertia", kNonNegative, 0.0);
  shape.width = number_or(table, "width", kNonNegative, 0.0);
  if (const auto layer = table.find("layer")) shape.layer = static_cast<int>(layer->integer(-1000000, 1000000, "an integer"));
  buildable = table.find("width") || table.find("layer");
  return geometry;
}

void read_mode(const Table& design, Job& job) {
  job.modes = {WorkingMode{}};
  const auto value = design.find("mode");
  if (!value) return;
  const std::string text = value->string(kModeExpected);
  if (text == "all") {
    job.all_modes = true;
    job.modes = every_mode();
  } else if (const auto mode = WorkingMode::parse(text)) {
    job.modes = {*mode};
  } else {
    value->fail(kModeExpected, in_quotes(text));
  }
}

void read_design(const Value& value, Job& job) {
  const Table table = value.table("a [design] table",
                                  {"base", "rail", "offset", "stroke", "crank_length", "coupler_length", "mode",
                                   "gravity", "characteristic_length", "platform", "crank", "coupler", "carriage"});
  Design& design = job.design;

  // Sub-tables first: a [design] key written after [design.crank] lands in that table, and
  // "unknown key design.crank.coupler_length" explains the slip better than "missing key".
  bool platform_buildable = false;
  job.platform = read_platform(table.require("platform", "a [design.platform] table"), design.platform,
                               design.platform_shape, platform_buildable);
  const LinkSpec crank = read_link(table, "crank", true);
  const LinkSpec coupler = read_link(table, "coupler", false);
  // The carriage of each linear axis (slide plus the rotary motor on it): a point mass, kg.
  std::array<double, 3> carriage_mass{};
  std::array<double, 3> carriage_resolution{};
  bool carriage_buildable = false;
  if (const auto carriage = table.find("carriage")) {
    const Table c = carriage->table("a [design.carriage] table", {"mass", "resolution"});
    carriage_mass = per_leg_or(c, "mass", kNonNegative, 0.0);
    carriage_resolution = per_leg_or(c, "resolution", kNonNegative, 0.0);
    carriage_buildable = c.find("resolution").has_value();
  }
  job.buildable = platform_buildable || crank.buildable || coupler.buildable || carriage_buildable;

  const auto base = read_points3(table.require("base", kPoints3Expected));
  const auto rail_items = table.require("rail", kPoints3Expected).array_of(3, kPoints3Expected);
  const auto stroke = per_leg_or(table, "stroke", kNonNegative, 1.0);
  const auto offset = per_leg_or(table, "offset", kAnyNumber, 0.0);
  const auto crank_length = per_leg_required(table, "crank_length", kPositive);
  const auto coupler_length = per_leg_required(table, "coupler_length", kPositive);

  for (std::size_t i = 0; i < 3; ++i) {
    if (std::abs(offset[i]) > stroke[i] / 2.0 + kStrokeTolerance) {
      // Only a written offset can be non-zero, so the key is there.
      table.find("offset")->fail("|offset| <= stroke / 2 on every axis",
                                 format_number(offset[i]) + " on axis " + std::to_string(i + 1) + " (stroke " +
                                     format_number(stroke[i]) + ")");
    }
  }

  for (std::size_t i = 0; i < 3; ++i) {
    Leg& leg = design.legs[i];
    const Vec2 rail = read_point(rail_items[i]);
    if (!(rail.norm() > 0.0)) rail_items[i].fail("a non-zero direction");
    leg.base0 = base[i];
    leg.rail = rail / rail.norm();
    leg.offset = offset[i];
    leg.stroke = stroke[i];
    leg.crank_length = crank_length[i];
    leg.coupler_length = coupler_length[i];
    leg.platform_joint = job.platform.joints[i];
    leg.crank = link_inertia(crank, i, crank_length[i]);
    leg.coupler = link_inertia(coupler, i, coupler_length[i]);
    leg.rotor_inertia = crank.rotor_inertia[i];
    leg.carriage_mass = carriage_mass[i];
    design.build[i].crank = {crank.width[i], crank.layer[i]};
    design.build[i].coupler = {coupler.width[i], coupler.layer[i]};
    design.build[i].crank_resolution = crank.resolution[i];
    design.build[i].carriage_resolution = carriage_resolution[i];
    job.crank_bar_inertia[i] = !crank.inertia[i].has_value();
    job.coupler_bar_inertia[i] = !coupler.inertia[i].has_value();
  }

  read_mode(table, job);
  if (const auto gravity = table.find("gravity")) design.gravity = read_point(*gravity);
  if (const auto length = table.find("characteristic_length")) {
    design.characteristic_length = length->number(kPositive);
  } else {
    // Joints all at the centre would make the Type II margin divide by zero; 1 m keeps it usable.
    const double radius = platform_circumradius(design);
    design.characteristic_length = radius > 0.0 ? radius : 1.0;
  }
}

// ---- [[trajectory]] --------------------------------------------------------------------------

constexpr std::string_view kProfileExpected = "\"quintic\", \"cycloidal\" or \"trapezoidal\"";

std::vector<SegmentTiming> read_timings(const Table& table, std::size_t segments, bool per_segment) {
  const auto duration = table.find("duration");
  const auto linear = table.find("peak_linear_acceleration");
  const auto angular = table.find("peak_angular_acceleration");
  if (duration && (linear || angular)) {
    duration->fail("either duration or peak accelerations",
                   std::string("both duration and ") +
                       (linear ? "peak_linear_acceleration" : "peak_angular_acceleration"));
  }
  if (!duration && !linear && !angular) {
    table.fail("duration, peak_linear_acceleration or peak_angular_acceleration", "none of them");
  }

  if (duration) {
    if (per_segment) {
      const std::string expected = "a positive number or an array of " + std::to_string(segments) +
                                   " positive numbers (one per segment)";
      if (duration->is_array()) {
        std::vector<SegmentTiming> timings;
        for (const Value& item : duration->array_of(segments, expected)) {
          timings.push_back({item.number(kPositive), std::nullopt, std::nullopt});
        }
        return timings;
      }
      return {{duration->number(kPositive, expected), std::nullopt, std::nullopt}};
    }
    return {{duration->number(kPositive), std::nullopt, std::nullopt}};
  }
  SegmentTiming timing;
  if (linear) timing.peak_linear_acceleration = linear->number(kPositive);
  if (angular) timing.peak_angular_acceleration = angular->number(kPositive);
  return {timing};
}

// A peak bound alone cannot time a segment that does not move along a bounded axis (the
// shortest duration would be zero); catch it here rather than when the batch samples it.
void check_peaks_can_time(const Table& table, const TrajectorySpec& spec) {
  for (std::size_t k = 0; k + 1 < spec.waypoints.size(); ++k) {
    const SegmentTiming& timing = spec.timings.size() == 1 ? spec.timings[0] : spec.timings[k];
    if (timing.duration) continue;
    const Pose delta = spec.waypoints[k + 1] - spec.waypoints[k];
    const bool moves_linear = timing.peak_linear_acceleration && std::hypot(delta.x(), delta.y()) > 0.0;
    const bool moves_angular = timing.peak_angular_acceleration && delta.z() != 0.0;
    if (moves_linear || moves_angular) continue;
    const std::string axes = timing.peak_linear_acceleration && timing.peak_angular_acceleration ? "x, y or phi"
                             : timing.peak_linear_acceleration                                 ? "x or y"
                                                                                               : "phi";
    table.fail("a duration, or peak accelerations for axes that each segment moves along",
               "segment " + std::to_string(k + 1) + " from " + format_pose(spec.waypoints[k]) + " to " +
                   format_pose(spec.waypoints[k + 1]) + ", which does not move in " + axes);
  }
}

// The trajectory's duration as sampling will compute it, and its sample count, within bounds:
// reported at the key that sets them (duration, or the peak accelerations that imply it; rate).
void check_duration_and_samples(const Table& table, const TrajectorySpec& spec) {
  const TimeScaling scaling(spec.profile, spec.ramp);
  const bool given = spec.timings.front().duration.has_value();
  const auto timing_key = [&] {
    if (given) return table.require("duration", "");
    if (const auto linear = table.find("peak_linear_acceleration")) return *linear;
    return table.require("peak_angular_acceleration", "");
  };
  double total = 0.0;
  for (std::size_t k = 0; k + 1 < spec.waypoints.size(); ++k) {
    const SegmentTiming& timing = spec.timings.size() == 1 ? spec.timings[0] : spec.timings[k];
    double segment = 0.0;
    try {
      segment = segment_duration(spec.waypoints[k], spec.waypoints[k + 1], scaling, timing);
    } catch (const std::invalid_argument& e) {
      timing_key().fail("a timing that gives every segment a duration", e.what());
    }
    if (!(segment >= kMinDuration)) {
      timing_key().fail("a timing that gives every segment at least 1e-6 s",
                        "segment " + std::to_string(k + 1) + " of " + format_float(segment) + " s");
    }
    total += segment;
  }
  if (!(total <= kMaxDuration)) {
    timing_key().fail("a trajectory of at most 1e6 s", format_float(total) + " s");
  }
  const double samples = total * spec.rate + 1.0 + static_cast<double>(spec.waypoints.size());
  if (!(samples <= kMaxSamplesPerTrajectory)) {
    const auto rate = table.find("rate");
    const Value& at = rate ? *rate : timing_key();
    at.fail("at most 1e6 samples per trajectory (duration x rate)",
            format_float(total) + " s x " + format_float(spec.rate) + " Hz = " + format_float(total * spec.rate) +
                " samples");
  }
}

TrajectorySpec read_trajectory(const Value& value, const std::filesystem::path& job_dir) {
  const Table table = value.table("a [[trajectory]] table",
                                  {"name", "profile", "ramp", "start", "end", "waypoints", "csv", "window",
                                   "duration", "peak_linear_acceleration", "peak_angular_acceleration",
                                   "rate"});
  TrajectorySpec spec;
  spec.name = read_name(table.require("name", "a non-empty string"));

  const bool line = table.has("start") || table.has("end");
  const bool waypoints = table.has("waypoints");
  const bool csv = table.has("csv");
  constexpr std::string_view one_form = "exactly one of start/end, waypoints or csv";
  if (!line && !waypoints && !csv) table.fail(one_form, "none of them");
  if (int(line) + int(waypoints) + int(csv) > 1) {
    table.fail(one_form, line && waypoints ? "start/end and waypoints" : line ? "start/end and csv" : "waypoints and csv");
  }

  if (csv) {
    // The file carries its own times; timing and profile keys would be silently ignored.
    for (const std::string_view key :
         {"profile", "ramp", "duration", "peak_linear_acceleration", "peak_angular_acceleration", "rate"}) {
      if (const auto stray = table.find(key)) only_with(*stray, "for start/end or waypoints trajectories", "a csv trajectory");
    }
    const Value path = table.require("csv", "a non-empty path");
    const std::string text = read_name(path);
    spec.kind = TrajectorySpec::Kind::csv;
    spec.csv = std::filesystem::absolute(job_dir / text).lexically_normal();
    if (const auto window = table.find("window")) {
      constexpr std::string_view expected = "an odd integer from 3 to 1001";
      static_assert(kMaxCsvWindow == 1001);
      spec.window = static_cast<int>(window->integer(3, kMaxCsvWindow, expected));
      if (spec.window % 2 == 0) window->fail(expected);
    }
    return spec;
  }

  if (const auto window = table.find("window")) {
    only_with(*window, "for csv trajectories", line ? "a start/end trajectory" : "a waypoints trajectory");
  }
  if (const auto profile = table.find("profile")) {
    const std::string text = profile->string(kProfileExpected);
    const auto parsed = parse_profile(text);
    if (!parsed) profile->fail(kProfileExpected, in_quotes(text));
    spec.profile = *parsed;
  }
  if (const auto ramp = table.find("ramp")) {
    if (spec.profile != Profile::trapezoidal) {
      only_with(*ramp, "with profile = \"trapezoidal\"", "profile = " + in_quotes(to_string(spec.profile)));
    }
    const double x = ramp->number(kPositive, "a number in (0, 0.25]");
    if (x > 0.25) ramp->fail("a number in (0, 0.25]");
    spec.ramp = x;
  }

  if (line) {
    spec.kind = TrajectorySpec::Kind::line;
    spec.waypoints = {read_pose(table.require("start", kPoseExpected)), read_pose(table.require("end", kPoseExpected))};
  } else {
    spec.kind = TrajectorySpec::Kind::waypoints;
    constexpr std::string_view expected = "an array of at least 2 [x, y, phi] poses";
    const Value list = table.require("waypoints", expected);
    const auto items = list.array(expected);
    if (items.size() < 2) list.fail(expected);
    for (const Value& item : items) spec.waypoints.push_back(read_pose(item));
  }
  spec.timings = read_timings(table, spec.waypoints.size() - 1, waypoints);
  check_peaks_can_time(table, spec);
  spec.rate = number_or(table, "rate", kPositive, 1000.0);
  const auto rate = table.find("rate");
  if (rate && spec.rate > kMaxRate) rate->fail("a positive number of Hz up to 1e6");
  check_duration_and_samples(table, spec);
  return spec;
}

// Reported at the later entry's name; the table itself was validated when it was read.
[[noreturn]] void duplicate_name(const Value& entry, std::string_view section, const std::string& name) {
  throw JobError(entry.file(), join_path(entry.path(), "name"), "a name not used by another " + std::string(section),
                 in_quotes(name));
}

std::vector<TrajectorySpec> read_trajectories(const Value& value, const std::filesystem::path& file) {
  constexpr std::string_view expected = "at least one [[trajectory]] table";
  const auto items = value.array(expected);
  if (items.empty()) value.fail(expected);
  std::vector<TrajectorySpec> specs;
  double samples = 0.0;
  for (const Value& item : items) {
    TrajectorySpec spec = read_trajectory(item, file.parent_path());
    if (spec.kind != TrajectorySpec::Kind::csv) {
      double total = 0.0;
      const TimeScaling scaling(spec.profile, spec.ramp);
      for (std::size_t k = 0; k + 1 < spec.waypoints.size(); ++k) {
        total += segment_duration(spec.waypoints[k], spec.waypoints[k + 1], scaling,
                                  spec.timings.size() == 1 ? spec.timings[0] : spec.timings[k]);
      }
      samples += total * spec.rate;
      if (samples > kMaxSamplesPerJob) {
        item.fail("at most 1e7 samples over all trajectories (duration x rate)",
                  format_float(samples) + " samples up to this one");
      }
    }
    for (const TrajectorySpec& other : specs) {
      if (other.name == spec.name) duplicate_name(item, "[[trajectory]]", spec.name);
    }
    specs.push_back(std::move(spec));
  }
  return specs;
}

// ---- [[study]] -------------------------------------------------------------------------------

std::vector<int> read_active(const Value& value) {
  constexpr std::string_view expected = "an array of distinct axis numbers 1, 2 or 3";
  const auto items = value.array(expected);
  if (items.size() > 3) value.fail(expected);
  std::vector<int> active;
  for (const Value& item : items) {
    const int axis = static_cast<int>(item.integer(1, 3, "an axis number 1, 2 or 3")) - 1;
    if (std::find(active.begin(), active.end(), axis) != active.end()) {
      item.fail("an axis not already listed");
    }
    active.push_back(axis);
  }
  return active;
}

void check_in_stroke(const Value& value, const Grid& grid, const Leg& leg, int axis) {
  for (const double s : grid) {
    if (std::abs(s) > leg.stroke / 2.0 + kStrokeTolerance) {
      value.fail("offsets within the stroke of axis " + std::to_string(axis + 1) + " (|s| <= " +
                     format_number(leg.stroke / 2.0) + ")",
                 format_number(s));
    }
  }
}

std::array<Grid, 3> read_offsets(const Table& table, const std::vector<int>& active, const Design& design) {
  std::array<Grid, 3> grids;
  for (std::size_t axis = 0; axis < 3; ++axis) grids[axis] = {design.legs[axis].offset};
  const std::string expected = "a {min, max, step} table or an array of " + std::to_string(active.size()) +
                               " grids (one per active axis)";
  if (active.empty()) {
    if (const auto value = table.find("offsets")) only_with(*value, "with active axes", "active = []");
    return grids;
  }
  const Value value = table.require("offsets", expected);
  if (value.is_table()) {
    const Grid grid = expand_range(value);
    for (const int axis : active) {
      check_in_stroke(value, grid, design.legs[static_cast<std::size_t>(axis)], axis);
      grids[static_cast<std::size_t>(axis)] = grid;
    }
    return grids;
  }
  const auto items = value.array_of(active.size(), expected);
  for (std::size_t j = 0; j < items.size(); ++j) {
    const auto axis = static_cast<std::size_t>(active[j]);
    // No bare numbers here: "offsets = [-0.1, 0.0, 0.1]" would read as one value per axis when a
    // shared list was probably meant.
    const Grid grid = read_grid(items[j], false, "a {min, max, step} table or an array of numbers");
    check_in_stroke(items[j], grid, design.legs[axis], active[j]);
    grids[axis] = grid;
  }
  return grids;
}

void read_lengths(const Table& table, std::string_view key, const std::array<double, 3>& design_values,
                  std::array<Grid, 3>& grids, bool& shared) {
  for (std::size_t i = 0; i < 3; ++i) grids[i] = {design_values[i]};
  shared = false;
  const auto value = table.find(key);
  if (!value) return;
  if (value->is_array()) {
    const auto items = value->array_of(3, "a positive number, a {min, max, step} table or an array of 3 per-leg grids");
    for (std::size_t i = 0; i < 3; ++i) {
      grids[i] = read_grid(items[i], true, "a number, a {min, max, step} table or an array of numbers");
      require_positive(items[i], grids[i], "lengths");
    }
    return;
  }
  const Grid grid = read_grid(*value, true, "a positive number, a {min, max, step} table or an array of 3 per-leg grids");
  require_positive(*value, grid, "lengths");
  grids = {grid, grid, grid};
  shared = true;
}

std::vector<WorkingMode> read_modes(const Value& value) {
  constexpr std::string_view expected = "\"all\", a mode string like \"+-+\" or a non-empty array of mode strings";
  if (value.is_string()) {
    const std::string text = value.string(expected);
    if (text == "all") return every_mode();
    if (const auto mode = WorkingMode::parse(text)) return {*mode};
    value.fail(expected, in_quotes(text));
  }
  const auto items = value.array(expected);
  if (items.empty()) value.fail(expected);
  std::vector<WorkingMode> modes;
  for (const Value& item : items) {
    constexpr std::string_view one = "3 characters of + and - (e.g. \"+-+\")";
    const std::string text = item.string(one);
    const auto mode = WorkingMode::parse(text);
    if (!mode) item.fail(one, in_quotes(text));
    if (std::find(modes.begin(), modes.end(), *mode) != modes.end()) item.fail("a mode not already listed", in_quotes(text));
    modes.push_back(*mode);
  }
  return modes;
}

std::vector<int> read_trajectory_refs(const Value& value, const std::vector<TrajectorySpec>& trajectories) {
  constexpr std::string_view expected = "a non-empty array of [[trajectory]] names";
  const auto items = value.array(expected);
  if (items.empty()) value.fail(expected);
  std::vector<std::string_view> names;
  for (const TrajectorySpec& spec : trajectories) names.push_back(spec.name);
  std::vector<int> refs;
  for (const Value& item : items) {
    const std::string name = item.string("a [[trajectory]] name");
    const auto found = std::find(names.begin(), names.end(), name);
    if (found == names.end()) item.fail("the name of a [[trajectory]] (one of: " + join_list(names) + ")", in_quotes(name));
    const int index = static_cast<int>(found - names.begin());
    if (std::find(refs.begin(), refs.end(), index) != refs.end()) item.fail("a trajectory not already listed", in_quotes(name));
    refs.push_back(index);
  }
  return refs;
}

/// [min, max] in degrees, min <= max, as radians.
Range read_degree_range(const Value& value) {
  constexpr std::string_view expected = "a [min, max] pair of angles in degrees, min <= max";
  const auto items = value.array_of(2, expected);
  const double lo = items[0].number(kAnyNumber, expected), hi = items[1].number(kAnyNumber, expected);
  if (!(lo <= hi)) value.fail(expected, "[" + format_number(lo) + ", " + format_number(hi) + "]");
  constexpr double rad = std::numbers::pi / 180.0;
  return {lo * rad, hi * rad};
}

StudyLimits read_limits(const Value& value) {
  const Table table = value.table("a [study.limits] table",
                                  {"min_type1_margin", "min_type2_margin", "max_torque", "min_clearance", "elbow_range",
                                   "platform_joint_range", "max_motor_speed", "max_motor_acceleration",
                                   "max_position_error", "max_orientation_error", "min_dexterity", "max_footprint"});
  StudyLimits limits;
  limits.min_type1_margin = number_or(table, "min_type1_margin", kFraction, limits.min_type1_margin);
  limits.min_type2_margin = number_or(table, "min_type2_margin", kFraction, limits.min_type2_margin);
  limits.max_torque = number_or(table, "max_torque", kPositiveOrInf, limits.max_torque);
  limits.min_clearance = number_or(table, "min_clearance", kAnyNumber, limits.min_clearance);
  if (const auto r = table.find("elbow_range")) limits.elbow_range = read_degree_range(*r);
  if (const auto r = table.find("platform_joint_range")) limits.platform_joint_range = read_degree_range(*r);
  limits.max_motor_speed = number_or(table, "max_motor_speed", kPositiveOrInf, limits.max_motor_speed);
  limits.max_motor_acceleration = number_or(table, "max_motor_acceleration", kPositiveOrInf, limits.max_motor_acceleration);
  limits.max_position_error = number_or(table, "max_position_error", kPositiveOrInf, limits.max_position_error);
  limits.max_orientation_error = number_or(table, "max_orientation_error", kPositiveOrInf, limits.max_orientation_error);
  limits.min_dexterity = number_or(table, "min_dexterity", kFraction, limits.min_dexterity);
  if (const auto f = table.find("max_footprint")) {
    constexpr std::string_view expected = "a [width, height] pair of positive numbers (m)";
    const auto items = f->array_of(2, expected);
    limits.max_footprint = std::array<double, 2>{items[0].number(kPositive, expected), items[1].number(kPositive, expected)};
  }
  for (const char* key : {"min_clearance", "elbow_range", "platform_joint_range", "max_motor_speed",
                          "max_motor_acceleration", "max_position_error", "max_orientation_error", "min_dexterity",
                          "max_footprint"}) {
    if (table.find(key)) limits.buildable = true;
  }
  return limits;
}

std::string read_study_name(const Value& value) {
  // The name becomes a folder / group name in the outputs.
  constexpr std::string_view expected = "a non-empty name without '/' that does not start with '.'";
  const std::string name = value.string(expected);
  if (name.empty() || name.find('/') != std::string::npos || name.front() == '.') value.fail(expected, in_quotes(name));
  return name;
}

// ---- [study.optimise] ------------------------------------------------------------------------

Bounds read_bounds(const Value& value, bool allow_per_leg, bool* per_leg_out) {
  const std::string expected = allow_per_leg ? "a {min, max} table of positive numbers (optionally per_leg = true)"
                                             : "a {min, max} table of positive numbers";
  const Table table = allow_per_leg ? value.table(expected, {"min", "max", "per_leg"}) : value.table(expected, {"min", "max"});
  Bounds b;
  b.min = table.require("min", "a positive number").number(kPositive);
  b.max = table.require("max", "a positive number").number(kPositive);
  if (!(b.max > b.min)) table.require("max", "").fail("a number above min (" + format_number(b.min) + ")");
  if (per_leg_out) {
    *per_leg_out = false;
    if (const auto flag = table.find("per_leg")) *per_leg_out = flag->boolean();
  }
  return b;
}

OptimiseSpec read_optimise(const Value& value, const StudySpec& study, const Job& job) {
  const Table table = value.table("a [study.optimise] table",
                                  {"variables", "crank_length", "coupler_length", "platform_radius", "objectives",
                                   "algorithm", "population", "generations", "budget", "seed", "start", "restarts",
                                   "start_designs", "ftol", "xtol"});
  OptimiseSpec o;
  constexpr std::string_view kVariables = "a non-empty array of distinct names among offsets, crank_length, coupler_length, platform_radius";
  const Value vars = table.require("variables", kVariables);
  const auto var_items = vars.array(kVariables);
  if (var_items.empty()) vars.fail(kVariables);
  for (const Value& item : var_items) {
    const std::string name = item.string(kVariables);
    bool* flag = name == "offsets"          ? &o.offsets
                 : name == "crank_length"   ? &o.crank_length
                 : name == "coupler_length" ? &o.coupler_length
                 : name == "platform_radius" ? &o.platform_radius
                                             : nullptr;
    if (flag == nullptr) item.fail("one of offsets, crank_length, coupler_length, platform_radius", in_quotes(name));
    if (*flag) item.fail("a variable not already listed", in_quotes(name));
    *flag = true;
  }
  if (o.offsets && study.active.empty()) {
    vars.fail("offsets only in a study with active axes", "offsets in a study with active = []");
  }
  auto bounds = [&](std::string_view key, bool listed, bool per_leg_ok, Bounds& b, bool* per_leg) {
    const auto v = table.find(key);
    if (!listed) {
      if (v) only_with(*v, "when variables lists " + std::string(key), "it without the variable");
      return;
    }
    if (!v) table.require(key, "a {min, max} table (the bounds of variable " + std::string(key) + ")");
    b = read_bounds(*v, per_leg_ok, per_leg);
  };
  bounds("crank_length", o.crank_length, true, o.crank_bounds, &o.crank_per_leg);
  bounds("coupler_length", o.coupler_length, true, o.coupler_bounds, &o.coupler_per_leg);
  bounds("platform_radius", o.platform_radius, false, o.platform_radius_bounds, nullptr);
  if (o.platform_radius && !job.platform.radius) {
    table.require("platform_radius", "").fail("a platform_radius variable only when [design.platform] gives radius", "joints");
  }
  // Axes the grid sweeps must be variables: the optimiser has no other value to give them.
  auto swept = [](const Grid& g) { return g.size() > 1; };
  const auto check_swept = [&](bool variable, bool is_swept, std::string_view what) {
    if (!variable && is_swept) {
      vars.fail("a list that includes " + std::string(what) + " (the study's grid sweeps it)", "it missing");
    }
  };
  check_swept(o.offsets, swept(study.offsets[0]) || swept(study.offsets[1]) || swept(study.offsets[2]), "offsets");
  check_swept(o.crank_length, swept(study.crank_length[0]) || swept(study.crank_length[1]) || swept(study.crank_length[2]),
              "crank_length");
  check_swept(o.coupler_length,
              swept(study.coupler_length[0]) || swept(study.coupler_length[1]) || swept(study.coupler_length[2]),
              "coupler_length");
  check_swept(o.platform_radius, swept(study.platform_radius), "platform_radius");

  constexpr std::string_view kObjectives =
      "a non-empty array of distinct names among peak_torque, rms_torque, workspace_area, singularity_free_area, "
      "min_type1_margin, min_type2_margin, min_clearance, max_position_error, footprint_area, min_dexterity, energy, "
      "peak_force, peak_axis_acceleration";
  if (const auto objs = table.find("objectives")) {
    const auto items = objs->array(kObjectives);
    if (items.empty()) objs->fail(kObjectives);
    o.objectives.clear();
    for (const Value& item : items) {
      const std::string name = item.string(kObjectives);
      std::optional<OptimiseObjective> found;
      for (int k = 0; k <= static_cast<int>(OptimiseObjective::peak_axis_acceleration); ++k) {
        if (name == to_string(static_cast<OptimiseObjective>(k))) found = static_cast<OptimiseObjective>(k);
      }
      if (!found) item.fail(kObjectives, in_quotes(name));
      if (std::find(o.objectives.begin(), o.objectives.end(), *found) != o.objectives.end()) {
        item.fail("an objective not already listed", in_quotes(name));
      }
      o.objectives.push_back(*found);
    }
  }
  // An online study's objectives are its online search's: its offline stage takes the first.
  const bool front = o.objectives.size() > 1 && study.strategy != StudyStrategy::online;
  o.algorithm = front ? OptimiseAlgorithm::nsga2 : OptimiseAlgorithm::cmaes;
  if (const auto algo = table.find("algorithm")) {
    constexpr std::string_view kAlgorithms = "one of cmaes, xnes, sade, pso, nelder-mead, nsga2, moead";
    const std::string name = algo->string(kAlgorithms);
    std::optional<OptimiseAlgorithm> found;
    for (int k = 0; k <= static_cast<int>(OptimiseAlgorithm::moead); ++k) {
      if (name == to_string(static_cast<OptimiseAlgorithm>(k))) found = static_cast<OptimiseAlgorithm>(k);
    }
    if (!found) algo->fail(kAlgorithms, in_quotes(name));
    if (multi_objective(*found) != front) {
      algo->fail(front ? "nsga2 or moead (two or more objectives make a Pareto front)"
                       : "cmaes, xnes, sade, pso or nelder-mead (one objective)",
                 in_quotes(name));
    }
    o.algorithm = *found;
  }
  constexpr auto kIntMax = std::numeric_limits<int>::max();
  if (const auto n = table.find("population")) {
    const int min = minimum_population(o.algorithm);
    const std::string expected = "an integer from " + std::to_string(min) + " to 100000 (" + to_string(o.algorithm) + ")" +
                                 (o.algorithm == OptimiseAlgorithm::nsga2 ? ", a multiple of 4" : "");
    o.population = static_cast<int>(n->integer(min, 100000, expected));
    if (o.algorithm == OptimiseAlgorithm::nsga2 && o.population % 4 != 0) n->fail(expected);
  } else if (o.population < minimum_population(o.algorithm)) {
    o.population = minimum_population(o.algorithm);
  }
  const auto generations = table.find("generations");
  const auto budget = table.find("budget");
  if (generations) o.generations = static_cast<int>(generations->integer(1, 1'000'000, "an integer from 1 to 1000000"));
  if (budget) {
    o.budget = static_cast<std::uint64_t>(budget->integer(1, std::numeric_limits<std::int64_t>::max(), "an integer >= 1 (evaluations)"));
    if (!generations) o.generations = 1'000'000;
  }
  if (const auto seed = table.find("seed")) {
    o.seed = static_cast<std::uint64_t>(seed->integer(0, std::numeric_limits<std::int64_t>::max(), "an integer >= 0"));
  }
  if (const auto start = table.find("start")) {
    const std::string name = start->string("\"grid\" or \"random\"");
    if (name != "grid" && name != "random") start->fail("\"grid\" or \"random\"", in_quotes(name));
    o.grid_start = name == "grid";
  }
  if (const auto n = table.find("restarts")) o.restarts = static_cast<int>(n->integer(1, 100000, "an integer from 1 to 100000"));
  if (const auto n = table.find("start_designs")) {
    if (!o.grid_start) only_with(*n, "with start = \"grid\"", "start = \"random\"");
    o.start_designs = static_cast<int>(n->integer(1, kIntMax, "an integer >= 1"));
  }
  o.ftol = number_or(table, "ftol", kNonNegative, o.ftol);
  o.xtol = number_or(table, "xtol", kNonNegative, o.xtol);
  if (study.trajectories.size() != 1) {
    value.fail("a [study.optimise] only in a study with one trajectory (set trajectories = [\"NAME\"])",
               std::to_string(study.trajectories.size()) + " trajectories");
  }
  return o;
}

// ---- [study.online] --------------------------------------------------------------------------

static_assert(kMinOnlineKnots >= kMinAxisKnots && kMaxOnlineKnots == kMaxAxisKnots, "knot bounds follow core/axis_path.hpp");

OnlineSpec read_online(const Value& value) {
  const Table table = value.table("a [study.online] table",
                                  {"knots", "max_axis_speed", "max_axis_acceleration", "max_axis_force", "force_weight",
                                   "method", "refine", "coarse_knots", "refine_starts", "starts", "nlp_evaluations", "nlp_tolerance", "front_points", "codesign",
                                   "codesign_population", "codesign_generations"});
  OnlineSpec o;
  const std::string knot_range = "an integer from " + std::to_string(kMinOnlineKnots) + " to " +
                                 std::to_string(kMaxOnlineKnots) + " (control values per axis path)";
  if (const auto knots = table.find("knots")) o.knots = static_cast<int>(knots->integer(kMinOnlineKnots, kMaxOnlineKnots, knot_range));
  if (const auto method = table.find("method")) {
    constexpr std::string_view kMethods = "\"hybrid\", \"cmaes\" or \"nlp\"";
    const std::string name = method->string(kMethods);
    if (name == "hybrid") o.method = OnlineMethod::hybrid;
    else if (name == "cmaes") o.method = OnlineMethod::cmaes;
    else if (name == "nlp") o.method = OnlineMethod::nlp;
    else method->fail(kMethods, in_quotes(name));
  }
  if (const auto refine = table.find("refine")) o.refine = refine->boolean();
  // The first level: one from which 2k - 1 steps reach knots exactly (every level nested, the
  // path kept at each), the largest of 4 .. 7; else min(knots, 6) (the last step then a fit).
  o.coarse_knots = std::min(o.knots, 6);
  for (int k = 4; k <= 7 && k < o.knots; ++k) {
    int level = k;
    while (level < o.knots) level = 2 * level - 1;
    if (level == o.knots) o.coarse_knots = k;
  }
  if (const auto rs = table.find("refine_starts")) {
    if (!o.refine) only_with(*rs, "with refine = true", "refine = false");
    o.refine_starts = static_cast<int>(rs->integer(1, 64, "an integer from 1 to 64"));
  }
  if (const auto coarse = table.find("coarse_knots")) {
    if (!o.refine) only_with(*coarse, "with refine = true", "refine = false");
    o.coarse_knots = static_cast<int>(coarse->integer(kMinOnlineKnots, o.knots,
                                                      "an integer from " + std::to_string(kMinOnlineKnots) + " to knots (" +
                                                          std::to_string(o.knots) + ")"));
  }
  if (const auto starts = table.find("starts")) o.starts = static_cast<int>(starts->integer(1, 64, "an integer from 1 to 64"));
  if (const auto c = table.find("codesign")) o.codesign = c->boolean();
  if (const auto c = table.find("codesign_population")) {
    if (!o.codesign) only_with(*c, "with codesign = true", "codesign = false");
    o.codesign_population = static_cast<int>(c->integer(5, 10000, "an integer from 5 to 10000"));
  }
  if (const auto c = table.find("codesign_generations")) {
    if (!o.codesign) only_with(*c, "with codesign = true", "codesign = false");
    o.codesign_generations = static_cast<int>(c->integer(1, 100000, "an integer from 1 to 100000"));
  }
  if (const auto points = table.find("front_points"))
    o.front_points = static_cast<int>(points->integer(1, 256, "an integer from 1 to 256"));
  if (const auto evals = table.find("nlp_evaluations"))
    o.nlp_evaluations = static_cast<int>(evals->integer(1, 100000, "an integer from 1 to 100000"));
  if (const auto tol = table.find("nlp_tolerance")) o.nlp_tolerance = tol->number(kNlpTolerance);
  o.max_axis_speed = table.require("max_axis_speed", "a positive number (m/s)").number(kPositive);
  o.max_axis_acceleration = table.require("max_axis_acceleration", "a positive number (m/s^2)").number(kPositive);
  if (const auto force = table.find("max_axis_force")) o.max_axis_force = force->number(kPositive);
  o.force_weight = number_or(table, "force_weight", kNonNegative, 0.0);
  return o;
}

StudySpec read_study(const Value& value, const Job& job) {
  const Table table = value.table("a [[study]] table",
                                  {"name", "active", "offsets", "modes", "trajectories", "crank_length",
                                   "coupler_length", "platform_radius", "reference_max_torque", "limits",
                                   "workspace", "workspace_resolution", "details", "optimise", "strategy", "online"});
  StudySpec study;
  study.name = read_study_name(table.require("name", "a non-empty string"));
  study.active = read_active(table.require("active", "an array of distinct axis numbers 1, 2 or 3"));
  study.offsets = read_offsets(table, study.active, job.design);

  const auto modes = table.find("modes");
  study.modes = modes ? read_modes(*modes) : job.modes;

  if (const auto refs = table.find("trajectories")) {
    study.trajectories = read_trajectory_refs(*refs, job.trajectories);
  } else {
    for (std::size_t i = 0; i < job.trajectories.size(); ++i) study.trajectories.push_back(static_cast<int>(i));
  }

  std::array<double, 3> crank{}, coupler{};
  for (std::size_t i = 0; i < 3; ++i) {
    crank[i] = job.design.legs[i].crank_length;
    coupler[i] = job.design.legs[i].coupler_length;
  }
  read_lengths(table, "crank_length", crank, study.crank_length, study.crank_shared);
  read_lengths(table, "coupler_length", coupler, study.coupler_length, study.coupler_shared);

  if (const auto radius = table.find("platform_radius")) {
    if (!job.platform.radius) only_with(*radius, "when [design.platform] gives radius", "joints");
    study.platform_radius = read_grid(*radius, true, "a positive number, a {min, max, step} table or an array of numbers");
    require_positive(*radius, study.platform_radius, "radii");
  }
  if (const auto torque = table.find("reference_max_torque")) study.reference_max_torque = torque->number(kPositive);
  if (const auto limits = table.find("limits")) study.limits = read_limits(*limits);
  // The study's size, as the enumeration counts it (docs: Design points, modes and their order),
  // in floating point first so that an absurd grid cannot overflow the count.
  double designs = static_cast<double>(study.trajectories.size()) *
                   static_cast<double>(std::max<std::size_t>(1, study.platform_radius.size()));
  for (const auto* grids : {&study.crank_length, &study.coupler_length}) {
    const bool shared = grids == &study.crank_length ? study.crank_shared : study.coupler_shared;
    for (std::size_t i = 0; i < (shared ? 1 : 3); ++i) designs *= static_cast<double>((*grids)[i].size());
  }
  for (const Grid& g : study.offsets) designs *= static_cast<double>(g.size());
  if (!(designs <= kMaxDesignsPerStudy)) {
    value.fail("at most 1e12 design points per study (trajectories x radii x lengths x offsets)",
               format_float(designs) + " design points");
  }
  if (const auto details = table.find("details")) {
    std::uint64_t count = study.trajectories.size() * std::max<std::size_t>(1, study.platform_radius.size());
    for (const auto* grids : {&study.crank_length, &study.coupler_length}) {
      const bool shared = grids == &study.crank_length ? study.crank_shared : study.coupler_shared;
      for (std::size_t i = 0; i < (shared ? 1 : 3); ++i) count *= (*grids)[i].size();
    }
    for (const Grid& g : study.offsets) count *= g.size();
    const std::string expected = "an array of distinct design-point indices from 0 to " + std::to_string(count - 1);
    for (const Value& item : details->array(expected)) {
      const auto index = static_cast<std::uint64_t>(item.integer(0, static_cast<std::int64_t>(count) - 1, expected));
      if (std::find(study.detail_indices.begin(), study.detail_indices.end(), index) != study.detail_indices.end()) {
        item.fail(expected, "a repeated index " + std::to_string(index));
      }
      study.detail_indices.push_back(index);
    }
    std::sort(study.detail_indices.begin(), study.detail_indices.end());
  }
  if (const auto flag = table.find("workspace")) study.workspace = flag->boolean();
  if (const auto res = table.find("workspace_resolution")) {
    study.workspace_resolution = static_cast<int>(res->integer(8, 4096, "an integer from 8 to 4096"));
  }
  if (const auto strategy = table.find("strategy")) {
    const std::string name = strategy->string("\"offline\" or \"online\"");
    if (name != "offline" && name != "online") strategy->fail("\"offline\" or \"online\"", in_quotes(name));
    study.strategy = name == "online" ? StudyStrategy::online : StudyStrategy::offline;
  }
  if (const auto optimise = table.find("optimise")) study.optimise = read_optimise(*optimise, study, job);
  const auto online = table.find("online");
  if (study.strategy == StudyStrategy::online) {
    if (study.active.empty()) {
      table.require("active", "").fail("at least one active axis (an online study moves its active axes)", "[]");
    }
    if (!study.optimise) {
      table.require("optimise", "a [study.optimise] table (an online study needs its algorithm, population, "
                                "generations and seed)");
    }
    if (!online) table.require("online", "a [study.online] table (knots, max_axis_speed, max_axis_acceleration)");
    study.online = read_online(*online);
    // The objectives are the online search's (one, or two for a front); the offline stage before
    // it minimises the first, with a single-objective algorithm.
    std::vector<OptimiseObjective>& objectives = study.optimise->objectives;
    const Value opt_value = table.require("optimise", "");
    constexpr std::string_view kOnlineObjectives =
        "objectives: one or two of peak_torque, rms_torque, energy, peak_force, peak_axis_acceleration for an online "
        "study";
    if (objectives.size() > 2) opt_value.fail(kOnlineObjectives, std::to_string(objectives.size()) + " objectives");
    for (const OptimiseObjective o : objectives) {
      const bool ok = o == OptimiseObjective::peak_torque || o == OptimiseObjective::rms_torque ||
                      o == OptimiseObjective::energy || o == OptimiseObjective::peak_force ||
                      o == OptimiseObjective::peak_axis_acceleration;
      if (!ok) opt_value.fail(kOnlineObjectives, in_quotes(to_string(o)));
    }
    if (objectives.size() == 2 && objectives[0] == OptimiseObjective::peak_axis_acceleration)
      opt_value.fail("objectives: a front's first objective other than peak_axis_acceleration (the offline stage "
                     "minimises it, and with the axes at rest it is 0)", "\"peak_axis_acceleration\" first");
    if (objectives.size() == 2 && study.online->method == OnlineMethod::cmaes)
      opt_value.fail("objectives: one objective with [study.online] method = \"cmaes\" (a front is an SLSQP sweep: "
                     "method \"hybrid\" or \"nlp\")", "two");
    study.online->objectives = objectives;
    objectives.resize(1);
    if (study.online->codesign) {
      const OptimiseSpec& o = *study.optimise;
      if (!o.crank_length && !o.coupler_length && !o.platform_radius)
        table.require("online", "").fail("codesign = true with crank_length, coupler_length or platform_radius among "
                                         "[study.optimise] variables (the dimensions it searches)", "none of them");
      if (objectives.empty() || study.online->objectives.size() != 1)
        table.require("online", "").fail("codesign = true with one objective", "a front");
    }
    if (multi_objective(study.optimise->algorithm)) study.optimise->algorithm = OptimiseAlgorithm::cmaes;
  } else if (online) {
    only_with(*online, "with strategy = \"online\"", "strategy = \"offline\"");
  }
  study.buildable = job.buildable || study.limits.buildable;
  if (study.optimise) {
    for (const OptimiseObjective o : study.optimise->objectives) study.buildable = study.buildable || needs_build(o);
  }
  return study;
}

std::vector<StudySpec> read_studies(const Value& value, const Job& job) {
  const auto items = value.array("an array of [[study]] tables");
  std::vector<StudySpec> studies;
  for (const Value& item : items) {
    StudySpec study = read_study(item, job);
    for (const StudySpec& other : studies) {
      if (other.name == study.name) duplicate_name(item, "[[study]]", study.name);
    }
    studies.push_back(std::move(study));
  }
  return studies;
}

// ---- [output] --------------------------------------------------------------------------------

OutputSpec read_output(const std::optional<Value>& value) {
  OutputSpec output;
  output.field_phi = {0.0};
  if (!value) return output;
  const Table table = value->table("an [output] table", {"best_k", "torque_series", "singularity_fields", "field_phi",
                                                         "field_resolution", "field_half_width"});
  if (const auto k = table.find("best_k")) output.best_k = static_cast<int>(k->integer(1, kMaxBestK, "an integer from 1 to 10000"));
  if (const auto flag = table.find("torque_series")) output.torque_series = flag->boolean();
  if (const auto flag = table.find("singularity_fields")) output.singularity_fields = flag->boolean();
  if (const auto phi = table.find("field_phi")) {
    constexpr std::string_view expected = "a number or a non-empty array of numbers (rad)";
    if (phi->is_array()) {
      const auto items = phi->array(expected);
      if (items.empty()) phi->fail(expected);
      if (items.size() > kMaxFieldPhi) phi->fail("at most 1000 orientations");
      output.field_phi.clear();
      for (const Value& item : items) output.field_phi.push_back(item.number(kAnyNumber));
    } else {
      output.field_phi = {phi->number(kAnyNumber, expected)};
    }
  }
  if (const auto n = table.find("field_resolution")) {
    output.field_resolution = static_cast<int>(n->integer(2, kMaxFieldResolution, "an integer from 2 to 4096"));
  }
  output.field_half_width = number_or(table, "field_half_width", kPositive, output.field_half_width);
  if (output.singularity_fields) {
    const double values = static_cast<double>(output.best_k) * static_cast<double>(output.field_phi.size()) *
                          static_cast<double>(output.field_resolution) * static_cast<double>(output.field_resolution);
    if (values > kMaxFieldValues) {
      table.fail("at most 1e8 singularity-field values (best_k x field_phi x field_resolution^2)",
                 format_float(values) + " values");
    }
  }
  return output;
}

}  // namespace

// ---- public API ------------------------------------------------------------------------------

JobError::JobError(const std::string& file, const std::string& key, const std::string& expected,
                   const std::string& got)
    : std::runtime_error(job_error_message(file, key, expected, got)), file_(file), key_(key) {}

std::array<Vec2, 3> platform_joints_from_radius(double radius, const std::array<double, 3>& angles_deg) {
  std::array<Vec2, 3> joints;
  for (std::size_t i = 0; i < 3; ++i) joints[i] = radius * unit_at(angles_deg[i] * std::numbers::pi / 180.0);
  return joints;
}

SampledTrajectory TrajectorySpec::sample() const {
  SampledTrajectory sampled;
  switch (kind) {
    case Kind::csv: sampled = load_csv_trajectory(csv, window); break;
    case Kind::line:
      sampled = sample_line(waypoints.at(0), waypoints.at(1), TimeScaling(profile, ramp), timings.at(0), rate);
      break;
    case Kind::waypoints: sampled = sample_waypoints(waypoints, TimeScaling(profile, ramp), timings, rate); break;
  }
  sampled.name = name;
  return sampled;
}

Job parse_job(const std::string& text, const std::filesystem::path& file) {
  const std::string name = file.string();
  if (text.size() > kMaxJobBytes) {
    throw JobError(name, "", "a job file of at most 16 MiB", std::to_string(text.size()) + " bytes");
  }
  // Before toml++ sees it: Debian's toml++ 3.3 has undefined behaviour on some non-ASCII input.
  if (const auto fault = toml_text::unsafe_text(text)) throw JobError(name, "", "valid TOML", *fault);
  toml::table root;
  try {
    root = toml_text::parse(text, name);
  } catch (const toml::parse_error& error) {
    const auto& where = error.source().begin;
    throw JobError(name, "", "valid TOML",
                   "a syntax error at line " + std::to_string(where.line) + ", column " + std::to_string(where.column) +
                       ": " + std::string(error.description()));
  }

  Job job;
  job.file = file;
  job.text = text;
  constexpr std::string_view kTopLevel[] = {"design", "trajectory", "study", "output", "machine"};
  const Table top(root, "", name, kTopLevel);
  read_design(top.require("design", "a [design] table"), job);
  job.trajectories = read_trajectories(top.require("trajectory", "at least one [[trajectory]] table"), file);
  if (const auto studies = top.find("study")) job.studies = read_studies(*studies, job);
  job.output = read_output(top.find("output"));
  // [machine] (motor and axis limits) is read by pkmx export; validated here with the job.
  if (const toml::node* machine = root.get("machine")) {
    const toml::table* table = machine->as_table();
    if (table == nullptr) throw JobError(name, "machine", "a [machine] table", describe(*machine));
    try {
      (void)parse_machine_limits(*table, "machine");
    } catch (const MachineConfigError& e) {
      throw JobError(name, e.key(), e.expected(), e.got());
    }
  }
  return job;
}

Job load_job(const std::filesystem::path& file) {
  const std::string name = file.string();
  std::error_code ec;
  if (std::filesystem::is_directory(file, ec)) throw JobError(name, "", "", "cannot read file (it is a directory)");
  std::ifstream in(file, std::ios::binary);
  if (!in) {
    const bool missing = !std::filesystem::exists(file, ec);
    throw JobError(name, "", "", missing ? "cannot read file (it does not exist)" : "cannot read file");
  }
  // Read at most one byte past the limit: parse_job refuses the text then, and a huge file (or
  // a device that never ends) is never read whole.
  std::string text;
  char chunk[1 << 16];
  while (in.read(chunk, sizeof chunk) || in.gcount() > 0) {
    text.append(chunk, static_cast<std::size_t>(in.gcount()));
    if (text.size() > kMaxJobBytes) throw JobError(name, "", "a job file of at most 16 MiB", "a larger file");
  }
  if (in.bad()) throw JobError(name, "", "", "cannot read file");
  return parse_job(text, file);
}

}  // namespace pkmx
