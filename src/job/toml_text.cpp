#include "job/toml_text.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <utility>
#include <vector>

namespace pkmx::toml_text {

std::string format_number(double x) {
  if (std::isnan(x)) return "nan";
  if (std::isinf(x)) return x > 0 ? "inf" : "-inf";
  char buf[64];
  const auto result = std::to_chars(buf, buf + sizeof buf, x);
  return std::string(buf, result.ptr);
}

std::string format_float(double x) {
  std::string text = format_number(x);
  if (std::isfinite(x) && text.find_first_of(".e") == std::string::npos) text += ".0";
  return text;
}

std::string in_quotes(std::string_view text) {
  constexpr std::size_t kMax = 60;
  std::string out(1, '"');
  out.append(text.substr(0, kMax));
  if (text.size() > kMax) out.append("...");
  out.push_back('"');
  return out;
}

std::string describe(const toml::node& node) {
  switch (node.type()) {
    case toml::node_type::integer: return std::to_string(node.as_integer()->get());
    case toml::node_type::floating_point: return format_float(node.as_floating_point()->get());
    case toml::node_type::boolean: return node.as_boolean()->get() ? "true" : "false";
    case toml::node_type::string: return "the string " + in_quotes(node.as_string()->get());
    case toml::node_type::table: return "a table";
    case toml::node_type::array: {
      const std::size_t n = node.as_array()->size();
      if (n == 0) return "an empty array";
      return "an array of " + std::to_string(n) + (n == 1 ? " element" : " elements");
    }
    case toml::node_type::date: return "a date";
    case toml::node_type::time: return "a time";
    case toml::node_type::date_time: return "a date-time";
    default: return "nothing";
  }
}

namespace {

/// Decodes the UTF-8 sequence at text[i]: its code point and length, or a length of 0 when the
/// bytes are not UTF-8 (overlong forms, surrogates and values above U+10FFFF included).
std::pair<char32_t, std::size_t> decode_utf8(std::string_view text, std::size_t i) {
  const auto byte = [&](std::size_t k) { return static_cast<std::uint8_t>(text[k]); };
  const std::uint8_t b0 = byte(i);
  if (b0 < 0x80) return {b0, 1};
  std::size_t n = 0;
  char32_t c = 0;
  char32_t least = 0;
  if ((b0 & 0xE0) == 0xC0) {
    n = 2, c = b0 & 0x1F, least = 0x80;
  } else if ((b0 & 0xF0) == 0xE0) {
    n = 3, c = b0 & 0x0F, least = 0x800;
  } else if ((b0 & 0xF8) == 0xF0) {
    n = 4, c = b0 & 0x07, least = 0x10000;
  } else {
    return {0, 0};
  }
  if (text.size() - i < n) return {0, 0};
  for (std::size_t k = 1; k < n; ++k) {
    if ((byte(i + k) & 0xC0) != 0x80) return {0, 0};
    c = (c << 6) | (byte(i + k) & 0x3F);
  }
  if (c < least || c > 0x10FFFF || (c >= 0xD800 && c <= 0xDFFF)) return {0, 0};
  return {c, n};
}

std::string code_point(char32_t c) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "U+%04X", static_cast<unsigned>(c));
  return buf;
}

/// Where the code points toml++ mishandles are moved while it parses: U+F0000 + c, in the
/// Supplementary Private Use Area-A, which toml++ classifies correctly (not whitespace, not a
/// bare-key character, not a control character).
constexpr char32_t kPlaceholderBase = 0xF0000;

}  // namespace

bool mishandled(char32_t c) {
  // Mirrors toml++ 3.3's is_non_ascii_horizontal_whitespace: the 64 blocks of 0x3FA code points
  // from U+00A0 on; blocks 0, 11 and 63 hold a code point it answers for (U+00A0, U+3000,
  // U+FEFF) and fall through to __builtin_unreachable() for every other one.
  if (c < 0xA0 || c > 0xFEFF || c == 0xA0 || c == 0x3000 || c == 0xFEFF) return false;
  const auto block = (static_cast<std::uint64_t>(c) - 0xA0) / 0x3FA;
  return block == 0 || block == 11 || block == 63;
}

