/// @file optimise_names.cpp
/// Names and properties of the [study.optimise] choices (job-file spellings).
#include "job/job.hpp"

namespace pkmx {

const char* to_string(OptimiseObjective objective) {
  switch (objective) {
    case OptimiseObjective::peak_torque: return "peak_torque";
    case OptimiseObjective::rms_torque: return "rms_torque";
    case OptimiseObjective::workspace_area: return "workspace_area";
    case OptimiseObjective::singularity_free_area: return "singularity_free_area";
    case OptimiseObjective::min_type1_margin: return "min_type1_margin";
    case OptimiseObjective::min_type2_margin: return "min_type2_margin";
    case OptimiseObjective::min_clearance: return "min_clearance";
    case OptimiseObjective::max_position_error: return "max_position_error";
    case OptimiseObjective::footprint_area: return "footprint_area";
    case OptimiseObjective::min_dexterity: return "min_dexterity";
    case OptimiseObjective::energy: return "energy";
    case OptimiseObjective::peak_force: return "peak_force";
    case OptimiseObjective::peak_axis_acceleration: return "peak_axis_acceleration";
  }
  return "unknown";
}

bool maximised(OptimiseObjective objective) {
  return objective != OptimiseObjective::peak_torque && objective != OptimiseObjective::rms_torque &&
         objective != OptimiseObjective::max_position_error && objective != OptimiseObjective::footprint_area &&
         objective != OptimiseObjective::energy && objective != OptimiseObjective::peak_force &&
         objective != OptimiseObjective::peak_axis_acceleration;
}

bool needs_build(OptimiseObjective objective) {
  return objective == OptimiseObjective::min_clearance || objective == OptimiseObjective::max_position_error ||
         objective == OptimiseObjective::footprint_area || objective == OptimiseObjective::min_dexterity;
}

bool needs_workspace(OptimiseObjective objective) {
  return objective == OptimiseObjective::workspace_area || objective == OptimiseObjective::singularity_free_area;
}

const char* to_string(OnlineMethod method) {
  switch (method) {
    case OnlineMethod::hybrid: return "hybrid";
    case OnlineMethod::cmaes: return "cmaes";
    case OnlineMethod::nlp: return "nlp";
  }
  return "unknown";
}

const char* to_string(StudyStrategy strategy) {
  return strategy == StudyStrategy::online ? "online" : "offline";
}

const char* to_string(OptimiseAlgorithm algorithm) {
  switch (algorithm) {
    case OptimiseAlgorithm::cmaes: return "cmaes";
    case OptimiseAlgorithm::xnes: return "xnes";
    case OptimiseAlgorithm::sade: return "sade";
    case OptimiseAlgorithm::pso: return "pso";
    case OptimiseAlgorithm::nelder_mead: return "nelder-mead";
    case OptimiseAlgorithm::nsga2: return "nsga2";
    case OptimiseAlgorithm::moead: return "moead";
  }
  return "unknown";
}

bool multi_objective(OptimiseAlgorithm algorithm) {
  return algorithm == OptimiseAlgorithm::nsga2 || algorithm == OptimiseAlgorithm::moead;
}

int minimum_population(OptimiseAlgorithm algorithm) {
  switch (algorithm) {
    case OptimiseAlgorithm::cmaes: return 5;
    case OptimiseAlgorithm::xnes: return 5;
    case OptimiseAlgorithm::sade: return 7;
    case OptimiseAlgorithm::pso: return 2;
    case OptimiseAlgorithm::nelder_mead: return 1;
    case OptimiseAlgorithm::nsga2: return 8;
    case OptimiseAlgorithm::moead: return 3;
  }
  return 1;
}

}  // namespace pkmx
