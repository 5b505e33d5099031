// pkmx workspace: the exact constant-orientation workspace of the job's design (area,
// components, holes, boundary arcs), the trajectory's containment, the singularity-free region
// of its start, and an SVG drawing. Method: docs/workspace.md.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "common.hpp"
#include "core/evaluate.hpp"
#include "core/kinematics.hpp"
#include "geometry/singularity_free.hpp"
#include "geometry/workspace.hpp"
#include "job/job.hpp"

namespace pkmx::cli {
namespace {

using geometry::Arc;
using geometry::Workspace;

struct WorkspaceOptions {
  std::string job;
  std::string offsets, phi, svg, trajectory;
  int resolution = 256;
  bool json = false;
};

double parse_number(const std::string& option, const std::string& text) {
  std::size_t used = 0;
  double value = 0.0;
  try {
    value = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (text.empty() || used != text.size() || !std::isfinite(value)) {
    throw UsageError(option + ": expected a finite number such as 0.3, got '" + text + "'");
  }
  return value;
}

void apply_offsets(Design& design, const std::string& text) {
  if (text.empty()) return;
  const auto s = parse_triple("--offsets", text);
  for (std::size_t i = 0; i < 3; ++i) {
    Leg& leg = design.legs[i];
    if (std::abs(s[i]) > 0.5 * leg.stroke + 1e-12) {
      throw UsageError("--offsets: expected |s" + std::to_string(i + 1) + "| <= stroke/2 = " +
                       std::to_string(0.5 * leg.stroke) + " m, got " + std::to_string(s[i]));
    }
    leg.offset = s[i];
  }
}

const TrajectorySpec& pick_trajectory(const Job& job, const std::string& name) {
  if (name.empty()) return job.trajectories.front();
  std::string names;
  for (const TrajectorySpec& t : job.trajectories) {
    if (t.name == name) return t;
    names += (names.empty() ? "" : ", ") + t.name;
  }
  throw UsageError("--trajectory: expected the name of a [[trajectory]] (one of: " + names + "), got '" + name + "'");
}

/// The strictest margins any study of the job asks for (0 without studies).
geometry::SingularityFreeOptions margins_of(const Job& job, int resolution) {
  geometry::SingularityFreeOptions o;
  for (const StudySpec& s : job.studies) {
    o.min_type1_margin = std::max(o.min_type1_margin, s.limits.min_type1_margin);
    o.min_type2_margin = std::max(o.min_type2_margin, s.limits.min_type2_margin);
  }
  o.resolution = resolution;
  o.classify_all = false;
  return o;
}

/// The working mode for the legs drawn and the singularity-free region: the job's mode, or with
/// several candidate modes the first in which the start pose meets the margins, else the first
/// that reaches it (reachability does not depend on the mode), else the first candidate.
WorkingMode pick_mode(const Job& job, const Design& design, const Pose& start,
                      const geometry::SingularityFreeOptions& margins) {
  if (job.modes.size() == 1) return job.modes.front();
  for (const WorkingMode mode : job.modes) {
    const PoseEvaluation ev = evaluate_pose(design, start, Vec3::Zero(), Vec3::Zero(), mode);
    if (ev.ok() && ev.jac.type1_margin >= margins.min_type1_margin &&
        ev.jac.type2_margin >= margins.min_type2_margin) {
      return mode;
    }
  }
  for (const WorkingMode mode : job.modes) {
    if (inverse_kinematics(design, start, mode).reachable) return mode;
  }
  return job.modes.front();
}

struct Report {
  double phi = 0.0;
  Design design;
  Workspace ws;
  std::string trajectory_name;
  SampledTrajectory trajectory;
  geometry::Containment containment;
  WorkingMode mode;
  geometry::SingularityFreeOptions margins;
  geometry::SingularityFreeRegion free_region;
};

nlohmann::ordered_json to_json(const Report& r) {
  nlohmann::ordered_json arcs = nlohmann::ordered_json::array();
  for (const Arc& a : r.ws.arcs()) {
    arcs.push_back({{"cx", a.cx}, {"cy", a.cy}, {"r", a.r}, {"start", a.start}, {"end", a.end}});
  }
  const nlohmann::ordered_json null;
  const auto opt_index = [&](std::int64_t k) { return k < 0 ? null : nlohmann::ordered_json(k); };
  const auto& s = r.free_region;
  return {
      {"phi", r.phi},
      {"offsets", {r.design.legs[0].offset, r.design.legs[1].offset, r.design.legs[2].offset}},
      {"area", r.ws.area()},
      {"components", r.ws.component_count()},
      {"holes", r.ws.hole_count()},
      {"arcs", arcs},
      {"trajectory",
       {{"name", r.trajectory_name},
        {"samples", r.trajectory.size()},
        {"inside", r.containment.inside},
        {"first_outside", opt_index(r.containment.first_outside)},
        {"min_clearance", std::isfinite(r.containment.min_clearance) ? nlohmann::ordered_json(r.containment.min_clearance)
                                                                      : null}}},
      {"singularity_free",
       {{"mode", r.mode.to_string()},
        {"min_type1_margin", r.margins.min_type1_margin},
        {"min_type2_margin", r.margins.min_type2_margin},
        {"seeded", s.seeded},
        {"area", s.area},
        {"error_bound", s.error_bound},
        {"cell", s.cell}}},
  };
}

void print_text(const Report& r) {
  std::printf("workspace at phi = %.9g rad, offsets %.9g, %.9g, %.9g m\n", r.phi, r.design.legs[0].offset,
              r.design.legs[1].offset, r.design.legs[2].offset);
  std::printf("  area        %.12g m^2 (exact)\n", r.ws.area());
  std::printf("  components  %d\n", r.ws.component_count());
  std::printf("  holes       %d\n", r.ws.hole_count());
  const std::vector<Arc> arcs = r.ws.arcs();
  std::printf("  arcs        %zu (counter-clockwise sweep > 0; holes run clockwise)\n", arcs.size());
  if (!arcs.empty()) std::printf("    %3s  %12s %12s %10s %12s %12s\n", "#", "cx m", "cy m", "r m", "start rad", "end rad");
  for (std::size_t k = 0; k < arcs.size(); ++k) {
    const Arc& a = arcs[k];
    std::printf("    %3zu  % 12.6f % 12.6f %10.6f % 12.6f % 12.6f\n", k + 1, a.cx, a.cy, a.r, a.start, a.end);
  }
  const auto& c = r.containment;
  if (c.inside) {
    std::printf("trajectory '%s' (%zu samples): inside the workspace at every sample's orientation, min clearance %.6g m\n",
                r.trajectory_name.c_str(), r.trajectory.size(), c.min_clearance);
  } else {
    std::printf("trajectory '%s' (%zu samples): leaves the workspace at sample %lld (t = %.6g s, leg %d), worst %.6g m\n",
                r.trajectory_name.c_str(), r.trajectory.size(), static_cast<long long>(c.first_outside),
                r.trajectory.t[static_cast<std::size_t>(c.first_outside)], c.leg + 1, -c.min_clearance);
  }
  const auto& s = r.free_region;
  std::printf("singularity-free region of the start (mode %s, margins >= %.6g (Type I), %.6g (Type II), grid %.6g m):\n",
              r.mode.to_string().c_str(), r.margins.min_type1_margin, r.margins.min_type2_margin, s.cell);
  if (s.seeded) {
    std::printf("  area        %.6g m^2 +- %.2g m^2 (%.1f %% of the workspace)\n", s.area, s.error_bound,
                r.ws.area() > 0.0 ? 100.0 * s.area / r.ws.area() : 0.0);
  } else {
    std::printf("  none: the start is outside the workspace or below a margin at phi\n");
  }
}

// ---- SVG -------------------------------------------------------------------------------------

/// World (m, y up) to SVG user units (y down), with the drawing's scale.
struct Frame {
  double x_min = 0.0, y_max = 0.0, scale = 1.0;  // px per m
  double X(double x) const { return (x - x_min) * scale; }
  double Y(double y) const { return (y_max - y) * scale; }
};

std::string fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f", v);
  return buf;
}

/// A loop as an SVG path with native elliptical-arc commands (arcs over pi split in two, as an
/// SVG arc cannot run a whole circle between equal end points). The y flip reverses the sweep.
void loop_path(std::ostream& out, const geometry::Loop& loop, const Frame& f) {
  if (loop.arcs.empty()) return;
  out << "M " << fmt(f.X(loop.arcs.front().x0)) << ' ' << fmt(f.Y(loop.arcs.front().y0)) << ' ';
  for (const Arc& a : loop.arcs) {
    const int pieces = std::abs(a.sweep()) > 3.0 ? 2 : 1;
    for (int k = 1; k <= pieces; ++k) {
      const double angle = a.start + a.sweep() * k / pieces;
      const double x = k == pieces ? a.x1 : a.cx + a.r * std::cos(angle);
      const double y = k == pieces ? a.y1 : a.cy + a.r * std::sin(angle);
      const int sweep_flag = a.sweep() > 0.0 ? 0 : 1;  // counter-clockwise in y-up is clockwise on screen
      out << "A " << fmt(a.r * f.scale) << ' ' << fmt(a.r * f.scale) << " 0 0 " << sweep_flag << ' ' << fmt(f.X(x))
          << ' ' << fmt(f.Y(y)) << ' ';
    }
  }
  out << "Z ";
}

void write_svg(const std::string& file, const Report& r) {
  const Design& d = r.design;
  // Extent: the workspace, the rails and the trajectory, with a margin.
  geometry::Box box = r.ws.bounding_box();
  const auto grow = [&](const Vec2& p) {
    box.x_min = std::min(box.x_min, p.x());
    box.x_max = std::max(box.x_max, p.x());
    box.y_min = std::min(box.y_min, p.y());
    box.y_max = std::max(box.y_max, p.y());
  };
  for (const Leg& leg : d.legs) {
    grow(leg.base0 + 0.5 * leg.stroke * leg.rail);
    grow(leg.base0 - 0.5 * leg.stroke * leg.rail);
  }
  for (const Pose& p : r.trajectory.p) grow({p.x(), p.y()});
  // The legs at the start pose, in the chosen mode.
  std::optional<IkResult> legs;
  if (!r.trajectory.p.empty()) {
    IkResult ik = inverse_kinematics(d, r.trajectory.p.front(), r.mode);
    if (ik.reachable) legs = ik;
  }
  if (legs) {
    for (const LegSolution& leg : legs->legs) {
      grow(leg.elbow_M);
      grow(leg.platform_B);
    }
  }
  const double pad = 0.08 * std::max(box.x_max - box.x_min, box.y_max - box.y_min);
  box.x_min -= pad;
  box.x_max += pad;
  box.y_min -= pad;
  box.y_max += pad;
  const double width_px = 900.0;
  Frame f{box.x_min, box.y_max, width_px / (box.x_max - box.x_min)};
  const double height_px = (box.y_max - box.y_min) * f.scale;
  const double legend_px = 70.0;

  std::ostringstream out;
  out << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << fmt(width_px) << "\" height=\""
      << fmt(height_px + legend_px) << "\" viewBox=\"0 0 " << fmt(width_px) << ' ' << fmt(height_px + legend_px)
      << "\" font-family=\"sans-serif\" font-size=\"14\">\n";
  out << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  // The workspace, holes by the even-odd rule.
  out << "<path fill=\"#c6dbef\" fill-rule=\"evenodd\" stroke=\"#2171b5\" stroke-width=\"1.5\" d=\"";
  for (const geometry::Component& c : r.ws.components()) {
    loop_path(out, c.outer, f);
    for (const geometry::Loop& h : c.holes) loop_path(out, h, f);
  }
  out << "\"/>\n";
  // The singularity-free region of the start: its cells, one rectangle per run along a row.
  const auto& s = r.free_region;
  if (s.seeded) {
    out << "<g fill=\"#74c476\" fill-opacity=\"0.75\" stroke=\"none\">\n";
    for (int iy = 0; iy < s.ny; ++iy) {
      int ix = 0;
      while (ix < s.nx) {
        const auto at = [&](int x) { return s.cells[static_cast<std::size_t>(iy) * s.nx + x] == geometry::Cell::region; };
        if (!at(ix)) {
          ++ix;
          continue;
        }
        int end = ix;
        while (end < s.nx && at(end)) ++end;
        const double x0 = s.x0 + ix * s.cell, y1 = s.y0 + (iy + 1) * s.cell;
        out << "<rect x=\"" << fmt(f.X(x0)) << "\" y=\"" << fmt(f.Y(y1)) << "\" width=\""
            << fmt((end - ix) * s.cell * f.scale + 0.3) << "\" height=\"" << fmt(s.cell * f.scale + 0.3) << "\"/>\n";
        ix = end;
      }
    }
    out << "</g>\n";
  }
  // Rails: A0_i -+ stroke / 2 along u_i.
  for (const Leg& leg : d.legs) {
    const Vec2 a = leg.base0 - 0.5 * leg.stroke * leg.rail, b = leg.base0 + 0.5 * leg.stroke * leg.rail;
    out << "<line x1=\"" << fmt(f.X(a.x())) << "\" y1=\"" << fmt(f.Y(a.y())) << "\" x2=\"" << fmt(f.X(b.x()))
        << "\" y2=\"" << fmt(f.Y(b.y())) << "\" stroke=\"#636363\" stroke-width=\"5\" stroke-linecap=\"round\"/>\n";
  }
  // The legs at the start pose: A_i M_i B_i, and the platform.
  if (legs) {
    for (const LegSolution& leg : legs->legs) {
      out << "<polyline fill=\"none\" stroke=\"#252525\" stroke-width=\"3\" stroke-linejoin=\"round\" points=\""
          << fmt(f.X(leg.base_A.x())) << ',' << fmt(f.Y(leg.base_A.y())) << ' ' << fmt(f.X(leg.elbow_M.x())) << ','
          << fmt(f.Y(leg.elbow_M.y())) << ' ' << fmt(f.X(leg.platform_B.x())) << ',' << fmt(f.Y(leg.platform_B.y()))
          << "\"/>\n";
      out << "<circle cx=\"" << fmt(f.X(leg.elbow_M.x())) << "\" cy=\"" << fmt(f.Y(leg.elbow_M.y()))
          << "\" r=\"4\" fill=\"white\" stroke=\"#252525\" stroke-width=\"2\"/>\n";
    }
    out << "<polygon fill=\"#fdae6b\" fill-opacity=\"0.8\" stroke=\"#252525\" stroke-width=\"2\" points=\"";
    for (const LegSolution& leg : legs->legs) out << fmt(f.X(leg.platform_B.x())) << ',' << fmt(f.Y(leg.platform_B.y())) << ' ';
    out << "\"/>\n";
  }
  // The trajectory, over the platform.
  if (!r.trajectory.p.empty()) {
    out << "<polyline fill=\"none\" stroke=\"#d62728\" stroke-width=\"2.5\" points=\"";
    const std::size_t n = r.trajectory.p.size();
    const std::size_t step = std::max<std::size_t>(1, n / 1000);
    for (std::size_t k = 0; k < n; k += step) {
      out << fmt(f.X(r.trajectory.p[k].x())) << ',' << fmt(f.Y(r.trajectory.p[k].y())) << ' ';
    }
    out << fmt(f.X(r.trajectory.p.back().x())) << ',' << fmt(f.Y(r.trajectory.p.back().y())) << "\"/>\n";
  }
  // The base joints A_i at their offsets.
  for (const Leg& leg : d.legs) {
    const Vec2 a = leg.base();
    out << "<circle cx=\"" << fmt(f.X(a.x())) << "\" cy=\"" << fmt(f.Y(a.y()))
        << "\" r=\"8\" fill=\"white\" stroke=\"#252525\" stroke-width=\"3\"/>\n";
  }
  // Legend.
  char line[512];
  std::snprintf(line, sizeof line,
                "workspace at phi = %.4g rad: area %.6g m^2, %d component(s), %d hole(s); offsets %.3g, %.3g, %.3g m",
                r.phi, r.ws.area(), r.ws.component_count(), r.ws.hole_count(), d.legs[0].offset, d.legs[1].offset,
                d.legs[2].offset);
  out << "<text x=\"10\" y=\"" << fmt(height_px + 22) << "\">" << line << "</text>\n";
  if (s.seeded) {
    std::snprintf(line, sizeof line,
                  "green: singularity-free region of the start, mode %s, margins >= %.3g / %.3g: %.4g +- %.2g m^2; "
                  "red: trajectory '%s'",
                  r.mode.to_string().c_str(), r.margins.min_type1_margin, r.margins.min_type2_margin, s.area,
                  s.error_bound, r.trajectory_name.c_str());
  } else {
    std::snprintf(line, sizeof line, "no singularity-free region at the start (mode %s); red: trajectory '%s'",
                  r.mode.to_string().c_str(), r.trajectory_name.c_str());
  }
  out << "<text x=\"10\" y=\"" << fmt(height_px + 48) << "\">" << line << "</text>\n";
  out << "</svg>\n";

  std::ofstream file_out(file, std::ios::binary);
  if (!file_out) throw std::runtime_error(file + ": cannot open for writing");
  file_out << out.str();
  file_out.close();
  if (!file_out) throw std::runtime_error(file + ": write failed");
}

int run_workspace(const WorkspaceOptions& o) {
  Job job = load_job(o.job);
  if (o.resolution < 2 || o.resolution > 4096) {
    throw UsageError("--resolution: expected an integer in [2, 4096], got " + std::to_string(o.resolution));
  }
  apply_offsets(job.design, o.offsets);
  const TrajectorySpec& spec = pick_trajectory(job, o.trajectory);
  Report r;
  r.design = job.design;
  r.trajectory_name = spec.name;
  r.trajectory = spec.sample();
  if (r.trajectory.p.empty()) throw std::runtime_error("trajectory '" + spec.name + "' has no samples");
  const Pose& start = r.trajectory.p.front();
  r.phi = o.phi.empty() ? start.z() : parse_number("--phi", o.phi);
  r.ws = geometry::constant_orientation_workspace(r.design, r.phi);
  r.containment = geometry::trajectory_containment(r.design, r.trajectory.p);
  r.margins = margins_of(job, o.resolution);
  r.mode = pick_mode(job, r.design, start, r.margins);
  r.free_region = geometry::singularity_free_region(r.design, r.ws, r.phi, {start.x(), start.y()}, r.mode, r.margins);
  if (!o.svg.empty()) write_svg(o.svg, r);
  if (o.json) {
    std::cout << to_json(r).dump(2) << "\n";
  } else {
    print_text(r);
  }
  return kExitOk;
}

}  // namespace

Runner add_workspace(CLI::App& app) {
  auto o = std::make_shared<WorkspaceOptions>();
  CLI::App* sub = app.add_subcommand(
      "workspace", "Exact constant-orientation workspace of the job's design: area, components, holes, arcs");
  sub->add_option("job", o->job, "Job file (TOML)")->required();
  sub->add_option("--offsets", o->offsets, "Linear-axis offsets S1,S2,S3 (m), default the job's [design].offset");
  sub->add_option("--phi", o->phi,
                  "Platform orientation (rad), default the trajectory's start; use --phi=-0.3 for negatives");
  sub->add_option("--trajectory", o->trajectory, "The [[trajectory]] to check and draw, default the first");
  sub->add_option("--resolution", o->resolution,
                  "Grid cells along the workspace's longer side for the singularity-free region (default 256)");
  sub->add_flag("--json", o->json, "Print one JSON object: area, components, holes, arcs, trajectory, singularity_free");
  sub->add_option("--svg", o->svg, "Also draw the workspace, rails, base joints, legs at the start pose and the trajectory");
  return [o] { return run_workspace(*o); };
}

}  // namespace pkmx::cli
