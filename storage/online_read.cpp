#include "storage/online_read.hpp"

#include <cmath>

#include "storage/h5.hpp"

namespace pkmx {
namespace {

std::vector<std::array<double, 3>> rows3(const h5::Group& g, const char* name) {
  const h5::Dataset ds = g.open_dataset(name);
  const std::vector<hsize_t> dims = ds.dims();
  if (dims.size() != 2 || dims[1] != 3) {
    throw h5::InputError(g.file_name() + ": " + g.path() + "/" + name + ": expected a samples x 3 dataset");
  }
  const std::vector<double> v = ds.read_all<double>();
  std::vector<std::array<double, 3>> out(v.size() / 3);
  for (std::size_t k = 0; k < out.size(); ++k) out[k] = {v[3 * k], v[3 * k + 1], v[3 * k + 2]};
  return out;
}

}  // namespace

std::optional<StoredOnlineStudy> read_online_study(const std::filesystem::path& file, const std::string& study) {
  const h5::File f = h5::File::open_read(file);
  const h5::Group studies = f.root().open_group("studies");
  if (!studies.exists(study) || !studies.open_group(study).exists("online")) return std::nullopt;
  const h5::Group g = studies.open_group(study).open_group("online");
  StoredOnlineStudy o;
  auto i64 = [&](const char* name) { return g.read_attribute<std::int64_t>(name); };
  auto f64 = [&](const char* name) { return g.read_attribute<double>(name); };
  o.knots = static_cast<int>(i64("knots"));
  o.degree = static_cast<int>(i64("degree"));
  o.duration = f64("duration");
  for (const std::int64_t a : g.read_attribute<std::vector<std::int64_t>>("active")) {
    if (a < 1 || a > 3) throw h5::InputError(file.string() + ": " + g.path() + ": attribute 'active': expected axes 1..3");
    o.active.push_back(static_cast<int>(a - 1));
  }
  o.max_axis_speed = f64("max_axis_speed");
  o.max_axis_acceleration = f64("max_axis_acceleration");
  o.max_axis_force = f64("max_axis_force");
  o.force_weight = f64("force_weight");
  const std::vector<double> mass = g.read_attribute<std::vector<double>>("carriage_mass");
  if (mass.size() != 3) throw h5::InputError(file.string() + ": " + g.path() + ": attribute 'carriage_mass': expected 3 values");
  o.carriage_mass = {mass[0], mass[1], mass[2]};
  o.evaluations = i64("evaluations");
  o.feasible_count = i64("feasible_count");
  o.has_optimum = i64("has_optimum") != 0;
  o.offline_max_torque = f64("offline_max_torque");
  o.max_torque = f64("max_torque");
  o.peak_force = f64("peak_force");
  o.peak_axis_speed = f64("peak_axis_speed");
  o.peak_axis_acceleration = f64("peak_axis_acceleration");
  o.mode = static_cast<int>(i64("mode"));
  o.start_reason = g.read_attribute<std::string>("start_reason");
  o.knot_vector = g.open_dataset("knot_vector").read_all<double>();
  if (!o.has_optimum) return o;
  const h5::Group opt = g.open_group("optimum");
  const h5::Dataset control = opt.open_dataset("control");
  const std::vector<hsize_t> dims = control.dims();
  if (dims.size() != 2 || dims[0] != 3 || dims[1] != static_cast<hsize_t>(o.knots)) {
    throw h5::InputError(file.string() + ": " + opt.path() + "/control: expected 3 x knots (" + std::to_string(o.knots) + ")");
  }
  const std::vector<double> c = control.read_all<double>();
  for (std::size_t i = 0; i < 3; ++i) {
    o.control[i].assign(c.begin() + static_cast<std::ptrdiff_t>(i * static_cast<std::size_t>(o.knots)),
                        c.begin() + static_cast<std::ptrdiff_t>((i + 1) * static_cast<std::size_t>(o.knots)));
  }
  const std::vector<double> offsets = opt.open_group("design").open_dataset("offsets").read_all<double>();
  if (offsets.size() != 3) throw h5::InputError(file.string() + ": " + opt.path() + "/design/offsets: expected one row of 3");
  o.offsets = {offsets[0], offsets[1], offsets[2]};
  o.time = opt.open_dataset("time").read_all<double>();
  o.s = rows3(opt, "s");
  o.tau = rows3(opt, "tau");
  o.force = rows3(opt, "force");
  return o;
}

}  // namespace pkmx
