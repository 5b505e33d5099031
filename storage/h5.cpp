#include "storage/h5.hpp"
#include "storage/interrupt.hpp"

#include <fcntl.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <memory>
#include <atomic>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <functional>
#include <system_error>

namespace pkmx::h5 {
namespace {

using detail::AttributeHandle;
using detail::DatasetHandle;
using detail::DataspaceHandle;
using detail::DatatypeHandle;
using detail::FileHandle;
using detail::GroupHandle;
using detail::ObjectHandle;
using detail::PropListHandle;

/// What an operation acts on, for error messages. Views only: build it from named strings,
/// never from temporaries.
struct Where {
  std::string_view file;
  std::string_view path;
  bool input = false;  // the file is an input (opened read-only): failures are InputError
};

[[noreturn]] void fail(const Where& where, std::string_view what) {
  std::string message;
  message.reserve(where.file.size() + where.path.size() + what.size() + 4);
  message.append(where.file).append(": ").append(where.path).append(": ").append(what);
  if (where.input) {
    throw InputError(message);
  }
  throw Error(message);
}

std::atomic<bool> g_close_failed{false};

extern "C" void terminate_hdf5() {
  // See close_failed(): with a file whose close failed, HDF5's clean-up would touch freed memory.
  if (!g_close_failed.load()) {
    H5close();
  }
}

/// Before the first HDF5 call of the process: HDF5's own exit handler is replaced by
/// terminate_hdf5, which skips the clean-up once a close has failed.
void take_over_library_exit() {
  static const bool done = [] {
    H5dont_atexit();  // effective only before the library initialises, hence here
    std::atexit(terminate_hdf5);
    return true;
  }();
  static_cast<void>(done);
}

/// HDF5's innermost message on one line. Operating-system failures (HDF5 writes "..., errno =
/// 28, error message = 'No space left on device', ..." with a time stamp and buffer addresses)
/// are reduced to "WHAT: No space left on device".
std::string tidy(std::string desc) {
  const std::string marker = "error message = '";
  if (const std::size_t at = desc.find(marker); at != std::string::npos) {
    const std::size_t from = at + marker.size();
    const std::size_t to = desc.find('\'', from);
    std::string head = desc.substr(0, desc.find_first_of(":,"));
    desc = head + ": " + desc.substr(from, to == std::string::npos ? std::string::npos : to - from);
  }
  std::replace(desc.begin(), desc.end(), '\n', ' ');
  return desc;
}

herr_t keep_innermost(unsigned n, const H5E_error2_t* err, void* data) {
  // Walking upward, entry 0 is where HDF5 detected the problem; outer entries only say which
  // API layers passed it on.
  if (n == 0 && err->desc != nullptr) {
    *static_cast<std::string*>(data) = err->desc;
  }
  return 0;
}

std::string innermost_hdf5_message() {
  std::string message;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_UPWARD, keep_innermost, &message);
  return tidy(std::move(message));
}

// Also at load time: HDF5's macros (H5F_ACC_RDONLY, H5P_FILE_ACCESS, H5T_NATIVE_DOUBLE) call
// H5open() as they are evaluated, which can come before any function of this layer runs.
[[maybe_unused]] const bool g_library_exit_taken = (take_over_library_exit(), true);

void silence_hdf5_error_printing() {
  // Thread-safe builds keep one error stack (and its auto-print setting) per thread.
  thread_local const bool silenced = [] {
    take_over_library_exit();
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    return true;
  }();
  static_cast<void>(silenced);
}

constexpr const char* kLockHint =
    "; on a file system without working locks (some NFS, Lustre, GPFS) set "
    "HDF5_USE_FILE_LOCKING=FALSE (docs/cluster.md)";

template <class R>
bool failed(R result) {
  if constexpr (std::is_enum_v<R>) {
    return static_cast<std::underlying_type_t<R>>(result) < 0;
  } else if constexpr (std::is_unsigned_v<R>) {
    return result == 0;  // size getters (H5Tget_size) report failure as 0
  } else {
    return result < 0;
  }
}

/// The one checked wrapper every HDF5 call goes through.
template <class F, class... Args>
auto call(const Where& where, const char* operation, F&& function, Args&&... args) {
  silence_hdf5_error_printing();
  auto result = std::invoke(std::forward<F>(function), std::forward<Args>(args)...);
  if (failed(result)) {
    std::string what = std::string(operation) + " failed";
    if (std::string inner = innermost_hdf5_message(); !inner.empty()) {
      what.append(": ").append(inner);
    }
    fail(where, what);
  }
  return result;
}

// Stringising the function keeps the reported operation name in step with the call.
#define PKMX_H5(where, function, ...) call(where, #function, function, __VA_ARGS__)

std::string join(std::string_view parent, std::string_view name) {
  if (!name.empty() && name.front() == '/') {
    return std::string(name);
  }
  std::string path(parent);
  if (path.empty() || path.back() != '/') {
    path += '/';
  }
  path.append(name);
  return path;
}

std::string attribute_where(std::string_view object_path, std::string_view name) {
  std::string text(object_path);
  text.append(" attribute \"").append(name).append("\"");
  return text;
}

std::size_t product(const std::vector<hsize_t>& dims, std::size_t from = 0) {
  std::size_t n = 1;
  for (std::size_t i = from; i < dims.size(); ++i) {
    n *= static_cast<std::size_t>(dims[i]);
  }
  return n;
}

PropListHandle make_plist(const Where& where, hid_t plist_class) {
  return PropListHandle{PKMX_H5(where, H5Pcreate, plist_class)};
}

void track_link_order(const Where& where, hid_t group_create_plist) {
  PKMX_H5(where, H5Pset_link_creation_order, group_create_plist,
          static_cast<unsigned>(H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED));
}

DataspaceHandle scalar_space(const Where& where) {
  return DataspaceHandle{PKMX_H5(where, H5Screate, H5S_SCALAR)};
}

DataspaceHandle simple_space(const Where& where, const std::vector<hsize_t>& dims) {
  return DataspaceHandle{
      PKMX_H5(where, H5Screate_simple, static_cast<int>(dims.size()), dims.data(), nullptr)};
}

std::vector<hsize_t> extent(const Where& where, hid_t space) {
  const int rank = PKMX_H5(where, H5Sget_simple_extent_ndims, space);
  std::vector<hsize_t> dims(static_cast<std::size_t>(rank));
  PKMX_H5(where, H5Sget_simple_extent_dims, space, dims.data(), nullptr);
  return dims;
}

std::size_t element_count(const Where& where, hid_t space) {
  return static_cast<std::size_t>(PKMX_H5(where, H5Sget_simple_extent_npoints, space));
}

/// Fixed-length, NUL-padded UTF-8 string type of size bytes (HDF5 rejects size 0).
DatatypeHandle fixed_string_type(const Where& where, std::size_t size,
                                 H5T_cset_t cset = H5T_CSET_UTF8) {
  DatatypeHandle type{PKMX_H5(where, H5Tcopy, H5T_C_S1)};
  PKMX_H5(where, H5Tset_size, type.get(), std::max<std::size_t>(size, 1));
  PKMX_H5(where, H5Tset_strpad, type.get(), H5T_STR_NULLPAD);
  PKMX_H5(where, H5Tset_cset, type.get(), cset);
  return type;
}

std::size_t longest(const std::vector<std::string>& values) {
  std::size_t n = 1;
  for (const std::string& v : values) {
    n = std::max(n, v.size());
  }
  return n;
}

std::vector<char> pack(const std::vector<std::string>& values, std::size_t width) {
  std::vector<char> buffer(values.size() * width, '\0');
  for (std::size_t i = 0; i < values.size(); ++i) {
    std::memcpy(buffer.data() + i * width, values[i].data(), values[i].size());
  }
  return buffer;
}

/// Reads n string elements of file_type through read(mem_type, buffer), accepting both
/// fixed-length and variable-length storage.
std::vector<std::string> read_string_elements(const Where& where, hid_t file_type, hid_t space,
                                              std::size_t n,
                                              const std::function<void(hid_t, void*)>& read) {
  if (PKMX_H5(where, H5Tget_class, file_type) != H5T_STRING) {
    fail(where, "holds numbers, not strings");
  }
  std::vector<std::string> out;
  if (n == 0) {
    return out;
  }
  out.reserve(n);
  const H5T_cset_t cset = PKMX_H5(where, H5Tget_cset, file_type);
  if (PKMX_H5(where, H5Tis_variable_str, file_type) > 0) {
    DatatypeHandle mem{PKMX_H5(where, H5Tcopy, H5T_C_S1)};
    PKMX_H5(where, H5Tset_size, mem.get(), H5T_VARIABLE);
    PKMX_H5(where, H5Tset_cset, mem.get(), cset);
    std::vector<char*> pointers(n, nullptr);
    read(mem.get(), pointers.data());
    // HDF5 allocated the strings; give them back even if copying them throws.
    struct Reclaim {
      hid_t type;
      hid_t space;
      void* buffer;
      ~Reclaim() {
#if H5_VERSION_GE(1, 12, 0)
        H5Treclaim(type, space, H5P_DEFAULT, buffer);
#else
        // The 1.10 headers declare H5Treclaim, but only 1.12 libraries export it.
        H5Dvlen_reclaim(type, space, H5P_DEFAULT, buffer);
#endif
      }
    } reclaim{mem.get(), space, pointers.data()};
    for (const char* p : pointers) {
      out.emplace_back(p != nullptr ? p : "");
    }
    return out;
  }
  const std::size_t width = PKMX_H5(where, H5Tget_size, file_type);
  DatatypeHandle mem = fixed_string_type(where, width, cset);
  std::vector<char> buffer(n * width);
  read(mem.get(), buffer.data());
  for (std::size_t i = 0; i < n; ++i) {
    std::string_view value(buffer.data() + i * width, width);
    const std::size_t end = value.find_last_not_of('\0');
    out.emplace_back(end == std::string_view::npos ? std::string_view{} : value.substr(0, end + 1));
  }
  return out;
}

void write_attribute_data(const Where& where, hid_t object, const std::string& name,
                          hid_t file_type, hid_t mem_type, hid_t space, const void* data,
                          std::size_t count) {
  if (PKMX_H5(where, H5Aexists, object, name.c_str()) > 0) {
    PKMX_H5(where, H5Adelete, object, name.c_str());
  }
  AttributeHandle attribute{
      PKMX_H5(where, H5Acreate2, object, name.c_str(), file_type, space, H5P_DEFAULT, H5P_DEFAULT)};
  if (count > 0) {
    PKMX_H5(where, H5Awrite, attribute.get(), mem_type, data);
  }
}

template <class T>
void write_number_attribute(const Where& where, hid_t object, const std::string& name,
                            const std::vector<T>& values, bool scalar) {
  DataspaceHandle space = scalar ? scalar_space(where) : simple_space(where, {values.size()});
  write_attribute_data(where, object, name, NativeType<T>::id(), NativeType<T>::id(), space.get(),
                       values.data(), values.size());
}

template <class T>
std::vector<T> read_number_attribute(const Where& where, hid_t object, const std::string& name) {
  AttributeHandle attribute{PKMX_H5(where, H5Aopen, object, name.c_str(), H5P_DEFAULT)};
  DatatypeHandle type{PKMX_H5(where, H5Aget_type, attribute.get())};
  const H5T_class_t type_class = PKMX_H5(where, H5Tget_class, type.get());
  if (type_class == H5T_STRING) {
    fail(where, "holds strings, not numbers");
  }
  if (type_class != H5T_INTEGER && type_class != H5T_FLOAT) {
    fail(where, "holds neither integers nor floating-point numbers");
  }
  DataspaceHandle space{PKMX_H5(where, H5Aget_space, attribute.get())};
  std::vector<T> values(element_count(where, space.get()));
  if (!values.empty()) {
    PKMX_H5(where, H5Aread, attribute.get(), NativeType<T>::id(), values.data());
  }
  return values;
}

std::vector<std::string> read_string_attribute(const Where& where, hid_t object,
                                               const std::string& name) {
  AttributeHandle attribute{PKMX_H5(where, H5Aopen, object, name.c_str(), H5P_DEFAULT)};
  DatatypeHandle type{PKMX_H5(where, H5Aget_type, attribute.get())};
  DataspaceHandle space{PKMX_H5(where, H5Aget_space, attribute.get())};
  return read_string_elements(where, type.get(), space.get(), element_count(where, space.get()),
                              [&](hid_t mem_type, void* buffer) {
                                PKMX_H5(where, H5Aread, attribute.get(), mem_type, buffer);
                              });
}

template <class T>
T single(const Where& where, std::vector<T> values) {
  if (values.size() != 1) {
    fail(where, "holds " + std::to_string(values.size()) + " values, expected a scalar");
  }
  return std::move(values.front());
}

void check_rows(const Where& where, std::string_view operation, hsize_t first, hsize_t count,
                const std::vector<hsize_t>& dims) {
  if (dims.empty()) {
    fail(where, std::string(operation) + ": a scalar dataset has no rows");
  }
  const hsize_t rows = dims.front();
  if (count > rows || first > rows - count) {
    fail(where, std::string(operation) + ": rows [" + std::to_string(first) + ", " +
                    std::to_string(first + count) + ") pass the end of the dataset (" +
                    std::to_string(rows) + " rows)");
  }
}

/// Selects whole rows [first, first + count) in file_space and returns the matching memory
/// space.
DataspaceHandle select_rows(const Where& where, hid_t file_space, std::vector<hsize_t> dims,
                            hsize_t first, hsize_t count) {
  std::vector<hsize_t> start(dims.size(), 0);
  start[0] = first;
  dims[0] = count;
  PKMX_H5(where, H5Sselect_hyperslab, file_space, H5S_SELECT_SET, start.data(), nullptr,
          dims.data(), nullptr);
  return simple_space(where, dims);
}

void fsync_path(const std::filesystem::path& path, int flags) {
  const int fd = ::open(path.c_str(), flags | O_CLOEXEC);
  if (fd < 0) {
    throw Error(path.string() + ": open for fsync failed: " +
                std::error_code(errno, std::generic_category()).message());
  }
  const int rc = ::fsync(fd);
  const int fsync_errno = errno;
  ::close(fd);
  if (rc != 0) {
    throw Error(path.string() + ": fsync failed: " +
                std::error_code(fsync_errno, std::generic_category()).message());
  }
}

}  // namespace

