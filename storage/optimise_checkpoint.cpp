#include "storage/optimise_checkpoint.hpp"

#include <fcntl.h>
#include <unistd.h>
#include <zlib.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <fstream>
#include <iterator>
#include <stdexcept>

#include "storage/byte_io.hpp"

namespace pkmx {
namespace {

constexpr char kMagic[8] = {'P', 'K', 'M', 'X', 'O', 'P', 'T', '1'};
// A record larger than this is a damaged length, not a generation's rows.
constexpr std::uint32_t kMaxRecord = 1U << 30;
// The dimension field of a blob record (OptimiseCheckpoint::append_blob).
constexpr std::uint32_t kBlob = 0xFFFFFFFFU;

double now_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::uint32_t crc_of(const unsigned char* data, std::size_t size) {
  return static_cast<std::uint32_t>(::crc32(0L, data, static_cast<uInt>(size)));
}

void write_all(int fd, const std::vector<unsigned char>& b, const std::filesystem::path& path) {
  std::size_t done = 0;
  while (done < b.size()) {
    const ssize_t n = ::write(fd, b.data() + done, b.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) throw std::runtime_error(path.string() + ": cannot write the checkpoint: " + std::strerror(errno));
    done += static_cast<std::size_t>(n);
  }
}

std::vector<unsigned char> header_bytes(const std::string& job_hash, const std::string& shard) {
  ByteWriter body;
  body.put_string(job_hash);
  body.put_string(shard);
  ByteWriter b;
  b.put_array(kMagic, sizeof kMagic);
  b.put(static_cast<std::uint32_t>(body.data.size()));
  b.put_array(body.data.data(), body.data.size());
  b.put(crc_of(body.data.data(), body.data.size()));
  return std::move(b.data);
}

}  // namespace

OptimiseCheckpoint::OptimiseCheckpoint(std::filesystem::path path, const std::string& job_hash, const std::string& shard,
                                       bool resume)
    : path_(std::move(path)) {
  std::error_code ec;
  if (resume && std::filesystem::exists(path_, ec)) read(job_hash, shard);
  if (valid_ > 0) {
    fd_ = ::open(path_.c_str(), O_WRONLY | O_CLOEXEC);
    if (fd_ < 0 || ::ftruncate(fd_, static_cast<off_t>(valid_)) != 0 || ::lseek(fd_, 0, SEEK_END) < 0)
      throw std::runtime_error(path_.string() + ": cannot reopen the checkpoint: " + std::strerror(errno));
  } else {
    fd_ = ::open(path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd_ < 0) throw std::runtime_error(path_.string() + ": cannot create the checkpoint: " + std::strerror(errno));
    write_all(fd_, header_bytes(job_hash, shard), path_);
    if (::fsync(fd_) != 0) throw std::runtime_error(path_.string() + ": cannot sync the checkpoint: " + std::strerror(errno));
  }
  last_sync_ = now_seconds();
}

OptimiseCheckpoint::~OptimiseCheckpoint() {
  if (fd_ >= 0) {
    (void)::fsync(fd_);
    ::close(fd_);
  }
}

void OptimiseCheckpoint::read(const std::string& job_hash, const std::string& shard) {
  std::ifstream in(path_, std::ios::binary);
  const std::vector<unsigned char> data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ByteReader c{data.data(), 0, data.size()};
  // An empty or torn header (a kill before the first sync): nothing to replay, start afresh.
  if (data.size() < sizeof kMagic || std::memcmp(data.data(), kMagic, sizeof kMagic) != 0) {
    if (data.size() >= sizeof kMagic)
      throw std::invalid_argument(path_.string() + ": not a pkmx optimise checkpoint (remove it to start afresh)");
    return;
  }
  c.pos = sizeof kMagic;
  std::uint32_t len = 0, crc = 0;
  if (!c.get(len) || len > c.end - c.pos) return;
  const std::size_t body = c.pos;
  ByteReader h{data.data(), body, body + len};
  std::string hash, sh;
  c.pos += len;
  if (!c.get(crc) || crc != crc_of(data.data() + body, len) || !h.get_string(hash) || !h.get_string(sh)) return;
  if (hash != job_hash || sh != shard) {
    throw std::invalid_argument("--resume: " + path_.string() + " belongs to another job or shard (" + hash +
                                (sh.empty() ? "" : ", shard " + sh) + "; this run: " + job_hash +
                                (shard.empty() ? "" : ", shard " + shard) + "); remove it to start afresh");
  }
  valid_ = c.pos;
  while (true) {
    if (!c.get(len) || len > kMaxRecord || len > c.end - c.pos) break;
    const std::size_t start = c.pos;
    if (c.end - start < std::size_t{len} + sizeof crc) break;
    std::memcpy(&crc, data.data() + start + len, sizeof crc);
    if (crc != crc_of(data.data() + start, len)) break;
    ByteReader r{data.data(), start, start + len};
    std::string stage;
    std::int32_t restart = 0;
    std::uint32_t dim = 0, nobj = 0, nextra = 0;
    std::uint64_t n = 0;
    if (!r.get_string(stage) || !r.get(restart) || !r.get(dim) || !r.get(nobj) || !r.get(nextra) || !r.get(n)) break;
    if (dim == kBlob) {
      std::vector<unsigned char> bytes;
      if (!r.get_array(bytes, n)) break;
      blobs_[{stage, restart}] = std::move(bytes);
      c.pos = start + len + sizeof crc;
      valid_ = c.pos;
      continue;
    }
    Rows chunk;
    if (!r.get_array(chunk.x, n * dim) || !r.get_array(chunk.f, n * nobj) || !r.get_array(chunk.extra, n * nextra) ||
        !r.get_array(chunk.violation, n) || !r.get_array(chunk.status, n) || !r.get_array(chunk.generation, n) ||
        !r.get_array(chunk.restart, n))
      break;
    Rows& to = logged_[{stage, restart}];
    if (to.size() == 0) {
      to.dim = dim;
      to.objectives = nobj;
      to.extras = nextra;
    } else if (to.dim != dim || to.objectives != nobj || to.extras != nextra) {
      break;  // not a record this program writes: the valid prefix ends here
    }
    auto append = [](auto& a, const auto& b) { a.insert(a.end(), b.begin(), b.end()); };
    append(to.x, chunk.x);
    append(to.f, chunk.f);
    append(to.extra, chunk.extra);
    append(to.violation, chunk.violation);
    append(to.status, chunk.status);
    append(to.generation, chunk.generation);
    append(to.restart, chunk.restart);
    replayable_ += n;
    c.pos = start + len + sizeof crc;
    valid_ = c.pos;
  }
}

const opt::Trace* OptimiseCheckpoint::rows(const std::string& stage, int restart, const opt::ProblemInfo& info) {
  std::lock_guard lock(mutex_);
  const auto key = std::make_pair(stage, restart);
  if (const auto t = traces_.find(key); t != traces_.end()) return &t->second;
  const auto it = logged_.find(key);
  if (it == logged_.end()) return nullptr;
  const Rows& r = it->second;
  if (r.dim != info.dimension() || r.objectives != info.objective_count() || r.extras != info.extra_count()) return nullptr;
  opt::Trace t(info);
  t.grow(r.size());
  std::copy(r.x.begin(), r.x.end(), t.x.begin());
  std::copy(r.f.begin(), r.f.end(), t.f.begin());
  std::copy(r.extra.begin(), r.extra.end(), t.extra.begin());
  std::copy(r.violation.begin(), r.violation.end(), t.violation.begin());
  std::copy(r.status.begin(), r.status.end(), t.status.begin());
  std::copy(r.generation.begin(), r.generation.end(), t.generation.begin());
  std::copy(r.restart.begin(), r.restart.end(), t.restart.begin());
  return &traces_.emplace(key, std::move(t)).first->second;
}

void OptimiseCheckpoint::append(const std::string& stage, int restart, const opt::Trace& trace, std::size_t first,
                                std::size_t n) {
  if (n == 0) return;
  const std::size_t d = trace.dimension, no = trace.objectives, ne = trace.extras;
  ByteWriter payload;
  payload.put_string(stage);
  payload.put(static_cast<std::int32_t>(restart));
  payload.put(static_cast<std::uint32_t>(d));
  payload.put(static_cast<std::uint32_t>(no));
  payload.put(static_cast<std::uint32_t>(ne));
  payload.put(static_cast<std::uint64_t>(n));
  payload.put_array(trace.x.data() + first * d, n * d);
  payload.put_array(trace.f.data() + first * no, n * no);
  payload.put_array(trace.extra.data() + first * ne, n * ne);
  payload.put_array(trace.violation.data() + first, n);
  payload.put_array(trace.status.data() + first, n);
  payload.put_array(trace.generation.data() + first, n);
  payload.put_array(trace.restart.data() + first, n);
  write_record(payload.data);
}

void OptimiseCheckpoint::append_blob(const std::string& stage, int id, const std::vector<unsigned char>& bytes) {
  ByteWriter payload;
  payload.put_string(stage);
  payload.put(static_cast<std::int32_t>(id));
  payload.put(kBlob);
  payload.put(std::uint32_t{0});
  payload.put(std::uint32_t{0});
  payload.put(static_cast<std::uint64_t>(bytes.size()));
  payload.put_array(bytes.data(), bytes.size());
  write_record(payload.data);
}

const std::vector<unsigned char>* OptimiseCheckpoint::blob(const std::string& stage, int id) const {
  const auto it = blobs_.find({stage, id});
  return it == blobs_.end() ? nullptr : &it->second;
}

void OptimiseCheckpoint::write_record(const std::vector<unsigned char>& payload) {
  ByteWriter b;
  b.put(static_cast<std::uint32_t>(payload.size()));
  b.put_array(payload.data(), payload.size());
  b.put(crc_of(payload.data(), payload.size()));
  std::lock_guard lock(mutex_);
  write_all(fd_, b.data, path_);
  const double t = now_seconds();
  if (t - last_sync_ >= 1.0) {
    (void)::fdatasync(fd_);
    last_sync_ = t;
  }
}

void OptimiseCheckpoint::sync() {
  std::lock_guard lock(mutex_);
  if (fd_ >= 0 && ::fsync(fd_) != 0)
    throw std::runtime_error(path_.string() + ": cannot sync the checkpoint: " + std::strerror(errno));
}

void OptimiseCheckpoint::remove() {
  std::lock_guard lock(mutex_);
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  std::error_code ec;
  std::filesystem::remove(path_, ec);
}

}  // namespace pkmx
