#include <cstdint>
#include <cstdio>

#include "job/job.hpp"

namespace pkmx {

std::string job_hash(const std::string& text) {
  // FNV-1a, 64 bit: identifies a job text across shards and checkpoints (not a security hash).
  std::uint64_t h = 1469598103934665603ULL;
  for (const unsigned char c : text) {
    h ^= c;
    h *= 1099511628211ULL;
  }
  char buf[32];
  std::snprintf(buf, sizeof buf, "fnv1a64:%016llx", static_cast<unsigned long long>(h));
  return buf;
}

}  // namespace pkmx
