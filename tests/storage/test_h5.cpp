#include "storage/h5.hpp"
#include "storage/interrupt.hpp"

#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <csignal>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <limits>
#include <optional>
#include <sstream>
#include <string>
#include <type_traits>
#include <vector>

namespace {

namespace fs = std::filesystem;
namespace h5 = pkmx::h5;
using pkmx::Interrupted;
using pkmx::StopOnSignals;
using pkmx::stop_signal;

static_assert(!std::is_copy_constructible_v<h5::File>);
static_assert(!std::is_copy_constructible_v<h5::Group>);
static_assert(!std::is_copy_constructible_v<h5::Dataset>);
static_assert(!std::is_copy_constructible_v<h5::AtomicFile>);
static_assert(std::is_nothrow_move_constructible_v<h5::File>);
static_assert(std::is_nothrow_move_constructible_v<h5::Group>);
static_assert(std::is_nothrow_move_constructible_v<h5::Dataset>);
static_assert(std::is_nothrow_move_constructible_v<h5::AtomicFile>);
static_assert(std::is_base_of_v<std::runtime_error, h5::Error>);

/// Gives every test its own empty folder, so tests can run in parallel (ctest -j) and leave
/// nothing behind.
class H5Test : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::string name = std::string(info->test_suite_name()) + "_" + info->name();
    for (char& c : name) {
      if (c == '/') {
        c = '_';
      }
    }
    dir_ = fs::temp_directory_path() / ("pkmx_h5_" + std::to_string(::getpid()) + "_" + name);
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    // RAII check: by now every handle a test made has been destroyed, so nothing may be open.
    EXPECT_EQ(H5Fget_obj_count(H5F_OBJ_ALL, H5F_OBJ_ALL), 0);
    std::error_code ignored;
    fs::remove_all(dir_, ignored);
  }
  [[nodiscard]] fs::path file(const std::string& name) const { return dir_ / name; }

  fs::path dir_;
};

std::string message_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const h5::Error& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected pkmx::h5::Error";
  return {};
}

