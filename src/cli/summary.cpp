// pkmx summary: the best design of each study of an explore output.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>

#include "core/buildable.hpp"

#include "app.hpp"
#include "common.hpp"
#include "storage/optimise_output.hpp"
#include "storage/results.hpp"

namespace pkmx::cli {
namespace {

struct SummaryOptions {
  std::string file;
  bool json = false;
};

nlohmann::ordered_json number_or_null(double v) {
  return std::isfinite(v) ? nlohmann::ordered_json(v) : nlohmann::ordered_json();
}

// The design a study of an optimise output reports: the optimum, or for a front its member with
// the lowest peak torque (ties: the earliest).
const OptimisedDesign* reported(const OptimiseStudyResult& s) {
  if (s.optimum) return &*s.optimum;
  const OptimisedDesign* best = nullptr;
  for (const OptimisedDesign& d : s.front)
    if (!best || d.metrics.peak_torque < best->metrics.peak_torque) best = &d;
  return best;
}

// The grid design shown beside it: the best seed, or for a front the seed with the lowest peak torque.
const OptimisedDesign* grid_reported(const OptimiseStudyResult& s) {
  const OptimisedDesign* best = nullptr;
  for (const OptimisedDesign& d : s.grid_best) {
    if (!best) best = &d;
    if (s.info.objective_count() > 1 && d.metrics.peak_torque < best->metrics.peak_torque) best = &d;
  }
  return best;
}

// The buildable measures of trace row `row` (a buildable study's extras: min_clearance,
// max_position_error, footprint_area, min_dexterity) as j["buildable"]; nothing for the others.
void add_buildable(nlohmann::ordered_json& j, const opt::ProblemInfo& info, const opt::Trace& trace, std::int64_t row) {
  if (row < 0 || static_cast<std::size_t>(row) >= trace.size()) return;
  nlohmann::ordered_json b = nlohmann::ordered_json::object();
  const auto extras = trace.extra_row(static_cast<std::size_t>(row));
  for (const char* name : {"min_clearance", "max_position_error", "footprint_area", "min_dexterity"}) {
    const auto it = std::find(info.extras.begin(), info.extras.end(), name);
    if (it != info.extras.end()) b[name] = number_or_null(extras[static_cast<std::size_t>(it - info.extras.begin())]);
  }
  if (!b.empty()) j["buildable"] = b;
}

nlohmann::ordered_json optimise_summary_json(const OptimiseFile& file) {
  {
    using J = nlohmann::ordered_json;
    J list = J::array();
    for (const OptimiseStudyResult& s : file.studies) {
      const OptimisedDesign* d = reported(s);
      const OptimisedDesign* g = grid_reported(s);
      J j = {
          {"study", s.name},
          {"index", d ? J(d->row) : J()},
          {"offsets", d ? J(d->offsets) : J()},
          {"mode", d ? J(WorkingMode{d->metrics.mode}.to_string()) : J()},
          {"max_torque", d ? number_or_null(d->metrics.peak_torque) : J()},
          {"min_type2_margin", d ? number_or_null(d->metrics.min_type2_margin) : J()},
          {"feasible_count", s.feasible_count},
          {"total_count", s.trace.size()},
          {"crank_length", d ? J(d->crank_length) : J()},
          {"coupler_length", d ? J(d->coupler_length) : J()},
          {"platform_radius", d ? number_or_null(d->platform_radius) : J()},
          {"grid_max_torque", g ? number_or_null(g->metrics.peak_torque) : J()},
          {"objectives", s.info.objectives},
          {"objective_values", d ? J(d->objectives) : J()},
      };
      if (s.info.objective_count() > 1) j["front_size"] = s.front.size();
      j["strategy"] = to_string(s.strategy);
      if (d) add_buildable(j, s.info, s.trace, d->row);
      if (s.online) {
        // An online study reports its online optimum (offsets: the axis positions at t = 0)
        // beside the offline optimum it started from; feasible_count/total_count stay offline.
        const OnlineStudyResult& o = *s.online;
        const OptimisedDesign* m = o.optimum ? &o.optimum->design : nullptr;
        j["index"] = m ? J(m->row) : J();
        j["offsets"] = m ? J(m->offsets) : J();
        j["mode"] = m ? J(WorkingMode{m->metrics.mode}.to_string()) : J();
        j["max_torque"] = m ? number_or_null(m->metrics.peak_torque) : J();
        j["min_type2_margin"] = m ? number_or_null(m->metrics.min_type2_margin) : J();
        j["objective_values"] = m ? J(m->objectives) : J();
        j["objective"] = o.objective;
        j["objective_value"] = m && !m->objectives.empty() ? number_or_null(m->objectives[0]) : J();
        j["method"] = o.method;
        j["front_size"] = o.front.size();
        if (o.codesign) {
          const auto& c = *o.codesign;
          J x = J::object();
          for (std::size_t v = 0; v < c.info.dimension() && v < c.x.size(); ++v) x[c.info.variables[v]] = c.x[v];
          j["codesign"] = {{"cost", number_or_null(c.cost)}, {"baseline_cost", number_or_null(c.baseline_cost)},
                           {"improved", c.improved}, {"mode", WorkingMode{static_cast<std::uint8_t>(c.mode)}.to_string()},
                           {"design", x}, {"evaluations", c.trace.size()}};
        }
        {
          J stages = J::array();
          for (const auto& st : o.stages)
            stages.push_back({{"kind", st.kind}, {"knots", st.knots}, {"start", st.start}, {"evaluations", st.evaluations},
                              {"gradient_evaluations", st.gradient_evaluations}, {"cost", number_or_null(st.cost)}});
          j["stages"] = stages;
        }
        j["offline_max_torque"] = number_or_null(o.offline_max_torque);
        j["max_axis_force"] = o.optimum ? number_or_null(o.optimum->peak_force) : J();
        j["max_axis_speed"] = o.optimum ? number_or_null(o.optimum->peak_axis_speed) : J();
        j["max_axis_acceleration"] = o.optimum ? number_or_null(o.optimum->peak_axis_acceleration) : J();
        j["online_evaluations"] = o.trace.size();
        j["online_feasible_count"] = o.feasible_count;
        // A buildable study's online optimum, measured along its moving axes.
        j.erase("buildable");
        if (m) add_buildable(j, o.info, o.trace, m->row);
        j["start_reason"] = o.start_reason;
      }
      list.push_back(j);
    }
    return list;
  }
}

int optimise_summary_text(const OptimiseFile& file) {
  std::printf("%-16s %-22s %11s %11s %8s  %-4s %-26s %s\n", "study", "objective", "grid best", "optimum", "change",
              "mode", "offsets s1,s2,s3 [m]", "evaluations (feasible)");
  for (const OptimiseStudyResult& s : file.studies) {
    const OptimisedDesign* d = reported(s);
    const OptimisedDesign* g = grid_reported(s);
    char evals[48];
    std::snprintf(evals, sizeof evals, "%zu (%llu)", s.trace.size(), static_cast<unsigned long long>(s.feasible_count));
    const std::string objective = s.info.objective_count() > 1 ? "front of " + std::to_string(s.front.size()) +
                                                                     " (peak_torque)"
                                                               : s.info.objectives.at(0);
    const std::size_t j = 0;
    char grid[24] = "-", best[24] = "-", change[16] = "-", offsets[48] = "-";
    if (g) std::snprintf(grid, sizeof grid, "%.4f", s.info.objective_count() > 1 ? g->metrics.peak_torque : g->objectives[j]);
    if (d) {
      const double v = s.info.objective_count() > 1 ? d->metrics.peak_torque : d->objectives[j];
      std::snprintf(best, sizeof best, "%.4f", v);
      const double ref = g ? (s.info.objective_count() > 1 ? g->metrics.peak_torque : g->objectives[j]) : 0.0;
      if (g && ref != 0.0) std::snprintf(change, sizeof change, "%+.2f%%", 100.0 * (v - ref) / std::abs(ref));
      std::snprintf(offsets, sizeof offsets, "%.4f,%.4f,%.4f", d->offsets[0], d->offsets[1], d->offsets[2]);
    }
    std::printf("%-16s %-22s %11s %11s %8s  %-4s %-26s %s%s\n", s.name.c_str(), objective.c_str(), grid, best, change,
                d ? WorkingMode{d->metrics.mode}.to_string().c_str() : "-", offsets, evals,
                d ? "" : "  (no feasible design)");
  }
  bool any_online = false;
  for (const OptimiseStudyResult& s : file.studies) any_online |= s.online.has_value();
  if (!any_online) return kExitOk;
  std::printf("\n%-16s %13s %13s %8s %10s %12s %14s  %s\n", "online study", "offline [N m]", "online [N m]", "change",
              "peak |F| N", "|sdot| m/s", "|sddot| m/s^2", "evaluations (feasible)");
  for (const OptimiseStudyResult& s : file.studies) {
    if (!s.online) continue;
    const OnlineStudyResult& o = *s.online;
    char off[24] = "-", on[24] = "-", change[16] = "-", force[24] = "-", speed[24] = "-", accel[24] = "-", evals[48];
    if (std::isfinite(o.offline_max_torque)) std::snprintf(off, sizeof off, "%.4f", o.offline_max_torque);
    if (o.optimum) {
      std::snprintf(on, sizeof on, "%.4f", o.max_torque());
      if (std::isfinite(o.offline_max_torque) && o.offline_max_torque != 0.0)
        std::snprintf(change, sizeof change, "%+.2f%%", 100.0 * (o.max_torque() - o.offline_max_torque) / std::abs(o.offline_max_torque));
      std::snprintf(force, sizeof force, "%.3f", o.optimum->peak_force);
      std::snprintf(speed, sizeof speed, "%.3f", o.optimum->peak_axis_speed);
      std::snprintf(accel, sizeof accel, "%.3f", o.optimum->peak_axis_acceleration);
    }
    std::snprintf(evals, sizeof evals, "%zu (%llu)", o.trace.size(), static_cast<unsigned long long>(o.feasible_count));
    const std::string note = !o.start_reason.empty() ? "  (not run: " + o.start_reason + ")"
                                                     : (o.optimum ? "" : "  (no feasible online design)");
    std::printf("%-16s %13s %13s %8s %10s %12s %14s  %s%s\n", s.name.c_str(), off, on, change, force, speed, accel, evals,
                note.c_str());
  }
  return kExitOk;
}


}  // namespace

nlohmann::ordered_json summary_json(const std::filesystem::path& file) {
  if (is_optimise_file(file)) return optimise_summary_json(read_optimise_file(file));
  nlohmann::ordered_json list = nlohmann::ordered_json::array();
  for (const StudySummary& s : read_summary(file)) {
    const bool any = s.best_index.has_value();
    nlohmann::ordered_json j = {
        {"study", s.name},
        {"index", any ? nlohmann::ordered_json(*s.best_index) : nlohmann::ordered_json()},
        {"offsets", any ? nlohmann::ordered_json(s.offsets) : nlohmann::ordered_json()},
        {"mode", any ? nlohmann::ordered_json(s.mode) : nlohmann::ordered_json()},
        {"max_torque", any ? nlohmann::ordered_json(s.max_torque) : nlohmann::ordered_json()},
        {"min_type2_margin", any ? nlohmann::ordered_json(s.min_type2_margin) : nlohmann::ordered_json()},
        {"feasible_count", s.feasible_count},
        {"total_count", s.total_count},
    };
    // Buildable studies: the best design's buildable measures and the designs each buildable
    // limit removed (docs/hdf5-layout.md).
    if (!s.build.empty()) {
      nlohmann::ordered_json b = nlohmann::ordered_json::object();
      for (const auto& [name, value] : s.build) b[name] = number_or_null(value);
      j["buildable"] = b;
    }
    if (s.status_counts.size() > static_cast<std::size_t>(kDesignStatusCount)) {
      nlohmann::ordered_json c = nlohmann::ordered_json::object();
      for (std::size_t k = 0; k < s.status_counts.size(); ++k) {
        c[to_string(static_cast<DesignStatus>(k))] = s.status_counts[k];
      }
      j["status_counts"] = c;
    }
    list.push_back(j);
  }
  return list;
}

namespace {

double build_value(const StudySummary& s, const char* name) {
  for (const auto& [n, v] : s.build) {
    if (n == name) return v;
  }
  return DesignMetrics::nan();
}

// Buildable studies: a line per study with the best design's clearance, accuracy and footprint,
// and the designs each buildable limit removed.
void print_buildable(const std::vector<StudySummary>& studies) {
  for (const StudySummary& s : studies) {
    if (s.status_counts.size() > static_cast<std::size_t>(kDesignStatusCount)) {
      std::string removed;
      for (std::size_t k = kDesignStatusCount; k < s.status_counts.size(); ++k) {
        if (s.status_counts[k] == 0) continue;
        removed += (removed.empty() ? "" : ", ") + std::string(to_string(static_cast<DesignStatus>(k))) + " " +
                   std::to_string(s.status_counts[k]);
      }
      std::printf("%-16s buildable limits removed: %s\n", s.name.c_str(), removed.empty() ? "none" : removed.c_str());
    }
    if (s.build.empty()) continue;
    const double a = build_value(s, "min_clearance_body_a"), b = build_value(s, "min_clearance_body_b");
    const std::string pair = std::isfinite(a) && std::isfinite(b)
                                 ? std::string(body_name(static_cast<int>(a))) + "-" + body_name(static_cast<int>(b))
                                 : "-";
    std::printf("%-16s best: clearance %.1f mm (%s), position error %.3f mm, orientation error %.3f mrad, "
                "dexterity %.3f, motor speed %.3g rad/s, acceleration %.3g rad/s^2, footprint %.3f x %.3f m "
                "(%.3f m^2)\n",
                s.name.c_str(), 1e3 * build_value(s, "min_clearance"), pair.c_str(),
                1e3 * build_value(s, "max_position_error"), 1e3 * build_value(s, "max_orientation_error"),
                build_value(s, "min_dexterity"), build_value(s, "max_motor_speed"),
                build_value(s, "max_motor_acceleration"), build_value(s, "footprint_width"),
                build_value(s, "footprint_height"), build_value(s, "footprint_area"));
  }
}

int run_summary(const SummaryOptions& o) {
  if (!o.json && is_optimise_file(o.file)) return optimise_summary_text(read_optimise_file(o.file));
  if (o.json) {
    std::cout << summary_json(o.file).dump(2) << "\n";
    return kExitOk;
  }
  const std::vector<StudySummary> studies = read_summary(o.file);
  bool any_reference = false;
  for (const StudySummary& s : studies) any_reference |= s.reference_max_torque.has_value();
  std::printf("%-16s %9s %9s %9s  %-4s %11s %s %9s %9s  %-14s %s\n", "study", "s1 [m]", "s2 [m]", "s3 [m]", "mode",
              "peak [N m]", any_reference ? "  ref [N m]" : "", "min m1", "min m2", "feasible", "lengths l1/l2 [m]");
  for (const StudySummary& s : studies) {
    char feasible[32];
    std::snprintf(feasible, sizeof feasible, "%llu/%llu", static_cast<unsigned long long>(s.feasible_count),
                  static_cast<unsigned long long>(s.total_count));
    char ref[24] = "";
    if (any_reference) {
      if (s.reference_max_torque) {
        std::snprintf(ref, sizeof ref, " %10.2f", *s.reference_max_torque);
      } else {
        std::snprintf(ref, sizeof ref, " %10s", "-");
      }
    }
    if (!s.best_index) {
      std::printf("%-16s %9s %9s %9s  %-4s %11s%s %9s %9s  %-14s (no feasible design)\n", s.name.c_str(), "-", "-", "-",
                  "-", "-", ref, "-", "-", feasible);
      continue;
    }
    std::printf("%-16s %9.3f %9.3f %9.3f  %-4s %11.3f%s %9.4f %9.4f  %-14s %.3g,%.3g,%.3g / %.3g,%.3g,%.3g\n",
                s.name.c_str(), s.offsets[0], s.offsets[1], s.offsets[2], s.mode.c_str(), s.max_torque, ref,
                s.min_type1_margin, s.min_type2_margin, feasible, s.crank_length[0], s.crank_length[1],
                s.crank_length[2], s.coupler_length[0], s.coupler_length[1], s.coupler_length[2]);
  }
  print_buildable(studies);
  return kExitOk;
}

}  // namespace

Runner add_summary(CLI::App& app) {
  auto o = std::make_shared<SummaryOptions>();
  CLI::App* sub = app.add_subcommand("summary", "Print the best feasible design of each study of an explore or optimise output");
  sub->add_option("file", o->file, "Output of pkmx explore or pkmx optimise (.h5)")->required();
  sub->add_flag("--json", o->json, "Print a JSON list, one object per study in the job's order");
  return [o] { return run_summary(*o); };
}

}  // namespace pkmx::cli
