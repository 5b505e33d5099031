#pragma once
/// @file results.hpp
/// The explore output file (layout: docs/hdf5-layout.md): a ResultSink that streams blocks into
/// chunked, compressed HDF5 datasets through an AtomicFile (OUT.h5.partial renamed to OUT.h5 on
/// success), and the reader behind `pkmx summary`.

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "engine/explore.hpp"

namespace pkmx {

inline constexpr const char* kResultsFormat = "pkmx-explore";
inline constexpr std::int64_t kResultsFormatVersion = 1;

/// Writes one explore run. commit() makes OUT.h5 appear; destroying it uncommitted leaves none.
/// The constructor takes OUT.h5.partial (a missing or unwritable folder, or another run writing
/// OUT.h5, fails there); begin() creates the HDF5 file in it, so that HDF5's initialisation and
/// the file's creation can run beside the first evaluations (explore calls begin from a task).
class ResultsWriter : public ResultSink {
 public:
  /// deflate_level 0..9 (0: no compression). ranges: per study the rows this file holds
  /// (a shard); empty = every design point. shard: "K/N" for a shard file, "" otherwise.
  ResultsWriter(std::filesystem::path out, std::uint64_t chunk_rows, int deflate_level = 1,
                std::vector<IndexRange> ranges = {}, std::string shard = "");
  ~ResultsWriter() override;

  void begin(const Job& job, const std::vector<StudyPlan>& plans,
             const std::vector<SampledTrajectory>& trajectories) override;
  void write(const ResultBlock& block) override;
  void end_study(const StudyPlan& plan, const StudyEnd& end) override;
  void finish() override;
  /// Closes, fsyncs and renames the partial file into place. Call after finish().
  void commit();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The best feasible design of a study as read back from a results file.
struct StudySummary {
  std::string name;
  std::uint64_t total_count = 0;
  std::uint64_t feasible_count = 0;
  std::optional<std::uint64_t> best_index;  ///< none when no design is feasible
  std::array<double, 3> offsets{};
  std::array<double, 3> crank_length{}, coupler_length{};
  double platform_radius = 0.0;
  std::string trajectory;
  std::string mode;
  double max_torque = 0.0;  ///< peak |tau| of the best design, N m
  std::array<double, 3> peak_torque_motor{};
  double min_type1_margin = 0.0, min_type2_margin = 0.0;
  std::optional<double> reference_max_torque;
  std::vector<std::uint64_t> status_counts;  ///< designs per DesignStatus code (the file's status_names)
  /// The best design's buildable measures (engine/buildable.hpp build_columns), name and value,
  /// in column order; empty when the study did not store them.
  std::vector<std::pair<std::string, double>> build;
};

/// Reads every study of a results file, in the job's order; the best design is recomputed from
/// the per-design datasets (lowest peak torque among feasible rows, ties: lowest index).
/// Every fault of the file (missing, not HDF5, damaged, not a pkmx explore file, inconsistent
/// datasets) throws h5::InputError naming it.
std::vector<StudySummary> read_summary(const std::filesystem::path& file);

namespace h5 {
class File;
}
/// The same, for a file already open (File::open_read or File::open_image).
std::vector<StudySummary> read_summary(const h5::File& file);

}  // namespace pkmx
