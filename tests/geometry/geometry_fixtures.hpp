#pragma once
// Designs and closed forms shared by the geometry tests.

#include <cmath>
#include <numbers>
#include <random>

#include "core/model.hpp"

namespace pkmx::test {

/// Area of the lens where disks of radii r1, r2 with centres d apart overlap (0 < |r1 - r2| < d
/// < r1 + r2): the two circular sectors less the kite between the centres and the chord.
inline double lens_area(double r1, double r2, double d) {
  const double a1 = std::acos((d * d + r1 * r1 - r2 * r2) / (2.0 * d * r1));
  const double a2 = std::acos((d * d + r2 * r2 - r1 * r1) / (2.0 * d * r2));
  const double kite = 0.5 * std::sqrt((-d + r1 + r2) * (d + r1 - r2) * (d - r1 + r2) * (d + r1 + r2));
  return r1 * r1 * a1 + r2 * r2 * a2 - kite;
}

/// The COBEM 2013 machine (Table 1 bases, 1 m links, 1 m strokes, rails tangent to the base
/// circle, 0.2 m equilateral platform), as in jobs/cobem2013.toml.
inline Design cobem_design() {
  Design d;
  const Vec2 bases[3] = {{0.0, 1.33}, {1.15, -0.67}, {-1.15, -0.67}};
  const Vec2 rails[3] = {{-1.0, 0.0}, {0.5, 0.8660254037844386}, {0.5, -0.8660254037844386}};
  for (int i = 0; i < 3; ++i) {
    Leg& leg = d.legs[static_cast<std::size_t>(i)];
    leg.base0 = bases[i];
    leg.rail = rails[i];
    leg.crank_length = 1.0;
    leg.coupler_length = 1.0;
    const double a = (90.0 + 120.0 * i) * std::numbers::pi / 180.0;
    leg.platform_joint = 0.2 * Vec2(std::cos(a), std::sin(a));
  }
  d.characteristic_length = platform_circumradius(d);
  return d;
}

/// A random machine around the paper's: bases on a circle of radius 1.1 .. 1.5 m at perturbed
/// angles, random rails and offsets, link lengths 0.5 .. 1.3 m drawn per leg (so the rings have
/// holes), platform joints 0.05 .. 0.35 m from the centre.
inline Design random_design(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Design d;
  for (int i = 0; i < 3; ++i) {
    Leg& leg = d.legs[static_cast<std::size_t>(i)];
    const double a = (90.0 + 120.0 * i + 30.0 * (u(rng) - 0.5)) * std::numbers::pi / 180.0;
    leg.base0 = (1.1 + 0.4 * u(rng)) * Vec2(std::cos(a), std::sin(a));
    const double r = 2.0 * std::numbers::pi * u(rng);
    leg.rail = Vec2(std::cos(r), std::sin(r));
    leg.stroke = 1.0;
    leg.offset = u(rng) - 0.5;
    leg.crank_length = 0.5 + 0.8 * u(rng);
    leg.coupler_length = 0.5 + 0.8 * u(rng);
    const double b = 2.0 * std::numbers::pi * u(rng);
    leg.platform_joint = (0.05 + 0.3 * u(rng)) * Vec2(std::cos(b), std::sin(b));
  }
  d.characteristic_length = platform_circumradius(d);
  return d;
}

}  // namespace pkmx::test
