#include "storage/merge.hpp"

#include <algorithm>
#include <cstdio>
#include <map>
#include <sstream>

#include "storage/h5.hpp"
#include "storage/results.hpp"

namespace pkmx {
namespace {

struct Shard {
  std::filesystem::path path;
  h5::File file;
  std::string hash;
};

struct Piece {
  std::uint64_t begin, end;
  std::size_t shard;
};

std::string range_text(std::uint64_t a, std::uint64_t b) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "[%llu, %llu)", static_cast<unsigned long long>(a), static_cast<unsigned long long>(b));
  return buf;
}

// Reads rows [first, first + n) of a study group into metrics.
std::vector<DesignMetrics> read_metrics(const h5::Group& g, hsize_t first, hsize_t n) {
  std::vector<DesignMetrics> m(n);
  if (n == 0) return m;
  const auto status = g.open_dataset("status").read_rows<std::uint8_t>(first, n);
  const auto mode = g.open_dataset("mode").read_rows<std::uint8_t>(first, n);
  const auto modes = g.open_dataset("feasible_modes").read_rows<std::uint8_t>(first, n);
  const auto motor = g.open_dataset("peak_motor").read_rows<std::int8_t>(first, n);
  const auto fail = g.open_dataset("fail_sample").read_rows<std::int32_t>(first, n);
  const auto sample = g.open_dataset("peak_sample").read_rows<std::int32_t>(first, n);
  const auto peak = g.open_dataset("peak_torque").read_rows<double>(first, n);
  const auto peak3 = g.open_dataset("peak_torque_motor").read_rows<double>(first, n);
  const auto rms3 = g.open_dataset("rms_torque").read_rows<double>(first, n);
  const auto m1 = g.open_dataset("min_type1_margin").read_rows<double>(first, n);
  const auto m2 = g.open_dataset("min_type2_margin").read_rows<double>(first, n);
  for (std::size_t i = 0; i < n; ++i) {
    DesignMetrics& x = m[i];
    x.status = static_cast<DesignStatus>(status[i]);
    x.mode = mode[i];
    x.feasible_modes = modes[i];
    x.peak_motor = motor[i];
    x.fail_sample = fail[i];
    x.peak_sample = sample[i];
    x.peak_torque = peak[i];
    for (std::size_t c = 0; c < 3; ++c) {
      x.peak_torque_motor[c] = peak3[3 * i + c];
      x.rms_torque[c] = rms3[3 * i + c];
    }
    x.min_type1_margin = m1[i];
    x.min_type2_margin = m2[i];
  }
  return m;
}

// The detailed designs a shard stored in group `name` (best/ or selected/), with their series,
// fields and arcs.
std::vector<BestDesign> read_details(const h5::Group& g, const char* name, const StudyPlan& plan,
                                     std::uint64_t first_index) {
  std::vector<BestDesign> out;
  const h5::Group b = g.open_group(name);
  const auto index = b.open_dataset("index").read_all<std::int64_t>();
  const bool series = b.exists("tau");
  const bool fields = b.exists("det_Jp");
  for (std::size_t r = 0; r < index.size(); ++r) {
    BestDesign d;
    d.index = static_cast<std::uint64_t>(index[r]);
    d.point = plan.decode(d.index);
    d.metrics = read_metrics(g, d.index - first_index, 1).front();
    if (series) {
      const auto dims = b.open_dataset("tau").dims();
      const auto tau = b.open_dataset("tau").read_rows<double>(r, 1);
      const auto n = static_cast<std::size_t>(b.open_dataset("samples").read_rows<std::int32_t>(r, 1)[0]);
      (void)dims;
      for (std::size_t s = 0; s < n; ++s) d.series.tau.emplace_back(tau[3 * s], tau[3 * s + 1], tau[3 * s + 2]);
    }
    if (b.exists("arcs")) {
      const auto arcs = b.open_dataset("arcs").read_rows<double>(r, 1);
      const auto n = static_cast<std::size_t>(b.open_dataset("arc_count").read_rows<std::int32_t>(r, 1)[0]);
      d.arcs.assign(arcs.begin(), arcs.begin() + static_cast<std::ptrdiff_t>(5 * n));
      d.arcs_phi = b.open_dataset("arcs_phi").read_rows<double>(r, 1)[0];
    }
    if (fields) {
      d.field_det_Jp = b.open_dataset("det_Jp").read_rows<double>(r, 1);
      d.field_type1 = b.open_dataset("type1_margin").read_rows<double>(r, 1);
      d.field_type2 = b.open_dataset("type2_margin").read_rows<double>(r, 1);
    }
    out.push_back(std::move(d));
  }
  return out;
}

}  // namespace

