#include "core/model.hpp"

namespace pkmx {

double platform_circumradius(const Design& design) {
  double sum = 0.0;
  for (const Leg& leg : design.legs) sum += leg.platform_joint.norm();
  return sum / 3.0;
}

std::string WorkingMode::to_string() const {
  std::string text(3, '-');
  for (int i = 0; i < 3; ++i) {
    if (sign(i) > 0) text[static_cast<std::size_t>(i)] = '+';
  }
  return text;
}

std::optional<WorkingMode> WorkingMode::parse(std::string_view text) {
  if (text.size() != 3) return std::nullopt;
  std::uint8_t bits = 0;
  for (std::size_t i = 0; i < 3; ++i) {
    if (text[i] == '+') {
      bits |= static_cast<std::uint8_t>(1U << i);
    } else if (text[i] != '-') {
      return std::nullopt;
    }
  }
  return WorkingMode{bits};
}

std::array<WorkingMode, 8> all_working_modes() {
  std::array<WorkingMode, 8> modes{};
  for (std::uint8_t code = 0; code < 8; ++code) modes[code] = WorkingMode{code};
  return modes;
}

}  // namespace pkmx
