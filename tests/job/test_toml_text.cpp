// The guard in front of toml++ (toml_text::unsafe_text): what it refuses is exactly what reaches
// toml++ 3.3's is_non_ascii_horizontal_whitespace, whose lookup executes __builtin_unreachable()
// for most non-ASCII code points (docs/hardening.md); everything else passes through untouched.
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

TEST(JobTextGuard, NonAsciiInStringsAndCommentsPasses) {
  // U+00E9 (é), U+00B0 (°), U+3001 (、), U+FB01 (ﬁ): each in one of the lookup's broken ranges.
  EXPECT_EQ(fault("# 30\u00B0 rotation, caf\u00E9\nname = \"caf\u00E9 \u3001\"\n"), "none");
  EXPECT_EQ(fault("a = 'lit\u00E9ral'\nb = '''\n\uFB01\n'''\n"), "none");
  EXPECT_EQ(fault("a = \"\"\"\n\u00E9 \u00B0\n\"\"\" # \u00E9\n"), "none");
  EXPECT_EQ(fault("\"cl\u00E9\" = 1\n"), "none");                  // a quoted key
  EXPECT_EQ(fault("a = \"\\\"\u00E9\"\n"), "none");                 // after an escaped quote
  EXPECT_EQ(fault("a = \"\"\"x\\\\\u00E9\"\"\"\n"), "none");        // after an escaped backslash
  EXPECT_EQ(fault("a = \"\"\"x\\\n  y\u00E9\"\"\"\n"), "none");     // after a line-ending backslash, not first
  EXPECT_EQ(fault("a = \"\"\"x\"\"\u00E9\"\"\"\n"), "none");        // two quotes inside
  EXPECT_EQ(fault("a = '''x''\u00E9'''\n"), "none");
  EXPECT_EQ(fault("\xEF\xBB\xBF" "a = 1\n"), "none");                   // a byte order mark, as toml++
  EXPECT_EQ(fault(""), "none");
}

TEST(JobTextGuard, NonAsciiOutsideStringsIsRefusedWithItsPosition) {
  EXPECT_EQ(fault("a = [\u00E9]\n"), "a non-ASCII character U+00E9 outside a string or comment at line 1, column 6");
  EXPECT_EQ(fault("x = 1\n\u3001 = 2\n"), "a non-ASCII character U+3001 outside a string or comment at line 2, column 1");
  EXPECT_EQ(fault("k\u00E9y = 1\n"), "a non-ASCII character U+00E9 outside a string or comment at line 1, column 2");
  EXPECT_EQ(fault("[t.\u00E9]\n"), "a non-ASCII character U+00E9 outside a string or comment at line 1, column 4");
  // Columns count characters, not bytes, as toml++'s do.
  EXPECT_EQ(fault("s = \"\u00E9\u00E9\" \uFB01\n"),
            "a non-ASCII character U+FB01 outside a string or comment at line 1, column 10");
  // Every string form ends where toml++ ends it: a line break ends the single-line ones, the
  // third to fifth quote of a run the multi-line ones.
  EXPECT_EQ(fault("s = 'x\n\u00E9\n").substr(0, 33), "a non-ASCII character U+00E9 outs");
  EXPECT_EQ(fault("s = \"x\\\n\u00E9\n").substr(0, 33), "a non-ASCII character U+00E9 outs");
  EXPECT_EQ(fault("s = \"\"\"x\"\"\"\" \u00E9\n"), "a non-ASCII character U+00E9 outside a string or comment at line 1, column 14");
  EXPECT_EQ(fault("s = \"\"\"x\"\"\"\"\" \u00E9\n"),
            "a non-ASCII character U+00E9 outside a string or comment at line 1, column 15");
  EXPECT_EQ(fault("s = '''x'''' \u00E9\n"), "a non-ASCII character U+00E9 outside a string or comment at line 1, column 14");
  EXPECT_EQ(fault("# c\u00E9\n\u00E9\n").substr(0, 33), "a non-ASCII character U+00E9 outs");
}

TEST(JobTextGuard, NonAsciiAfterABackslashInAMultiLineStringIsRefused) {
  // marzer/tomlplusplus#190's own example: a line-ending backslash, then U+00A7.
  EXPECT_EQ(fault("s = \"\"\"\\\n\u00A7\"\"\"\n"),
            "a non-ASCII character U+00A7 right after a backslash in a multi-line string (toml++ mishandles it; "
            "write it as a \\u escape) at line 2, column 1");
  EXPECT_NE(fault("s = \"\"\"\\  \n\n   \u00E9\"\"\"\n"), "none");
  EXPECT_NE(fault("s = \"\"\"\\\u00E9\"\"\"\n"), "none");
  // Single-line basic strings never ask toml++'s whitespace question after a backslash.
  EXPECT_EQ(fault("s = \"\\\u00E9\"\n"), "none");
  // Literal strings have no escapes.
  EXPECT_EQ(fault("s = '''\\\n\u00E9'''\n"), "none");
}

TEST(JobTextGuard, BytesThatAreNotUtf8AreRefused) {
  EXPECT_EQ(fault("a = 1 # \xC3"), "bytes that are not UTF-8 (0xC3) at line 1, column 9");
  EXPECT_EQ(fault("a = '\xC0\xAF'"), "bytes that are not UTF-8 (0xC0) at line 1, column 6");          // overlong '/'
  EXPECT_EQ(fault("a = '\xED\xA0\x80'"), "bytes that are not UTF-8 (0xED) at line 1, column 6");      // a surrogate
  EXPECT_EQ(fault("a = '\xF4\x90\x80\x80'"), "bytes that are not UTF-8 (0xF4) at line 1, column 6");  // > U+10FFFF
  EXPECT_EQ(fault("a = '\xFF'"), "bytes that are not UTF-8 (0xFF) at line 1, column 6");
  EXPECT_EQ(fault("a = '\xF0\x9F\x98\x80'"), "none");  // U+1F600, four bytes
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

// The job parser refuses such text before toml++ sees it, with the usual one-line message.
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
                 "finding.toml: expected valid TOML, got a non-ASCII character U+0322 outside a string or comment "
                 "at line 31, column 11");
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
