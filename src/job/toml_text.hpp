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

// Debian's toml++ (3.3.0, the one this project builds against) classifies a character as
// whitespace with a generated lookup, is_non_ascii_horizontal_whitespace, that reaches
// __builtin_unreachable() (undefined behaviour: anything may happen) for 3,019 non-ASCII code
// points in U+00A1..U+0499, U+2C5E..U+3057 and U+FB26..U+FEFE (upstream marzer/tomlplusplus#190,
// fixed in later releases by #305). The parser asks that question of characters in many places:
// outside strings and comments, inside bare values it scans ahead (`x = 1'é`), after a backslash
// in multi-line strings. So no such character ever reaches it: parse() hands toml++ a copy of the
// text in which each is moved to a private-use code point toml++ classifies correctly (neither
// whitespace nor a bare-key character, exactly what the lookup should have answered), then moves
// them back in every string and key of the result and in the description of a syntax error.
// Lines and columns are unchanged (toml++ counts code points). No lexing of ours is involved,
// so it cannot disagree with toml++ about where a string starts.

/// True for the code points toml++ 3.3's whitespace lookup mishandles (see above).
bool mishandled(char32_t c);

/// Why `text` must not be parsed, or nothing when it may: bytes that are not UTF-8, and the
/// code points U+F0000..U+FFFFF parse() reserves (write them as \U escapes). The fault reads
/// "bytes that are not UTF-8 (0xC3) at line 1, column 9".
std::optional<std::string> unsafe_text(std::string_view text);

/// toml::parse(text, source_path) without toml++'s undefined behaviour (see above), for text
/// unsafe_text() passes. Throws toml::parse_error as toml::parse does.
toml::table parse(std::string_view text, std::string_view source_path);

}  // namespace pkmx::toml_text
