#include "storage/checkpoint.hpp"

#include <fcntl.h>
#include <unistd.h>
#include <zlib.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <fstream>
#include <stdexcept>

namespace pkmx {
namespace {

constexpr char kMagic[8] = {'P', 'K', 'M', 'X', 'C', 'K', 'P', '1'};
constexpr std::uint32_t kRecordMagic = 0x314B4C42;  // "BLK1"
constexpr std::size_t kRowBytes = 4 + 4 + 4 + 8 + 24 + 24 + 16;

double now_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

template <class T>
void put(std::vector<unsigned char>& b, T v) {
  const std::size_t n = b.size();
  b.resize(n + sizeof(T));
  std::memcpy(b.data() + n, &v, sizeof(T));
}

template <class T>
T get(const unsigned char*& p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  p += sizeof(T);
  return v;
}

void write_all(int fd, const unsigned char* data, std::size_t size, const std::filesystem::path& path) {
  while (size > 0) {
    const ssize_t n = ::write(fd, data, size);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw std::runtime_error(path.string() + ": cannot write checkpoint: " + std::strerror(errno));
    }
    data += n;
    size -= static_cast<std::size_t>(n);
  }
}

std::vector<unsigned char> header_bytes(const CheckpointHeader& h) {
  std::vector<unsigned char> b(kMagic, kMagic + 8);
  put<std::uint32_t>(b, static_cast<std::uint32_t>(h.job_hash.size()));
  b.insert(b.end(), h.job_hash.begin(), h.job_hash.end());
  put<std::uint64_t>(b, h.shard_k);
  put<std::uint64_t>(b, h.shard_n);
  put<std::uint64_t>(b, h.block_size);
  put<std::uint32_t>(b, crc32(b.data(), b.size()));
  return b;
}

}  // namespace

std::uint32_t crc32(const unsigned char* data, std::size_t size, std::uint32_t crc) {
  // zlib's: the same CRC (and the one optimise checkpoints use), several bytes a step where a
  // table a byte at a time took one (3.5 % of an explore run with every buildable field on).
  return static_cast<std::uint32_t>(::crc32_z(crc, data, size));
}

CheckpointWriter::CheckpointWriter(std::filesystem::path path, const CheckpointHeader& header,
                                   std::optional<std::uint64_t> resume_at)
    : path_(std::move(path)) {
  fd_ = ::open(path_.c_str(), resume_at ? O_WRONLY : (O_WRONLY | O_CREAT | O_TRUNC), 0644);
  if (fd_ < 0) throw std::runtime_error(path_.string() + ": cannot open checkpoint: " + std::strerror(errno));
  if (resume_at) {
    // Drop a torn last record so new records follow the valid prefix directly.
    if (::ftruncate(fd_, static_cast<off_t>(*resume_at)) != 0 || ::lseek(fd_, 0, SEEK_END) < 0) {
      throw std::runtime_error(path_.string() + ": cannot truncate checkpoint: " + std::strerror(errno));
    }
  } else {
    const auto b = header_bytes(header);
    write_all(fd_, b.data(), b.size(), path_);
  }
  last_sync_ = now_seconds();
  first_sync_ = std::async(std::launch::async, [fd = fd_] { return ::fsync(fd) == 0 ? 0 : errno; });
}

void CheckpointWriter::wait_first_sync(bool report) {
  if (!first_sync_.valid()) return;
  const int e = first_sync_.get();
  if (report && e != 0) {
    throw std::runtime_error(path_.string() + ": cannot fsync checkpoint: " + std::strerror(e));
  }
}

CheckpointWriter::~CheckpointWriter() {
  wait_first_sync(false);
  if (fd_ >= 0) {
    ::fsync(fd_);
    ::close(fd_);
  }
}

void CheckpointWriter::append(const ResultBlock& block) {
  buf_.clear();
  put<std::uint32_t>(buf_, kRecordMagic);
  put<std::uint32_t>(buf_, static_cast<std::uint32_t>(block.study));
  put<std::uint64_t>(buf_, block.begin);
  put<std::uint32_t>(buf_, static_cast<std::uint32_t>(block.metrics.size()));
  put<std::uint32_t>(buf_, static_cast<std::uint32_t>(block.extra.size()));
  for (const double v : block.extra) put<double>(buf_, v);
  for (const DesignMetrics& m : block.metrics) {
    put<std::uint8_t>(buf_, static_cast<std::uint8_t>(m.status));
    put<std::uint8_t>(buf_, m.mode);
    put<std::uint8_t>(buf_, m.feasible_modes);
    put<std::int8_t>(buf_, m.peak_motor);
    put<std::int32_t>(buf_, m.fail_sample);
    put<std::int32_t>(buf_, m.peak_sample);
    put<double>(buf_, m.peak_torque);
    for (const double v : m.peak_torque_motor) put<double>(buf_, v);
    for (const double v : m.rms_torque) put<double>(buf_, v);
    put<double>(buf_, m.min_type1_margin);
    put<double>(buf_, m.min_type2_margin);
  }
  put<std::uint32_t>(buf_, crc32(buf_.data(), buf_.size()));
  write_all(fd_, buf_.data(), buf_.size(), path_);
  if (now_seconds() - last_sync_ > 1.0) sync();
}