bool close_failed() noexcept { return g_close_failed.load(); }

namespace {
std::atomic<std::size_t> g_input_read_limit{std::size_t{16} << 30};
}  // namespace

std::size_t input_read_limit() noexcept { return g_input_read_limit.load(); }
void set_input_read_limit(std::size_t bytes) noexcept { g_input_read_limit.store(bytes); }

void detail::note_close_failure() noexcept { g_close_failed.store(true); }

// ---------------------------------------------------------------------------------------------
// Annotated

template <class Derived>
bool Annotated<Derived>::has_attribute(std::string_view name) const {
  const std::string where_text = attribute_where(self().path(), name);
  const Where where{self().file_name(), where_text, self().reads_input()};
  return PKMX_H5(where, H5Aexists, self().id(), std::string(name).c_str()) > 0;
}

template <class Derived>
void Annotated<Derived>::write_attribute(std::string_view name, std::string_view value) {
  const std::string where_text = attribute_where(self().path(), name);
  const Where where{self().file_name(), where_text, self().reads_input()};
  DatatypeHandle type = fixed_string_type(where, value.size());
  DataspaceHandle space = scalar_space(where);
  std::vector<char> buffer(std::max<std::size_t>(value.size(), 1), '\0');
  std::memcpy(buffer.data(), value.data(), value.size());
  write_attribute_data(where, self().id(), std::string(name), type.get(), type.get(), space.get(),
                       buffer.data(), 1);
}

