// Shared pieces of the subcommands (common.hpp).
#include "common.hpp"

#include <cmath>

namespace pkmx::cli {

std::optional<double> parse_finite(const std::string& text) {
  std::size_t used = 0;
  double value = 0.0;
  try {
    value = std::stod(text, &used);
  } catch (const std::exception&) {
    return std::nullopt;
  }
  if (text.empty() || used != text.size() || !std::isfinite(value)) return std::nullopt;
  return value;
}

std::array<double, 3> parse_triple(const std::string& option, const std::string& text) {
  std::array<double, 3> out{};
  std::size_t pos = 0;
  for (int k = 0; k < 3; ++k) {
    const std::size_t end = text.find(',', pos);
    const std::string item = text.substr(pos, end == std::string::npos ? std::string::npos : end - pos);
    const std::optional<double> value = parse_finite(item);
    const bool last = k == 2;
    if (!value || (last != (end == std::string::npos))) {
      throw UsageError(option + ": expected three comma-separated numbers such as 0.1,-0.2,0.3, got '" + text + "'");
    }
    out[static_cast<std::size_t>(k)] = *value;
    pos = end + 1;
  }
  return out;
}

std::array<double, 3> parse_one_or_three(const std::string& option, const std::string& text, bool inclusive) {
  std::array<double, 3> v{};
  if (text.find(',') != std::string::npos) {
    v = parse_triple(option, text);
  } else {
    const std::optional<double> x = parse_finite(text);
    if (!x) throw UsageError(option + ": expected a number or three comma-separated numbers, got '" + text + "'");
    v.fill(*x);
  }
  for (const double x : v) {
    if (inclusive ? !(x >= 0.0) : !(x > 0.0)) {
      throw UsageError(option + ": expected " + (inclusive ? "numbers >= 0" : "positive numbers") + ", got '" + text + "'");
    }
  }
  return v;
}

}  // namespace pkmx::cli
