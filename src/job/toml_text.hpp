#pragma once
/// @file toml_text.hpp
/// How TOML values read in error messages ("..., got <this>"), shared by every reader of job
/// files (the job parser and the [machine] section's reader) so all messages look alike.

#include <optional>
#include <string>
#include <string_view>

#include <toml++/toml.h>

namespace pkmx::toml_text {

/// Shortest text that reads back as the same double; "nan", "inf", "-inf".
std::string format_number(double x);
/// A TOML float with a visible fraction, so "expected an integer, got 1.0" does not read "got 1".
std::string format_float(double x);
/// "text" in double quotes, cut to 60 characters.
std::string in_quotes(std::string_view text);
/// What a node is: scalars by value ("-1", "2.0", "the string \"x\""), containers by kind.
std::string describe(const toml::node& node);

/// Why `text` must not be handed to toml++, or nothing when it may. Every job-file reader calls
/// this before toml::parse. The toml++ this project builds against (Debian's 3.3.0) classifies a
/// character as whitespace with a generated lookup, is_non_ascii_horizontal_whitespace, that
/// reaches __builtin_unreachable() (undefined behaviour: anything may happen) for most non-ASCII
/// code points in U+00A1..U+0499, U+2C8E..U+3087 and U+FBA6..U+FEFE (upstream
/// marzer/tomlplusplus#190, fixed by #305). The parser asks that question of every character
/// outside strings and comments, and, in multi-line basic strings, of the characters after a
/// backslash. So this refuses (a) bytes that are not UTF-8, (b) any non-ASCII character outside
/// strings and comments (never valid TOML 1.0: bare keys and whitespace are ASCII), (c) a
/// non-ASCII character as the first one after a backslash, or after the spaces and line breaks
/// that follow a line-ending backslash, in a multi-line basic string (valid TOML, but written
/// as a \uXXXX escape just as well). Strings and comments may hold any other character.
/// The fault reads "a non-ASCII character U+00E9 outside a string or comment at line 3, column 7".
std::optional<std::string> unsafe_text(std::string_view text);

}  // namespace pkmx::toml_text
