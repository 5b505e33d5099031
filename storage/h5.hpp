#pragma once
/// @file h5.hpp
/// A small RAII layer over the HDF5 C API (in the spirit of HighFive).
///
/// Ownership: every hid_t lives in a move-only handle that closes it with the matching
/// H5*close, so no code path (exceptions included) leaks an HDF5 object.
///
/// Errors: every HDF5 C call goes through one checked wrapper that throws pkmx::h5::Error with
/// "FILE: OBJECT-PATH: OPERATION failed: INNERMOST-HDF5-MESSAGE", e.g.
/// "out.h5: /studies/3RRR/peak_torque: H5Dwrite failed: ...". HDF5's own printing of its error
/// stack to stderr is switched off (per thread, before the first call a thread makes) because
/// the exception carries the message and stderr noise from expected failures (probing) hides
/// the real ones.
///
/// Threads: the Debian libhdf5 is built thread-safe, which means the library holds one global
/// lock, so concurrent use from several threads is safe but serialised. With a non-thread-safe
/// build, callers must serialise all use themselves. A single handle must not be used from two
/// threads at once either way.
///
/// Strings (attributes and string datasets) are written as fixed-length, NUL-padded UTF-8
/// strings (H5T_STR_NULLPAD, H5T_CSET_UTF8): h5py reads them as bytes (numpy 'S'), which
/// .decode() turns into str, and fixed length keeps h5dump, MATLAB and pandas happy. Trailing
/// NUL characters of a value are not preserved. Reading also accepts variable-length strings so
/// that files annotated by Python tools can be read back.

#include <hdf5.h>

#include <concepts>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

