#include "storage/results.hpp"

#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/task_group.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <deque>
#include <exception>
#include <map>
#include <memory>
#include <stdexcept>
#include <thread>
#include <utility>
#include <vector>

#include "pkmx/version.hpp"
#include "engine/buildable.hpp"
#include "storage/h5.hpp"

namespace pkmx {
namespace {

enum class Kind { f64, i32, u8, i8 };

// Every per-design dataset: one row per design point, in index order (docs/hdf5-layout.md).
struct ColumnSpec {
  const char* name;
  Kind kind;
  int width;  // 1, or 3 for per-leg / per-motor values (N x 3)
  const char* units;
  const char* description;
};

constexpr ColumnSpec kColumns[] = {
    {"trajectory", Kind::i32, 1, "1", "index into /trajectories (attribute 'names' of /trajectories)"},
    {"platform_radius", Kind::f64, 1, "m", "platform circumradius; NaN when the design's joints were used"},
    {"crank_length", Kind::f64, 3, "m", "l1 per leg"},
    {"coupler_length", Kind::f64, 3, "m", "l2 per leg"},
    {"offsets", Kind::f64, 3, "m", "linear-axis offsets s_i"},
    {"status", Kind::u8, 1, "1", "DesignStatus code, names in the file attribute 'status_names'"},
    {"feasible", Kind::u8, 1, "1", "1 when status == 0"},
    {"fail_sample", Kind::i32, 1, "1", "first sample where the status's condition holds; -1 if feasible"},
    {"mode", Kind::u8, 1, "1", "kept working mode code, names in the file attribute 'mode_names'"},
    {"feasible_modes", Kind::u8, 1, "1", "number of candidate modes that were feasible"},
    {"peak_torque", Kind::f64, 1, "N m", "max |tau| over motors and samples (NaN if not evaluable)"},
    {"peak_motor", Kind::i8, 1, "1", "motor (0-based) of the peak; -1 if not evaluable"},
    {"peak_sample", Kind::i32, 1, "1", "sample of the peak; -1 if not evaluable"},
    {"peak_torque_motor", Kind::f64, 3, "N m", "max |tau_i| per motor"},
    {"rms_torque", Kind::f64, 3, "N m", "root mean square of tau_i over the samples"},
    {"min_type1_margin", Kind::f64, 1, "1", "min over samples of min_i |sin(alpha_i - theta_i)|"},
    {"min_type2_margin", Kind::f64, 1, "1", "min over samples of |det N| / prod |N_i|"},
};

// Every status when some study checks the buildable limits; else the per-sample ones only, as
// files were before those limits existed (bit for bit).
std::vector<std::string> status_names(bool buildable) {
  std::vector<std::string> n;
  const int count = buildable ? kAllDesignStatusCount : kDesignStatusCount;
  for (int s = 0; s < count; ++s) n.emplace_back(to_string(static_cast<DesignStatus>(s)));
  return n;
}

std::vector<std::string> mode_names() {
  std::vector<std::string> n;
  for (const WorkingMode m : all_working_modes()) n.push_back(m.to_string());
  return n;
}

std::vector<std::int64_t> as_int64(const std::vector<int>& v, int add = 0) {
  std::vector<std::int64_t> out;
  for (const int x : v) out.push_back(x + add);
  return out;
}

std::size_t element_size(Kind k) {
  switch (k) {
    case Kind::f64: return 8;
    case Kind::i32: return 4;
    case Kind::u8:
    case Kind::i8: break;
  }
  return 1;
}

// Bytes whose resize leaves them uninitialised: a chunk's raw bytes are all written (fill rows,
// then the rows delivered), so zeroing them first was a pass over every chunk for nothing.
template <class T>
struct DefaultInit : std::allocator<T> {
  template <class U>
  struct rebind {
    using other = DefaultInit<U>;
  };
  using std::allocator<T>::allocator;
  template <class U>
  void construct(U* p) noexcept {
    ::new (static_cast<void*>(p)) U;
  }
  template <class U, class... A>
  void construct(U* p, A&&... a) {
    ::new (static_cast<void*>(p)) U(std::forward<A>(a)...);
  }
};
using RawBytes = std::vector<unsigned char, DefaultInit<unsigned char>>;

// One chunk of every per-design dataset of a study, assembled here from the blocks that cover
// it, then encoded column by column (shuffle + deflate, as the datasets' filters would) off the
// serial writer and stored with H5Dwrite_chunk. Whoever encodes a column first claims it
// (`next`): the tasks started when the chunk is complete, or the writer itself while it waits
// for the chunk at a study's end. The bytes do not depend on who encodes them.
struct StagedChunk {
  hsize_t index = 0;   // chunk number; its first row is index * chunk rows
  hsize_t rows = 0;    // rows of the dataset in it (fewer in the edge chunk)
  hsize_t filled = 0;  // rows delivered so far
  int level = 0;       // deflate level
  std::vector<std::size_t> element_size;            // per column
  std::vector<RawBytes> raw;                        // per column, the whole chunk, fill-padded
  std::vector<std::vector<unsigned char>> encoded;  // per column, the stored bytes
  std::vector<std::exception_ptr> error;            // per column, a failed encoding
  std::unique_ptr<std::atomic<bool>[]> done;        // per column: encoded (or failed)
  std::atomic<std::size_t> next{0};                 // the first column nobody has claimed
  std::size_t stored = 0;                           // columns stored so far (the writer's)

  std::size_t columns() const { return raw.size(); }

