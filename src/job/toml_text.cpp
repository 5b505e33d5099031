#include "job/toml_text.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <utility>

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

/// How many times `quote` repeats from text[i] on.
std::size_t run_of(std::string_view text, std::size_t i, char quote) {
  std::size_t n = 0;
  while (i + n < text.size() && text[i + n] == quote) ++n;
  return n;
}

bool blank_or_newline(char32_t c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; }

}  // namespace

std::optional<std::string> unsafe_text(std::string_view text) {
  // A lexer of TOML's strings and comments, no more: toml++ stops at its first error, so where
  // this and toml++ could disagree about being inside a string (an unterminated one, a stray
  // quote after a value) toml++ has already stopped before the characters that follow.
  enum class In { code, comment, basic, literal, ml_basic, ml_literal };
  In in = In::code;
  bool escaped = false;   // ml_basic: the character right after a backslash
  bool skipping = false;  // ml_basic: the blanks and line breaks after a line-ending backslash
  std::size_t line = 1;
  std::size_t column = 0;  // of the current code point, counted in code points as toml++ does
  std::size_t i = text.starts_with("\xEF\xBB\xBF") ? 3 : 0;  // a UTF-8 byte order mark, as toml++
  const auto at = [&] { return " at line " + std::to_string(line) + ", column " + std::to_string(column); };
  while (i < text.size()) {
    const auto [c, size] = decode_utf8(text, i);
    ++column;
    if (size == 0) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "0x%02X", static_cast<unsigned>(static_cast<std::uint8_t>(text[i])));
      return "bytes that are not UTF-8 (" + std::string(buf) + ")" + at();
    }
    const bool ascii = c < 0x80;
    std::size_t next = i + size;
    switch (in) {
      case In::code:
        if (!ascii) return "a non-ASCII character " + code_point(c) + " outside a string or comment" + at();
        if (c == '#') {
          in = In::comment;
        } else if (c == '"' || c == '\'') {
          const bool multi = run_of(text, i, static_cast<char>(c)) >= 3;
          if (multi) next = i + 3, column += 2;
          in = c == '"' ? (multi ? In::ml_basic : In::basic) : (multi ? In::ml_literal : In::literal);
        }
        break;
      case In::comment:
        if (c == '\n') in = In::code;
        break;
      case In::basic:
        if (c == '\\') {
          // The escaped character cannot end the string (a line break ends it, as an error).
          if (next < text.size() && text[next] != '\n' && decode_utf8(text, next).second != 0) {
            next += decode_utf8(text, next).second, ++column;
          }
        } else if (c == '"' || c == '\n') {
          in = In::code;
        }
        break;
      case In::literal:
        if (c == '\'' || c == '\n') in = In::code;
        break;
      case In::ml_basic:
      case In::ml_literal: {
        if (escaped || skipping) {
          const bool first = escaped;
          escaped = false;
          if (blank_or_newline(c)) {
            skipping = true;
            break;
          }
          if (!ascii) {
            return "a non-ASCII character " + code_point(c) + " right after a backslash in a multi-line string" +
                   " (toml++ mishandles it; write it as a \\u escape)" + at();
          }
          skipping = false;
          if (first) break;  // the escaped character itself (\" or \\ included)
        }
        const char quote = in == In::ml_basic ? '"' : '\'';
        if (in == In::ml_basic && c == '\\') {
          escaped = true;
        } else if (c == static_cast<char32_t>(quote)) {
          // Up to two quotes may precede the closing three; toml++ closes at the third to fifth.
          const std::size_t n = run_of(text, i, quote);
          if (n >= 3) {
            next = i + std::min<std::size_t>(n, 5);
            in = In::code;
          } else {
            next = i + n;
          }
          column += (next - i) - 1;
        }
        break;
      }
    }
    if (c == '\n') ++line, column = 0;
    i = next;
  }
  return std::nullopt;
}

}  // namespace pkmx::toml_text