void CheckpointWriter::sync() {
  wait_first_sync(true);
  if (fd_ >= 0 && ::fsync(fd_) != 0) {
    throw std::runtime_error(path_.string() + ": cannot fsync checkpoint: " + std::strerror(errno));
  }
  last_sync_ = now_seconds();
}

void CheckpointWriter::remove() {
  wait_first_sync(false);  // the log goes: whether it reached the disk no longer matters
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  std::error_code ec;
  std::filesystem::remove(path_, ec);
}

CheckpointReader::CheckpointReader(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path.string() + ": cannot read checkpoint");
  data_.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  const unsigned char* p = data_.data();
  const auto bad = [&] { return std::runtime_error(path.string() + ": not a pkmx checkpoint (bad header)"); };
  if (data_.size() < 12 || std::memcmp(p, kMagic, 8) != 0) throw bad();
  p += 8;
  const auto hash_len = get<std::uint32_t>(p);
  if (hash_len > 256 || data_.size() < 12 + hash_len + 28) throw bad();
  header_.job_hash.assign(reinterpret_cast<const char*>(p), hash_len);
  p += hash_len;
  header_.shard_k = get<std::uint64_t>(p);
  header_.shard_n = get<std::uint64_t>(p);
  header_.block_size = get<std::uint64_t>(p);
  const auto stored = get<std::uint32_t>(p);
  pos_ = static_cast<std::size_t>(p - data_.data());
  if (crc32(data_.data(), pos_ - 4) != stored) throw bad();
  valid_ = pos_;
}

bool CheckpointReader::read_record() {
  if (ended_) return false;
  const std::size_t head = 4 + 4 + 8 + 4 + 4;
  if (data_.size() - pos_ < head) return ended_ = true, false;
  const unsigned char* p = data_.data() + pos_;
  const auto magic = get<std::uint32_t>(p);
  const auto study = get<std::uint32_t>(p);
  const auto begin = get<std::uint64_t>(p);
  const auto count = get<std::uint32_t>(p);
  const auto extra = get<std::uint32_t>(p);
  const std::size_t size = head + static_cast<std::size_t>(extra) * 8 + static_cast<std::size_t>(count) * kRowBytes + 4;
  if (magic != kRecordMagic || data_.size() - pos_ < size) return ended_ = true, false;
  const unsigned char* end = data_.data() + pos_ + size - 4;
  const unsigned char* q = end;
  if (crc32(data_.data() + pos_, size - 4) != get<std::uint32_t>(q)) return ended_ = true, false;
  ResultBlock b;
  b.study = static_cast<int>(study);
  b.begin = begin;
  b.extra.resize(extra);
  for (double& v : b.extra) v = get<double>(p);
  b.metrics.resize(count);
  for (DesignMetrics& m : b.metrics) {
    m.status = static_cast<DesignStatus>(get<std::uint8_t>(p));
    m.mode = get<std::uint8_t>(p);
    m.feasible_modes = get<std::uint8_t>(p);
    m.peak_motor = get<std::int8_t>(p);
    m.fail_sample = get<std::int32_t>(p);
    m.peak_sample = get<std::int32_t>(p);
    m.peak_torque = get<double>(p);
    for (double& v : m.peak_torque_motor) v = get<double>(p);
    for (double& v : m.rms_torque) v = get<double>(p);
    m.min_type1_margin = get<double>(p);
    m.min_type2_margin = get<double>(p);
  }
  pos_ += size;
  pending_ = std::move(b);
  return true;
}

bool CheckpointReader::next(int study, ResultBlock& block) {
  if (!pending_ && !read_record()) return false;
  if (pending_->study != study) return false;
  block = std::move(*pending_);
  pending_.reset();
  valid_ = pos_;
  ++blocks_;
  return true;
}

}  // namespace pkmx