template <class Derived>
void Annotated<Derived>::write_attribute(std::string_view name, double value) {
  const std::string where_text = attribute_where(self().path(), name);
  write_number_attribute<double>({self().file_name(), where_text, self().reads_input()}, self().id(), std::string(name),
                                 {value}, true);
}

template <class Derived>
void Annotated<Derived>::write_attribute(std::string_view name, std::int64_t value) {
  const std::string where_text = attribute_where(self().path(), name);
  write_number_attribute<std::int64_t>({self().file_name(), where_text, self().reads_input()}, self().id(),
                                       std::string(name), {value}, true);
}

template <class Derived>
void Annotated<Derived>::write_attribute(std::string_view name, const std::vector<double>& value) {
  const std::string where_text = attribute_where(self().path(), name);
  write_number_attribute<double>({self().file_name(), where_text, self().reads_input()}, self().id(), std::string(name),
                                 value, false);
}

template <class Derived>
void Annotated<Derived>::write_attribute(std::string_view name,
                                         const std::vector<std::int64_t>& value) {
  const std::string where_text = attribute_where(self().path(), name);
  write_number_attribute<std::int64_t>({self().file_name(), where_text, self().reads_input()}, self().id(),
                                       std::string(name), value, false);
}

template <class Derived>
void Annotated<Derived>::write_attribute(std::string_view name,
                                         const std::vector<std::string>& value) {
  const std::string where_text = attribute_where(self().path(), name);
  const Where where{self().file_name(), where_text, self().reads_input()};
  const std::size_t width = longest(value);
  DatatypeHandle type = fixed_string_type(where, width);
  DataspaceHandle space = simple_space(where, {value.size()});
  const std::vector<char> buffer = pack(value, width);
  write_attribute_data(where, self().id(), std::string(name), type.get(), type.get(), space.get(),
                       buffer.data(), value.size());
}