namespace pkmx::h5 {

/// Thrown by every failing operation of this layer. what() names the file, the object path and
/// the operation, and ends with HDF5's innermost error message when there is one (one line: an
/// operating-system failure is reduced to its strerror text, e.g. "No space left on device").
/// A plain Error is a run-time or environment failure (writing, disk full, permissions).
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A file given as input is unusable: missing, not HDF5, truncated, damaged (a bad checksum, an
/// unreadable object) or lacking what the reader expects. Every failure on a file opened with
/// File::open_read is one. The CLI exits with code 2 (bad input).
class InputError : public Error {
 public:
  using Error::Error;
};

/// Another process holds the file: a run writing the same output (AtomicFile's lock), or HDF5's
/// own file lock. The CLI exits with code 1; the message mentions HDF5_USE_FILE_LOCKING for
/// file systems whose locks do not work (docs/cluster.md).
class LockedError : public Error {
 public:
  using Error::Error;
};

/// True once an HDF5 file failed to close (a flush that hit a full disk, say). HDF5 1.10 keeps
/// such a file's id pointing at freed memory, and its exit-time clean-up (H5close) would crash
/// on it, so this layer then skips H5close at exit (the process ends anyway; the file is lost).
[[nodiscard]] bool close_failed() noexcept;

/// The largest dataset, in bytes, read_all/read_rows read from an input file (default 16 GiB);
/// a damaged file claiming more is an InputError. The fuzz targets lower it.
[[nodiscard]] std::size_t input_read_limit() noexcept;
void set_input_read_limit(std::size_t bytes) noexcept;

/// Maps a C++ element type to its native HDF5 type. Only the specialisations below exist, so
/// an unsupported type fails at compile time (see the Element concept).
template <class T>
struct NativeType;

template <>
struct NativeType<double> {
  static hid_t id() { return H5T_NATIVE_DOUBLE; }
};
template <>
struct NativeType<float> {
  static hid_t id() { return H5T_NATIVE_FLOAT; }
};
template <>
struct NativeType<std::int64_t> {
  static hid_t id() { return H5T_NATIVE_INT64; }
};
template <>
struct NativeType<std::int32_t> {
  static hid_t id() { return H5T_NATIVE_INT32; }
};
template <>
struct NativeType<std::uint8_t> {
  static hid_t id() { return H5T_NATIVE_UINT8; }
};
template <>
struct NativeType<std::int8_t> {
  static hid_t id() { return H5T_NATIVE_INT8; }
};

/// Element types a dataset can hold: double, float, int64, int32, uint8, int8.
template <class T>
concept Element = requires {
  { NativeType<T>::id() } -> std::same_as<hid_t>;
};

/// Value that rows never written read back as: NaN for floating types (so a missing result is
/// distinguishable from a computed zero), 0 for integers.
template <Element T>
constexpr T fill_value() noexcept {
  if constexpr (std::is_floating_point_v<T>) {
    return std::numeric_limits<T>::quiet_NaN();
  } else {
    return T{0};
  }
}

namespace detail {

/// Records that an H5*close failed (see close_failed()).
void note_close_failure() noexcept;

/// Move-only owner of one hid_t, closed with Close. The destructor ignores close errors because
/// it cannot throw; code that must know (File::close, AtomicFile::commit) closes explicitly.
template <herr_t (*Close)(hid_t)>
class Handle {
 public:
  Handle() noexcept = default;
  explicit Handle(hid_t id) noexcept : id_(id) {}
  ~Handle() { reset(); }
  Handle(Handle&& other) noexcept : id_(std::exchange(other.id_, H5I_INVALID_HID)) {}
  Handle& operator=(Handle&& other) noexcept {
    if (this != &other) {
      reset();
      id_ = std::exchange(other.id_, H5I_INVALID_HID);
    }
    return *this;
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;

  [[nodiscard]] hid_t get() const noexcept { return id_; }
  explicit operator bool() const noexcept { return id_ >= 0; }
  /// Gives up ownership without closing.
  hid_t release() noexcept { return std::exchange(id_, H5I_INVALID_HID); }
  void reset() noexcept {
    if (id_ >= 0 && Close(id_) < 0) {
      note_close_failure();
    }
    id_ = H5I_INVALID_HID;
  }

 private:
  hid_t id_ = H5I_INVALID_HID;
};

using FileHandle = Handle<&H5Fclose>;
using GroupHandle = Handle<&H5Gclose>;
using DatasetHandle = Handle<&H5Dclose>;
using AttributeHandle = Handle<&H5Aclose>;
using DataspaceHandle = Handle<&H5Sclose>;
using DatatypeHandle = Handle<&H5Tclose>;
using PropListHandle = Handle<&H5Pclose>;
using ObjectHandle = Handle<&H5Oclose>;

}  // namespace detail

/// Attribute access shared by Group and Dataset (CRTP: Derived provides id(), file_name() and
/// path()). Attributes are meant for small metadata: HDF5 keeps them in the object header,
/// where one attribute must stay under 64 KiB.
///
/// Writing an attribute that already exists replaces it (type and shape may change).
template <class Derived>
class Annotated {
 public:
  /// True when the object has an attribute called name.
  [[nodiscard]] bool has_attribute(std::string_view name) const;

  /// Scalar fixed-length UTF-8 string.
  void write_attribute(std::string_view name, std::string_view value);
  /// Scalar native double.
  void write_attribute(std::string_view name, double value);
  /// Scalar native 64-bit integer.
  void write_attribute(std::string_view name, std::int64_t value);
  /// Any other integer type is stored as int64, so writing `3` or a std::size_t needs no cast.
  /// Throws Error when the value does not fit in int64.
  template <std::integral I>
    requires(!std::same_as<I, bool> && !std::same_as<I, std::int64_t>)
  void write_attribute(std::string_view name, I value) {
    if (!std::in_range<std::int64_t>(value)) {
      fail_int64_range(name);
    }
    write_attribute(name, static_cast<std::int64_t>(value));
  }
  /// 1-D array of doubles (may be empty).
  void write_attribute(std::string_view name, const std::vector<double>& value);
  /// 1-D array of 64-bit integers (may be empty).
  void write_attribute(std::string_view name, const std::vector<std::int64_t>& value);
  /// 1-D array of fixed-length UTF-8 strings, all padded to the longest (may be empty).
  void write_attribute(std::string_view name, const std::vector<std::string>& value);

  /// Reads an attribute as T, one of std::string, double, std::int64_t, std::vector<double>,
  /// std::vector<std::int64_t>, std::vector<std::string>. Numbers are converted by HDF5 (an
  /// integer attribute reads as double); a scalar T requires exactly one stored element, a
  /// vector T accepts a scalar as one element. Throws Error when the attribute is missing or
  /// holds the wrong kind (string vs number).
  template <class T>
  [[nodiscard]] T read_attribute(std::string_view name) const {
    T value{};
    read_attribute_into(name, value);
    return value;
  }

  /// Attribute names in name order.
  [[nodiscard]] std::vector<std::string> attribute_names() const;

 private:
  void read_attribute_into(std::string_view name, std::string& out) const;
  void read_attribute_into(std::string_view name, double& out) const;
  void read_attribute_into(std::string_view name, std::int64_t& out) const;
  void read_attribute_into(std::string_view name, std::vector<double>& out) const;
  void read_attribute_into(std::string_view name, std::vector<std::int64_t>& out) const;
  void read_attribute_into(std::string_view name, std::vector<std::string>& out) const;
  [[noreturn]] void fail_int64_range(std::string_view name) const;

  const Derived& self() const noexcept { return static_cast<const Derived&>(*this); }
};

class Group;
class File;

/// An open dataset: a fixed-size array of dims() whose first dimension counts rows. Row-wise
/// access always covers whole rows (all further dimensions), in row-major order.
///
/// Element conversion: T need not equal the stored type; HDF5 converts (reading a float
/// dataset as double is exact, writing doubles into an int8 dataset rounds and clamps).
class Dataset : public Annotated<Dataset> {
 public:
  /// Current extent, dims()[0] being the row count (empty for a scalar dataset made elsewhere).
  [[nodiscard]] std::vector<hsize_t> dims() const;
  /// dims()[0]. Throws Error for a scalar dataset, which has no rows (read_all still works).
  [[nodiscard]] hsize_t rows() const;
  /// Total number of elements (product of dims()).
  [[nodiscard]] std::size_t size() const;

  /// Writes rows [first_row, first_row + count) from count * (product of dims()[1..]) values
  /// at data. count = 0 does nothing. Throws Error when the rows pass the end of the dataset.
  template <Element T>
  void write_rows(hsize_t first_row, hsize_t count, const T* data) {
    write_rows_raw(first_row, count, NativeType<T>::id(), data);
  }
  /// Writes the whole dataset; values.size() must equal size().
  template <Element T>
  void write_all(const std::vector<T>& values) {
    write_all_raw(values.size(), NativeType<T>::id(), values.data());
  }
  /// Reads the whole dataset (size() values, row-major). On an input file, a dataset larger
  /// than input_read_limit() bytes is an InputError rather than an allocation that fails.
  template <Element T>
  [[nodiscard]] std::vector<T> read_all() const {
    check_read_size(size(), sizeof(T));
    std::vector<T> out(size());
    read_all_raw(NativeType<T>::id(), out.data(), out.size());
    return out;
  }
  /// Reads rows [first_row, first_row + count). Throws Error when they pass the end.
  template <Element T>
  [[nodiscard]] std::vector<T> read_rows(hsize_t first_row, hsize_t count) const {
    check_read_size(row_values(first_row, count), sizeof(T));
    std::vector<T> out(row_values(first_row, count));
    read_rows_raw(first_row, count, NativeType<T>::id(), out.data());
    return out;
  }
  /// Reads a string dataset (fixed- or variable-length) as one string per element.
  [[nodiscard]] std::vector<std::string> read_strings() const;

  /// Stores one chunk as it is, bypassing the filters (H5Dwrite_chunk): first_row is the
  /// chunk's first row (a multiple of the chunk's rows), bytes what the dataset's filter
  /// pipeline would have made of the whole chunk (an edge chunk padded to full size with the
  /// fill value), e.g. encode_shuffle_deflate's output. An interruption point like write_rows.
  void write_chunk(hsize_t first_row, const void* bytes, std::size_t size);

  /// The raw id, for C API calls this layer does not cover; ownership stays here.
  [[nodiscard]] hid_t id() const noexcept { return handle_.get(); }
  /// The file name used in error messages.
  [[nodiscard]] const std::string& file_name() const noexcept { return file_; }
  /// Absolute path of the dataset inside the file.
  [[nodiscard]] const std::string& path() const noexcept { return path_; }
  /// True when the file was opened read-only, as an input: failures throw InputError.
  [[nodiscard]] bool reads_input() const noexcept { return input_; }

 private:
  friend class Group;
  Dataset(detail::DatasetHandle handle, std::string file, std::string path, bool input);

  void write_rows_raw(hsize_t first_row, hsize_t count, hid_t mem_type, const void* data);
  void write_all_raw(std::size_t count, hid_t mem_type, const void* data);
  void read_all_raw(hid_t mem_type, void* data, std::size_t count) const;
  void read_rows_raw(hsize_t first_row, hsize_t count, hid_t mem_type, void* data) const;
  std::size_t row_values(hsize_t first_row, hsize_t count) const;
  void check_read_size(std::size_t values, std::size_t value_size) const;

  detail::DatasetHandle handle_;
  std::string file_;
  std::string path_;
  bool input_ = false;
};

/// What the filters of create_dataset with deflate_level in 1..9 (HDF5's shuffle, then its
/// deflate at that level) make of one chunk of `size` bytes of elements of element_size bytes,
/// computed without HDF5 (byte shuffle, then zlib's compress2, which is what HDF5's deflate
/// filter calls): byte-for-byte the stored chunk, so chunks can be encoded on any thread and
/// stored with Dataset::write_chunk. Thread-safe; out is overwritten. Throws Error on a zlib
/// failure (out of memory).
void encode_shuffle_deflate(const void* data, std::size_t size, std::size_t element_size, int level,
                            std::vector<unsigned char>& out);

/// An open group. Names passed to its members are relative to it (an absolute "/a/b" resolves
/// from the file root, as in HDF5); intermediate groups are never created implicitly.
class Group : public Annotated<Group> {
 public:
  /// Creates a child group that tracks and indexes link creation order, so children() lists
  /// its members in the order they were made. Throws Error if name already exists.
  Group create_group(std::string_view name);
  /// Opens an existing child group.
  [[nodiscard]] Group open_group(std::string_view name) const;
  /// True when name (a link name or a relative path) resolves to an object. Missing
  /// intermediate groups and dangling links give false rather than an error.
  [[nodiscard]] bool exists(std::string_view name) const;
  /// Names of the direct members: in creation order for groups made by this layer (or any group
  /// tracking creation order, e.g. h5py's track_order=True), in name order otherwise.
  [[nodiscard]] std::vector<std::string> children() const;

  /// Creates a fixed-size dataset of T with extent dims (dims[0] = rows, rank 1 to 32).
  ///
  /// Layout: chunked with chunk {clamp(chunk_rows, 1, rows), dims[1], ...}, i.e. whole rows per
  /// chunk, so a row block write touches few chunks; with deflate_level in 1..9 the chunks go
  /// through the shuffle and deflate filters, 0 stores them uncompressed. A dataset with zero
  /// elements (rows = 0 or any other dim 0) cannot be chunked (HDF5 requires non-zero chunk
  /// dims no larger than fixed dims), so it is stored contiguous and unfiltered.
  ///
  /// Rows never written read back as fill_value<T>() (NaN for floating types, 0 otherwise);
  /// with chunking, chunks never written take no space in the file.
  template <Element T>
  Dataset create_dataset(std::string_view name, const std::vector<hsize_t>& dims,
                         hsize_t chunk_rows, int deflate_level = 4) {
    const T fill = fill_value<T>();
    return create_dataset_raw(name, dims, chunk_rows, deflate_level, NativeType<T>::id(), &fill);
  }
  /// Creates and writes a 1-D contiguous dataset of fixed-length UTF-8 strings, padded to the
  /// longest, for small tables such as status names (may be empty).
  Dataset create_string_dataset(std::string_view name, const std::vector<std::string>& values);
  /// Opens an existing dataset.
  [[nodiscard]] Dataset open_dataset(std::string_view name) const;

  /// The raw id, for C API calls this layer does not cover; ownership stays here.
  [[nodiscard]] hid_t id() const noexcept { return handle_.get(); }
  /// The file name used in error messages.
  [[nodiscard]] const std::string& file_name() const noexcept { return file_; }
  /// Absolute path of the group inside the file ("/" for the root).
  [[nodiscard]] const std::string& path() const noexcept { return path_; }
  /// True when the file was opened read-only, as an input: failures throw InputError.
  [[nodiscard]] bool reads_input() const noexcept { return input_; }

 private:
  friend class File;
  Group(detail::GroupHandle handle, std::string file, std::string path, bool input);
  Dataset create_dataset_raw(std::string_view name, const std::vector<hsize_t>& dims,
                             hsize_t chunk_rows, int deflate_level, hid_t type, const void* fill);

  detail::GroupHandle handle_;
  std::string file_;
  std::string path_;
  bool input_ = false;
};

extern template class Annotated<Group>;
extern template class Annotated<Dataset>;

/// An open HDF5 file. Groups and datasets obtained from it keep the underlying file open until
/// they are destroyed too (HDF5's weak close), so they may outlive the File object.
class File {
 public:
  /// Creates path, truncating an existing file. The root group tracks link creation order.
  static File create(const std::filesystem::path& path);
  /// Opens an existing file read-only, as an input: a missing file, one that is not HDF5 and
  /// one HDF5 cannot open (truncated, damaged) throw InputError naming it, as does every later
  /// failure on the file and its objects; HDF5's lock refusal (another process writing it)
  /// throws LockedError.
  static File open_read(const std::filesystem::path& path);
  /// Opens an existing file for reading and writing.
  static File open_rw(const std::filesystem::path& path);
  /// Opens the HDF5 file image data[0, size) held in memory (HDF5's core driver; the bytes are
  /// copied), read-only and as an input, like open_read; name is what messages call it.
  static File open_image(const void* data, std::size_t size, const std::string& name);

  /// The path the file was created or opened with.
  [[nodiscard]] const std::filesystem::path& path() const noexcept { return path_; }
  /// The root group "/".
  [[nodiscard]] Group root() const;
  /// Flushes all buffers of the file (and of files mounted in it) to the OS (H5F_SCOPE_GLOBAL).
  /// This does not fsync; AtomicFile::commit does.
  void flush();
  /// Closes the file now, reporting failure (the destructor cannot). No-op when closed.
  void close();
  /// False after close() or when moved from.
  [[nodiscard]] bool is_open() const noexcept { return static_cast<bool>(handle_); }
  /// The raw id, for C API calls this layer does not cover; ownership stays here.
  [[nodiscard]] hid_t id() const noexcept { return handle_.get(); }

 private:
  friend class AtomicFile;
  File() = default;
  File(detail::FileHandle handle, std::filesystem::path path, bool input);
  static File create_with(const std::filesystem::path& path, H5F_close_degree_t degree);
  static File open_with(const std::filesystem::path& path, unsigned flags);

  detail::FileHandle handle_;
  std::filesystem::path path_;
  std::string name_;  // path_ as text, for error messages
  bool input_ = false;
};

/// Writes PATH all-or-nothing: the data goes to "PATH.partial", and commit() makes it PATH.
///
/// commit() closes the file, fsyncs it, renames PATH.partial to PATH (rename(2) replaces an
/// existing PATH atomically) and fsyncs the directory so the rename itself is durable. Until
/// commit() returns, an existing PATH is untouched; destroying the AtomicFile without commit
/// (exception, early return) closes and removes PATH.partial. A crash or kill -9 at any point
/// leaves at most a stale PATH.partial (truncated by the next AtomicFile for PATH), never a
/// file at PATH that looks whole but is not.
///
/// One writer per PATH: the constructor takes an exclusive lock (an open-file-description lock,
/// F_OFD_SETLK) on PATH.partial before HDF5 truncates it, held until commit() or destruction;
/// when another process holds it, the constructor throws LockedError ("another run holds PATH")
/// and touches nothing. Where the file system has no working locks (ENOLCK, EOPNOTSUPP) the lock
/// is skipped.
///
/// Write failures: when any write, flush or close fails (a full disk, a quota), the Error says
/// which file and why; the destructor then removes PATH.partial, and PATH is never touched.
///
/// Every Group and Dataset obtained from file() must be destroyed before commit(): the file is
/// opened with HDF5's semi close degree, so commit() refuses (throws, nothing changes, retry
/// allowed) rather than leave objects that would keep writing into PATH after the rename. They
/// must not outlive the AtomicFile either. One writer per PATH at a time.
class AtomicFile {
 public:
  /// Tag of the constructor that leaves the HDF5 file's creation to create().
  struct Deferred {};

  /// Creates (truncating) PATH.partial.
  explicit AtomicFile(std::filesystem::path path);
  /// Takes PATH.partial as the constructor above does (creates it, locks it: a missing or
  /// unwritable folder and another run on PATH fail here) but creates the HDF5 file in it only
  /// when create() is called, e.g. by a task beside the first computations instead of on a
  /// program's start-up path (HDF5's initialisation and the file's creation take milliseconds).
  AtomicFile(std::filesystem::path path, Deferred);
  /// Discards PATH.partial unless committed; never throws.
  ~AtomicFile();
  AtomicFile(AtomicFile&& other) noexcept;
  /// Discards this object's uncommitted file first.
  AtomicFile& operator=(AtomicFile&& other) noexcept;
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  /// Creates the HDF5 file (truncating PATH.partial) of a deferred AtomicFile; a no-op once it
  /// exists. Throws Error on failure, after which the destructor removes PATH.partial.
  void create();
  /// The file being written (its path() is PATH.partial), once created. Closed after commit().
  [[nodiscard]] File& file() noexcept { return file_; }
  /// The final PATH.
  [[nodiscard]] const std::filesystem::path& path() const noexcept { return path_; }
  /// PATH.partial.
  [[nodiscard]] const std::filesystem::path& partial_path() const noexcept { return partial_; }
  /// Publishes the file at PATH (see the class comment). Throws Error on failure, after which
  /// the destructor removes PATH.partial, except when objects are still open (then nothing has
  /// happened and commit() may be retried). Throws when called twice, or before create().
  void commit();
  /// True once the rename has happened.
  [[nodiscard]] bool committed() const noexcept { return committed_; }

 private:
  void discard() noexcept;

  std::filesystem::path path_;
  std::filesystem::path partial_;
  File file_;
  int lock_fd_ = -1;    // holds the OFD lock on PATH.partial
  bool armed_ = false;  // this object owns PATH.partial and must remove it if not committed
  bool created_ = false;  // the HDF5 file exists in PATH.partial
  bool committed_ = false;
};

}  // namespace pkmx::h5
