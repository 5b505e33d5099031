// Shared pieces of the subcommands (common.hpp).
#include "common.hpp"

#include <cmath>

namespace pkmx::cli {

std::array<double, 3> parse_triple(const std::string& option, const std::string& text) {
  std::array<double, 3> out{};
  std::size_t pos = 0;
  for (int k = 0; k < 3; ++k) {
    const std::size_t end = text.find(',', pos);
    const std::string item = text.substr(pos, end == std::string::npos ? std::string::npos : end - pos);
    std::size_t used = 0;
    double value = 0.0;
    try {
      value = std::stod(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    const bool last = k == 2;
    if (item.empty() || used != item.size() || !std::isfinite(value) || (last != (end == std::string::npos))) {
      throw UsageError(option + ": expected three comma-separated numbers such as 0.1,-0.2,0.3, got '" + text + "'");
    }
    out[static_cast<std::size_t>(k)] = value;
    pos = end + 1;
  }
  return out;
}

}  // namespace pkmx::cli
