#pragma once
/// @file merge.hpp
/// `pkmx merge`: shard files of one job (contiguous index ranges of every study) into the file a
/// single run of the job writes — the same datasets with the same values, best-k recomputed
/// across the shards.

#include <filesystem>
#include <stdexcept>
#include <vector>

namespace pkmx {

/// The shards do not fit together (foreign job, missing or overlapping ranges): the message
/// names the files and ranges. The CLI exits with code 2.
class MergeError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

void merge_shards(const std::vector<std::filesystem::path>& shards, const std::filesystem::path& out,
                  std::uint64_t chunk_rows = 4096, int deflate_level = 1);

}  // namespace pkmx
