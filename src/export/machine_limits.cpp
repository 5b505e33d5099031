#include "export/machine_limits.hpp"

#include "job/toml_text.hpp"

#include <charconv>
#include <cmath>
#include <vector>

namespace pkmx {
namespace {

constexpr std::string_view kKeys[] = {"max_torque",     "max_speed",      "max_acceleration",      "min_margin",
                                      "stroke",         "axis_speed",     "axis_max_speed",        "axis_max_acceleration",
                                      "axis_max_force", "motor_joints",   "axis_joints",           "elbow_range",
                                      "platform_joint_range"};

std::string join_keys() {
  std::string out;
  for (const std::string_view k : kKeys) {
    if (!out.empty()) out += ", ";
    out += k;
  }
  return out;
}

using toml_text::describe;

std::string join(std::string_view path, std::string_view key) { return std::string(path) + "." + std::string(key); }

// A finite number (an integer is accepted), checked against [min, max] with min exclusive when
// asked.
double number(const toml::node& node, const std::string& key, const std::string& expected, double min,
              bool min_exclusive, double max) {
  double value = 0.0;
  if (const auto* i = node.as_integer()) {
    value = static_cast<double>(i->get());
  } else if (const auto* f = node.as_floating_point()) {
    value = f->get();
  } else {
    throw MachineConfigError(key, expected, describe(node));
  }
  if (!std::isfinite(value) || value < min || (min_exclusive && value == min) || value > max) {
    throw MachineConfigError(key, expected, describe(node));
  }
  return value;
}

std::array<double, 3> per_unit(const toml::node& node, const std::string& key, const std::string& what, double min,
                               bool min_exclusive) {
  const std::string expected = "a " + what + " or an array of 3 of them";
  std::array<double, 3> out{};
  if (const auto* a = node.as_array()) {
    if (a->size() != 3) throw MachineConfigError(key, expected, describe(node));
    for (std::size_t i = 0; i < 3; ++i) {
      out[i] = number(*a->get(i), key + "[" + std::to_string(i) + "]", "a " + what, min, min_exclusive, HUGE_VAL);
    }
  } else {
    out.fill(number(node, key, expected, min, min_exclusive, HUGE_VAL));
  }
  return out;
}

std::array<std::string, 3> names(const toml::node& node, const std::string& key) {
  const std::string expected = "an array of 3 distinct, non-empty strings";
  const auto* a = node.as_array();
  if (a == nullptr || a->size() != 3) throw MachineConfigError(key, expected, describe(node));
  std::array<std::string, 3> out;
  for (std::size_t i = 0; i < 3; ++i) {
    const auto* s = a->get(i)->as_string();
    const std::string item_key = key + "[" + std::to_string(i) + "]";
    if (s == nullptr || s->get().empty()) throw MachineConfigError(item_key, "a non-empty string", describe(*a->get(i)));
    for (std::size_t j = 0; j < i; ++j) {
      if (out[j] == s->get()) throw MachineConfigError(item_key, "a name distinct from the others", describe(*a->get(i)));
    }
    out[i] = s->get();
  }
  return out;
}

// [min, max] in degrees, min <= max, returned in radians.
std::array<double, 2> degree_range(const toml::node& node, const std::string& key) {
  const std::string expected = "a [min, max] pair of angles in degrees, min <= max";
  const auto* a = node.as_array();
  if (a == nullptr || a->size() != 2) throw MachineConfigError(key, expected, describe(node));
  std::array<double, 2> out{};
  for (std::size_t i = 0; i < 2; ++i) {
    out[i] = number(*a->get(i), key + "[" + std::to_string(i) + "]", "an angle in degrees", -HUGE_VAL, false, HUGE_VAL);
  }
  if (out[0] > out[1]) throw MachineConfigError(key, expected, describe(node));
  constexpr double rad = 3.14159265358979323846 / 180.0;
  return {out[0] * rad, out[1] * rad};
}

}  // namespace

MachineConfigError::MachineConfigError(std::string key, std::string expected, std::string got)
    : std::runtime_error("key '" + key + "': expected " + expected + (got.empty() ? "" : ", got " + got)),
      key_(std::move(key)),
      expected_(std::move(expected)),
      got_(std::move(got)) {}

MachineLimits MachineLimits::overridden_by(const MachineLimits& over) const {
  MachineLimits m = *this;
  if (over.max_torque) m.max_torque = over.max_torque;
  if (over.max_speed) m.max_speed = over.max_speed;
  if (over.max_acceleration) m.max_acceleration = over.max_acceleration;
  if (over.min_margin) m.min_margin = over.min_margin;
  if (over.stroke) m.stroke = over.stroke;
  if (over.axis_speed) m.axis_speed = over.axis_speed;
  if (over.axis_max_speed) m.axis_max_speed = over.axis_max_speed;
  if (over.axis_max_acceleration) m.axis_max_acceleration = over.axis_max_acceleration;
  if (over.axis_max_force) m.axis_max_force = over.axis_max_force;
  if (over.elbow_range) m.elbow_range = over.elbow_range;
  if (over.platform_joint_range) m.platform_joint_range = over.platform_joint_range;
  if (over.motor_joints) m.motor_joints = over.motor_joints;
  if (over.axis_joints) m.axis_joints = over.axis_joints;
  return m;
}

MachineLimits parse_machine_limits(const toml::table& machine, std::string_view path) {
  for (const auto& [key, node] : machine) {
    bool known = false;
    for (const std::string_view k : kKeys) known |= key.str() == k;
    if (!known) throw MachineConfigError(join(path, key.str()), "one of: " + join_keys(), "an unknown key");
  }
  MachineLimits m;
  auto find = [&](std::string_view key) { return machine.get(key); };
  if (const auto* n = find("max_torque")) m.max_torque = per_unit(*n, join(path, "max_torque"), "positive number", 0.0, true);
  if (const auto* n = find("max_speed")) m.max_speed = per_unit(*n, join(path, "max_speed"), "positive number", 0.0, true);
  if (const auto* n = find("max_acceleration")) {
    m.max_acceleration = per_unit(*n, join(path, "max_acceleration"), "positive number", 0.0, true);
  }
  if (const auto* n = find("min_margin")) m.min_margin = number(*n, join(path, "min_margin"), "a number in [0, 1]", 0.0, false, 1.0);
  if (const auto* n = find("stroke")) m.stroke = per_unit(*n, join(path, "stroke"), "number >= 0", 0.0, false);
  if (const auto* n = find("axis_speed")) {
    m.axis_speed = number(*n, join(path, "axis_speed"), "a positive number", 0.0, true, HUGE_VAL);
  }
  auto positive = [&](const char* key, std::optional<std::array<double, 3>>& out) {
    if (const auto* n = find(key)) out = per_unit(*n, join(path, key), "positive number", 0.0, true);
  };
  positive("axis_max_speed", m.axis_max_speed);
  positive("axis_max_acceleration", m.axis_max_acceleration);
  positive("axis_max_force", m.axis_max_force);
  if (const auto* n = find("elbow_range")) m.elbow_range = degree_range(*n, join(path, "elbow_range"));
  if (const auto* n = find("platform_joint_range")) {
    m.platform_joint_range = degree_range(*n, join(path, "platform_joint_range"));
  }
  if (const auto* n = find("motor_joints")) m.motor_joints = names(*n, join(path, "motor_joints"));
  if (const auto* n = find("axis_joints")) m.axis_joints = names(*n, join(path, "axis_joints"));
  return m;
}

std::optional<MachineLimits> machine_limits_from_job_text(std::string_view text, std::string_view file) {
  // As parse_job: text Debian's toml++ 3.3 would mishandle never reaches it (job/toml_text.hpp).
  if (const auto fault = toml_text::unsafe_text(text)) throw MachineConfigError("", "valid TOML", *fault);
  toml::table root;
  try {
    root = toml_text::parse(text, file);
  } catch (const toml::parse_error& e) {
    throw MachineConfigError("", "valid TOML", "a syntax error: " + std::string(e.description()));
  }
  const toml::node* node = root.get("machine");
  if (node == nullptr) return std::nullopt;
  const auto* table = node->as_table();
  if (table == nullptr) throw MachineConfigError("machine", "a [machine] table", describe(*node));
  return parse_machine_limits(*table, "machine");
}

}  // namespace pkmx
