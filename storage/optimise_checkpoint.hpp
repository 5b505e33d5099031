#pragma once
/// @file optimise_checkpoint.hpp
/// Durable progress of a `pkmx optimise` run, for --resume after a kill, a preemption or a
/// requeue (docs/cluster.md).
///
/// An append-only log next to the output (OUT.h5.ckpt): a header naming the job (hash) and the
/// shard, then one record per generation of each restart of each search stage — the stage's name
/// ("STUDY/offline", "STUDY/online", "STUDY/codesign"), the restart, and the trace rows that
/// generation evaluated — and one per finished SLSQP start of the online search ("STUDY/online-nlp",
/// an opaque blob), each closed by a CRC-32. A kill at any moment leaves a valid prefix plus
/// at most one torn record, which reading discards.
///
/// Resuming replays, it does not restore: the searches run again from their seeds, and every
/// evaluation whose point is in the log bit for bit takes the logged row instead of evaluating
/// (opt::DriverSettings::replay). The algorithms' own work is cheap; the evaluations are what
/// costs (an online co-design evaluation runs a whole SLSQP solve). So a resumed run retraces the
/// killed one's steps without their cost and ends with the file an uninterrupted run writes.

#include <cstdint>
#include <filesystem>
#include <map>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "optimise/problem.hpp"

namespace pkmx {

class OptimiseCheckpoint {
 public:
  /// Opens the log at `path` for the job with hash job_hash and shard ("" or "K/N"). With
  /// resume, an existing log's valid records are kept for replay and new records are appended
  /// after them; a log of another job or shard throws std::invalid_argument naming both. Without
  /// resume (or with no log) a new log is written. Throws std::runtime_error when the file
  /// cannot be written.
  OptimiseCheckpoint(std::filesystem::path path, const std::string& job_hash, const std::string& shard, bool resume);
  ~OptimiseCheckpoint();
  OptimiseCheckpoint(const OptimiseCheckpoint&) = delete;
  OptimiseCheckpoint& operator=(const OptimiseCheckpoint&) = delete;

  /// The rows logged for (stage, restart), in order, as a trace of `info`'s shape (nullptr when
  /// none, or when their shape is another's).
  const opt::Trace* rows(const std::string& stage, int restart, const opt::ProblemInfo& info);
  /// Appends rows [first, first + n) of `trace` as one record of (stage, restart). Thread-safe.
  /// Synced to disk at most once a second (and by sync()).
  void append(const std::string& stage, int restart, const opt::Trace& trace, std::size_t first, std::size_t n);
  /// A finished unit of work that is not a generation (an SLSQP start of the online search) as
  /// one opaque record: bytes the caller encodes and decodes. Thread-safe.
  void append_blob(const std::string& stage, int id, const std::vector<unsigned char>& bytes);
  /// The bytes logged for (stage, id), nullptr when none.
  const std::vector<unsigned char>* blob(const std::string& stage, int id) const;
  /// Flushes and fsyncs now.
  void sync();
  /// Closes and deletes the log (after the output was committed).
  void remove();
  /// Rows read from the log at opening (0 for a new log).
  std::uint64_t replayable_rows() const { return replayable_; }

 private:
  struct Rows {
    std::uint32_t dim = 0, objectives = 0, extras = 0;
    std::vector<double> x, f, extra, violation;
    std::vector<std::int32_t> status, generation, restart;
    std::size_t size() const { return violation.size(); }
  };
  void read(const std::string& job_hash, const std::string& shard);
  void write_record(const std::vector<unsigned char>& payload);

  std::filesystem::path path_;
  int fd_ = -1;
  std::mutex mutex_;
  std::map<std::pair<std::string, int>, Rows> logged_;
  std::map<std::pair<std::string, int>, opt::Trace> traces_;
  std::map<std::pair<std::string, int>, std::vector<unsigned char>> blobs_;
  std::uint64_t valid_ = 0, replayable_ = 0;
  double last_sync_ = 0.0;
};

}  // namespace pkmx
