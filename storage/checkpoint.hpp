#pragma once
/// @file checkpoint.hpp
/// Durable progress of an explore run, for --resume after a kill, a preemption or a requeue.
///
/// An append-only log next to the output (OUT.h5.ckpt): a header naming the job (hash), the
/// shard and the block size, then one record per completed block — study, first index, the
/// block's metrics — each closed by a CRC-32. Records are appended in index order by the serial
/// writer stage and fsync'd at most once a second and always when the run stops, so a kill at
/// any moment leaves a valid prefix plus at most one torn record, which reading discards. The
/// HDF5 file itself is never trusted after a crash: a resumed run writes it anew from the log.

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <future>
#include <optional>
#include <string>
#include <vector>

#include "engine/explore.hpp"

namespace pkmx {

struct CheckpointHeader {
  std::string job_hash;
  std::uint64_t shard_k = 0, shard_n = 1;  ///< 0-based shard of n
  std::uint64_t block_size = 0;
};

/// Appends blocks to a checkpoint log.
class CheckpointWriter {
 public:
  /// Creates (truncates) the log and writes the header, or, with resume_at set, opens an
  /// existing log and truncates it to resume_at bytes (the end of its valid prefix). The
  /// fsync that follows runs on a helper thread (it waits for the disk, 1-3 ms on a VM, and the
  /// caller is the engine's writer stage); records may be appended meanwhile, and sync(),
  /// remove() and the destructor wait for it first (sync() reports its failure).
  CheckpointWriter(std::filesystem::path path, const CheckpointHeader& header,
                   std::optional<std::uint64_t> resume_at = std::nullopt);
  ~CheckpointWriter();
  CheckpointWriter(const CheckpointWriter&) = delete;
  CheckpointWriter& operator=(const CheckpointWriter&) = delete;

  void append(const ResultBlock& block);
  /// Flushes and fsyncs now.
  void sync();
  /// Closes and deletes the log (after the output was committed).
  void remove();

 private:
  void wait_first_sync(bool report);

  std::filesystem::path path_;
  int fd_ = -1;
  std::future<int> first_sync_;  // errno of the opening fsync, 0 when it succeeded
  std::vector<unsigned char> buf_;
  double last_sync_ = 0.0;
};

/// Reads the valid prefix of a checkpoint log.
class CheckpointReader {
 public:
  /// Throws std::runtime_error naming the file when the header is unreadable.
  explicit CheckpointReader(const std::filesystem::path& path);
  const CheckpointHeader& header() const { return header_; }
  /// The next valid block of `study` (metrics only), or false when the next record belongs to
  /// a later study or the valid prefix ends.
  bool next(int study, ResultBlock& block);
  /// Bytes of the valid prefix read so far (where appending resumes).
  std::uint64_t valid_bytes() const { return valid_; }
  std::uint64_t blocks_read() const { return blocks_; }

 private:
  bool read_record();
  std::vector<unsigned char> data_;
  CheckpointHeader header_;
  std::size_t pos_ = 0;
  std::uint64_t valid_ = 0, blocks_ = 0;
  std::optional<ResultBlock> pending_;
  bool ended_ = false;
};

/// CRC-32 (IEEE 802.3, as zlib's crc32).
std::uint32_t crc32(const unsigned char* data, std::size_t size, std::uint32_t crc = 0);

}  // namespace pkmx
