// libFuzzer target: the job-file parser (every section: [design], [[trajectory]], [[study]],
// [output], [machine], and whatever later sections parse_job reads). Any input must end in a
// Job or a JobError; anything else (a crash, another exception, a sanitizer report, a leak) is
// a finding. Run: scripts/fuzz (docs/hardening.md).
#include <cstddef>
#include <cstdint>
#include <string>

#include "job/job.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const pkmx::Job job = pkmx::parse_job(text, "fuzz.toml");
    static_cast<void>(job);
  } catch (const pkmx::JobError& e) {
    // The contract: one line naming the file.
    const std::string m = e.what();
    if (m.find('\n') != std::string::npos || m.rfind("fuzz.toml", 0) != 0) __builtin_trap();
  }
  return 0;
}