  // Claims the next unclaimed column and encodes it; false when every column is claimed.
  bool encode_next() {
    const std::size_t c = next.fetch_add(1, std::memory_order_relaxed);
    if (c >= columns()) return false;
    try {
      h5::encode_shuffle_deflate(raw[c].data(), raw[c].size(), element_size[c], level, encoded[c]);
      RawBytes().swap(raw[c]);
    } catch (...) {
      error[c] = std::current_exception();
    }
    done[c].store(true, std::memory_order_release);
    return true;
  }
};

// A per-design dataset as the staging sees it.
struct StagedColumn {
  std::string name;
  std::size_t element_size = 0;
  std::size_t row_bytes = 0;
  std::vector<unsigned char> fill_row;  // one row of the fill value
};

}  // namespace

struct ResultsWriter::Impl {
  h5::AtomicFile file;
  std::uint64_t chunk_rows;
  int deflate;
  const Job* job = nullptr;
  const std::vector<SampledTrajectory>* trajectories = nullptr;
  std::optional<h5::Group> study;  // the study whose blocks arrive now (index `current`)
  int current = -1;
  std::map<std::string, h5::Dataset> columns;
  // Studies whose blocks are all written and columns closed, waiting for their end_study (the
  // engine ends a study while the next one runs): their groups and extra-column counts.
  std::map<int, std::pair<h5::Group, std::size_t>> awaiting_end;
  std::vector<double> f64;
  std::vector<std::int32_t> i32;
  std::vector<std::uint8_t> u8;
  std::vector<std::int8_t> i8;

  std::vector<IndexRange> ranges;
  std::string shard;
  std::size_t extra_count = 0;

  // Direct chunk writes (deflate > 0, non-empty study): chunks are assembled in `open` as the
  // blocks arrive, encoded by `encoders` once complete, and stored in chunk order (then column
  // order) from `encoding`, whatever the thread count or the blocking: the same HDF5 calls in
  // the same order, hence the same file.
  bool direct = false;
  hsize_t chunk_len = 0;
  hsize_t study_rows = 0;
  std::vector<StagedColumn> staged;
  std::map<hsize_t, std::shared_ptr<StagedChunk>> open;
  std::deque<std::shared_ptr<StagedChunk>> encoding;  // complete, in chunk order; tasks share them
  oneapi::tbb::task_group encoders;

  Impl(std::filesystem::path out, std::uint64_t chunk, int level, std::vector<IndexRange> r, std::string k)
      : file(std::move(out), h5::AtomicFile::Deferred{}), chunk_rows(chunk), deflate(level), ranges(std::move(r)), shard(std::move(k)) {}

  IndexRange range(int index) const { return ranges.at(static_cast<std::size_t>(index)); }

  // The current study's blocks are all in: store its last chunks, close its per-design datasets
  // and keep its group for end_study.
  void close_columns() {
    if (!study) return;
    if (direct) drain(Drain::all);
    staged.clear();
    direct = false;
    columns.clear();
    awaiting_end.emplace(current, std::make_pair(std::move(*study), extra_count));
    study.reset();
    current = -1;
  }

  void stage_column(const std::string& name, std::size_t size, std::size_t width, Kind kind) {
    StagedColumn c;
    c.name = name;
    c.element_size = size;
    c.row_bytes = size * width;
    c.fill_row.resize(c.row_bytes);
    for (std::size_t i = 0; i < width; ++i) {
      unsigned char* at = c.fill_row.data() + i * size;
      switch (kind) {  // the datasets' fill values (h5::fill_value)
        case Kind::f64: { const double f = h5::fill_value<double>(); std::memcpy(at, &f, 8); break; }
        case Kind::i32: { const std::int32_t f = h5::fill_value<std::int32_t>(); std::memcpy(at, &f, 4); break; }
        case Kind::u8: { const std::uint8_t f = h5::fill_value<std::uint8_t>(); std::memcpy(at, &f, 1); break; }
        case Kind::i8: { const std::int8_t f = h5::fill_value<std::int8_t>(); std::memcpy(at, &f, 1); break; }
      }
    }
    staged.push_back(std::move(c));
  }

  template <class T, class Get>
  void put(const char* name, const ResultBlock& b, int width, std::vector<T>& buf, Get&& get) {
    const std::size_t n = b.points.size();
    buf.resize(n * static_cast<std::size_t>(width));
    for (std::size_t j = 0; j < n; ++j) get(b.points[j], b.metrics[j], &buf[j * static_cast<std::size_t>(width)]);
    store(name, b.begin - range(b.study).begin, n, buf.data());
  }

  // Rows [first, first + n) of one column, as contiguous native values.
  template <class T>
  void store(const std::string& name, hsize_t first, std::size_t n, const T* data) {
    if (!direct) {
      columns.at(name).write_rows(first, n, data);
      return;
    }
    const std::size_t col = column_index(name);
    const StagedColumn& c = staged[col];
    const auto* src = reinterpret_cast<const unsigned char*>(data);
    for (hsize_t row = first; row < first + n;) {
      StagedChunk& k = chunk(row / chunk_len);
      const hsize_t in = row - k.index * chunk_len;
      const hsize_t take = std::min<hsize_t>(first + n - row, k.rows - in);
      std::memcpy(k.raw[col].data() + in * c.row_bytes, src + (row - first) * c.row_bytes, take * c.row_bytes);
      row += take;
    }
  }

