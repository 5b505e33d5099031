#pragma once
/// @file sha256.hpp
/// SHA-256 (FIPS 180-4, identical to FIPS 180-2 for this function), self-contained so the
/// exporter needs no crypto dependency. Used to fingerprint exported files, not for security.

#include <array>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>

namespace pkmx {

/// Incremental SHA-256: update() any number of times, then digest() once.
class Sha256 {
 public:
  Sha256();
  /// Appends bytes to the message. Must not be called after digest().
  void update(const void* data, std::size_t size);
  void update(std::string_view text) { update(text.data(), text.size()); }
  /// Finishes the message and returns the 32-byte digest (the object is then spent).
  std::array<std::uint8_t, 32> digest();
  /// digest() as 64 lower-case hexadecimal characters.
  std::string hex_digest();

 private:
  void compress(const std::uint8_t* block);

  std::array<std::uint32_t, 8> state_;
  std::array<std::uint8_t, 64> buffer_{};
  std::size_t buffered_ = 0;
  std::uint64_t length_ = 0;  // message length in bytes
  bool finished_ = false;
};

/// SHA-256 of a byte string, as lower-case hex.
std::string sha256_hex(std::string_view data);

/// SHA-256 of a file's contents, as lower-case hex. Throws std::runtime_error naming the file
/// when it cannot be read.
std::string sha256_file_hex(const std::filesystem::path& file);

}  // namespace pkmx
