// The shield in front of toml++ (toml_text::parse, unsafe_text): no code point that toml++ 3.3's
// is_non_ascii_horizontal_whitespace mishandles (its lookup executes __builtin_unreachable() for
// 3,019 of them, docs/hardening.md) ever reaches it, and every string and key comes back as written.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <string_view>

#include "job/job.hpp"
#include "job/toml_text.hpp"

namespace pkmx {
namespace {

using toml_text::unsafe_text;

std::string fault(std::string_view text) { return unsafe_text(text).value_or("none"); }

/// toml_text::parse's result: "ok", or "error: <description> at L:C".
std::string parsed(std::string_view text, toml::table* out = nullptr) {
  try {
    toml::table t = toml_text::parse(text, "t.toml");
    if (out) *out = std::move(t);
    return "ok";
  } catch (const toml::parse_error& e) {
    return "error: " + std::string(e.description()) + " at " + std::to_string(e.source().begin.line) + ":" +
           std::to_string(e.source().begin.column);
  }
}

std::string utf8(char32_t c) {
  std::string s;
  const auto byte = [&](unsigned v) { s.push_back(static_cast<char>(v)); };
  if (c < 0x80) {
    byte(c);
  } else if (c < 0x800) {
    byte(0xC0 | (c >> 6)), byte(0x80 | (c & 0x3F));
  } else if (c < 0x10000) {
    byte(0xE0 | (c >> 12)), byte(0x80 | ((c >> 6) & 0x3F)), byte(0x80 | (c & 0x3F));
  } else {
    byte(0xF0 | (c >> 18)), byte(0x80 | ((c >> 12) & 0x3F)), byte(0x80 | ((c >> 6) & 0x3F)), byte(0x80 | (c & 0x3F));
  }
  return s;
}

// The predicate is complete: toml++'s lookup is called here for every other code point, which
// the sanitizer build (UBSan, -fsanitize=unreachable) reports if one of them still reaches
// __builtin_unreachable(); and the lookup still answers the Unicode whitespace it knows.
TEST(JobTextGuard, MishandledIsExactlyWhatTheLookupCannotAnswer) {
  int mishandled = 0;
  char32_t first = 0, last = 0;
  int whitespace = 0;
  for (char32_t c = 0; c <= 0x10FFFF; ++c) {
    if (toml_text::mishandled(c)) {
      if (mishandled++ == 0) first = c;
      last = c;
    } else if (toml::impl::is_non_ascii_horizontal_whitespace(c)) {
      ++whitespace;
    }
  }
  EXPECT_EQ(mishandled, 3019);
  EXPECT_EQ(first, U'\u00A1');
  EXPECT_EQ(last, U'\uFEFE');
  EXPECT_EQ(whitespace, 20);  // U+00A0, U+1680, U+180E, U+2000..U+200B, U+202F, U+205F, U+2060, U+3000, U+FEFF
  EXPECT_TRUE(toml_text::mishandled(U'\u00E9'));
  EXPECT_TRUE(toml_text::mishandled(U'\u3001'));
  EXPECT_TRUE(toml_text::mishandled(U'\u2C5E'));
  EXPECT_FALSE(toml_text::mishandled(U'\u2C5D'));
  EXPECT_TRUE(toml_text::mishandled(U'\u3057'));
  EXPECT_FALSE(toml_text::mishandled(U'\u3058'));
  EXPECT_TRUE(toml_text::mishandled(U'\uFB26'));
  EXPECT_FALSE(toml_text::mishandled(U'\uFB25'));
}

TEST(JobTextGuard, NonAsciiInStringsCommentsAndKeysComesBackUnchanged) {
  toml::table t;
  const std::string text =
      "# 30\u00B0 rotation, caf\u00E9\n"
      "name = \"caf\u00E9 \u3001\"\n"
      "lit = 'lit\u00E9ral'\n"
      "ml = '''\n\uFB01\uFEFE\n'''\n"
      "mb = \"\"\"\n\u00E9 \u00B0\\\n   \u00A7\"\"\" # \u00E9\n"
      "\"cl\u00E9\" = 1\n"
      "[\"t\u00E9\".\"\u0499\"]\n"
      "k = [\"\u00E9\", {\"\u00E9\" = \"\u00E8\"}]\n";
  ASSERT_EQ(parsed(text, &t), "ok");
  EXPECT_EQ(t["name"].value_or(std::string()), "caf\u00E9 \u3001");
  EXPECT_EQ(t["lit"].value_or(std::string()), "lit\u00E9ral");
  EXPECT_EQ(t["ml"].value_or(std::string()), "\uFB01\uFEFE\n");
  EXPECT_EQ(t["mb"].value_or(std::string()), "\u00E9 \u00B0\u00A7");  // the line-ending backslash trims
  EXPECT_EQ(t["cl\u00E9"].value_or(0), 1);
  ASSERT_NE(t.get("cl\u00E9"), nullptr);
  EXPECT_EQ(t.get("cl\u00E9")->source().begin.line, 10U);  // moved under its restored key, source kept
  EXPECT_EQ(t["t\u00E9"]["\u0499"]["k"][0].value_or(std::string()), "\u00E9");
  EXPECT_EQ(t["t\u00E9"]["\u0499"]["k"][1]["\u00E9"].value_or(std::string()), "\u00E8");
  EXPECT_EQ(t.size(), 6U);
  // Every code point of the BMP from U+00A0 on, in one string and one comment.
  std::string all;
  for (char32_t c = 0xA0; c <= 0xFFFF; ++c) {
    if (c < 0xD800 || c > 0xDFFF) all += utf8(c);
  }
  ASSERT_EQ(parsed("s = '" + all + "' # " + all + "\n", &t), "ok");
  EXPECT_EQ(t["s"].value_or(std::string()), all);
}

// Where toml++ reads one of them as code (outside strings, inside a bare value it scans ahead,
// after a line-ending backslash), it now sees a character it classifies correctly: a syntax
// error, or, after the backslash, the string's content.
TEST(JobTextGuard, MishandledOutsideStringsIsASyntaxErrorNotUndefinedBehaviour) {
  for (char32_t c = 0; c <= 0xFFFF; ++c) {
    if (!toml_text::mishandled(c)) continue;
    const std::string ch = utf8(c);
    EXPECT_NE(parsed("x = " + ch + "\n"), "ok");
    EXPECT_NE(parsed("x = 1" + ch + "\n"), "ok");
    EXPECT_NE(parsed("x = [[1'" + ch + "'\n"), "ok");  // the form of the fuzzer's second finding
    EXPECT_NE(parsed(ch + " = 1\n"), "ok");
    EXPECT_NE(parsed("[t." + ch + "]\n"), "ok");
    toml::table t;
    ASSERT_EQ(parsed("s = \"\"\"\\\n" + ch + "\"\"\"\n", &t), "ok");
    EXPECT_EQ(t["s"].value_or(std::string()), ch);
  }
  for (const std::string text : {"x = 1\u00E9\n", "k\u00E9y = 1\n", "x = [[1'\u00E9'\n"}) {
    const std::string message = parsed(text);
    EXPECT_EQ(message.find("\xF3\xB0"), std::string::npos) << message;  // no placeholder shown
  }
  EXPECT_NE(parsed("k\u00E9y = 1\n").find(" at 1:2"), std::string::npos) << parsed("k\u00E9y = 1\n");
}

TEST(JobTextGuard, BytesThatAreNotUtf8AndReservedCodePointsAreRefused) {
  EXPECT_EQ(fault("a = 1 # \xC3"), "bytes that are not UTF-8 (0xC3) at line 1, column 9");
  EXPECT_EQ(fault("a = '\xC0\xAF'"), "bytes that are not UTF-8 (0xC0) at line 1, column 6");          // overlong '/'
  EXPECT_EQ(fault("a = '\xED\xA0\x80'"), "bytes that are not UTF-8 (0xED) at line 1, column 6");      // a surrogate
  EXPECT_EQ(fault("a = '\xF4\x90\x80\x80'"), "bytes that are not UTF-8 (0xF4) at line 1, column 6");  // > U+10FFFF
  EXPECT_EQ(fault("a = '\xFF'"), "bytes that are not UTF-8 (0xFF) at line 1, column 6");
  EXPECT_EQ(fault("\u00E9 = 1\na = '" + utf8(0xF00E9) + "'"),
            "a private-use character U+F00E9 (U+F0000..U+FFFFF are reserved by pkmx's TOML reader; write it as a "
            "\\U escape) at line 2, column 6");
  EXPECT_EQ(fault("a = '\xF0\x9F\x98\x80'"), "none");  // U+1F600, four bytes
  EXPECT_EQ(fault("a = '" + utf8(0x10FFFD) + "'"), "none");
  EXPECT_EQ(fault("# caf\u00E9 \u3001\nk\u00E9y = 1\n"), "none");  // toml++ judges these now
  EXPECT_EQ(fault(""), "none");
}

TEST(JobTextGuard, EveryJobInTheRepositoryPasses) {
  for (const auto& dir : {std::filesystem::path(PKMX_SOURCE_DIR) / "jobs", std::filesystem::path(PKMX_SOURCE_DIR) / "tests"}) {
    for (const auto& entry : std::filesystem::recursive_directory_iterator(dir)) {
      if (entry.path().extension() != ".toml") continue;
      std::ifstream in(entry.path(), std::ios::binary);
      std::ostringstream text;
      text << in.rdbuf();
      EXPECT_EQ(fault(text.str()), "none") << entry.path();
    }
  }
}

// The fuzzer's first finding (U+0322 where a value should start) is now toml++'s syntax error,
// with the usual one-line message.
TEST(JobTextGuard, ParseJobRefusesTheFuzzFinding) {
  const std::filesystem::path finding =
      std::filesystem::path(PKMX_SOURCE_DIR) / "tests/fuzz/regressions/job/tomlplusplus-unreachable-whitespace";
  std::ifstream in(finding, std::ios::binary);
  ASSERT_TRUE(in) << finding;
  std::ostringstream text;
  text << in.rdbuf();
  try {
    parse_job(text.str(), "finding.toml");
    ADD_FAILURE() << "no JobError thrown";
  } catch (const JobError& e) {
    EXPECT_STREQ(e.what(),
                 "finding.toml: expected valid TOML, got a syntax error at line 31, column 11: Error while parsing "
                 "value: could not determine value type");
  }
}

TEST(JobTextGuard, JobTextsBeyond16MiBAreRefused) {
  const std::string text = "# " + std::string(16u << 20, 'x') + "\n";
  try {
    parse_job(text, "big.toml");
    ADD_FAILURE() << "no JobError thrown";
  } catch (const JobError& e) {
    EXPECT_STREQ(e.what(), ("big.toml: expected a job file of at most 16 MiB, got " + std::to_string(text.size()) +
                            " bytes").c_str());
  }
}

// Every input that ever made the job fuzz target fail (tests/fuzz/regressions/job/), replayed
// here too, so the sanitizer build (scripts/test-sanitize, GCC) checks them as well as the fuzz
// build (scripts/fuzz, clang): each must end in a Job or a one-line JobError naming the file.
TEST(JobFuzzRegressions, EveryInputEndsInAJobOrAOneLineError) {
  const std::filesystem::path dir = std::filesystem::path(PKMX_SOURCE_DIR) / "tests/fuzz/regressions/job";
  int replayed = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    std::ifstream in(entry.path(), std::ios::binary);
    std::ostringstream text;
    text << in.rdbuf();
    try {
      (void)parse_job(text.str(), "fuzz.toml");
    } catch (const JobError& e) {
      const std::string what = e.what();
      EXPECT_EQ(what.rfind("fuzz.toml: ", 0), 0U) << entry.path() << ": " << what;
      EXPECT_EQ(what.find('\n'), std::string::npos) << entry.path() << ": " << what;
    }
    ++replayed;
  }
  EXPECT_GE(replayed, 1);
}

}  // namespace
}  // namespace pkmx