  std::size_t column_index(const std::string& name) const {
    for (std::size_t i = 0; i < staged.size(); ++i)
      if (staged[i].name == name) return i;
    throw std::logic_error("results writer: no column '" + name + "'");
  }

  StagedChunk& chunk(hsize_t index) {
    auto it = open.find(index);
    if (it != open.end()) return *it->second;
    auto k = std::make_shared<StagedChunk>();
    k->index = index;
    k->rows = std::min<hsize_t>(chunk_len, study_rows - index * chunk_len);
    k->level = deflate;
    k->raw.resize(staged.size());
    k->encoded.resize(staged.size());
    k->error.resize(staged.size());
    k->done = std::make_unique<std::atomic<bool>[]>(staged.size());
    for (std::size_t c = 0; c < staged.size(); ++c) {
      k->element_size.push_back(staged[c].element_size);
      // The fill row, then the filled part copied onto the rest (doubling): a few large copies
      // where a copy a row (1 to 24 bytes) took a call each.
      const std::size_t row_bytes = staged[c].row_bytes, total = chunk_len * row_bytes;
      k->raw[c].resize(total);
      unsigned char* raw = k->raw[c].data();
      if (total > 0) std::memcpy(raw, staged[c].fill_row.data(), row_bytes);
      for (std::size_t done = row_bytes; done < total;) {
        const std::size_t n = std::min(done, total - done);
        std::memcpy(raw + done, raw, n);
        done += n;
      }
    }
    return *open.emplace(index, std::move(k)).first->second;
  }

  // Counts the rows of a block delivered (every column staged); a chunk now complete gets one
  // encoding task per column (the columns' sizes differ, 1 to 24 bytes a row, so the threads
  // share a chunk's work evenly). Then stores what is encoded, in order.
  void delivered(hsize_t first, std::size_t n) {
    for (hsize_t row = first; row < first + n;) {
      StagedChunk& k = chunk(row / chunk_len);
      const hsize_t take = std::min<hsize_t>(first + n - row, k.index * chunk_len + k.rows - row);
      k.filled += take;
      row += take;
      if (k.filled == k.rows) {
        std::shared_ptr<StagedChunk> p = std::move(open.extract(k.index).mapped());
        for (std::size_t c = 0; c < p->columns(); ++c) encoders.run([p] { p->encode_next(); });
        encoding.push_back(std::move(p));
      }
    }
    drain();
  }

