// The only unit that constructs, evolves and destroys pagmo objects (pagmo_bridge.hpp says why).
// Compiled with libpagmo's Eigen allocation rule (src/CMakeLists.txt): no -march flags and,
// under the sanitizers, EIGEN_MALLOC_ALREADY_ALIGNED=1 as libpagmo itself has it. It must not
// include pkmx headers that carry Eigen types.
#include "optimise/pagmo_bridge.hpp"

#include <Eigen/Core>
#include <algorithm>
#include <pagmo/algorithm.hpp>
#include <pagmo/algorithms/cmaes.hpp>
#include <pagmo/algorithms/moead.hpp>
#include <pagmo/algorithms/nsga2.hpp>
#include <pagmo/algorithms/pso_gen.hpp>
#include <pagmo/algorithms/sade.hpp>
#include <pagmo/algorithms/xnes.hpp>
#include <pagmo/batch_evaluators/member_bfe.hpp>
#include <pagmo/bfe.hpp>
#include <pagmo/population.hpp>
#include <pagmo/problem.hpp>
#include <stdexcept>
#include <string>
#include <utility>

namespace pkmx::opt::pagmo_bridge {

namespace {

using pagmo::vector_double;

// The pagmo user-defined problem: a view of the caller's Fitness (pagmo copies problems freely;
// every copy points to the same Fitness, which outlives the Evolution).
struct Udp {
  Fitness* fitness_of = nullptr;
  vector_double lower, upper;
  vector_double::size_type objectives = 1;

  vector_double fitness(const vector_double& x) const { return fitness_of->fitness(x); }
  vector_double batch_fitness(const vector_double& dvs) const { return fitness_of->batch_fitness(dvs); }
  std::pair<vector_double, vector_double> get_bounds() const { return {lower, upper}; }
  vector_double::size_type get_nobj() const { return objectives; }
  std::string get_name() const { return "pkmx problem"; }
};

pagmo::algorithm make_algorithm(Algorithm a, unsigned seed, std::size_t population) {
  // One generation per evolve() call, with memory so the adapted state carries over; internal
  // stopping tolerances off (the driver checks ftol/xtol itself, the same way for every algorithm).
  switch (a) {
    case Algorithm::cmaes:
      return pagmo::algorithm{pagmo::cmaes(1, -1, -1, -1, -1, 0.3, 0.0, 0.0, true, true, seed)};
    case Algorithm::xnes:
      return pagmo::algorithm{pagmo::xnes(1, -1, -1, -1, -1, 0.0, 0.0, true, true, seed)};
    case Algorithm::sade:
      return pagmo::algorithm{pagmo::sade(1, 2, 1, 0.0, 0.0, true, seed)};
    case Algorithm::pso: {
      pagmo::pso_gen pso(1, 0.7298, 2.05, 2.05, 0.5, 5, 2, 4, true, seed);
      pso.set_bfe(pagmo::bfe{pagmo::member_bfe{}});
      return pagmo::algorithm{pso};
    }
    case Algorithm::nsga2: {
      pagmo::nsga2 ga(1, 0.95, 10.0, 0.01, 50.0, seed);
      ga.set_bfe(pagmo::bfe{pagmo::member_bfe{}});
      return pagmo::algorithm{ga};
    }
    case Algorithm::moead: {
      const auto neighbours = static_cast<pagmo::population::size_type>(std::min<std::size_t>(20, population - 1));
      return pagmo::algorithm{
          pagmo::moead(1, "low discrepancy", "tchebycheff", neighbours, 1.0, 0.5, 20.0, 0.9, 2, true, seed)};
    }
  }
  throw std::logic_error("pagmo_bridge: unknown algorithm");
}

}  // namespace

struct Evolution::State {
  pagmo::population population;
  pagmo::algorithm algorithm;
};

Evolution::Evolution(Algorithm algorithm, unsigned seed, std::size_t population, const std::vector<double>& lower,
                     const std::vector<double>& upper, std::size_t objectives, Fitness& fitness)
    : state_(std::make_unique<State>(State{pagmo::population(pagmo::problem{Udp{&fitness, lower, upper, objectives}}, 0, seed),
                                           make_algorithm(algorithm, seed, population)})) {}

Evolution::~Evolution() = default;

void Evolution::push_back(const std::vector<double>& x, const std::vector<double>& f) { state_->population.push_back(x, f); }

void Evolution::evolve() { state_->population = state_->algorithm.evolve(state_->population); }

const std::vector<std::vector<double>>& Evolution::xs() const { return state_->population.get_x(); }
const std::vector<std::vector<double>>& Evolution::fs() const { return state_->population.get_f(); }

EigenRule eigen_rule() {
#if EIGEN_MALLOC_ALREADY_ALIGNED
  constexpr bool already = true;
#else
  constexpr bool already = false;
#endif
  return {already, EIGEN_MAX_ALIGN_BYTES};
}

}  // namespace pkmx::opt::pagmo_bridge
