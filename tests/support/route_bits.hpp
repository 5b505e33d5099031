#pragma once
// Two routes to the same number (a SIMD kernel and the scalar route; the moving-axes route with
// the axes at rest and the fixed-base route): bit for bit in the portable build, where every
// route does the same roundings in the same order (no FMA contraction, -ffp-contract=off).
// Under PKMX_NATIVE on a CPU with FMA, Eigen 3.4's packet operations fuse multiply-adds
// (EIGEN_VECTORIZE_FMA follows __FMA__, and is forced on whenever __AVX512F__ is defined:
// Eigen/src/Core/util/ConfigureVectorization.h, with no switch to turn it off), so a route
// through Eigen's small matrix products rounds some a*b + c once where the other, in plain
// doubles or Highway lanes, rounds twice. There the routes agree to kNativeRouteTolerance
// (relative, or absolute below 1): docs/performance.md, "PKMX_NATIVE". Results stay identical
// for any thread count and sharding in both builds (every design takes the same route).
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstring>

namespace pkmx::test {

#if defined(PKMX_NATIVE_BUILD)
inline constexpr bool kRoutesBitIdentical = false;
#else
inline constexpr bool kRoutesBitIdentical = true;
#endif
inline constexpr double kNativeRouteTolerance = 1e-11;

/// `conditioning` (>= 1) widens the native tolerance where the quantity is ill-conditioned: a
/// torque near a singularity (1 / margin) amplifies one rounding's difference by as much.
inline bool same_route_value(double a, double b, double conditioning = 1.0) {
  if (std::memcmp(&a, &b, sizeof a) == 0) return true;
  if (kRoutesBitIdentical) return false;
  if (std::isnan(a) || std::isnan(b)) return std::isnan(a) && std::isnan(b);
  return std::abs(a - b) <= kNativeRouteTolerance * conditioning * std::max({1.0, std::abs(a), std::abs(b)});
}

template <class Derived>
bool same_route_value(const Eigen::DenseBase<Derived>& a, const Eigen::DenseBase<Derived>& b, double conditioning = 1.0) {
  if (a.rows() != b.rows() || a.cols() != b.cols()) return false;
  for (Eigen::Index r = 0; r < a.rows(); ++r)
    for (Eigen::Index c = 0; c < a.cols(); ++c)
      if (!same_route_value(static_cast<double>(a(r, c)), static_cast<double>(b(r, c)), conditioning)) return false;
  return true;
}

}  // namespace pkmx::test
