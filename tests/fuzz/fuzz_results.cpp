// libFuzzer target: the HDF5 result reader behind summary (and the checks export and merge make
// on an input file), fed with mutated pkmx files held in memory (HDF5's core driver with a file
// image: no disk I/O per input).
//
// The mutations are made through HDF5's own API, not by flipping bytes: the input is a script of
// edits (delete, retype, resize or rewrite an attribute, a dataset or a group) applied to a valid
// explore output (tests/fuzz/base/explore.h5). Byte-level mutation mostly exercises libhdf5's
// own parser, and Debian's libhdf5 1.10.8 crashes on such files by itself within seconds (e.g.
// a SEGV in H5F__accum_read under H5B2__hdr_protect), which pkmx cannot prevent; what pkmx's
// reader must survive is every well-formed HDF5 file that is not the pkmx file it expects.
//
// Any input must give a summary or an h5::InputError naming the file (exit 2 in the CLI);
// anything else (a crash, another exception, a sanitizer report, a leak) is a finding.
// Run: scripts/fuzz (docs/hardening.md).
#include <fuzzer/FuzzedDataProvider.h>
#include <hdf5.h>

#include <cstddef>
#include <cstdint>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "storage/h5.hpp"
#include "storage/results.hpp"

namespace {

const std::vector<char>& base_image() {
  static const std::vector<char> bytes = [] {
    std::ifstream in(PKMX_FUZZ_BASE, std::ios::binary);
    std::vector<char> b((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (b.empty()) __builtin_trap();  // the base file is part of the build
    return b;
  }();
  return bytes;
}

// The objects and names read_summary looks at, and a few it does not.
constexpr const char* kObjects[] = {"/", "/studies", "/studies/3RRR", "/trajectories", "/design",
                                    "/studies/3RRR/status", "/studies/3RRR/peak_torque"};
constexpr const char* kAttributes[] = {"format", "mode_names", "names", "index_begin", "reference_max_torque",
                                       "job_text", "status_names", "best_index", "count", "units"};
constexpr const char* kDatasets[] = {"status", "peak_torque", "mode", "trajectory", "offsets", "crank_length",
                                     "coupler_length", "peak_torque_motor", "platform_radius", "min_type1_margin",
                                     "min_type2_margin"};
constexpr const char* kGroups[] = {"/studies/3RRR", "/trajectories", "/studies", "/studies/3RRR/best"};

template <std::size_t N>
const char* pick(FuzzedDataProvider& in, const char* const (&names)[N]) {
  return names[in.ConsumeIntegralInRange<std::size_t>(0, N - 1)];
}

hid_t type_of(int kind) {
  switch (kind) {
    case 0: return H5T_NATIVE_UINT8;
    case 1: return H5T_NATIVE_INT32;
    case 2: return H5T_NATIVE_INT64;
    default: return H5T_NATIVE_DOUBLE;
  }
}

void write_attribute(FuzzedDataProvider& in, hid_t file) {
  const hid_t object = H5Oopen(file, pick(in, kObjects), H5P_DEFAULT);
  if (object < 0) return;
  const char* name = pick(in, kAttributes);
  if (H5Aexists(object, name) > 0) H5Adelete(object, name);
  const int kind = in.ConsumeIntegralInRange<int>(0, 5);
  if (kind < 4) {
    const hsize_t n = in.ConsumeIntegralInRange<hsize_t>(0, 4);
    const hid_t space = in.ConsumeBool() ? H5Screate(H5S_SCALAR) : H5Screate_simple(1, &n, nullptr);
    const hid_t type = type_of(kind);
    const std::vector<std::uint8_t> bytes = in.ConsumeBytes<std::uint8_t>(H5Tget_size(type) * 4);
    std::vector<std::uint8_t> value(H5Tget_size(type) * 4, 0);
    std::copy(bytes.begin(), bytes.end(), value.begin());
    const hid_t a = H5Acreate2(object, name, type, space, H5P_DEFAULT, H5P_DEFAULT);
    if (a >= 0) {
      H5Awrite(a, type, value.data());
      H5Aclose(a);
    }
    H5Sclose(space);
  } else if (kind == 4) {
    // Fixed-length strings, one or several.
    const std::string text = in.ConsumeRandomLengthString(64);
    const hsize_t n = in.ConsumeIntegralInRange<hsize_t>(1, 3);
    const hid_t type = H5Tcopy(H5T_C_S1);
    H5Tset_size(type, text.empty() ? 1 : text.size());
    const hid_t space = H5Screate_simple(1, &n, nullptr);
    std::string buffer;
    for (hsize_t i = 0; i < n; ++i) buffer += text.empty() ? std::string(1, '\0') : text;
    const hid_t a = H5Acreate2(object, name, type, space, H5P_DEFAULT, H5P_DEFAULT);
    if (a >= 0) {
      H5Awrite(a, type, buffer.data());
      H5Aclose(a);
    }
    H5Sclose(space);
    H5Tclose(type);
  }  // kind 5: the attribute is just deleted
  H5Oclose(object);
}

void write_dataset(FuzzedDataProvider& in, hid_t file) {
  const hid_t group = H5Gopen2(file, "/studies/3RRR", H5P_DEFAULT);
  if (group < 0) return;
  const char* name = pick(in, kDatasets);
  if (H5Lexists(group, name, H5P_DEFAULT) > 0) H5Ldelete(group, name, H5P_DEFAULT);
  if (in.ConsumeBool()) {
    const int rank = in.ConsumeIntegralInRange<int>(0, 2);
    hsize_t dims[2] = {in.ConsumeIntegralInRange<hsize_t>(0, 6), in.ConsumeIntegralInRange<hsize_t>(0, 4)};
    const hid_t space = rank == 0 ? H5Screate(H5S_SCALAR) : H5Screate_simple(rank, dims, nullptr);
    const bool text = in.ConsumeIntegralInRange<int>(0, 4) == 0;
    const hid_t type = text ? H5Tcopy(H5T_C_S1) : H5Tcopy(type_of(in.ConsumeIntegralInRange<int>(0, 3)));
    if (text) H5Tset_size(type, 3);
    const auto n = static_cast<std::size_t>(H5Sget_simple_extent_npoints(space));
    std::vector<std::uint8_t> value(n * H5Tget_size(type) + 1, 0);
    const std::vector<std::uint8_t> bytes = in.ConsumeBytes<std::uint8_t>(value.size());
    std::copy(bytes.begin(), bytes.end(), value.begin());
    const hid_t d = H5Dcreate2(group, name, type, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    if (d >= 0) {
      if (n > 0) H5Dwrite(d, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, value.data());
      H5Dclose(d);
    }
    H5Tclose(type);
    H5Sclose(space);
  }
  H5Gclose(group);
}

void delete_group(FuzzedDataProvider& in, hid_t file) {
  const char* path = pick(in, kGroups);
  if (H5Lexists(file, path, H5P_DEFAULT) > 0) H5Ldelete(file, path, H5P_DEFAULT);
  if (in.ConsumeBool()) {
    // Something else under the same name: a dataset where a group belongs.
    const hsize_t n = 2;
    const hid_t space = H5Screate_simple(1, &n, nullptr);
    const hid_t d = H5Dcreate2(file, path, H5T_NATIVE_DOUBLE, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    if (d >= 0) H5Dclose(d);
    H5Sclose(space);
  }
}

/// The base file with the input's edits, as a file image.
std::vector<char> edited_image(const std::uint8_t* data, std::size_t size) {
  const std::vector<char>& base = base_image();
  const hid_t fapl = H5Pcreate(H5P_FILE_ACCESS);
  H5Pset_fapl_core(fapl, 64 * 1024, false);
  H5Pset_file_image(fapl, const_cast<char*>(base.data()), base.size());
  const hid_t file = H5Fopen("edit.h5", H5F_ACC_RDWR, fapl);
  H5Pclose(fapl);
  if (file < 0) __builtin_trap();
  FuzzedDataProvider in(data, size);
  for (int edits = 0; edits < 16 && in.remaining_bytes() > 0; ++edits) {
    switch (in.ConsumeIntegralInRange<int>(0, 2)) {
      case 0: write_attribute(in, file); break;
      case 1: write_dataset(in, file); break;
      default: delete_group(in, file); break;
    }
  }
  H5Fflush(file, H5F_SCOPE_GLOBAL);
  std::vector<char> image;
  const ssize_t n = H5Fget_file_image(file, nullptr, 0);
  if (n > 0) {
    image.resize(static_cast<std::size_t>(n));
    H5Fget_file_image(file, image.data(), image.size());
  }
  H5Fclose(file);
  return image;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  // A file may claim datasets of any size: refuse more than 64 MiB per read, as an InputError,
  // rather than let libFuzzer's memory limit count it as a crash.
  pkmx::h5::set_input_read_limit(std::size_t{64} << 20);
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const std::vector<char> image = edited_image(data, size);
  try {
    const pkmx::h5::File file = pkmx::h5::File::open_image(image.data(), image.size(), "fuzz.h5");
    const auto studies = pkmx::read_summary(file);
    static_cast<void>(studies);
  } catch (const pkmx::h5::InputError& e) {
    const std::string m = e.what();
    if (m.find('\n') != std::string::npos || m.rfind("fuzz.h5", 0) != 0) __builtin_trap();
  }
  return 0;
}