template <class Derived>
void Annotated<Derived>::read_attribute_into(std::string_view name, std::string& out) const {
  const std::string where_text = attribute_where(self().path(), name);
  const Where where{self().file_name(), where_text, self().reads_input()};
  out = single(where, read_string_attribute(where, self().id(), std::string(name)));
}

template <class Derived>
void Annotated<Derived>::read_attribute_into(std::string_view name, double& out) const {
  const std::string where_text = attribute_where(self().path(), name);
  const Where where{self().file_name(), where_text, self().reads_input()};
  out = single(where, read_number_attribute<double>(where, self().id(), std::string(name)));
}

template <class Derived>
void Annotated<Derived>::read_attribute_into(std::string_view name, std::int64_t& out) const {
  const std::string where_text = attribute_where(self().path(), name);
  const Where where{self().file_name(), where_text, self().reads_input()};
  out = single(where, read_number_attribute<std::int64_t>(where, self().id(), std::string(name)));
}

template <class Derived>
void Annotated<Derived>::read_attribute_into(std::string_view name,
                                             std::vector<double>& out) const {
  const std::string where_text = attribute_where(self().path(), name);
  out = read_number_attribute<double>({self().file_name(), where_text, self().reads_input()}, self().id(),
                                      std::string(name));
}

template <class Derived>
void Annotated<Derived>::read_attribute_into(std::string_view name,
                                             std::vector<std::int64_t>& out) const {
  const std::string where_text = attribute_where(self().path(), name);
  out = read_number_attribute<std::int64_t>({self().file_name(), where_text, self().reads_input()}, self().id(),
                                            std::string(name));
}

template <class Derived>
void Annotated<Derived>::read_attribute_into(std::string_view name,
                                             std::vector<std::string>& out) const {
  const std::string where_text = attribute_where(self().path(), name);
  out = read_string_attribute({self().file_name(), where_text, self().reads_input()}, self().id(), std::string(name));
}

template <class Derived>
std::vector<std::string> Annotated<Derived>::attribute_names() const {
  const Where where{self().file_name(), self().path(), self().reads_input()};
  std::vector<std::string> names;
  hsize_t index = 0;
  const H5A_operator2_t collect = [](hid_t, const char* name, const H5A_info_t*,
                                     void* data) -> herr_t {
    // An exception must not cross HDF5's C frames; report it as an iteration failure.
    try {
      static_cast<std::vector<std::string>*>(data)->emplace_back(name);
      return 0;
    } catch (...) {
      return -1;
    }
  };
  PKMX_H5(where, H5Aiterate2, self().id(), H5_INDEX_NAME, H5_ITER_INC, &index, collect, &names);
  return names;
}

template <class Derived>
void Annotated<Derived>::fail_int64_range(std::string_view name) const {
  const std::string where_text = attribute_where(self().path(), name);
  fail({self().file_name(), where_text, self().reads_input()}, "integer value does not fit in int64");
}

template class Annotated<Group>;
template class Annotated<Dataset>;

// ---------------------------------------------------------------------------------------------
// Dataset

Dataset::Dataset(DatasetHandle handle, std::string file, std::string path, bool input)
    : handle_(std::move(handle)), file_(std::move(file)), path_(std::move(path)), input_(input) {}

std::vector<hsize_t> Dataset::dims() const {
  const Where where{file_, path_, input_};
  DataspaceHandle space{PKMX_H5(where, H5Dget_space, id())};
  return extent(where, space.get());
}

hsize_t Dataset::rows() const {
  const std::vector<hsize_t> d = dims();
  if (d.empty()) {
    const Where where{file_, path_, input_};
    fail(where, "rows: a scalar dataset has no rows");
  }
  return d.front();
}

std::size_t Dataset::size() const {
  const std::vector<hsize_t> d = dims();
  // A damaged input may claim dims whose product overflows.
  long double n = 1;
  for (const hsize_t x : d) n *= static_cast<long double>(x);
  if (n > static_cast<long double>(std::numeric_limits<std::size_t>::max() / 16)) {
    fail({file_, path_, input_}, "size: the dataset's extent is too large to read");
  }
  return product(d);
}

void Dataset::check_read_size(std::size_t values, std::size_t value_size) const {
  if (input_ && values > input_read_limit() / value_size) {
    fail({file_, path_, input_}, "read: " + std::to_string(values) + " values, more than an input may hold here (" +
                                     std::to_string(input_read_limit() >> 20) + " MiB)");
  }
}

std::size_t Dataset::row_values(hsize_t first_row, hsize_t count) const {
  const std::vector<hsize_t> d = dims();
  check_rows({file_, path_, input_}, "read_rows", first_row, count, d);
  return static_cast<std::size_t>(count) * product(d, 1);
}

