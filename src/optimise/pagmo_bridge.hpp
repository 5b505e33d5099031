#pragma once
/// @file pagmo_bridge.hpp
/// pkmx's one door to pagmo2: the only translation unit that constructs, copies, evolves or
/// destroys pagmo objects is pagmo_bridge.cpp, behind this header of standard types.
///
/// Why a door. pagmo's algorithms (cmaes, xnes) keep Eigen vectors and matrices as members.
/// Eigen decides per translation unit how it allocates them: with plain malloc/free when it
/// believes malloc is already aligned enough (EIGEN_MALLOC_ALREADY_ALIGNED: glibc, 64 bits,
/// default alignment 16 bytes, no AddressSanitizer), otherwise with its "handmade" aligned
/// allocator, which frees by reading the word before the block. Debian's libpagmo is built for
/// the plain x86-64 baseline, so what it allocates inside evolve() comes from malloc; a unit of
/// pkmx built with -march=native (AVX: 32/64-byte alignment) or with AddressSanitizer would free
/// the same objects (the destructors are inline, compiled here) through the handmade allocator
/// and corrupt the heap. pagmo_bridge.cpp is therefore compiled with libpagmo's rule whatever
/// PKMX_NATIVE and PKMX_SANITIZE say (src/CMakeLists.txt), and it includes no pkmx header with
/// Eigen types, so that no pkmx type is laid out under two alignment rules (no ODR hazard).
/// tests/optimise/test_pagmo_bridge.cpp checks the unit's rule against libpagmo's (probed by
/// CMake, cmake/PagmoEigenRule.cmake) and runs cmaes and xnes through the door.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

namespace pkmx::opt::pagmo_bridge {

enum class Algorithm : std::uint8_t { cmaes, xnes, sade, pso, nsga2, moead };

/// What pagmo asks of the problem: the (penalised, minimised) objectives of one point, and of a
/// batch of points (row-major; pso and nsga2 evaluate their offspring in batches).
class Fitness {
 public:
  virtual ~Fitness() = default;
  virtual std::vector<double> fitness(const std::vector<double>& x) = 0;
  virtual std::vector<double> batch_fitness(const std::vector<double>& xs) = 0;
};

/// One restart's pagmo problem, population and algorithm (one generation per evolve()).
class Evolution {
 public:
  /// `fitness` must outlive the Evolution; bounds have one entry per variable.
  Evolution(Algorithm algorithm, unsigned seed, std::size_t population, const std::vector<double>& lower,
            const std::vector<double>& upper, std::size_t objectives, Fitness& fitness);
  ~Evolution();
  Evolution(const Evolution&) = delete;
  Evolution& operator=(const Evolution&) = delete;

  /// Adds an individual whose objectives are already known (no evaluation).
  void push_back(const std::vector<double>& x, const std::vector<double>& f);
  /// One generation of the algorithm on the population.
  void evolve();
  /// The population now: its decision vectors and their objectives.
  const std::vector<std::vector<double>>& xs() const;
  const std::vector<std::vector<double>>& fs() const;

 private:
  struct State;
  std::unique_ptr<State> state_;
};

/// The Eigen allocation rule pagmo_bridge.cpp was compiled with: which allocator Eigen's dynamic
/// storage goes through, and the alignment Eigen's code assumes of it.
struct EigenRule {
  bool malloc_already_aligned = false;  ///< EIGEN_MALLOC_ALREADY_ALIGNED: plain malloc/free
  int max_align_bytes = 0;              ///< EIGEN_MAX_ALIGN_BYTES
};
EigenRule eigen_rule();

}  // namespace pkmx::opt::pagmo_bridge
