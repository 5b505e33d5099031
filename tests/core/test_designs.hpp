#pragma once
// Designs shared by the core tests.

#include <random>

#include "core/model.hpp"

namespace pkmx::test {

/// The paper's machine (Table 1 bases, 1 m links, 0.4 kg links), with deliberately unequal
/// inertia, centres of mass and a non-equilateral platform so no symmetry hides an error.
inline Design paper_like_design() {
  Design d;
  const Vec2 bases[3] = {{0.0, 1.33}, {1.15, -0.67}, {-1.15, -0.67}};
  const Vec2 rails[3] = {{1.0, 0.0}, {-0.5, 0.8660254037844386}, {-0.5, -0.8660254037844386}};
  const Vec2 joints[3] = {{0.01, 0.21}, {-0.17, -0.11}, {0.18, -0.09}};
  for (int i = 0; i < 3; ++i) {
    Leg& leg = d.legs[static_cast<std::size_t>(i)];
    leg.base0 = bases[i];
    leg.rail = rails[i];
    leg.offset = 0.05 * (i - 1);
    leg.stroke = 1.0;
    leg.crank_length = 1.0 + 0.03 * i;
    leg.coupler_length = 0.97 + 0.02 * i;
    leg.platform_joint = joints[i];
    leg.crank = {0.4 + 0.01 * i, 0.45 + 0.03 * i, 0.03 + 0.002 * i};
    leg.coupler = {0.35 + 0.02 * i, 0.55 - 0.04 * i, 0.028 + 0.003 * i};
    leg.rotor_inertia = 1e-4 * (i + 1);
  }
  d.platform = {0.45, 0.0041};
  d.characteristic_length = platform_circumradius(d);
  return d;
}

/// A pose reachable by paper_like_design in every working mode, away from singularities.
inline Pose central_pose() { return {0.05, -0.03, 0.12}; }

}  // namespace pkmx::test