void Dataset::write_rows_raw(hsize_t first_row, hsize_t count, hid_t mem_type, const void* data) {
  throw_if_stopped();  // an interruption point (storage/interrupt.hpp)
  const Where where{file_, path_, input_};
  DataspaceHandle file_space{PKMX_H5(where, H5Dget_space, id())};
  const std::vector<hsize_t> d = extent(where, file_space.get());
  check_rows(where, "write_rows", first_row, count, d);
  if (count == 0 || product(d, 1) == 0) {
    return;
  }
  if (data == nullptr) {
    fail(where, "write_rows: null data");
  }
  DataspaceHandle mem_space = select_rows(where, file_space.get(), d, first_row, count);
  PKMX_H5(where, H5Dwrite, id(), mem_type, mem_space.get(), file_space.get(), H5P_DEFAULT, data);
}

void Dataset::write_chunk(hsize_t first_row, const void* bytes, std::size_t size) {
  throw_if_stopped();
  const Where where{file_, path_, input_};
  DataspaceHandle file_space{PKMX_H5(where, H5Dget_space, id())};
  std::vector<hsize_t> offset(extent(where, file_space.get()).size(), 0);
  offset[0] = first_row;
  PKMX_H5(where, H5Dwrite_chunk, id(), H5P_DEFAULT, std::uint32_t{0}, offset.data(), size, bytes);
}

void encode_shuffle_deflate(const void* data, std::size_t size, std::size_t element_size, int level,
                            std::vector<unsigned char>& out) {
  const auto* src = static_cast<const unsigned char*>(data);
  // Scratch buffers per thread, kept between calls and never zero-filled: fresh memory costs a
  // page fault per 4 KiB on first touch (expensive on a VM), and compressBound's worst case is
  // mostly never written.
  thread_local std::unique_ptr<unsigned char[]> shuffled, packed;
  thread_local std::size_t shuffled_size = 0, packed_size = 0;
  const auto reserve = [](std::unique_ptr<unsigned char[]>& buffer, std::size_t& have, std::size_t need) {
    if (have < need) {
      buffer.reset(new unsigned char[need]);  // default-initialised: no zero fill
      have = need;
    }
    return buffer.get();
  };
  // HDF5's shuffle filter (H5Zshuffle.c): byte j of element i goes to j * n + i; a trailing
  // partial element stays as it is; one-byte elements and single elements are left alone.
  const std::size_t n = element_size > 0 ? size / element_size : 0;
  if (element_size > 1 && n > 1) {
    unsigned char* to = reserve(shuffled, shuffled_size, size);
    for (std::size_t j = 0; j < element_size; ++j) {
      unsigned char* dst = to + j * n;
      for (std::size_t i = 0; i < n; ++i) dst[i] = src[i * element_size + j];
    }
    std::copy(src + n * element_size, src + size, to + n * element_size);
    src = to;
  }
  // HDF5's deflate filter (H5Zdeflate.c): one compress2 call at the dataset's level.
  uLongf dst_size = compressBound(static_cast<uLong>(size));
  unsigned char* dst = reserve(packed, packed_size, dst_size);
  const int rc = compress2(dst, &dst_size, src, static_cast<uLong>(size), level);
  if (rc != Z_OK) {
    throw Error("encode_shuffle_deflate: zlib compress2 failed (code " + std::to_string(rc) + ")");
  }
  out.assign(dst, dst + dst_size);
}

void Dataset::write_all_raw(std::size_t count, hid_t mem_type, const void* data) {
  throw_if_stopped();
  const Where where{file_, path_, input_};
  const std::size_t expected = size();
  if (count != expected) {
    fail(where, "write_all: got " + std::to_string(count) + " values, the dataset holds " +
                    std::to_string(expected));
  }
  if (count > 0) {
    PKMX_H5(where, H5Dwrite, id(), mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data);
  }
}

void Dataset::read_all_raw(hid_t mem_type, void* data, std::size_t count) const {
  if (count > 0) {
    const Where where{file_, path_, input_};
    PKMX_H5(where, H5Dread, id(), mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data);
  }
}

void Dataset::read_rows_raw(hsize_t first_row, hsize_t count, hid_t mem_type, void* data) const {
  const Where where{file_, path_, input_};
  DataspaceHandle file_space{PKMX_H5(where, H5Dget_space, id())};
  const std::vector<hsize_t> d = extent(where, file_space.get());
  check_rows(where, "read_rows", first_row, count, d);
  if (count == 0 || product(d, 1) == 0) {
    return;
  }
  DataspaceHandle mem_space = select_rows(where, file_space.get(), d, first_row, count);
  PKMX_H5(where, H5Dread, id(), mem_type, mem_space.get(), file_space.get(), H5P_DEFAULT, data);
}

std::vector<std::string> Dataset::read_strings() const {
  const Where where{file_, path_, input_};
  DatatypeHandle type{PKMX_H5(where, H5Dget_type, id())};
  DataspaceHandle space{PKMX_H5(where, H5Dget_space, id())};
  return read_string_elements(where, type.get(), space.get(), element_count(where, space.get()),
                              [&](hid_t mem_type, void* buffer) {
                                PKMX_H5(where, H5Dread, id(), mem_type, H5S_ALL, H5S_ALL,
                                        H5P_DEFAULT, buffer);
                              });
}

// ---------------------------------------------------------------------------------------------
// Group

Group::Group(GroupHandle handle, std::string file, std::string path, bool input)
    : handle_(std::move(handle)), file_(std::move(file)), path_(std::move(path)), input_(input) {}