std::optional<std::string> unsafe_text(std::string_view text) {
  std::size_t line = 1;
  std::size_t column = 0;  // of the current code point, counted in code points as toml++ does
  for (std::size_t i = 0; i < text.size();) {
    const auto [c, size] = decode_utf8(text, i);
    ++column;
    const auto at = [&] { return " at line " + std::to_string(line) + ", column " + std::to_string(column); };
    if (size == 0) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "0x%02X", static_cast<unsigned>(static_cast<std::uint8_t>(text[i])));
      return "bytes that are not UTF-8 (" + std::string(buf) + ")" + at();
    }
    if (c >= kPlaceholderBase && c <= kPlaceholderBase + 0xFFFF) {
      return "a private-use character " + code_point(c) +
             " (U+F0000..U+FFFFF are reserved by pkmx's TOML reader; write it as a \\U escape)" + at();
    }
    if (c == '\n') ++line, column = 0;
    i += size;
  }
  return std::nullopt;
}

namespace {

void append_utf8(std::string& out, char32_t c) {
  if (c < 0x80) {
    out.push_back(static_cast<char>(c));
  } else if (c < 0x800) {
    out.push_back(static_cast<char>(0xC0 | (c >> 6)));
    out.push_back(static_cast<char>(0x80 | (c & 0x3F)));
  } else if (c < 0x10000) {
    out.push_back(static_cast<char>(0xE0 | (c >> 12)));
    out.push_back(static_cast<char>(0x80 | ((c >> 6) & 0x3F)));
    out.push_back(static_cast<char>(0x80 | (c & 0x3F)));
  } else {
    out.push_back(static_cast<char>(0xF0 | (c >> 18)));
    out.push_back(static_cast<char>(0x80 | ((c >> 12) & 0x3F)));
    out.push_back(static_cast<char>(0x80 | ((c >> 6) & 0x3F)));
    out.push_back(static_cast<char>(0x80 | (c & 0x3F)));
  }
}

/// `text` (valid UTF-8) with every code point mapped by `map`, or nothing when none changes.
template <typename Map>
std::optional<std::string> mapped(std::string_view text, Map map) {
  std::optional<std::string> out;
  for (std::size_t i = 0; i < text.size();) {
    const auto [c, size] = decode_utf8(text, i);
    const std::size_t n = size == 0 ? 1 : size;  // bytes that are not UTF-8 stay as they are
    const char32_t to = size == 0 ? c : map(c);
    if (to != c && !out) out.emplace(text.substr(0, i));
    if (out) {
      if (to != c) {
        append_utf8(*out, to);
      } else {
        out->append(text.substr(i, n));
      }
    }
    i += n;
  }
  return out;
}

std::optional<std::string> restored(std::string_view text) {
  return mapped(text, [](char32_t c) {
    return c >= kPlaceholderBase && mishandled(c - kPlaceholderBase) ? c - kPlaceholderBase : c;
  });
}

void restore(toml::node& node);

void restore(toml::table& table) {
  std::vector<std::string> renamed;
  for (auto&& [key, value] : table) {
    restore(value);
    if (restored(key.str())) renamed.emplace_back(key.str());
  }
  for (const std::string& old : renamed) {
    const auto it = table.find(old);
    toml::key key(*restored(old), it->first.source());
    table.insert_or_assign(std::move(key), std::move(it->second));
    table.erase(old);
  }
}

void restore(toml::node& node) {
  if (auto* table = node.as_table()) {
    restore(*table);
  } else if (auto* array = node.as_array()) {
    for (toml::node& element : *array) restore(element);
  } else if (auto* string = node.as_string()) {
    if (auto original = restored(string->get())) *string = std::move(*original);
  }
}

}  // namespace

toml::table parse(std::string_view text, std::string_view source_path) {
  const auto shielded = mapped(text, [](char32_t c) { return mishandled(c) ? kPlaceholderBase + c : c; });
  if (!shielded) return toml::parse(text, source_path);
  toml::table root;
  try {
    root = toml::parse(*shielded, source_path);
  } catch (const toml::parse_error& e) {
    const auto description = restored(e.description());
    if (!description) throw;
    throw toml::parse_error(description->c_str(), e.source());  // the exception copies the text
  }
  restore(root);
  return root;
}

}  // namespace pkmx::toml_text