  // Stores the encoded columns at the front of the queue, in chunk order, then column order:
  // `ready`, those encoded by now; `complete`, every complete chunk's, encoding unclaimed
  // columns here meanwhile (a task that was not started yet then finds its column taken);
  // `all`, those, then the chunks still incomplete (rows never delivered, which read back as
  // the fill value), encoded here, in chunk order.
  enum class Drain { ready, complete, all };
  void drain(Drain mode = Drain::ready) {
    while (!encoding.empty()) {
      StagedChunk& k = *encoding.front();
      while (k.stored < k.columns() && k.done[k.stored].load(std::memory_order_acquire)) {
        const std::size_t c = k.stored;
        if (k.error[c]) std::rethrow_exception(k.error[c]);
        columns.at(staged[c].name).write_chunk(k.index * chunk_len, k.encoded[c].data(), k.encoded[c].size());
        std::vector<unsigned char>().swap(k.encoded[c]);
        ++k.stored;
      }
      if (k.stored == k.columns()) {
        encoding.pop_front();
        continue;
      }
      if (mode == Drain::ready) return;
      // The next column to store is being encoded elsewhere: encode another one meanwhile, or
      // wait (columns take well under a millisecond).
      bool helped = false;
      for (const auto& other : encoding) {
        if (other->encode_next()) {
          helped = true;
          break;
        }
      }
      if (!helped) std::this_thread::yield();
    }
    if (mode != Drain::all) return;
    std::vector<unsigned char> bytes;
    for (auto& [index, k] : open) {
      for (std::size_t c = 0; c < staged.size(); ++c) {
        h5::encode_shuffle_deflate(k->raw[c].data(), k->raw[c].size(), staged[c].element_size, deflate, bytes);
        columns.at(staged[c].name).write_chunk(index * chunk_len, bytes.data(), bytes.size());
      }
    }
    open.clear();
  }
};

ResultsWriter::ResultsWriter(std::filesystem::path out, std::uint64_t chunk_rows, int deflate_level,
                             std::vector<IndexRange> ranges, std::string shard)
    : impl_(std::make_unique<Impl>(std::move(out), chunk_rows, deflate_level, std::move(ranges), std::move(shard))) {}

ResultsWriter::~ResultsWriter() {
  // Encoding tasks read the staged chunks: let them end first (a failure no longer matters).
  try {
    impl_->encoders.wait();
  } catch (...) {
  }
  // Handles must close before the AtomicFile removes (or renames) the partial file.
  impl_->columns.clear();
  impl_->study.reset();
  impl_->awaiting_end.clear();
}

void ResultsWriter::begin(const Job& job, const std::vector<StudyPlan>& plans,
                          const std::vector<SampledTrajectory>& trajectories) {
  impl_->file.create();
  impl_->job = &job;
  impl_->trajectories = &trajectories;
  for (std::size_t s = impl_->ranges.size(); s < plans.size(); ++s) impl_->ranges.push_back({0, plans[s].count()});
  h5::Group root = impl_->file.file().root();
  root.write_attribute("format", std::string_view(kResultsFormat));
  root.write_attribute("format_version", kResultsFormatVersion);
  root.write_attribute("pkmx_version", std::string_view(kVersion));
  root.write_attribute("job_file", std::string_view(job.file.string()));
  root.write_attribute("job_text", std::string_view(job.text));
  root.write_attribute("job_hash", std::string_view(job_hash(job.text)));
  if (!impl_->shard.empty()) root.write_attribute("shard", std::string_view(impl_->shard));
  root.write_attribute("units", std::string_view("SI: m, rad, s, kg, N m; margins are unit-free in [0, 1]"));
  const bool buildable =
      std::any_of(job.studies.begin(), job.studies.end(), [](const StudySpec& s) { return s.buildable; });
  root.write_attribute("status_names", status_names(buildable));
  root.write_attribute("mode_names", mode_names());
  root.write_attribute("characteristic_length", job.design.characteristic_length);

  // The base design, so post-processing needs no TOML parser for the geometry.
  h5::Group design = root.create_group("design");
  auto per_leg = [&](const char* name, int width, const char* units, auto&& get) {
    std::vector<double> v;
    for (const Leg& leg : job.design.legs) get(leg, v);
    std::vector<hsize_t> dims{3};
    if (width > 1) dims.push_back(static_cast<hsize_t>(width));
    h5::Dataset ds = design.create_dataset<double>(name, dims, 3, 0);
    ds.write_all(v);
    ds.write_attribute("units", std::string_view(units));
  };
  per_leg("base", 2, "m", [](const Leg& l, std::vector<double>& v) { v.insert(v.end(), {l.base0.x(), l.base0.y()}); });
  per_leg("rail", 2, "1", [](const Leg& l, std::vector<double>& v) { v.insert(v.end(), {l.rail.x(), l.rail.y()}); });
  per_leg("offset", 1, "m", [](const Leg& l, std::vector<double>& v) { v.push_back(l.offset); });
  per_leg("stroke", 1, "m", [](const Leg& l, std::vector<double>& v) { v.push_back(l.stroke); });
  per_leg("crank_length", 1, "m", [](const Leg& l, std::vector<double>& v) { v.push_back(l.crank_length); });
  per_leg("coupler_length", 1, "m", [](const Leg& l, std::vector<double>& v) { v.push_back(l.coupler_length); });
  per_leg("platform_joints", 2, "m", [](const Leg& l, std::vector<double>& v) {
    v.insert(v.end(), {l.platform_joint.x(), l.platform_joint.y()});
  });
  design.write_attribute("platform_mass", job.design.platform.mass);
  design.write_attribute("platform_inertia", job.design.platform.inertia);
  design.write_attribute("platform_angles_deg", std::vector<double>(job.platform.angles_deg.begin(), job.platform.angles_deg.end()));
  design.write_attribute("gravity", std::vector<double>{job.design.gravity.x(), job.design.gravity.y()});

  h5::Group trajs = root.create_group("trajectories");
  std::vector<std::string> names;
  for (const SampledTrajectory& t : trajectories) {
    names.push_back(t.name);
    h5::Group g = trajs.create_group(t.name);
    const hsize_t n = t.size();
    auto write = [&](const char* name, const std::vector<Vec3>& v, const char* units) {
      h5::Dataset ds = g.create_dataset<double>(name, {n, 3}, std::max<hsize_t>(1, n), impl_->deflate);
      ds.write_rows(0, n, v.empty() ? nullptr : v.front().data());
      ds.write_attribute("units", std::string_view(units));
    };
    h5::Dataset time = g.create_dataset<double>("t", {n}, std::max<hsize_t>(1, n), impl_->deflate);
    time.write_all(t.t);
    time.write_attribute("units", std::string_view("s"));
    write("p", t.p, "m, m, rad");
    write("pdot", t.pdot, "m/s, m/s, rad/s");
    write("pddot", t.pddot, "m/s^2, m/s^2, rad/s^2");
  }
  trajs.write_attribute("names", names);
  h5::Group studies = root.create_group("studies");
  std::vector<std::string> study_names;
  for (const StudyPlan& p : plans) study_names.push_back(p.spec().name);
  studies.write_attribute("names", study_names);
}

void ResultsWriter::write(const ResultBlock& b) {
  Impl& m = *impl_;
  if (m.study && m.current != b.study) m.close_columns();  // the previous study's blocks are all in
  if (!m.study) {
    // First block of a study: create its group and datasets.
    const StudySpec& spec = m.job->studies[static_cast<std::size_t>(b.study)];
    const StudyPlan plan(*m.job, b.study);
    h5::Group g = m.file.file().root().open_group("studies").create_group(spec.name);
    g.write_attribute("name", std::string_view(spec.name));
    g.write_attribute("order", static_cast<std::int64_t>(b.study));
    g.write_attribute("count", static_cast<std::int64_t>(plan.count()));
    const IndexRange range = m.range(b.study);
    g.write_attribute("index_begin", static_cast<std::int64_t>(range.begin));
    g.write_attribute("index_end", static_cast<std::int64_t>(range.end));
    g.write_attribute("active", as_int64(spec.active, 1));
    std::vector<std::string> modes;
    for (const WorkingMode w : spec.modes) modes.push_back(w.to_string());
    g.write_attribute("modes", modes);
    std::vector<std::string> trajs;
    for (const int t : spec.trajectories) trajs.push_back(m.job->trajectories[static_cast<std::size_t>(t)].name);
    g.write_attribute("trajectories", trajs);
    g.write_attribute("min_type1_margin", spec.limits.min_type1_margin);
    g.write_attribute("min_type2_margin", spec.limits.min_type2_margin);
    g.write_attribute("max_torque", spec.limits.max_torque);
    if (spec.reference_max_torque) g.write_attribute("reference_max_torque", *spec.reference_max_torque);
    std::vector<std::string> axis_names;
    h5::Group axes = g.create_group("axes");
    for (const SweepAxis& a : plan.axes()) {
      axis_names.push_back(a.name);
      h5::Dataset ds = axes.create_dataset<double>(a.name, {a.values.size()}, a.values.size(), 0);
      ds.write_all(a.values);
      const bool index_axis = a.name == "trajectory";
      ds.write_attribute("units", std::string_view(index_axis ? "1" : "m"));
      ds.write_attribute("description", std::string_view(index_axis ? "trajectory indices (whole numbers)"
                                                                    : "values of this enumeration axis"));
    }
    g.write_attribute("axes", axis_names);
    const hsize_t rows = range.size();
    const hsize_t chunk = std::max<hsize_t>(1, std::min<hsize_t>(m.chunk_rows, rows));
    for (const ColumnSpec& c : kColumns) {
      std::vector<hsize_t> dims{rows};
      if (c.width > 1) dims.push_back(static_cast<hsize_t>(c.width));
      h5::Dataset ds = [&] {
        switch (c.kind) {
          case Kind::f64: return g.create_dataset<double>(c.name, dims, chunk, m.deflate);
          case Kind::i32: return g.create_dataset<std::int32_t>(c.name, dims, chunk, m.deflate);
          case Kind::u8: return g.create_dataset<std::uint8_t>(c.name, dims, chunk, m.deflate);
          case Kind::i8: break;
        }
        return g.create_dataset<std::int8_t>(c.name, dims, chunk, m.deflate);
      }();
      ds.write_attribute("units", std::string_view(c.units));
      ds.write_attribute("description", std::string_view(c.description));
      m.columns.emplace(c.name, std::move(ds));
      m.stage_column(c.name, element_size(c.kind), static_cast<std::size_t>(c.width), c.kind);
    }
    std::vector<std::string> extra_names;
    if (b.extra_columns) {
      for (const ExtraColumn& c : *b.extra_columns) {
        h5::Dataset ds = g.create_dataset<double>(c.name, {rows}, chunk, m.deflate);
        ds.write_attribute("units", std::string_view(c.units));
        ds.write_attribute("description", std::string_view(c.description));
        m.columns.emplace(c.name, std::move(ds));
        m.stage_column(c.name, 8, 1, Kind::f64);
        extra_names.push_back(c.name);
      }
    }
    g.write_attribute("extra_columns", extra_names);
    m.extra_count = extra_names.size();
    m.direct = m.deflate > 0 && rows > 0;
    m.chunk_len = chunk;
    m.study_rows = rows;
    m.study.emplace(std::move(g));
    m.current = b.study;
  }
  using P = DesignPoint;
  using M = DesignMetrics;
  m.put("trajectory", b, 1, m.i32, [](const P& p, const M&, std::int32_t* o) { o[0] = p.trajectory; });
  m.put("platform_radius", b, 1, m.f64, [](const P& p, const M&, double* o) { o[0] = p.platform_radius; });
  m.put("crank_length", b, 3, m.f64, [](const P& p, const M&, double* o) { std::copy_n(p.crank_length.data(), 3, o); });
  m.put("coupler_length", b, 3, m.f64,
        [](const P& p, const M&, double* o) { std::copy_n(p.coupler_length.data(), 3, o); });
  m.put("offsets", b, 3, m.f64, [](const P& p, const M&, double* o) { std::copy_n(p.offset.data(), 3, o); });
  m.put("status", b, 1, m.u8, [](const P&, const M& x, std::uint8_t* o) { o[0] = static_cast<std::uint8_t>(x.status); });
  m.put("feasible", b, 1, m.u8, [](const P&, const M& x, std::uint8_t* o) { o[0] = x.feasible() ? 1 : 0; });
  m.put("fail_sample", b, 1, m.i32, [](const P&, const M& x, std::int32_t* o) { o[0] = x.fail_sample; });
  m.put("mode", b, 1, m.u8, [](const P&, const M& x, std::uint8_t* o) { o[0] = x.mode; });
  m.put("feasible_modes", b, 1, m.u8, [](const P&, const M& x, std::uint8_t* o) { o[0] = x.feasible_modes; });
  m.put("peak_torque", b, 1, m.f64, [](const P&, const M& x, double* o) { o[0] = x.peak_torque; });
  m.put("peak_motor", b, 1, m.i8, [](const P&, const M& x, std::int8_t* o) { o[0] = x.peak_motor; });
  m.put("peak_sample", b, 1, m.i32, [](const P&, const M& x, std::int32_t* o) { o[0] = x.peak_sample; });
  m.put("peak_torque_motor", b, 3, m.f64,
        [](const P&, const M& x, double* o) { std::copy_n(x.peak_torque_motor.data(), 3, o); });
  m.put("rms_torque", b, 3, m.f64, [](const P&, const M& x, double* o) { std::copy_n(x.rms_torque.data(), 3, o); });
  m.put("min_type1_margin", b, 1, m.f64, [](const P&, const M& x, double* o) { o[0] = x.min_type1_margin; });
  m.put("min_type2_margin", b, 1, m.f64, [](const P&, const M& x, double* o) { o[0] = x.min_type2_margin; });
  const std::size_t n_extra = b.extra_columns ? b.extra_columns->size() : 0;
  if (n_extra != m.extra_count || b.extra.size() != b.points.size() * n_extra) {
    throw std::logic_error("results writer: a block's extra metrics do not match the study's columns");
  }
  for (std::size_t c = 0; c < n_extra; ++c) {
    m.f64.resize(b.points.size());
    for (std::size_t j = 0; j < b.points.size(); ++j) m.f64[j] = b.extra[j * n_extra + c];
    m.store((*b.extra_columns)[c].name, b.begin - m.range(b.study).begin, b.points.size(), m.f64.data());
  }
  if (m.direct) m.delivered(b.begin - m.range(b.study).begin, b.points.size());
}

namespace {

// Datasets of a details group with one chunk per design (chunk rows 1: tau, t, arcs and the
// singularity fields). Their rows are gathered by reference (a field row is the design's own
// vector, no copy), then, with deflate > 0, every chunk of the group is encoded at once by
// oneTBB tasks (shuffle + deflate, what the datasets' filters would store:
// h5::encode_shuffle_deflate) and stored with H5Dwrite_chunk, dataset after dataset and row
// after row in the serial writer: the same HDF5 calls in the same order for any thread count.
// With deflate 0 the rows are written as they are.
class RowChunks {
 public:
  explicit RowChunks(int deflate) : deflate_(deflate) {}
  // A dataset whose rows are `rows` (each `values` doubles); `owned` keeps rows built here alive.
  void add(h5::Dataset ds, std::vector<const double*> rows, std::size_t values, std::vector<double> owned = {}) {
    if (values == 0) rows.clear();  // a dataset with no elements (no samples): nothing to store
    Item item{std::move(ds), std::move(owned), std::move(rows), values, {}};
    item.encoded.resize(item.rows.size());
    items_.push_back(std::move(item));
  }
  void write() {
    if (deflate_ > 0) {
      std::vector<std::pair<std::size_t, std::size_t>> chunks;
      for (std::size_t i = 0; i < items_.size(); ++i)
        for (std::size_t r = 0; r < items_[i].rows.size(); ++r) chunks.emplace_back(i, r);
      oneapi::tbb::parallel_for(std::size_t{0}, chunks.size(), [&](std::size_t c) {
        Item& item = items_[chunks[c].first];
        const std::size_t r = chunks[c].second;
        h5::encode_shuffle_deflate(item.rows[r], item.values * sizeof(double), sizeof(double), deflate_,
                                   item.encoded[r]);
      });
    }
    for (Item& item : items_) {
      for (std::size_t r = 0; r < item.rows.size(); ++r) {
        if (deflate_ > 0) {
          item.ds.write_chunk(r, item.encoded[r].data(), item.encoded[r].size());
          std::vector<unsigned char>().swap(item.encoded[r]);
        } else {
          item.ds.write_rows(r, 1, item.rows[r]);
        }
      }
    }
    items_.clear();
  }