Group Group::create_group(std::string_view name) {
  std::string path = join(path_, name);
  const Where where{file_, path, input_};
  PropListHandle gcpl = make_plist(where, H5P_GROUP_CREATE);
  track_link_order(where, gcpl.get());
  GroupHandle group{PKMX_H5(where, H5Gcreate2, id(), std::string(name).c_str(), H5P_DEFAULT,
                            gcpl.get(), H5P_DEFAULT)};
  return Group(std::move(group), file_, std::move(path), input_);
}

Group Group::open_group(std::string_view name) const {
  std::string path = join(path_, name);
  const Where where{file_, path, input_};
  GroupHandle group{PKMX_H5(where, H5Gopen2, id(), std::string(name).c_str(), H5P_DEFAULT)};
  return Group(std::move(group), file_, std::move(path), input_);
}

bool Group::exists(std::string_view name) const {
  const std::string path = join(path_, name);
  const Where where{file_, path, input_};
  if (name.empty()) {
    return false;
  }
  // H5Lexists fails, rather than answering false, when an intermediate component is missing or
  // not a group, so walk the path one component at a time.
  std::string prefix = name.front() == '/' ? "/" : "";
  std::size_t pos = 0;
  while (pos < name.size()) {
    const std::size_t slash = std::min(name.find('/', pos), name.size());
    if (slash > pos) {
      if (!prefix.empty() && prefix.back() != '/') {
        prefix += '/';
      }
      prefix.append(name.substr(pos, slash - pos));
      if (PKMX_H5(where, H5Lexists, id(), prefix.c_str(), H5P_DEFAULT) <= 0 ||
          PKMX_H5(where, H5Oexists_by_name, id(), prefix.c_str(), H5P_DEFAULT) <= 0) {
        return false;
      }
      if (name.find_first_not_of('/', slash) != std::string_view::npos) {
        ObjectHandle object{PKMX_H5(where, H5Oopen, id(), prefix.c_str(), H5P_DEFAULT)};
        if (PKMX_H5(where, H5Iget_type, object.get()) != H5I_GROUP) {
          return false;
        }
      }
    }
    pos = slash + 1;
  }
  return true;
}

std::vector<std::string> Group::children() const {
  const Where where{file_, path_, input_};
  PropListHandle gcpl{PKMX_H5(where, H5Gget_create_plist, id())};
  unsigned order_flags = 0;
  PKMX_H5(where, H5Pget_link_creation_order, gcpl.get(), &order_flags);
  const H5_index_t index =
      (order_flags & H5P_CRT_ORDER_TRACKED) != 0 ? H5_INDEX_CRT_ORDER : H5_INDEX_NAME;

  struct Collected {
    std::vector<std::string> names;
    std::exception_ptr error;
  } collected;
  const H5L_iterate_t collect = [](hid_t, const char* name, const H5L_info_t*,
                                   void* data) -> herr_t {
    // An exception must not cross HDF5's C frames; carry it out and rethrow it below.
    auto* c = static_cast<Collected*>(data);
    try {
      c->names.emplace_back(name);
      return 0;
    } catch (...) {
      c->error = std::current_exception();
      return -1;
    }
  };
  hsize_t position = 0;
  try {
    PKMX_H5(where, H5Literate, id(), index, H5_ITER_INC, &position, collect, &collected);
  } catch (const Error&) {
    if (collected.error) {
      std::rethrow_exception(collected.error);
    }
    throw;
  }
  return std::move(collected.names);
}

Dataset Group::create_dataset_raw(std::string_view name, const std::vector<hsize_t>& dims,
                                  hsize_t chunk_rows, int deflate_level, hid_t type,
                                  const void* fill) {
  std::string path = join(path_, name);
  const Where where{file_, path, input_};
  if (dims.empty() || dims.size() > H5S_MAX_RANK) {
    fail(where, "create_dataset: rank must be 1 to " + std::to_string(H5S_MAX_RANK) + ", got " +
                    std::to_string(dims.size()));
  }
  if (deflate_level < 0 || deflate_level > 9) {
    fail(where,
         "create_dataset: deflate_level must be 0 to 9, got " + std::to_string(deflate_level));
  }
  DataspaceHandle space = simple_space(where, dims);
  PropListHandle dcpl = make_plist(where, H5P_DATASET_CREATE);
  PKMX_H5(where, H5Pset_fill_value, dcpl.get(), type, fill);
  if (product(dims) > 0) {
    std::vector<hsize_t> chunk = dims;
    chunk[0] = std::clamp<hsize_t>(chunk_rows, 1, dims[0]);
    PKMX_H5(where, H5Pset_chunk, dcpl.get(), static_cast<int>(chunk.size()), chunk.data());
    if (deflate_level > 0) {
      // Shuffle first: grouping the bytes of equal significance is what lets deflate find
      // the redundancy in floating-point columns.
      PKMX_H5(where, H5Pset_shuffle, dcpl.get());
      PKMX_H5(where, H5Pset_deflate, dcpl.get(), static_cast<unsigned>(deflate_level));
    }
  }
  DatasetHandle dataset{PKMX_H5(where, H5Dcreate2, id(), std::string(name).c_str(), type,
                                space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT)};
  return Dataset(std::move(dataset), file_, std::move(path), input_);
}

