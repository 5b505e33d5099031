#pragma once
/// @file model.hpp
/// The immutable description of a planar 3RRR manipulator whose base joints may ride on linear
/// axes (the kinematically redundant (P)RRR variants of Santos, Rocha, da Silva, COBEM 2013).
/// Everything here is plain data: cheap to copy, safe to share between threads.

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "core/types.hpp"

namespace pkmx {

/// Inertia of a slender link (crank or coupler).
struct LinkInertia {
  double mass = 0.0;     ///< kg
  double com = 0.5;      ///< centre of mass as a fraction of the length from the proximal joint
  double inertia = 0.0;  ///< kg m^2 about the centre of mass, out of the plane
};

/// The moving platform with its payload. Its centre of mass is at the platform centre C.
struct PlatformInertia {
  double mass = 0.0;     ///< kg
  double inertia = 0.0;  ///< kg m^2 about C
};

/// A link or the platform as a solid for interference checks (core/buildable.hpp): a capsule of
/// half-width `width` around its segment (the platform: its joints' triangle grown by `width`),
/// on layer `layer`. Bodies on different layers never collide.
struct BodyShape {
  double width = 0.0;  ///< m, half-width; 0: the bare segment
  int layer = 0;
};

/// What a leg is built of beyond its kinematics and inertia (core/buildable.hpp). Kept beside
/// the Leg, not in it: the SIMD kernels read the Leg as 18 consecutive doubles.
struct LegBuild {
  BodyShape crank;                  ///< for link interference
  BodyShape coupler;
  double crank_resolution = 0.0;    ///< rad: the motor's position resolution |dtheta_i|
  double carriage_resolution = 0.0; ///< m: the linear axis' position resolution |ds_i| (moving axes)
};

/// One leg: linear axis (rail) carrying the actuated revolute joint A_i, crank A_i M_i, coupler
/// M_i B_i, platform joint B_i = C + R(phi) cb_i.
struct Leg {
  Vec2 base0 = Vec2::Zero();        ///< A0_i: base joint with the axis at offset 0, m
  Vec2 rail = Vec2::UnitX();        ///< u_i: unit direction of the linear axis
  double offset = 0.0;              ///< s_i, m: A_i = A0_i + s_i u_i
  double stroke = 1.0;              ///< m: the axis allows |s_i| <= stroke / 2
  double crank_length = 1.0;        ///< l1_i, m
  double coupler_length = 1.0;      ///< l2_i, m
  Vec2 platform_joint = Vec2::Zero();  ///< cb_i: B_i in the platform frame, m
  LinkInertia crank;
  LinkInertia coupler;
  double rotor_inertia = 0.0;       ///< kg m^2 of the motor rotor, added to the crank about A_i
  /// kg: the carriage of the linear axis (slide plus the rotary motor it carries), a point mass
  /// at A_i translating along u_i. Matters when the axis moves, and for the axis force F_i.
  double carriage_mass = 0.0;

  /// A_i = A0_i + s_i u_i.
  Vec2 base() const { return base0 + offset * rail; }
  /// Crank inertia about its motor axis A_i (parallel-axis theorem plus rotor), kg m^2.
  double crank_inertia_about_base() const {
    const double r = crank.com * crank_length;
    return crank.inertia + crank.mass * r * r + rotor_inertia;
  }
};

/// A whole machine: three legs, platform, gravity. Immutable during evaluation.
struct Design {
  std::array<Leg, 3> legs{};
  PlatformInertia platform;
  Vec2 gravity = Vec2::Zero();  ///< m/s^2 in the plane of motion
  /// Characteristic length (m) that makes the phi column of J_p commensurate with x and y in
  /// the Type II margin. Defaults to the platform circumradius (mean |cb_i|).
  double characteristic_length = 1.0;
  std::array<LegBuild, 3> build{};  ///< per leg: link shapes and resolutions (core/buildable.hpp)
  BodyShape platform_shape;         ///< the platform as a solid (core/buildable.hpp)
};

/// Uniform slender bar: m l^2 / 12 about its centre.
inline double bar_inertia(double mass, double length) { return mass * length * length / 12.0; }

/// Mean |cb_i|, the default characteristic length.
double platform_circumradius(const Design& design);

/// Working mode: for each leg the sign of the z-component of (M_i - A_i) x (B_i - M_i).
/// Bit i set means '+' for leg i. There are 8 modes, codes 0..7; code 7 is "+++".
struct WorkingMode {
  std::uint8_t bits = 7;

  constexpr int sign(int leg) const { return (bits >> leg) & 1U ? +1 : -1; }
  constexpr bool operator==(const WorkingMode&) const = default;

  /// "+-+" style text, leg 1 first.
  std::string to_string() const;
  /// Parses "+-+" (exactly three characters of '+' or '-'); nullopt otherwise.
  static std::optional<WorkingMode> parse(std::string_view text);
  static constexpr WorkingMode from_signs(int s1, int s2, int s3) {
    return WorkingMode{static_cast<std::uint8_t>((s1 > 0 ? 1 : 0) | (s2 > 0 ? 2 : 0) | (s3 > 0 ? 4 : 0))};
  }
};

/// The 8 working modes in code order 0..7 ("---", "+--", "-+-", ... "+++").
std::array<WorkingMode, 8> all_working_modes();

}  // namespace pkmx