 private:
  struct Item {
    h5::Dataset ds;
    std::vector<double> owned;
    std::vector<const double*> rows;
    std::size_t values = 0;
    std::vector<std::vector<unsigned char>> encoded;
  };
  int deflate_;
  std::vector<Item> items_;
};

// Row pointers into a k x values array.
std::vector<const double*> rows_of(const std::vector<double>& all, std::size_t k, std::size_t values) {
  std::vector<const double*> rows(k);
  for (std::size_t r = 0; r < k; ++r) rows[r] = all.data() + r * values;
  return rows;
}

// A group of per-design details (the best designs, or the study's selected `details`): their
// indices, torque series, singularity fields and workspace arcs, as the job asks.
void write_details(h5::Group& parent, const char* name, const std::vector<BestDesign>& best, const char* what,
                   const Job* job_ptr, const std::vector<SampledTrajectory>& trajectories, std::size_t extra_count,
                   int deflate) {
  h5::Group bg = parent.create_group(name);
  const hsize_t k = best.size();
  RowChunks chunked(deflate);
  std::vector<std::int64_t> index;
  index.reserve(k);
  for (const BestDesign& b : best) index.push_back(static_cast<std::int64_t>(b.index));
  h5::Dataset ids = bg.create_dataset<std::int64_t>("index", {k}, std::max<hsize_t>(1, k), 0);
  ids.write_all(index);
  ids.write_attribute("units", std::string_view("1"));
  ids.write_attribute("description", std::string_view(what));
  const Job& job = *job_ptr;
  if (job.output.torque_series && k > 0) {
    std::size_t s_max = 0;
    for (const BestDesign& b : best) s_max = std::max(s_max, b.series.tau.size());
    std::vector<double> tau(k * s_max * 3, std::nan("")), t(k * s_max, std::nan(""));
    std::vector<std::int32_t> count;
    count.reserve(k);
    for (std::size_t r = 0; r < k; ++r) {
      const BestDesign& b = best[r];
      const SampledTrajectory& traj = trajectories[static_cast<std::size_t>(b.point.trajectory)];
      for (std::size_t s = 0; s < b.series.tau.size(); ++s) {
        for (int c = 0; c < 3; ++c) tau[(r * s_max + s) * 3 + static_cast<std::size_t>(c)] = b.series.tau[s](c);
        t[r * s_max + s] = traj.t[s];
      }
      count.push_back(static_cast<std::int32_t>(b.series.tau.size()));
    }
    h5::Dataset ds = bg.create_dataset<double>("tau", {k, s_max, 3}, 1, deflate);
    ds.write_attribute("units", std::string_view("N m"));
    ds.write_attribute("description", std::string_view("motor torques per best design and sample, NaN-padded"));
    std::vector<const double*> tau_rows = rows_of(tau, k, s_max * 3);  // before tau moves
    chunked.add(std::move(ds), std::move(tau_rows), s_max * 3, std::move(tau));
    h5::Dataset ts = bg.create_dataset<double>("t", {k, s_max}, 1, deflate);
    ts.write_attribute("units", std::string_view("s"));
    ts.write_attribute("description", std::string_view("sample times per best design, NaN-padded"));
    std::vector<const double*> t_rows = rows_of(t, k, s_max);  // before t moves
    chunked.add(std::move(ts), std::move(t_rows), s_max, std::move(t));
    h5::Dataset cs = bg.create_dataset<std::int32_t>("samples", {k}, k, 0);
    cs.write_all(count);
    cs.write_attribute("units", std::string_view("1"));
    cs.write_attribute("description", std::string_view("number of valid samples in each row of tau and t"));
  }
  std::size_t max_arcs = 0;
  for (const BestDesign& b : best) max_arcs = std::max(max_arcs, b.arcs.size() / 5);
  if (extra_count > 0 && k > 0) {
    const std::size_t row = std::max<std::size_t>(max_arcs, 1) * 5;
    std::vector<double> arcs(k * row, std::nan(""));
    std::vector<std::int32_t> counts;
    std::vector<double> phis;
    for (std::size_t r = 0; r < k; ++r) {
      std::copy(best[r].arcs.begin(), best[r].arcs.end(), arcs.begin() + static_cast<std::ptrdiff_t>(r * row));
      counts.push_back(static_cast<std::int32_t>(best[r].arcs.size() / 5));
      phis.push_back(best[r].arcs_phi);
    }
    h5::Dataset ds = bg.create_dataset<double>("arcs", {k, std::max<hsize_t>(max_arcs, 1), 5}, 1, deflate);
    ds.write_attribute("units", std::string_view("m, m, m, rad, rad"));
    ds.write_attribute("description",
                       std::string_view("exact workspace boundary at arcs_phi: (cx, cy, r, start, end) per arc, "
                                        "counter-clockwise when end > start; NaN-padded past arc_count"));
    std::vector<const double*> arcs_rows = rows_of(arcs, k, row);  // before arcs moves
    chunked.add(std::move(ds), std::move(arcs_rows), row, std::move(arcs));
    h5::Dataset cs = bg.create_dataset<std::int32_t>("arc_count", {k}, k, 0);
    cs.write_all(counts);
    cs.write_attribute("units", std::string_view("1"));
    cs.write_attribute("description", std::string_view("number of valid arcs in each row of arcs"));
    h5::Dataset ps = bg.create_dataset<double>("arcs_phi", {k}, k, 0);
    ps.write_all(phis);
    ps.write_attribute("units", std::string_view("rad"));
    ps.write_attribute("description", std::string_view("platform orientation of the arcs (the trajectory's start)"));
  }
  if (job.output.singularity_fields && k > 0) {
    const std::vector<double> axis = field_axis(job.output);
    const hsize_t n = axis.size(), nphi = job.output.field_phi.size();
    h5::Dataset ax = bg.create_dataset<double>("field_x", {n}, n, 0);
    ax.write_all(axis);
    ax.write_attribute("units", std::string_view("m"));
    h5::Dataset ay = bg.create_dataset<double>("field_y", {n}, n, 0);
    ay.write_all(axis);
    ay.write_attribute("units", std::string_view("m"));
    h5::Dataset ap = bg.create_dataset<double>("field_phi", {nphi}, std::max<hsize_t>(1, nphi), 0);
    ap.write_all(job.output.field_phi);
    ap.write_attribute("units", std::string_view("rad"));
    auto field = [&](const char* dataset, std::vector<double> BestDesign::*member, const char* units) {
      const std::size_t values = static_cast<std::size_t>(nphi * n * n);
      std::vector<const double*> rows;
      rows.reserve(k);
      for (const BestDesign& b : best) {
        if ((b.*member).size() != values) {
          throw std::logic_error(std::string("results writer: a singularity field '") + dataset + "' of " +
                                 std::to_string((b.*member).size()) + " values, the grid has " +
                                 std::to_string(values));
        }
        rows.push_back((b.*member).data());
      }
      h5::Dataset ds = bg.create_dataset<double>(dataset, {k, nphi, n, n}, 1, deflate);
      ds.write_attribute("units", std::string_view(units));
      ds.write_attribute("description", std::string_view("[best][phi][y][x] in the kept mode; NaN where unreachable"));
      chunked.add(std::move(ds), std::move(rows), values);
    };
    field("det_Jp", &BestDesign::field_det_Jp, "m^4");
    field("type1_margin", &BestDesign::field_type1, "1");
    field("type2_margin", &BestDesign::field_type2, "1");
  }
  chunked.write();
}

}  // namespace

void ResultsWriter::end_study(const StudyPlan& plan, const StudyEnd& end) {
  Impl& m = *impl_;
  const int index = plan.study_index();
  // The end of an earlier study while this one's chunks are stored as they get encoded (the
  // engine ends a study while the next one runs): first store every complete chunk, so that
  // what precedes the end's HDF5 calls is a function of the rows delivered, not of how far the
  // encoders got (the file's layout, every object's offset, stays the same for any thread count).
  if (m.study && m.current != index && m.direct) m.drain(Impl::Drain::complete);
  if (m.current != index && !m.awaiting_end.count(index)) {
    // A study with no design points still gets its (empty) group.
    ResultBlock empty;
    empty.study = index;
    empty.begin = m.range(empty.study).begin;
    write(empty);
  }
  if (m.current == index) m.close_columns();
  auto node = m.awaiting_end.extract(index);
  h5::Group& g = node.mapped().first;
  const std::size_t extra_count = node.mapped().second;
  g.write_attribute("feasible_count", static_cast<std::int64_t>(end.feasible));
  g.write_attribute("best_index",
                    end.best.empty() ? std::int64_t{-1} : static_cast<std::int64_t>(end.best.front().index));
  write_details(g, "best", end.best, "design-point indices of the best designs, best first", m.job, *m.trajectories,
                extra_count, m.deflate);
  write_details(g, "selected", end.selected, "design-point indices of the study's `details`, in index order", m.job,
                *m.trajectories, extra_count, m.deflate);
}

void ResultsWriter::finish() { impl_->file.file().flush(); }

void ResultsWriter::commit() {
  impl_->columns.clear();
  impl_->study.reset();
  impl_->awaiting_end.clear();
  impl_->file.commit();
}

std::vector<StudySummary> read_summary(const std::filesystem::path& path) {
  return read_summary(h5::File::open_read(path));
}

std::vector<StudySummary> read_summary(const h5::File& file) {
  const std::filesystem::path& path = file.path();
  const h5::Group root = file.root();
  if (!root.has_attribute("format") || root.read_attribute<std::string>("format") != kResultsFormat) {
    throw h5::InputError(path.string() + ": not a pkmx explore file (attribute 'format' is not '" + kResultsFormat + "')");
  }
  const auto modes = root.read_attribute<std::vector<std::string>>("mode_names");
  const std::size_t status_count =
      std::min<std::size_t>(root.read_attribute<std::vector<std::string>>("status_names").size(), kAllDesignStatusCount);
  const auto traj_names = root.open_group("trajectories").read_attribute<std::vector<std::string>>("names");
  const h5::Group studies = root.open_group("studies");
  std::vector<StudySummary> out;
  for (const std::string& name : studies.read_attribute<std::vector<std::string>>("names")) {
    const h5::Group g = studies.open_group(name);
    StudySummary s;
    s.name = name;
    if (g.has_attribute("reference_max_torque")) s.reference_max_torque = g.read_attribute<double>("reference_max_torque");
    const auto first = static_cast<std::uint64_t>(g.read_attribute<std::int64_t>("index_begin"));
    const auto status = g.open_dataset("status").read_all<std::uint8_t>();
    const auto peak = g.open_dataset("peak_torque").read_all<double>();
    const auto damaged = [&](const std::string& what) {
      throw h5::InputError(path.string() + ": /studies/" + name + ": " + what + " (not a pkmx explore file, or damaged)");
    };
    if (peak.size() != status.size()) damaged("peak_torque and status differ in length");
    s.total_count = status.size();
    s.status_counts.assign(status_count, 0);
    for (std::size_t i = 0; i < status.size(); ++i) {
      if (status[i] < status_count) ++s.status_counts[status[i]];
      if (status[i] != 0) continue;
      ++s.feasible_count;
      if (!s.best_index || peak[i] < peak[*s.best_index]) s.best_index = i;
    }
    if (s.best_index) {
      const hsize_t i = *s.best_index;
      *s.best_index += first;
      auto row3 = [&](const char* ds) {
        const auto v = g.open_dataset(ds).read_rows<double>(i, 1);
        if (v.size() != 3) damaged(std::string(ds) + " does not hold 3 values per row");
        return std::array<double, 3>{v[0], v[1], v[2]};
      };
      auto one = [&](const char* ds) {
        const auto v = g.open_dataset(ds).read_rows<double>(i, 1);
        if (v.size() != 1) damaged(std::string(ds) + " does not hold 1 value per row");
        return v[0];
      };
      s.offsets = row3("offsets");
      s.crank_length = row3("crank_length");
      s.coupler_length = row3("coupler_length");
      s.peak_torque_motor = row3("peak_torque_motor");
      s.platform_radius = one("platform_radius");
      s.max_torque = peak[i];
      s.min_type1_margin = one("min_type1_margin");
      s.min_type2_margin = one("min_type2_margin");
      const auto mode = g.open_dataset("mode").read_rows<std::uint8_t>(i, 1);
      if (mode.size() != 1 || mode[0] >= modes.size()) damaged("a mode code outside the file's mode_names");
      s.mode = modes[mode[0]];
      const auto traj = g.open_dataset("trajectory").read_rows<std::int32_t>(i, 1);
      if (traj.size() != 1 || traj[0] < 0 || static_cast<std::size_t>(traj[0]) >= traj_names.size()) {
        damaged("a trajectory index outside /trajectories");
      }
      s.trajectory = traj_names[static_cast<std::size_t>(traj[0])];
      // The buildable measures of the best design, where the study stored them.
      if (g.has_attribute("extra_columns")) {
        for (const std::string& c : g.read_attribute<std::vector<std::string>>("extra_columns")) {
          if (build_column(c) >= 0) s.build.emplace_back(c, one(c.c_str()));
        }
      }
    }
    out.push_back(std::move(s));
  }
  return out;
}

}  // namespace pkmx
