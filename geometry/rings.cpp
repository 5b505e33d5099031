// The double-precision side of the workspace: leg rings (paper Eqs. 36-41), point and
// trajectory tests, arc sampling, and orientation ranges assembled from exact pieces.
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/kinematics.hpp"
#include "geometry/workspace.hpp"

namespace pkmx::geometry {
namespace {

double reach_min(const Leg& leg) { return std::abs(leg.crank_length - leg.coupler_length); }  // Eq. (37)
double reach_max(const Leg& leg) { return leg.crank_length + leg.coupler_length; }            // Eq. (36)

/// The IK's reach tolerance (kinematics.cpp, solve_leg): a few ulps of the leg's size.
double reach_tolerance(const Leg& leg) { return 4.0 * std::numeric_limits<double>::epsilon() * reach_max(leg); }

Ring widened(const Ring& ring, double delta) {
  return {ring.centre, std::max(0.0, ring.r_inner - delta), ring.r_outer + delta};
}

/// The ring shrunk by delta on both sides; a disk stays a disk (|C - c| >= 0 needs no margin).
Ring shrunk(const Ring& ring, double delta) {
  return {ring.centre, ring.r_inner > 0.0 ? ring.r_inner + delta : 0.0, ring.r_outer - delta};
}

struct PhiSampling {
  std::vector<double> phi;
  double delta = 0.0;
};

/// Equally spaced orientations over [phi_min, phi_max] (one sample: the midpoint) and the bound
/// on how far a ring centre moves between an orientation and its nearest sample: the chord
/// 2 b sin(h / 4) of a circle of radius b = max |cb_i| over half the spacing h / 2.
PhiSampling sample_orientations(const Design& design, double phi_min, double phi_max, int samples) {
  if (!(phi_max >= phi_min) || !std::isfinite(phi_min) || !std::isfinite(phi_max)) {
    throw std::invalid_argument("orientation range: expected finite phi_min <= phi_max, got [" +
                                std::to_string(phi_min) + ", " + std::to_string(phi_max) + "]");
  }
  if (samples < 1) throw std::invalid_argument("orientation range: expected samples >= 1, got " + std::to_string(samples));
  PhiSampling s;
  const double range = phi_max - phi_min;
  double spacing = 0.0;
  if (samples == 1 || range == 0.0) {
    s.phi = {0.5 * (phi_min + phi_max)};
    spacing = 2.0 * range;  // the nearest sample is at most range / 2 away
  } else {
    spacing = range / (samples - 1);
    for (int k = 0; k < samples; ++k) s.phi.push_back(k == samples - 1 ? phi_max : phi_min + k * spacing);
  }
  double b = 0.0;
  for (const Leg& leg : design.legs) b = std::max(b, leg.platform_joint.norm());
  s.delta = 2.0 * b * std::sin(std::min(0.25 * spacing, 0.5 * std::numbers::pi));
  return s;
}

/// The union of many regions, joined pairwise in a balanced tree: each exact union then works on
/// pieces of similar size, instead of growing one arrangement by a small piece at a time.
Workspace union_of(std::vector<Workspace> pieces) {
  if (pieces.empty()) return Workspace();
  while (pieces.size() > 1) {
    std::vector<Workspace> next;
    next.reserve((pieces.size() + 1) / 2);
    for (std::size_t k = 0; k + 1 < pieces.size(); k += 2) next.push_back(pieces[k].united(pieces[k + 1]));
    if (pieces.size() % 2 == 1) next.push_back(pieces.back());
    pieces = std::move(next);
  }
  return pieces.front();
}

}  // namespace

Ring leg_ring(const Leg& leg, double phi) {
  // Eqs. (38)-(39): C = A_i + |A_i B_i| u(t) - R(phi) cb_i.
  return {leg.base() - rotate(phi, leg.platform_joint), reach_min(leg), reach_max(leg)};
}

std::array<Ring, 3> leg_rings(const Design& design, double phi) {
  return {leg_ring(design.legs[0], phi), leg_ring(design.legs[1], phi), leg_ring(design.legs[2], phi)};
}

std::array<Ring, 3> total_workspace_rings(const Design& design) {
  std::array<Ring, 3> rings;
  for (std::size_t i = 0; i < 3; ++i) {
    const Leg& leg = design.legs[i];
    // Eqs. (40)-(41): |A_i C| = |A_i B_i - R(phi) cb_i| with |A_i B_i| in [r_min, r_max] and phi
    // free sweeps [max(0, r_min - b, b - r_max), r_max + b].
    const double b = leg.platform_joint.norm();
    const double r_min = reach_min(leg), r_max = reach_max(leg);
    rings[i] = {leg.base(), std::max({0.0, r_min - b, b - r_max}), r_max + b};
  }
  return rings;
}

double ring_clearance(const Ring& ring, const Vec2& p) {
  const double d = (p - ring.centre).norm();
  const double outer = ring.r_outer - d;
  return ring.r_inner > 0.0 ? std::min(d - ring.r_inner, outer) : outer;
}

bool inside_rings(std::span<const Ring> rings, const Vec2& p, double tol) {
  for (const Ring& ring : rings) {
    if (!(ring_clearance(ring, p) >= -tol)) return false;
  }
  return true;
}

double Arc::area_term() const {
  const double d = sweep();
  return 0.5 * (x0 * y1 - x1 * y0) + 0.5 * r * r * (d - std::sin(d));
}

std::vector<Vec2> Arc::sample(double max_step) const {
  const double d = sweep();
  const double step = max_step > 0.0 ? max_step : 0.02;
  const int n = std::max(1, static_cast<int>(std::ceil(std::abs(d) / step)));
  std::vector<Vec2> pts;
  pts.reserve(static_cast<std::size_t>(n) + 1);
  pts.emplace_back(x0, y0);
  for (int j = 1; j < n; ++j) {
    const double a = start + d * j / n;
    pts.emplace_back(cx + r * std::cos(a), cy + r * std::sin(a));
  }
  pts.emplace_back(x1, y1);
  return pts;
}

Workspace constant_orientation_workspace(const Design& design, double phi) {
  const std::array<Ring, 3> rings = leg_rings(design, phi);
  return Workspace::intersection_of(rings);
}

Workspace total_workspace(const Design& design) {
  const std::array<Ring, 3> rings = total_workspace_rings(design);
  return Workspace::intersection_of(rings);
}

OrientationRangeWorkspace maximal_workspace(const Design& design, double phi_min, double phi_max, int samples,
                                            bool with_bounds) {
  const PhiSampling s = sample_orientations(design, phi_min, phi_max, samples);
  OrientationRangeWorkspace out;
  out.phi = s.phi;
  out.delta = s.delta;
  std::vector<Workspace> pieces, outer;
  for (const double phi : s.phi) {
    const std::array<Ring, 3> rings = leg_rings(design, phi);
    pieces.push_back(Workspace::intersection_of(rings));
    if (with_bounds) {
      const std::array<Ring, 3> wide = {widened(rings[0], s.delta), widened(rings[1], s.delta),
                                        widened(rings[2], s.delta)};
      outer.push_back(Workspace::intersection_of(wide));
    }
  }
  out.region = union_of(std::move(pieces));
  out.area_lower = out.region.area();
  out.area_upper = with_bounds ? union_of(std::move(outer)).area() : std::numeric_limits<double>::quiet_NaN();
  return out;
}

OrientationRangeWorkspace dexterous_workspace(const Design& design, double phi_min, double phi_max, int samples,
                                              bool with_bounds) {
  const PhiSampling s = sample_orientations(design, phi_min, phi_max, samples);
  OrientationRangeWorkspace out;
  out.phi = s.phi;
  out.delta = s.delta;
  // The intersection over the samples is the intersection of all 3 n rings: one exact call.
  std::vector<Ring> rings, inner;
  for (const double phi : s.phi) {
    for (const Ring& ring : leg_rings(design, phi)) {
      rings.push_back(ring);
      inner.push_back(shrunk(ring, s.delta));
    }
  }
  out.region = Workspace::intersection_of(rings);
  out.area_upper = out.region.area();
  out.area_lower = with_bounds ? Workspace::intersection_of(inner).area() : std::numeric_limits<double>::quiet_NaN();
  return out;
}

Containment trajectory_containment(const Design& design, std::span<const Pose> samples) {
  Containment out;
  for (std::size_t k = 0; k < samples.size(); ++k) {
    const Pose& p = samples[k];
    const double c = std::cos(p.z()), sn = std::sin(p.z());
    for (int i = 0; i < 3; ++i) {
      const Leg& leg = design.legs[static_cast<std::size_t>(i)];
      // The IK's own distance |A_i B_i| and tolerance, so the verdicts agree bit for bit.
      const double dist = (platform_joint_world(leg, p, c, sn) - leg.base()).norm();
      const double r_min = reach_min(leg), r_max = reach_max(leg), tol = reach_tolerance(leg);
      const double clearance = r_min > 0.0 ? std::min(dist - r_min, r_max - dist) : r_max - dist;
      if (clearance < out.min_clearance) {
        out.min_clearance = clearance;
        out.min_clearance_sample = static_cast<std::int64_t>(k);
      }
      if (out.inside && (dist > r_max + tol || dist < r_min - tol)) {
        out.inside = false;
        out.first_outside = static_cast<std::int64_t>(k);
        out.leg = i;
      }
    }
  }
  return out;
}

}  // namespace pkmx::geometry