void merge_shards(const std::vector<std::filesystem::path>& paths, const std::filesystem::path& out,
                  std::uint64_t chunk_rows, int deflate_level) {
  if (paths.empty()) throw MergeError("no shard files given");
  std::vector<Shard> shards;
  for (const auto& p : paths) {
    h5::File f = h5::File::open_read(p);
    const h5::Group root = f.root();
    if (!root.has_attribute("format") || root.read_attribute<std::string>("format") != kResultsFormat ||
        !root.has_attribute("job_hash")) {
      throw MergeError(p.string() + ": not a pkmx explore file");
    }
    const std::string hash = root.read_attribute<std::string>("job_hash");
    if (!shards.empty() && hash != shards.front().hash) {
      throw MergeError(p.string() + ": from another job (job_hash " + hash + ", but " + shards.front().path.string() +
                       " has " + shards.front().hash + ")");
    }
    shards.push_back({p, std::move(f), hash});
  }
  const h5::Group root0 = shards.front().file.root();
  const Job job = parse_job(root0.read_attribute<std::string>("job_text"), root0.read_attribute<std::string>("job_file"));

  // Every study's ranges must cover [0, count) exactly once.
  std::vector<std::vector<Piece>> pieces(job.studies.size());
  std::ostringstream problems;
  for (std::size_t s = 0; s < job.studies.size(); ++s) {
    const StudyPlan plan(job, static_cast<int>(s));
    for (std::size_t k = 0; k < shards.size(); ++k) {
      const h5::Group g = shards[k].file.root().open_group("studies").open_group(job.studies[s].name);
      pieces[s].push_back({static_cast<std::uint64_t>(g.read_attribute<std::int64_t>("index_begin")),
                           static_cast<std::uint64_t>(g.read_attribute<std::int64_t>("index_end")), k});
    }
    std::sort(pieces[s].begin(), pieces[s].end(), [](const Piece& a, const Piece& b) {
      return a.begin != b.begin ? a.begin < b.begin : a.end < b.end;
    });
    std::uint64_t covered = 0;
    for (const Piece& p : pieces[s]) {
      if (p.begin == p.end) continue;
      if (p.begin > covered) problems << "; study '" << job.studies[s].name << "': rows " << range_text(covered, p.begin) << " missing";
      if (p.begin < covered) {
        problems << "; study '" << job.studies[s].name << "': rows " << range_text(p.begin, std::min(covered, p.end))
                 << " in more than one shard (" << shards[p.shard].path.string() << " overlaps)";
      }
      covered = std::max(covered, p.end);
    }
    if (covered < plan.count()) {
      problems << "; study '" << job.studies[s].name << "': rows " << range_text(covered, plan.count()) << " missing";
    }
  }
  if (!problems.str().empty()) throw MergeError("the shards do not cover every design point exactly once: " + problems.str().substr(2));

  std::vector<StudyPlan> plans;
  for (std::size_t s = 0; s < job.studies.size(); ++s) plans.emplace_back(job, static_cast<int>(s));
  const std::vector<SampledTrajectory> trajectories = sample_trajectories(job);
  ResultsWriter writer(out, chunk_rows, deflate_level);
  writer.begin(job, plans, trajectories);
  for (std::size_t s = 0; s < job.studies.size(); ++s) {
    const StudyPlan& plan = plans[s];
    std::vector<BestDesign> candidates;
    StudyEnd done;
    // Extra metric columns as the shards recorded them (all shards of a job have the same).
    std::vector<ExtraColumn> extra;
    {
      const h5::Group g = shards[pieces[s].front().shard].file.root().open_group("studies").open_group(job.studies[s].name);
      for (const std::string& name : g.read_attribute<std::vector<std::string>>("extra_columns")) {
        const h5::Dataset ds = g.open_dataset(name);
        extra.push_back({name, ds.read_attribute<std::string>("units"), ds.read_attribute<std::string>("description")});
      }
    }
    for (const Piece& p : pieces[s]) {
      if (p.begin == p.end) continue;
      const h5::Group g = shards[p.shard].file.root().open_group("studies").open_group(job.studies[s].name);
      // Blocks on the same chunk-aligned boundaries a single run uses.
      for (std::uint64_t at = p.begin; at < p.end;) {
        const std::uint64_t end = std::min(p.end, (at / chunk_rows + 1) * chunk_rows);
        ResultBlock b;
        b.study = static_cast<int>(s);
        b.begin = at;
        b.metrics = read_metrics(g, at - p.begin, end - at);
        for (std::uint64_t i = at; i < end; ++i) b.points.push_back(plan.decode(i));
        for (const DesignMetrics& m : b.metrics) done.feasible += m.feasible() ? 1 : 0;
        if (!extra.empty()) {
          b.extra_columns = &extra;
          b.extra.resize(b.metrics.size() * extra.size());
          for (std::size_t c = 0; c < extra.size(); ++c) {
            const auto col = g.open_dataset(extra[c].name).read_rows<double>(at - p.begin, end - at);
            for (std::size_t j = 0; j < col.size(); ++j) b.extra[j * extra.size() + c] = col[j];
          }
        }
        writer.write(b);
        at = end;
      }
      for (BestDesign& d : read_details(g, "best", plan, p.begin)) candidates.push_back(std::move(d));
      // Shards come in index order, so their selected designs do too.
      for (BestDesign& d : read_details(g, "selected", plan, p.begin)) done.selected.push_back(std::move(d));
    }
    std::stable_sort(candidates.begin(), candidates.end(), [](const BestDesign& a, const BestDesign& b) {
      return a.metrics.peak_torque != b.metrics.peak_torque ? a.metrics.peak_torque < b.metrics.peak_torque
                                                            : a.index < b.index;
    });
    if (candidates.size() > static_cast<std::size_t>(job.output.best_k)) candidates.resize(static_cast<std::size_t>(job.output.best_k));
    done.best = std::move(candidates);
    writer.end_study(plan, done);
  }
  writer.finish();
  writer.commit();
}

}  // namespace pkmx
