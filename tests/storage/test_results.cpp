// The results writer (storage/results.cpp) against the order in which the engine hands it a
// study's end: the engine ends study s while study s + 1 runs (end_study(s) after the blocks of
// s + 1); a sink that gets end_study(s) right after the last block of s (the order of earlier
// engines) must make the same file: every dataset's values, bit for bit, the same members in
// the same creation order, the same study attributes.
#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "engine/explore.hpp"
#include "engine/sweep.hpp"
#include "job/job.hpp"
#include "storage/checkpoint.hpp"
#include "storage/h5.hpp"
#include "storage/results.hpp"

namespace pkmx {
namespace {

namespace fs = std::filesystem;

// Forwards to a writer in the study-by-study order: blocks of a study whose predecessor has not
// ended yet are held back until it has.
class InOrderSink : public ResultSink {
 public:
  explicit InOrderSink(ResultSink& to) : to_(to) {}
  void begin(const Job& job, const std::vector<StudyPlan>& plans, const std::vector<SampledTrajectory>& t) override {
    to_.begin(job, plans, t);
  }
  void write(const ResultBlock& b) override {
    if (b.study == open_) {
      to_.write(b);
    } else {
      held_.push_back(b);
      ++reordered;
    }
  }
  void end_study(const StudyPlan& plan, const StudyEnd& end) override {
    EXPECT_EQ(plan.study_index(), open_) << "studies end in order";
    to_.end_study(plan, end);
    open_ = plan.study_index() + 1;
    for (const ResultBlock& b : held_) {
      EXPECT_EQ(b.study, open_) << "held blocks belong to the next study";
      to_.write(b);
    }
    held_.clear();
  }
  void finish() override {
    EXPECT_TRUE(held_.empty());
    to_.finish();
  }
  int reordered = 0;

 private:
  ResultSink& to_;
  int open_ = 0;
  std::vector<ResultBlock> held_;
};

Job small_paper_job() {
  Job job = load_job(std::string(PKMX_SOURCE_DIR) + "/jobs/cobem2013.toml");
  job.studies.resize(3);  // 1, 11 and 121 design points, all 8 modes
  job.output.field_resolution = 15;
  job.output.best_k = 2;
  job.studies[1].detail_indices = {0, 4, 10};  // a `selected` group too
  return job;
}

void expect_same_dataset(const h5::Group& a, const h5::Group& b, const std::string& name, const std::string& where) {
  const std::vector<double> x = a.open_dataset(name).read_all<double>();
  const std::vector<double> y = b.open_dataset(name).read_all<double>();
  ASSERT_EQ(x.size(), y.size()) << where << name;
  // memcmp's pointers must be valid even for 0 bytes (an empty dataset's vectors hold none).
  if (!x.empty()) {
    EXPECT_EQ(std::memcmp(x.data(), y.data(), x.size() * sizeof(double)), 0) << where << name;
  }
}

void expect_same_group(const h5::Group& a, const h5::Group& b, const std::string& where, int& datasets) {
  const std::vector<std::string> members = a.children();
  ASSERT_EQ(members, b.children()) << where;
  for (const std::string& m : members) {
    if (m == "axes" || m == "best" || m == "selected") {
      expect_same_group(a.open_group(m), b.open_group(m), where + m + "/", datasets);
    } else {
      expect_same_dataset(a, b, m, where);
      ++datasets;
    }
  }
}

TEST(ResultsWriter, StudyEndAfterTheNextStudysBlocksGivesTheSameFile) {
  const fs::path dir = fs::temp_directory_path() / ("pkmx_results_order_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const Job job = small_paper_job();
  ExploreOptions options;
  options.block_size = 16;  // several blocks per study
  {
    ResultsWriter writer(dir / "engine.h5", 16);
    explore(job, writer, options);
    writer.commit();
  }
  int reordered = 0;
  {
    ResultsWriter writer(dir / "in_order.h5", 16);
    InOrderSink sink(writer);
    explore(job, sink, options);
    writer.commit();
    reordered = sink.reordered;
  }
  EXPECT_GT(reordered, 0) << "the engine no longer ends a study after the next one's blocks";
  const h5::File a = h5::File::open_read(dir / "engine.h5");
  const h5::File b = h5::File::open_read(dir / "in_order.h5");
  const h5::Group sa = a.root().open_group("studies"), sb = b.root().open_group("studies");
  const std::vector<std::string> studies = sa.children();
  ASSERT_EQ(studies, sb.children());
  ASSERT_EQ(studies.size(), 3u);
  int datasets = 0;
  for (const std::string& s : studies) {
    const h5::Group ga = sa.open_group(s), gb = sb.open_group(s);
    EXPECT_EQ(ga.read_attribute<std::int64_t>("feasible_count"), gb.read_attribute<std::int64_t>("feasible_count"));
    EXPECT_EQ(ga.read_attribute<std::int64_t>("best_index"), gb.read_attribute<std::int64_t>("best_index"));
    expect_same_group(ga, gb, s + "/", datasets);
  }
  EXPECT_TRUE(sa.open_group(studies[1]).open_group("selected").exists("det_Jp"));
  EXPECT_GT(datasets, 60);
  fs::remove_all(dir);
}

// The checkpoints' CRC is CRC-32 (IEEE 802.3, zlib's): the standard check value, and pieces
// chained give the whole's.
TEST(Checkpoint, Crc32IsTheStandardOneAndChains) {
  const std::string s = "123456789";
  const auto* p = reinterpret_cast<const unsigned char*>(s.data());
  EXPECT_EQ(crc32(p, s.size()), 0xCBF43926U);
  EXPECT_EQ(crc32(p + 4, s.size() - 4, crc32(p, 4)), 0xCBF43926U);
  EXPECT_EQ(crc32(p, 0), 0U);
}

}  // namespace
}  // namespace pkmx