std::string slurp(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

/// Distinct, exactly representable values spanning each type's range.
template <class T>
T sample(std::size_t i) {
  if constexpr (std::is_floating_point_v<T>) {
    return static_cast<T>(i) * static_cast<T>(0.25) - static_cast<T>(7.5);
  } else if constexpr (sizeof(T) == 8) {
    return static_cast<T>(i) * 3'000'000'000'000LL - 100'000'000'000'000LL;
  } else if constexpr (std::is_signed_v<T>) {
    return static_cast<T>(static_cast<int>(i * 37 % 251) - 125);
  } else {
    return static_cast<T>(i * 37 % 256);
  }
}

template <class T>
std::vector<T> samples(std::size_t n) {
  std::vector<T> v(n);
  for (std::size_t i = 0; i < n; ++i) {
    v[i] = sample<T>(i);
  }
  return v;
}

std::size_t product(const std::vector<hsize_t>& dims) {
  std::size_t n = 1;
  for (hsize_t d : dims) {
    n *= d;
  }
  return n;
}

std::string shape_name(std::size_t s) {
  // Appending, not "d" + to_string(s): GCC 12 warns falsely (-Wrestrict) on the latter.
  std::string name = "d";
  name += std::to_string(s);
  return name;
}

template <class T>
class H5Typed : public H5Test {};

using ElementTypes =
    ::testing::Types<double, float, std::int64_t, std::int32_t, std::uint8_t, std::int8_t>;
TYPED_TEST_SUITE(H5Typed, ElementTypes);

TYPED_TEST(H5Typed, RoundTripInOddBlocks) {
  using T = TypeParam;
  const fs::path path = this->file("blocks.h5");
  const std::vector<std::vector<hsize_t>> shapes = {{23}, {23, 3}, {23, 2, 4}};
  // Block sizes straddle the 4-row chunks in every way and sum to the 23 rows.
  const std::vector<hsize_t> blocks = {1, 2, 3, 5, 7, 5};
  {
    h5::Group root = h5::File::create(path).root();
    for (std::size_t s = 0; s < shapes.size(); ++s) {
      const std::vector<hsize_t>& dims = shapes[s];
      h5::Dataset ds = root.create_dataset<T>(shape_name(s), dims, 4);
      const std::vector<T> values = samples<T>(product(dims));
      const std::size_t row = product(dims) / dims[0];
      hsize_t first = 0;
      for (hsize_t count : blocks) {
        ds.write_rows(first, count, values.data() + first * row);
        first += count;
      }
      ASSERT_EQ(first, dims[0]);
    }
  }
  const h5::File f = h5::File::open_read(path);
  for (std::size_t s = 0; s < shapes.size(); ++s) {
    const std::vector<hsize_t>& dims = shapes[s];
    const h5::Dataset ds = f.root().open_dataset(shape_name(s));
    EXPECT_EQ(ds.dims(), dims);
    EXPECT_EQ(ds.rows(), 23U);
    const std::vector<T> values = samples<T>(product(dims));
    EXPECT_EQ(ds.template read_all<T>(), values);
    const std::size_t row = product(dims) / dims[0];
    const std::vector<T> middle(values.begin() + 5 * row, values.begin() + 12 * row);
    EXPECT_EQ(ds.template read_rows<T>(5, 7), middle);
  }
}

TYPED_TEST(H5Typed, WriteAllReadAll) {
  using T = TypeParam;
  const fs::path path = this->file("all.h5");
  const std::vector<T> values = samples<T>(6 * 5);
  h5::File f = h5::File::create(path);
  h5::Dataset ds = f.root().create_dataset<T>("x", {6, 5}, 2);
  ds.write_all(values);
  EXPECT_EQ(ds.template read_all<T>(), values);
  EXPECT_THROW(ds.write_all(std::vector<T>(29)), h5::Error);
}

TYPED_TEST(H5Typed, UnwrittenRowsReadAsFill) {
  using T = TypeParam;
  const fs::path path = this->file("fill.h5");
  {
    h5::File f = h5::File::create(path);
    h5::Dataset ds = f.root().create_dataset<T>("x", {10, 2}, 3);
    // Rows 0-2 are a chunk never written; row 3 shares a chunk with written rows 4-5.
    const std::vector<T> values = {sample<T>(1), sample<T>(2), sample<T>(3), sample<T>(4)};
    ds.write_rows(4, 2, values.data());
  }
  const std::vector<T> got = h5::File::open_read(path).root().open_dataset("x").read_all<T>();
  ASSERT_EQ(got.size(), 20U);
  for (std::size_t i = 0; i < got.size(); ++i) {
    const std::size_t row = i / 2;
    if (row == 4 || row == 5) {
      EXPECT_EQ(got[i], sample<T>(i - 8 + 1)) << i;
    } else if constexpr (std::is_floating_point_v<T>) {
      EXPECT_TRUE(std::isnan(got[i])) << i;
    } else {
      EXPECT_EQ(got[i], T{0}) << i;
    }
  }
}

// Chunks encoded outside HDF5 (encode_shuffle_deflate) and stored with write_chunk are the
// chunks HDF5's own shuffle + deflate filters store: the same values read back, and the same
// stored bytes, chunk by chunk (edge chunk included, padded with the fill value), at several
// levels, shapes and a value mix that compresses (repeats) and one that hardly does.
TYPED_TEST(H5Typed, DirectChunksEqualFilteredChunks) {
  using T = TypeParam;
  const fs::path path = this->file("direct.h5");
  const hsize_t rows = 1000, chunk = 384;  // chunks of 384, 384 and an edge of 232 rows
  for (const hsize_t width : {hsize_t{1}, hsize_t{3}}) {
    for (const int level : {1, 6, 9}) {
      std::vector<hsize_t> dims{rows};
      if (width > 1) dims.push_back(width);
      std::vector<T> values(rows * width);
      for (std::size_t i = 0; i < values.size(); ++i) values[i] = sample<T>(i % 97 < 50 ? i : i / 7);
      const std::size_t row_bytes = width * sizeof(T);
      std::vector<std::vector<unsigned char>> filtered, direct;
      std::vector<T> read_filtered, read_direct;
      {
        h5::File f = h5::File::create(path);
        h5::Dataset a = f.root().create_dataset<T>("filtered", dims, chunk, level);
        h5::Dataset b = f.root().create_dataset<T>("direct", dims, chunk, level);
        a.write_rows(0, rows, values.data());
        std::vector<unsigned char> raw, encoded;
        for (hsize_t first = 0; first < rows; first += chunk) {
          const T fill = h5::fill_value<T>();
          raw.assign(chunk * row_bytes, 0);
          for (std::size_t k = 0; k < chunk * width; ++k) std::memcpy(raw.data() + k * sizeof(T), &fill, sizeof(T));
          const hsize_t n = std::min(chunk, rows - first);
          std::memcpy(raw.data(), values.data() + first * width, n * row_bytes);
          h5::encode_shuffle_deflate(raw.data(), raw.size(), sizeof(T), level, encoded);
          b.write_chunk(first, encoded.data(), encoded.size());
        }
        f.flush();
        for (h5::Dataset* ds : {&a, &b}) {
          auto& out = ds == &a ? filtered : direct;
          for (hsize_t first = 0; first < rows; first += chunk) {
            std::vector<hsize_t> offset(dims.size(), 0);
            offset[0] = first;
            hsize_t size = 0;
            ASSERT_GE(H5Dget_chunk_storage_size(ds->id(), offset.data(), &size), 0);
            std::vector<unsigned char> bytes(size);
            std::uint32_t mask = 1;
            ASSERT_GE(H5Dread_chunk(ds->id(), H5P_DEFAULT, offset.data(), &mask, bytes.data()), 0);
            EXPECT_EQ(mask, 0U);
            out.push_back(std::move(bytes));
          }
        }
      }
      const h5::File f = h5::File::open_read(path);
      read_filtered = f.root().open_dataset("filtered").read_all<T>();
      read_direct = f.root().open_dataset("direct").read_all<T>();
      ASSERT_EQ(read_direct.size(), values.size());
      EXPECT_EQ(std::memcmp(read_direct.data(), values.data(), values.size() * sizeof(T)), 0);
      EXPECT_EQ(std::memcmp(read_filtered.data(), values.data(), values.size() * sizeof(T)), 0);
      ASSERT_EQ(direct.size(), filtered.size());
      for (std::size_t c = 0; c < direct.size(); ++c)
        EXPECT_EQ(direct[c], filtered[c]) << "chunk " << c << ", width " << width << ", level " << level;
    }
  }
}

TYPED_TEST(H5Typed, EmptyDataset) {
  using T = TypeParam;
  const fs::path path = this->file("empty.h5");
  {
    h5::File f = h5::File::create(path);
    h5::Dataset ds = f.root().create_dataset<T>("x", {0, 3}, 64);
    EXPECT_EQ(ds.dims(), (std::vector<hsize_t>{0, 3}));
    EXPECT_NO_THROW(ds.write_rows<T>(0, 0, nullptr));
    EXPECT_NO_THROW(ds.write_all(std::vector<T>{}));
    const T one = sample<T>(1);
    EXPECT_THROW(ds.write_rows(0, 1, &one), h5::Error);
  }
  const h5::Dataset ds = h5::File::open_read(path).root().open_dataset("x");
  EXPECT_EQ(ds.dims(), (std::vector<hsize_t>{0, 3}));
  EXPECT_EQ(ds.size(), 0U);
  EXPECT_TRUE(ds.read_all<T>().empty());
  EXPECT_TRUE(ds.read_rows<T>(0, 0).empty());
  EXPECT_THROW(static_cast<void>(ds.read_rows<T>(0, 1)), h5::Error);
}

TEST_F(H5Test, ReadConvertsBetweenTypes) {
  h5::File f = h5::File::create(file("convert.h5"));
  h5::Dataset ds = f.root().create_dataset<float>("x", {3}, 3);
  const std::vector<float> values = {0.5F, -1.25F, 3.0F};
  ds.write_all(values);
  EXPECT_EQ(ds.read_all<double>(), (std::vector<double>{0.5, -1.25, 3.0}));
}

/// Writes one attribute of every supported type on obj and checks them, also after reopening.
template <class Object>
void write_every_attribute(Object& obj) {
  obj.write_attribute("name", "3RRR \xce\xa9 design");  // UTF-8 capital omega
  obj.write_attribute("empty_string", std::string());
  obj.write_attribute("mass", 2.75);
  obj.write_attribute("nan", std::numeric_limits<double>::quiet_NaN());
  obj.write_attribute("big", std::numeric_limits<std::int64_t>::max());
  obj.write_attribute("small", std::numeric_limits<std::int64_t>::min());
  obj.write_attribute("plain_int", 7);
  obj.write_attribute("size", std::size_t{42});
  obj.write_attribute("lengths", std::vector<double>{0.25, -1.5, 1e300});
  obj.write_attribute("no_doubles", std::vector<double>{});
  obj.write_attribute("seeds", std::vector<std::int64_t>{-1, 0, std::int64_t{1} << 62});
  obj.write_attribute("no_ints", std::vector<std::int64_t>{});
  obj.write_attribute("labels", std::vector<std::string>{"a", "", "longer label", "\xce\xa9"});
  obj.write_attribute("no_labels", std::vector<std::string>{});
  obj.write_attribute("replaced", 1.0);
  obj.write_attribute("replaced", std::string("now a string"));
}

template <class Object>
void check_every_attribute(const Object& obj) {
  EXPECT_EQ(obj.template read_attribute<std::string>("name"), "3RRR \xce\xa9 design");
  EXPECT_EQ(obj.template read_attribute<std::string>("empty_string"), "");
  EXPECT_EQ(obj.template read_attribute<double>("mass"), 2.75);
  EXPECT_TRUE(std::isnan(obj.template read_attribute<double>("nan")));
  EXPECT_EQ(obj.template read_attribute<std::int64_t>("big"),
            std::numeric_limits<std::int64_t>::max());
  EXPECT_EQ(obj.template read_attribute<std::int64_t>("small"),
            std::numeric_limits<std::int64_t>::min());
  EXPECT_EQ(obj.template read_attribute<std::int64_t>("plain_int"), 7);
  EXPECT_EQ(obj.template read_attribute<double>("plain_int"), 7.0);
  EXPECT_EQ(obj.template read_attribute<std::int64_t>("size"), 42);
  EXPECT_EQ(obj.template read_attribute<std::vector<double>>("lengths"),
            (std::vector<double>{0.25, -1.5, 1e300}));
  EXPECT_TRUE(obj.template read_attribute<std::vector<double>>("no_doubles").empty());
  EXPECT_EQ(obj.template read_attribute<std::vector<std::int64_t>>("seeds"),
            (std::vector<std::int64_t>{-1, 0, std::int64_t{1} << 62}));
  EXPECT_TRUE(obj.template read_attribute<std::vector<std::int64_t>>("no_ints").empty());
  EXPECT_EQ(obj.template read_attribute<std::vector<std::string>>("labels"),
            (std::vector<std::string>{"a", "", "longer label", "\xce\xa9"}));
  EXPECT_TRUE(obj.template read_attribute<std::vector<std::string>>("no_labels").empty());
  EXPECT_EQ(obj.template read_attribute<std::vector<double>>("mass"), (std::vector<double>{2.75}));
  EXPECT_EQ(obj.template read_attribute<std::string>("replaced"), "now a string");

  EXPECT_TRUE(obj.has_attribute("mass"));
  EXPECT_FALSE(obj.has_attribute("massive"));
  const std::vector<std::string> names = obj.attribute_names();
  EXPECT_EQ(names.size(), 15U);
  EXPECT_TRUE(std::is_sorted(names.begin(), names.end()));

  // Kind mismatches are errors, not garbage.
  EXPECT_THROW(static_cast<void>(obj.template read_attribute<double>("name")), h5::Error);
  EXPECT_THROW(static_cast<void>(obj.template read_attribute<std::string>("mass")), h5::Error);
  EXPECT_THROW(static_cast<void>(obj.template read_attribute<double>("lengths")), h5::Error);
}

TEST_F(H5Test, AttributesOfEveryTypeOnGroupsAndDatasets) {
  const fs::path path = file("attrs.h5");
  {
    h5::File f = h5::File::create(path);
    h5::Group g = f.root().create_group("study");
    h5::Dataset ds = g.create_dataset<double>("torque", {4, 3}, 2);
    write_every_attribute(g);
    write_every_attribute(ds);
    check_every_attribute(g);
    check_every_attribute(ds);
  }
  const h5::File f = h5::File::open_read(path);
  check_every_attribute(f.root().open_group("study"));
  check_every_attribute(f.root().open_dataset("study/torque"));
}

TEST_F(H5Test, StringAttributesAreFixedLengthUtf8) {
  const fs::path path = file("utf8.h5");
  h5::File f = h5::File::create(path);
  h5::Group root = f.root();
  root.write_attribute("s", "x");
  h5::detail::AttributeHandle a{H5Aopen(root.id(), "s", H5P_DEFAULT)};
  ASSERT_TRUE(a);
  h5::detail::DatatypeHandle t{H5Aget_type(a.get())};
  EXPECT_EQ(H5Tget_class(t.get()), H5T_STRING);
  EXPECT_EQ(H5Tis_variable_str(t.get()), 0);
  EXPECT_EQ(H5Tget_cset(t.get()), H5T_CSET_UTF8);
  EXPECT_EQ(H5Tget_strpad(t.get()), H5T_STR_NULLPAD);
}

TEST_F(H5Test, ReadsVariableLengthStringsWrittenElsewhere) {
  // h5py writes Python str attributes as variable-length strings.
  h5::File f = h5::File::create(file("vlen.h5"));
  h5::Group root = f.root();
  h5::detail::DatatypeHandle t{H5Tcopy(H5T_C_S1)};
  H5Tset_size(t.get(), H5T_VARIABLE);
  H5Tset_cset(t.get(), H5T_CSET_UTF8);
  {
    h5::detail::DataspaceHandle scalar{H5Screate(H5S_SCALAR)};
    h5::detail::AttributeHandle a{
        H5Acreate2(root.id(), "one", t.get(), scalar.get(), H5P_DEFAULT, H5P_DEFAULT)};
    const char* value = "variable \xce\xa9";
    ASSERT_GE(H5Awrite(a.get(), t.get(), static_cast<const void*>(&value)), 0);
  }
  {
    const hsize_t n = 3;
    h5::detail::DataspaceHandle space{H5Screate_simple(1, &n, nullptr)};
    h5::detail::AttributeHandle a{
        H5Acreate2(root.id(), "many", t.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT)};
    const char* values[] = {"x", "", "yz"};
    ASSERT_GE(H5Awrite(a.get(), t.get(), static_cast<const void*>(values)), 0);
  }
  EXPECT_EQ(root.read_attribute<std::string>("one"), "variable \xce\xa9");
  EXPECT_EQ(root.read_attribute<std::vector<std::string>>("many"),
            (std::vector<std::string>{"x", "", "yz"}));
}

TEST_F(H5Test, ScalarDatasetWrittenElsewhere) {
  h5::File f = h5::File::create(file("scalar.h5"));
  {
    h5::detail::DataspaceHandle scalar{H5Screate(H5S_SCALAR)};
    h5::detail::DatasetHandle d{H5Dcreate2(f.id(), "s", H5T_NATIVE_DOUBLE, scalar.get(),
                                           H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT)};
    const double value = 2.5;
    ASSERT_GE(H5Dwrite(d.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, &value), 0);
  }
  const h5::Dataset ds = f.root().open_dataset("s");
  EXPECT_TRUE(ds.dims().empty());
  EXPECT_EQ(ds.read_all<double>(), (std::vector<double>{2.5}));
  EXPECT_THROW(static_cast<void>(ds.rows()), h5::Error);
  EXPECT_THROW(static_cast<void>(ds.read_rows<double>(0, 1)), h5::Error);
}

TEST_F(H5Test, IntegerAttributeOutOfInt64RangeThrows) {
  h5::File f = h5::File::create(file("range.h5"));
  h5::Group root = f.root();
  EXPECT_THROW(root.write_attribute("huge", std::numeric_limits<std::uint64_t>::max()), h5::Error);
  EXPECT_FALSE(root.has_attribute("huge"));
}

TEST_F(H5Test, ChildrenInCreationOrder) {
  const fs::path path = file("order.h5");
  const std::vector<std::string> expected = {"zeta", "alpha", "mid", "beta", "aaa"};
  {
    h5::File f = h5::File::create(path);
    h5::Group root = f.root();
    h5::Group zeta = root.create_group("zeta");
    root.create_group("alpha");
    root.create_group("mid");
    root.create_dataset<double>("beta", {2}, 2);
    root.create_string_dataset("aaa", {"x"});
    EXPECT_EQ(root.children(), expected);
    zeta.create_group("z2");
    zeta.create_group("z1");
    EXPECT_EQ(zeta.children(), (std::vector<std::string>{"z2", "z1"}));
    EXPECT_EQ(zeta.path(), "/zeta");
  }
  const h5::File f = h5::File::open_read(path);
  const h5::Group root = f.root();
  EXPECT_EQ(root.children(), expected);
  EXPECT_EQ(root.open_group("zeta").children(), (std::vector<std::string>{"z2", "z1"}));
  EXPECT_TRUE(root.open_group("zeta").open_group("z1").children().empty());
  EXPECT_EQ(root.open_group("zeta/z1").path(), "/zeta/z1");
}

TEST_F(H5Test, Exists) {
  h5::File f = h5::File::create(file("exists.h5"));
  h5::Group root = f.root();
  h5::Group a = root.create_group("a");
  a.create_group("b");
  a.create_dataset<std::int32_t>("d", {3}, 3);
  EXPECT_TRUE(root.exists("a"));
  EXPECT_TRUE(root.exists("a/b"));
  EXPECT_TRUE(root.exists("/a/b"));
  EXPECT_TRUE(root.exists("a/d"));
  EXPECT_TRUE(a.exists("b"));
  EXPECT_TRUE(a.exists("/a"));
  EXPECT_FALSE(root.exists("b"));
  EXPECT_FALSE(root.exists("nope/b"));
  EXPECT_FALSE(root.exists("a/d/x"));
  EXPECT_FALSE(root.exists(""));
}

TEST_F(H5Test, StringDataset) {
  const fs::path path = file("strings.h5");
  const std::vector<std::string> names = {"ok", "singular", "", "unreachable \xce\xa9"};
  {
    h5::File f = h5::File::create(path);
    h5::Dataset ds = f.root().create_string_dataset("status_names", names);
    ds.write_attribute("about", "status code -> name");
    f.root().create_string_dataset("none", {});
  }
  const h5::File f = h5::File::open_read(path);
  const h5::Dataset ds = f.root().open_dataset("status_names");
  EXPECT_EQ(ds.dims(), (std::vector<hsize_t>{4}));
  EXPECT_EQ(ds.read_strings(), names);
  EXPECT_EQ(ds.read_attribute<std::string>("about"), "status code -> name");
  EXPECT_TRUE(f.root().open_dataset("none").read_strings().empty());
  EXPECT_THROW(static_cast<void>(ds.read_all<double>()), h5::Error);
}

struct Layout {
  H5D_layout_t layout = H5D_LAYOUT_ERROR;
  std::vector<hsize_t> chunk;
  std::vector<H5Z_filter_t> filters;
  unsigned deflate_level = 0;
};

Layout layout_of(const h5::Dataset& ds) {
  Layout out;
  h5::detail::PropListHandle dcpl{H5Dget_create_plist(ds.id())};
  out.layout = H5Pget_layout(dcpl.get());
  if (out.layout == H5D_CHUNKED) {
    out.chunk.resize(ds.dims().size());
    H5Pget_chunk(dcpl.get(), static_cast<int>(out.chunk.size()), out.chunk.data());
  }
  const int n = H5Pget_nfilters(dcpl.get());
  for (int i = 0; i < n; ++i) {
    unsigned flags = 0;
    std::size_t n_values = 1;
    unsigned values[1] = {0};
    unsigned config = 0;
    const H5Z_filter_t filter = H5Pget_filter2(dcpl.get(), static_cast<unsigned>(i), &flags,
                                               &n_values, values, 0, nullptr, &config);
    out.filters.push_back(filter);
    if (filter == H5Z_FILTER_DEFLATE) {
      out.deflate_level = values[0];
    }
  }
  return out;
}

TEST_F(H5Test, DatasetsAreChunkedAndCompressed) {
  h5::File f = h5::File::create(file("layout.h5"));
  h5::Group root = f.root();

  const Layout normal = layout_of(root.create_dataset<double>("normal", {100, 3}, 16));
  EXPECT_EQ(normal.layout, H5D_CHUNKED);
  EXPECT_EQ(normal.chunk, (std::vector<hsize_t>{16, 3}));
  EXPECT_EQ(normal.filters, (std::vector<H5Z_filter_t>{H5Z_FILTER_SHUFFLE, H5Z_FILTER_DEFLATE}));
  EXPECT_EQ(normal.deflate_level, 4U);

  const Layout level9 = layout_of(root.create_dataset<float>("level9", {10, 2, 2}, 4, 9));
  EXPECT_EQ(level9.chunk, (std::vector<hsize_t>{4, 2, 2}));
  EXPECT_EQ(level9.deflate_level, 9U);

  EXPECT_EQ(layout_of(root.create_dataset<std::int8_t>("big_chunk", {5, 3}, 1000)).chunk,
            (std::vector<hsize_t>{5, 3}));
  EXPECT_EQ(layout_of(root.create_dataset<std::int8_t>("zero_chunk", {5, 3}, 0)).chunk,
            (std::vector<hsize_t>{1, 3}));

  const Layout raw = layout_of(root.create_dataset<std::int32_t>("raw", {8}, 4, 0));
  EXPECT_EQ(raw.layout, H5D_CHUNKED);
  EXPECT_TRUE(raw.filters.empty());

  EXPECT_EQ(layout_of(root.create_dataset<double>("empty", {0}, 4)).layout, H5D_CONTIGUOUS);

  EXPECT_THROW(root.create_dataset<double>("bad_level", {4}, 4, 10), h5::Error);
  EXPECT_THROW(root.create_dataset<double>("no_rank", {}, 4), h5::Error);
  EXPECT_FALSE(root.exists("bad_level"));
}

TEST_F(H5Test, H5dumpReadsTheFile) {
  if (std::system("command -v h5dump > /dev/null 2>&1") != 0) {
    GTEST_SKIP() << "h5dump not on PATH";
  }
  const fs::path path = file("dump.h5");
  {
    h5::File f = h5::File::create(path);
    h5::Group g = f.root().create_group("studies").create_group("3RRR");
    g.write_attribute("name", "3RRR");
    g.write_attribute("labels", std::vector<std::string>{"a", "bc"});
    g.write_attribute("limits", std::vector<double>{1.0, 2.0});
    h5::Dataset ds = g.create_dataset<double>("peak_torque", {50, 3}, 8);
    const std::vector<double> values = samples<double>(150);
    ds.write_all(values);
    g.create_dataset<std::uint8_t>("status", {0}, 8);
    g.create_string_dataset("status_names", {"ok", "singular"});
  }
  const fs::path out = file("dump.txt");
  const std::string command = "h5dump -H -p '" + path.string() + "' > '" + out.string() + "' 2>&1";
  const int status = std::system(command.c_str());
  const std::string dump = slurp(out);
  ASSERT_TRUE(WIFEXITED(status)) << dump;
  ASSERT_EQ(WEXITSTATUS(status), 0) << dump;
  EXPECT_NE(dump.find("peak_torque"), std::string::npos) << dump;
  EXPECT_NE(dump.find("CHUNKED ( 8, 3 )"), std::string::npos) << dump;
  EXPECT_NE(dump.find("SHUFFLE"), std::string::npos) << dump;
  EXPECT_NE(dump.find("DEFLATE"), std::string::npos) << dump;
  EXPECT_NE(dump.find("H5T_CSET_UTF8"), std::string::npos) << dump;
}

TEST_F(H5Test, AtomicCommitPublishesFile) {
  const fs::path path = file("out.h5");
  h5::AtomicFile af(path);
  EXPECT_EQ(af.partial_path(), file("out.h5.partial"));
  EXPECT_EQ(af.file().path(), af.partial_path());
  {
    h5::Group root = af.file().root();
    root.write_attribute("version", 2);
    root.create_dataset<double>("x", {3}, 3).write_all(std::vector<double>{1, 2, 3});
  }
  EXPECT_TRUE(fs::exists(af.partial_path()));
  EXPECT_FALSE(fs::exists(path));
  af.commit();
  EXPECT_TRUE(af.committed());
  EXPECT_FALSE(af.file().is_open());
  EXPECT_TRUE(fs::exists(path));
  EXPECT_FALSE(fs::exists(af.partial_path()));
  EXPECT_THROW(af.commit(), h5::Error);

  const h5::File f = h5::File::open_read(path);
  EXPECT_EQ(f.root().read_attribute<std::int64_t>("version"), 2);
  EXPECT_EQ(f.root().open_dataset("x").read_all<double>(), (std::vector<double>{1, 2, 3}));
}

TEST_F(H5Test, AtomicWithoutCommitLeavesNothing) {
  const fs::path path = file("out.h5");
  const fs::path partial = file("out.h5.partial");
  {
    h5::AtomicFile af(path);
    af.file().root().create_group("g");
    EXPECT_TRUE(fs::exists(partial));
  }
  EXPECT_FALSE(fs::exists(path));
  EXPECT_FALSE(fs::exists(partial));

  EXPECT_THROW(
      {
        h5::AtomicFile af(path);
        h5::Dataset ds = af.file().root().create_dataset<double>("x", {4}, 4);
        throw std::runtime_error("evaluation failed");
      },
      std::runtime_error);
  EXPECT_FALSE(fs::exists(path));
  EXPECT_FALSE(fs::exists(partial));
}

TEST_F(H5Test, ExistingFileSurvivesFailedRewrite) {
  const fs::path path = file("out.h5");
  {
    h5::AtomicFile af(path);
    af.file().root().write_attribute("version", 1);
    af.commit();
  }
  const std::string before = slurp(path);
  ASSERT_FALSE(before.empty());
  try {
    h5::AtomicFile af(path);
    af.file().root().write_attribute("version", 2);
    af.file().flush();
    EXPECT_EQ(h5::File::open_read(path).root().read_attribute<std::int64_t>("version"), 1);
    throw std::runtime_error("interrupted");
  } catch (const std::runtime_error&) {
  }
  EXPECT_EQ(slurp(path), before);
  EXPECT_FALSE(fs::exists(file("out.h5.partial")));

  {
    h5::AtomicFile af(path);
    af.file().root().write_attribute("version", 3);
    af.commit();
  }
  EXPECT_EQ(h5::File::open_read(path).root().read_attribute<std::int64_t>("version"), 3);
}

TEST_F(H5Test, AtomicCommitRefusesWhileObjectsAreOpen) {
  const fs::path path = file("out.h5");
  h5::AtomicFile af(path);
  std::optional<h5::Dataset> ds = af.file().root().create_dataset<double>("x", {2}, 2);
  const std::string message = message_of([&] { af.commit(); });
  EXPECT_NE(message.find("still open"), std::string::npos) << message;
  EXPECT_NE(message.find("out.h5.partial"), std::string::npos) << message;
  EXPECT_FALSE(fs::exists(path));
  ds->write_all(std::vector<double>{4, 5});
  ds.reset();
  af.commit();
  EXPECT_EQ(h5::File::open_read(path).root().open_dataset("x").read_all<double>(),
            (std::vector<double>{4, 5}));
}

TEST_F(H5Test, AtomicFileMoves) {
  const fs::path path = file("out.h5");
  std::optional<h5::AtomicFile> outer;
  {
    h5::AtomicFile inner(path);
    inner.file().root().write_attribute("v", 1);
    outer.emplace(std::move(inner));
  }
  EXPECT_TRUE(fs::exists(file("out.h5.partial")));
  outer->commit();
  EXPECT_TRUE(fs::exists(path));

  h5::AtomicFile first(file("first.h5"));
  first = h5::AtomicFile(file("second.h5"));
  EXPECT_FALSE(fs::exists(file("first.h5.partial")));
  EXPECT_TRUE(fs::exists(file("second.h5.partial")));
}

TEST_F(H5Test, ErrorsNameFileObjectAndOperation) {
  const fs::path missing = file("missing.h5");
  std::string m = message_of([&] { static_cast<void>(h5::File::open_read(missing)); });
  EXPECT_NE(m.find(missing.string()), std::string::npos) << m;
  EXPECT_NE(m.find("no such file"), std::string::npos) << m;
  EXPECT_THROW(static_cast<void>(h5::File::open_rw(missing)), std::runtime_error);

  const fs::path path = file("out.h5");
  h5::File f = h5::File::create(path);
  h5::Group studies = f.root().create_group("studies");
  h5::Dataset ds = studies.create_dataset<double>("peak_torque", {10, 3}, 4);

  m = message_of([&] { static_cast<void>(studies.open_group("nope")); });
  EXPECT_NE(m.find(path.string()), std::string::npos) << m;
  EXPECT_NE(m.find("/studies/nope"), std::string::npos) << m;

  m = message_of([&] { static_cast<void>(ds.read_attribute<std::string>("units")); });
  EXPECT_NE(m.find(path.string()), std::string::npos) << m;
  EXPECT_NE(m.find("/studies/peak_torque"), std::string::npos) << m;
  EXPECT_NE(m.find("units"), std::string::npos) << m;

  const std::vector<double> rows(9, 1.0);
  m = message_of([&] { ds.write_rows(8, 3, rows.data()); });
  EXPECT_NE(m.find(path.string()), std::string::npos) << m;
  EXPECT_NE(m.find("/studies/peak_torque"), std::string::npos) << m;
  EXPECT_NE(m.find("write_rows"), std::string::npos) << m;
  EXPECT_THROW(ds.write_rows(std::numeric_limits<hsize_t>::max(), 2, rows.data()), h5::Error);
  EXPECT_THROW(static_cast<void>(ds.read_rows<double>(10, 1)), h5::Error);

  m = message_of([&] { studies.create_group("peak_torque"); });
  EXPECT_NE(m.find("/studies/peak_torque: H5Gcreate2 failed"), std::string::npos) << m;
  m = message_of([&] { static_cast<void>(studies.open_dataset("nothing")); });
  EXPECT_NE(m.find("/studies/nothing: H5Dopen2 failed"), std::string::npos) << m;
}

TEST_F(H5Test, ReadOnlyFileRejectsWrites) {
  const fs::path path = file("ro.h5");
  h5::File::create(path).root().create_dataset<double>("x", {2}, 2);
  const h5::File f = h5::File::open_read(path);
  h5::Group root = f.root();
  const std::string m = message_of([&] { root.write_attribute("a", 1.0); });
  EXPECT_NE(m.find(path.string()), std::string::npos) << m;
  h5::Dataset ds = root.open_dataset("x");
  const std::vector<double> v = {1, 2};
  EXPECT_THROW(ds.write_all(v), h5::Error);
}

TEST_F(H5Test, HDF5PrintsNothingToStderr) {
  ::testing::internal::CaptureStderr();
  EXPECT_THROW(static_cast<void>(h5::File::open_read(file("missing.h5"))), h5::Error);
  h5::File f = h5::File::create(file("quiet.h5"));
  EXPECT_THROW(static_cast<void>(f.root().open_group("nope")), h5::Error);
  EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");
}

TEST_F(H5Test, FileCloseAndMovedFromHandles) {
  h5::File f = h5::File::create(file("close.h5"));
  f.flush();
  h5::Group root = f.root();
  h5::Group moved = std::move(root);
  EXPECT_LT(root.id(), 0);  // NOLINT(bugprone-use-after-move): checking the moved-from state
  EXPECT_GE(moved.id(), 0);
  f.close();
  EXPECT_FALSE(f.is_open());
  EXPECT_NO_THROW(f.close());
  EXPECT_THROW(static_cast<void>(f.root()), h5::Error);
  EXPECT_THROW(f.flush(), h5::Error);
  // The group keeps the file open after the File is closed (weak close degree).
  moved.write_attribute("still", 1);
  EXPECT_EQ(moved.read_attribute<std::int64_t>("still"), 1);
}

TEST_F(H5Test, DamagedInputsAreInputErrorsNamingTheFile) {
  const auto input_error = [](const fs::path& p) {
    try {
      static_cast<void>(h5::File::open_read(p));
    } catch (const h5::InputError& e) {
      return std::string(e.what());
    }
    return std::string("no InputError");
  };
  EXPECT_EQ(input_error(file("missing.h5")), file("missing.h5").string() + ": no such file");
  std::ofstream(file("text.h5")) << "plain text, not HDF5\n";
  EXPECT_EQ(input_error(file("text.h5")), file("text.h5").string() + ": not an HDF5 file");
  {
    h5::File f = h5::File::create(file("whole.h5"));
    std::vector<double> v(4096, 1.5);
    f.root().create_dataset<double>("x", {4096}, 4096, 0).write_all(v);
  }
  std::string bytes;
  {
    std::ifstream in(file("whole.h5"), std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  std::ofstream(file("cut.h5"), std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  const std::string m = input_error(file("cut.h5"));
  EXPECT_EQ(m.rfind(file("cut.h5").string() + ": an HDF5 file that cannot be opened", 0), 0u) << m;
  // Every failure on an input file's objects is an InputError too.
  const h5::File f = h5::File::open_read(file("whole.h5"));
  EXPECT_THROW(static_cast<void>(f.root().open_dataset("nothing")), h5::InputError);
  EXPECT_THROW(static_cast<void>(f.root().read_attribute<double>("nothing")), h5::InputError);
}

TEST_F(H5Test, AtomicFileRefusesASecondWriterAndLeavesTheFirstIntact) {
  const fs::path path = file("out.h5");
  h5::AtomicFile first(path);
  first.file().root().write_attribute("who", std::string_view("first"));
  try {
    h5::AtomicFile second(path);
    ADD_FAILURE() << "a second writer was allowed";
  } catch (const h5::LockedError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("another run holds " + path.string()), std::string::npos) << m;
    EXPECT_NE(m.find("HDF5_USE_FILE_LOCKING=FALSE"), std::string::npos) << m;
  }
  EXPECT_TRUE(fs::exists(first.partial_path()));
  first.commit();
  EXPECT_EQ(h5::File::open_read(path).root().read_attribute<std::string>("who"), "first");
  h5::AtomicFile third(path);  // the lock went with the commit
  third.commit();
}

// A deferred AtomicFile takes PATH.partial (created, locked) at once and the HDF5 file only in
// create(): a second writer is refused before it, nothing is published without it, and
// destruction before or after it leaves nothing behind.
TEST_F(H5Test, DeferredAtomicFileLocksFirstAndCreatesLater) {
  const fs::path path = file("out.h5");
  {
    h5::AtomicFile af(path, h5::AtomicFile::Deferred{});
    EXPECT_TRUE(fs::exists(af.partial_path()));
    EXPECT_EQ(fs::file_size(af.partial_path()), 0u);  // not yet an HDF5 file
    EXPECT_FALSE(af.file().is_open());
    EXPECT_THROW(h5::AtomicFile second(path), h5::LockedError);
    const std::string m = message_of([&] { af.commit(); });
    EXPECT_NE(m.find("nothing to commit"), std::string::npos) << m;
    EXPECT_FALSE(fs::exists(path));
  }
  EXPECT_FALSE(fs::exists(path));
  EXPECT_FALSE(fs::exists(file("out.h5.partial")));

  {
    h5::AtomicFile af(path, h5::AtomicFile::Deferred{});
    af.create();
    af.create();  // a no-op once created
    af.file().root().write_attribute("v", 1);
  }
  EXPECT_FALSE(fs::exists(path));
  EXPECT_FALSE(fs::exists(file("out.h5.partial")));

  // A stale partial file of a killed run is taken over and truncated.
  std::ofstream(file("out.h5.partial")) << "left by a run killed with -9";
  h5::AtomicFile af(path, h5::AtomicFile::Deferred{});
  std::optional<h5::AtomicFile> moved;
  moved.emplace(std::move(af));
  moved->create();
  moved->file().root().write_attribute("v", 2);
  moved->commit();
  EXPECT_FALSE(fs::exists(file("out.h5.partial")));
  EXPECT_EQ(h5::File::open_read(path).root().read_attribute<std::int64_t>("v"), 2);
}

// A full disk, as RLIMIT_FSIZE makes it (EFBIG), in a child process: the write fails with an
// Error naming the file and the cause, the partial file goes, and the process then exits
// normally. (HDF5 1.10's exit-time clean-up used to crash on the file whose close had failed.)
TEST_F(H5Test, WriteFailureOnAFullDiskIsAnErrorAndExitIsClean) {
  const fs::path path = file("full.h5");
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    std::signal(SIGXFSZ, SIG_IGN);
    const rlimit limit{64 * 1024, 64 * 1024};
    ::setrlimit(RLIMIT_FSIZE, &limit);
    int code = 10;
    try {
      h5::AtomicFile out(path);
      std::vector<double> v(1 << 16);
      for (std::size_t i = 0; i < v.size(); ++i) v[i] = std::sin(static_cast<double>(i));
      {
        h5::Dataset ds = out.file().root().create_dataset<double>("x", {v.size()}, 1024, 0);
        ds.write_all(v);
      }
      out.commit();
    } catch (const h5::Error& e) {
      const std::string m = e.what();
      code = m.find("File too large") != std::string::npos && m.find(path.string() + ".partial") != std::string::npos &&
                     m.find('\n') == std::string::npos
                 ? 0
                 : 11;
    }
    if (fs::exists(path) || fs::exists(fs::path(path) += ".partial")) code = 12;
    std::exit(code);  // runs the exit handlers, HDF5's clean-up among them
  }
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFEXITED(status)) << "the child died by signal " << WTERMSIG(status);
  EXPECT_EQ(WEXITSTATUS(status), 0);
  EXPECT_TRUE(h5::close_failed() == false);  // only the child saw the failure
}

// A stop request (SIGINT/SIGTERM under StopOnSignals) ends a write at its next dataset write, or
// at the commit before the rename, and the partial file goes with the unwinding.
TEST_F(H5Test, StopRequestsEndAWriteWithNothingLeft) {
  const fs::path path = file("stopped.h5");
  const fs::path partial = fs::path(path) += ".partial";
  const std::vector<double> v(64, 1.0);
  for (const bool at_commit : {false, true}) {
    {
      const StopOnSignals scope;
      EXPECT_EQ(stop_signal(), 0);
      try {
        h5::AtomicFile out(path);
        {
          h5::Dataset ds = out.file().root().create_dataset<double>("x", {v.size()}, 16, 0);
          if (!at_commit) std::raise(SIGINT);
          ds.write_all(v);
        }
        EXPECT_TRUE(at_commit) << "the write went on after the stop request";
        EXPECT_TRUE(fs::exists(partial));
        std::raise(SIGTERM);
        out.commit();
        ADD_FAILURE() << "commit went on after the stop request";
      } catch (const Interrupted& e) {
        EXPECT_EQ(e.signal(), at_commit ? SIGTERM : SIGINT);
      }
      EXPECT_FALSE(fs::exists(path));
      EXPECT_FALSE(fs::exists(partial));
    }
    EXPECT_EQ(stop_signal(), 0) << "the request ends with the scope";
  }
  // Without a request the same write completes.
  h5::AtomicFile out(path);
  out.file().root().create_dataset<double>("x", {v.size()}, 16, 0).write_all(v);
  out.commit();
  EXPECT_TRUE(fs::exists(path));
}

}  // namespace