Dataset Group::create_string_dataset(std::string_view name,
                                     const std::vector<std::string>& values) {
  std::string path = join(path_, name);
  const Where where{file_, path, input_};
  const std::size_t width = longest(values);
  DatatypeHandle type = fixed_string_type(where, width);
  DataspaceHandle space = simple_space(where, {values.size()});
  DatasetHandle dataset{PKMX_H5(where, H5Dcreate2, id(), std::string(name).c_str(), type.get(),
                                space.get(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT)};
  if (!values.empty()) {
    const std::vector<char> buffer = pack(values, width);
    PKMX_H5(where, H5Dwrite, dataset.get(), type.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT,
            buffer.data());
  }
  return Dataset(std::move(dataset), file_, std::move(path), input_);
}

Dataset Group::open_dataset(std::string_view name) const {
  std::string path = join(path_, name);
  const Where where{file_, path, input_};
  DatasetHandle dataset{PKMX_H5(where, H5Dopen2, id(), std::string(name).c_str(), H5P_DEFAULT)};
  return Dataset(std::move(dataset), file_, std::move(path), input_);
}

// ---------------------------------------------------------------------------------------------
// File

File::File(FileHandle handle, std::filesystem::path path, bool input)
    : handle_(std::move(handle)), path_(std::move(path)), name_(path_.string()), input_(input) {}

namespace {

/// Runs an H5Fcreate/H5Fopen through call(), turning HDF5's lock refusal into LockedError.
template <class F>
hid_t open_or_create(const Where& where, const char* operation, F&& f) {
  try {
    return call(where, operation, std::forward<F>(f));
  } catch (const Error& e) {
    const std::string what = e.what();
    if (what.find("unable to lock file") != std::string::npos) {
      throw LockedError(std::string(where.file) +
                        ": another process has this file open for writing (HDF5 file lock refused)" +
                        kLockHint);
    }
    throw;
  }
}

}  // namespace

File File::create(const std::filesystem::path& path) {
  return create_with(path, H5F_CLOSE_DEFAULT);
}

File File::create_with(const std::filesystem::path& path, H5F_close_degree_t degree) {
  const std::string name = path.string();
  const Where where{name, "/"};
  PropListHandle fcpl = make_plist(where, H5P_FILE_CREATE);
  track_link_order(where, fcpl.get());
  PropListHandle fapl = make_plist(where, H5P_FILE_ACCESS);
  PKMX_H5(where, H5Pset_fclose_degree, fapl.get(), degree);
  FileHandle file{open_or_create(where, "H5Fcreate", [&] {
    return H5Fcreate(name.c_str(), H5F_ACC_TRUNC, fcpl.get(), fapl.get());
  })};
  return File(std::move(file), path, false);
}

File File::open_read(const std::filesystem::path& path) {
  silence_hdf5_error_printing();
  return open_with(path, H5F_ACC_RDONLY);
}

File File::open_rw(const std::filesystem::path& path) {
  silence_hdf5_error_printing();
  return open_with(path, H5F_ACC_RDWR);
}

File File::open_with(const std::filesystem::path& path, unsigned flags) {
  const std::string name = path.string();
  const bool input = flags == H5F_ACC_RDONLY;
  const Where where{name, "/", input};
  silence_hdf5_error_printing();
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (!std::filesystem::exists(status)) {
    throw InputError(name + ": no such file");
  }
  if (!std::filesystem::is_regular_file(status)) {
    throw InputError(name + ": not a regular file");
  }
  if (H5Fis_hdf5(name.c_str()) <= 0) {
    // Either no HDF5 signature or the file cannot be read at all.
    if (::access(name.c_str(), R_OK) != 0) {
      throw InputError(name + ": cannot read: " + std::error_code(errno, std::generic_category()).message());
    }
    throw InputError(name + ": not an HDF5 file");
  }
  try {
    FileHandle file{open_or_create(where, "H5Fopen", [&] { return H5Fopen(name.c_str(), flags, H5P_DEFAULT); })};
    return File(std::move(file), path, input);
  } catch (const LockedError&) {
    throw;
  } catch (const Error& e) {
    if (!input) {
      throw;
    }
    const std::string what = e.what();
    const std::size_t at = what.find("failed: ");
    throw InputError(name + ": an HDF5 file that cannot be opened (truncated or damaged?)" +
                     (at == std::string::npos ? std::string() : ": " + what.substr(at + 8)));
  }
}

File File::open_image(const void* data, std::size_t size, const std::string& name) {
  silence_hdf5_error_printing();
  const Where where{name, "/", true};
  static constexpr char kSignature[8] = {'\x89', 'H', 'D', 'F', '\r', '\n', '\x1a', '\n'};
  if (size < sizeof kSignature || std::memcmp(data, kSignature, sizeof kSignature) != 0) {
    throw InputError(name + ": not an HDF5 file");
  }
  PropListHandle fapl = make_plist(where, H5P_FILE_ACCESS);
  PKMX_H5(where, H5Pset_fapl_core, fapl.get(), std::size_t{64 * 1024}, false);
  PKMX_H5(where, H5Pset_file_image, fapl.get(), const_cast<void*>(data), size);
  try {
    FileHandle file{PKMX_H5(where, H5Fopen, name.c_str(), H5F_ACC_RDONLY, fapl.get())};
    return File(std::move(file), name, true);
  } catch (const Error& e) {
    const std::string what = e.what();
    const std::size_t at = what.find("failed: ");
    throw InputError(name + ": an HDF5 file that cannot be opened (truncated or damaged?)" +
                     (at == std::string::npos ? std::string() : ": " + what.substr(at + 8)));
  }
}

Group File::root() const {
  const Where where{name_, "/", input_};
  if (!is_open()) {
    fail(where, "root: the file is closed");
  }
  GroupHandle group{PKMX_H5(where, H5Gopen2, id(), "/", H5P_DEFAULT)};
  return Group(std::move(group), name_, "/", input_);
}

void File::flush() {
  const Where where{name_, "/", input_};
  if (!is_open()) {
    fail(where, "flush: the file is closed");
  }
  PKMX_H5(where, H5Fflush, id(), H5F_SCOPE_GLOBAL);
}

void File::close() {
  if (is_open()) {
    // Released first: after a failed H5Fclose the id is in an unknown state (HDF5 1.10 keeps it
    // pointing at freed memory), so nothing may close it again.
    const Where where{name_, "/", input_};
    const hid_t id = handle_.release();
    try {
      PKMX_H5(where, H5Fclose, id);
    } catch (...) {
      detail::note_close_failure();
      throw;
    }
  }
}

// ---------------------------------------------------------------------------------------------
// AtomicFile

namespace {

/// Opens (creating, never truncating) path and takes an exclusive open-file-description lock on
/// it. Returns the descriptor, or -1 when the file system has no such locks.
int lock_partial(const std::filesystem::path& path, const std::filesystem::path& final_path) {
  const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) {
    const int e = errno;
    const std::string what = path.string() + ": cannot create: " + std::error_code(e, std::generic_category()).message();
    if (e == ENOENT || e == ENOTDIR) {
      throw InputError(what);  // the folder named on the command line does not exist
    }
    throw Error(what);
  }
  struct flock lock {};
  lock.l_type = F_WRLCK;
  lock.l_whence = SEEK_SET;
  if (::fcntl(fd, F_OFD_SETLK, &lock) != 0) {
    const int e = errno;
    ::close(fd);
    if (e == EAGAIN || e == EACCES) {
      throw LockedError(final_path.string() + ": another run holds " + final_path.string() + " (" +
                        path.string() + " is locked by another process); wait for it to end or write elsewhere" +
                        kLockHint);
    }
    if (e == ENOLCK || e == EOPNOTSUPP || e == EINVAL || e == ENOSYS) {
      return -1;  // no locks on this file system: one writer per PATH is then the user's duty
    }
    throw Error(path.string() + ": cannot lock: " + std::error_code(e, std::generic_category()).message());
  }
  return fd;
}

}  // namespace

