#pragma once
/// @file types.hpp
/// Fixed-size Eigen aliases and small planar helpers used across pkmx. SI units throughout.

#include <Eigen/Dense>
#include <cmath>

namespace pkmx {

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;
using Mat2 = Eigen::Matrix2d;
using Mat3 = Eigen::Matrix3d;

/// Planar pose p = (x, y, phi): platform centre C (m) and orientation phi (rad).
using Pose = Vec3;

/// E v with E = [[0,-1],[1,0]]: v rotated by +90 degrees (paper's E_phi, Eq. 34).
inline Vec2 perp(const Vec2& v) { return {-v.y(), v.x()}; }

/// u(a) = (cos a, sin a).
inline Vec2 unit_at(double angle) { return {std::cos(angle), std::sin(angle)}; }

/// R(phi) v (paper's R_phi, Eq. 2).
inline Vec2 rotate(double phi, const Vec2& v) {
  const double c = std::cos(phi);
  const double s = std::sin(phi);
  return {c * v.x() - s * v.y(), s * v.x() + c * v.y()};
}

/// z-component of the planar cross product a x b.
inline double cross2(const Vec2& a, const Vec2& b) { return a.x() * b.y() - a.y() * b.x(); }

}  // namespace pkmx
