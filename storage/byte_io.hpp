#pragma once
/// @file byte_io.hpp
/// Native-endian byte buffers for the checkpoint logs' records (storage/optimise_checkpoint.hpp
/// and what its callers put in blobs): plain values, arrays, length-prefixed vectors and
/// strings. The reader never reads past its end: a short or damaged buffer makes get() false.

#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

namespace pkmx {

struct ByteWriter {
  std::vector<unsigned char> data;

  template <class T>
  void put(const T& v) {
    const auto* p = reinterpret_cast<const unsigned char*>(&v);
    data.insert(data.end(), p, p + sizeof(T));
  }
  template <class T>
  void put_array(const T* v, std::size_t n) {
    const auto* p = reinterpret_cast<const unsigned char*>(v);
    data.insert(data.end(), p, p + n * sizeof(T));
  }
  /// A u64 count, then the elements.
  template <class T>
  void put_vector(const std::vector<T>& v) {
    put(static_cast<std::uint64_t>(v.size()));
    put_array(v.data(), v.size());
  }
  /// A u32 length, then the characters.
  void put_string(const std::string& s) {
    put(static_cast<std::uint32_t>(s.size()));
    data.insert(data.end(), s.begin(), s.end());
  }
};

/// Reads [pos, end) of p.
struct ByteReader {
  const unsigned char* p;
  std::size_t pos, end;

  template <class T>
  bool get(T& v) {
    if (end - pos < sizeof(T)) return false;
    std::memcpy(&v, p + pos, sizeof(T));
    pos += sizeof(T);
    return true;
  }
  template <class T>
  bool get_array(std::vector<T>& v, std::size_t n) {
    if (n > (end - pos) / sizeof(T)) return false;
    v.resize(n);
    if (n) std::memcpy(v.data(), p + pos, n * sizeof(T));
    pos += n * sizeof(T);
    return true;
  }
  template <class T>
  bool get_vector(std::vector<T>& v) {
    std::uint64_t n = 0;
    return get(n) && get_array(v, static_cast<std::size_t>(n));
  }
  bool get_string(std::string& s) {
    std::uint32_t n = 0;
    if (!get(n) || n > end - pos) return false;
    s.assign(reinterpret_cast<const char*>(p + pos), n);
    pos += n;
    return true;
  }
  bool done() const { return pos == end; }
};

}  // namespace pkmx