// Should create() throw, the destructor runs (the delegated-to constructor has completed) and
// removes PATH.partial.
AtomicFile::AtomicFile(std::filesystem::path path) : AtomicFile(std::move(path), Deferred{}) { create(); }

AtomicFile::AtomicFile(std::filesystem::path path, Deferred)
    : path_(std::move(path)), partial_(std::filesystem::path(path_) += ".partial") {
  lock_fd_ = lock_partial(partial_, path_);
  armed_ = true;  // lock_partial created PATH.partial (or found a stale one): ours to remove
}

void AtomicFile::create() {
  if (created_) return;
  if (!armed_) {
    const std::string name = partial_.string();
    fail(Where{name, "/"}, "create: this AtomicFile was moved from");
  }
  silence_hdf5_error_printing();
  // Semi close degree makes H5Fclose fail instead of deferring the close while objects are
  // open, so commit() can never rename a file that is still being written to.
  file_ = File::create_with(partial_, H5F_CLOSE_SEMI);
  created_ = true;
}

AtomicFile::~AtomicFile() { discard(); }

AtomicFile::AtomicFile(AtomicFile&& other) noexcept
    : path_(std::move(other.path_)),
      partial_(std::move(other.partial_)),
      file_(std::move(other.file_)),
      lock_fd_(std::exchange(other.lock_fd_, -1)),
      armed_(std::exchange(other.armed_, false)),
      created_(std::exchange(other.created_, false)),
      committed_(other.committed_) {}

AtomicFile& AtomicFile::operator=(AtomicFile&& other) noexcept {
  if (this != &other) {
    discard();
    path_ = std::move(other.path_);
    partial_ = std::move(other.partial_);
    file_ = std::move(other.file_);
    lock_fd_ = std::exchange(other.lock_fd_, -1);
    armed_ = std::exchange(other.armed_, false);
    created_ = std::exchange(other.created_, false);
    committed_ = other.committed_;
  }
  return *this;
}

void AtomicFile::discard() noexcept {
  if (armed_) {
    // A failed close (the write error that got us here, hit again by the final flush) is
    // recorded by the handle; the partial file is removed either way.
    file_.handle_.reset();
    std::error_code ignored;
    std::filesystem::remove(partial_, ignored);
    armed_ = false;
  }
  if (lock_fd_ >= 0) {
    ::close(lock_fd_);
    lock_fd_ = -1;
  }
}

void AtomicFile::commit() {
  const std::string name = partial_.string();
  const Where where{name, "/"};
  if (!armed_ || !created_) {
    fail(where, committed_ ? "commit: already committed" : "commit: nothing to commit");
  }
  if (file_.is_open()) {
    const auto open_objects =
        PKMX_H5(where, H5Fget_obj_count, file_.id(),
                static_cast<unsigned>(H5F_OBJ_DATASET | H5F_OBJ_GROUP | H5F_OBJ_DATATYPE |
                                      H5F_OBJ_ATTR | H5F_OBJ_LOCAL));
    if (open_objects > 0) {
      fail(where, "commit: " + std::to_string(open_objects) +
                      " group/dataset handle(s) still open; destroy them before commit");
    }
    file_.close();
  }
  fsync_path(partial_, O_RDONLY);
  throw_if_stopped();  // the last interruption point: after it, PATH is published
  std::error_code ec;
  std::filesystem::rename(partial_, path_, ec);
  if (ec) {
    fail(where, "commit: rename to " + path_.string() + " failed: " + ec.message());
  }
  armed_ = false;
  committed_ = true;
  if (lock_fd_ >= 0) {
    ::close(lock_fd_);
    lock_fd_ = -1;
  }
  const std::filesystem::path parent = path_.parent_path();
  fsync_path(parent.empty() ? std::filesystem::path(".") : parent, O_RDONLY | O_DIRECTORY);
}

#undef PKMX_H5

}  // namespace pkmx::h5
