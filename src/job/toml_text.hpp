#pragma once
/// @file toml_text.hpp
/// How TOML values read in error messages ("..., got <this>"), shared by every reader of job
/// files (the job parser and the [machine] section's reader) so all messages look alike.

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

}  // namespace pkmx::toml_text
