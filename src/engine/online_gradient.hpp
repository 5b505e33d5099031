#pragma once
/// @file online_gradient.hpp
/// Exact derivatives of the moving-axis evaluation (online redundancy), for gradient-based
/// trajectory optimisation.
///
/// At one sample the torques tau, the linear-motor forces F, the crank rates and the margins
/// depend on the axes' states (s_i, sdot_i, sddot_i) of that sample only; along a path those
/// are linear in the control values through the B-spline basis (core/axis_path.hpp), so the
/// Jacobian with respect to the control values is banded. sample_sensitivity gives the
/// per-sample partials by forward-mode dual numbers through the same virtual-work model as
/// evaluate_pose (core/dynamics.hxx): each leg's terms with three directions (its own axis
/// state), then the cofactor solve J_p^T y = F by the implicit rule (nine right-hand sides with
/// the same cofactors). sample_sensitivities is the same template with a sample per SIMD lane,
/// bit for bit (tested on every target). The value parts equal evaluate_pose's to rounding
/// (tested); the partials are checked against central finite differences.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>
#include <span>

#include <Eigen/Core>

#include "core/model.hpp"
#include "core/types.hpp"
#include "core/kinematics.hpp"
#include "core/trajectory.hpp"

namespace pkmx {

/// One sample's values and partials. Directions: q = (s_0, sdot_0, sddot_0, s_1, ..., sddot_2),
/// column 3 i + d for axis i and derivative order d.
struct SampleSensitivity {
  Vec3 tau = Vec3::Zero();        ///< N m
  Vec3 force = Vec3::Zero();      ///< N, linear motors
  Vec3 theta_dot = Vec3::Zero();  ///< rad/s, crank rates
  Vec3 sin_gap = Vec3::Zero();    ///< sin(alpha_i - theta_i) (signed; |.| is the Type I margin)
  double type2 = 0.0;             ///< det N / prod |N_i| (signed; |.| is the Type II margin below 1)
  double det_Jp = 0.0;
  Eigen::Matrix<double, 3, 9> dtau = Eigen::Matrix<double, 3, 9>::Zero();
  Eigen::Matrix<double, 3, 9> dforce = Eigen::Matrix<double, 3, 9>::Zero();
  /// Row i: leg i's crank rate / sin_gap with respect to its own axis state (s_i, sdot_i, sddot_i).
  Eigen::Matrix3d dtheta_dot = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d dsin_gap = Eigen::Matrix3d::Zero();
  Eigen::Matrix<double, 1, 9> dtype2 = Eigen::Matrix<double, 1, 9>::Zero();
};

/// Values and partials at one sample: the design's leg offsets are the axis positions s_i,
/// `axes` their rates. False when the pose is unreachable or exactly singular (no partials).
/// `moving` (bit i: axis i) names the axes whose partials are wanted: the others' columns are
/// zero and their legs are evaluated without dual numbers. Allocation-free.
bool sample_sensitivity(const Design& design, const Pose& p, const Vec3& pdot, const Vec3& pddot, WorkingMode mode,
                        const AxisMotion& axes, SampleSensitivity& out, unsigned moving = 7U);

/// Many samples' values and partials, field by field (each field's samples side by side, as the
/// lanes compute them): the same quantities as SampleSensitivity. Allocates once; its storage is
/// not initialised (sample_sensitivities writes every field of a regular sample).
class SensitivityTable {
 public:
  SensitivityTable() = default;
  explicit SensitivityTable(std::size_t samples);
  std::size_t samples() const { return n_; }

  double tau(std::size_t k, int i) const { return at(kTau + i, k); }
  double force(std::size_t k, int i) const { return at(kForce + i, k); }
  double theta_dot(std::size_t k, int i) const { return at(kThetaDot + i, k); }
  double sin_gap(std::size_t k, int i) const { return at(kSinGap + i, k); }
  double type2(std::size_t k) const { return at(kType2, k); }
  double det_Jp(std::size_t k) const { return at(kDet, k); }
  /// Column c = 3 a + d: axis a's state of order d (s, sdot, sddot).
  double dtau(std::size_t k, int i, int c) const { return at(kDtau + 9 * i + c, k); }
  double dforce(std::size_t k, int i, int c) const { return at(kDforce + 9 * i + c, k); }
  /// Leg i's crank rate and sin_gap with respect to its own axis state of order d.
  double dtheta_dot(std::size_t k, int i, int d) const { return at(kDthetaDot + 3 * i + d, k); }
  double dsin_gap(std::size_t k, int i, int d) const { return at(kDsinGap + 3 * i + d, k); }
  double dtype2(std::size_t k, int c) const { return at(kDtype2 + c, k); }

  /// The field layout (online_gradient.cpp): field f of sample k at data()[f * samples() + k].
  static constexpr int kTau = 0, kForce = 3, kThetaDot = 6, kSinGap = 9, kType2 = 12, kDet = 13;
  static constexpr int kDtau = 14, kDforce = 41, kDthetaDot = 68, kDsinGap = 77, kDtype2 = 86, kFields = 95;
  double* data() { return f_.get(); }

 private:
  double at(int field, std::size_t k) const { return f_[static_cast<std::size_t>(field) * n_ + k]; }
  std::unique_ptr<double[]> f_;
  std::size_t n_ = 0;
};

/// The part of sample_sensitivities' inputs that the axis paths do not change, once per design
/// and trajectory: per sample the platform joints B_i, their velocities and accelerations, the
/// arms B_i - C, and the platform's acceleration.
class SensitivityPath {
 public:
  static constexpr int kFields = 27;
  SensitivityPath() = default;
  SensitivityPath(const Design& design, const SampledTrajectory& traj);  ///< allocates
  std::size_t samples() const { return n_; }
  const double* data() const { return f_.data(); }  ///< field f of sample k at f * samples() + k

 private:
  std::vector<double> f_;
  std::size_t n_ = 0;
};

/// Each axis's state along a trajectory, field by field: column 3 i + d holds axis i's
/// derivative d (s, sdot, sddot) at every sample. A resting axis: its offset and zeros.
class AxisSeries {
 public:
  AxisSeries() = default;
  explicit AxisSeries(std::size_t samples);  ///< zeros; allocates
  std::size_t samples() const { return n_; }
  double* column(int c) { return f_[static_cast<std::size_t>(c)].data(); }
  const double* column(int c) const { return f_[static_cast<std::size_t>(c)].data(); }

 private:
  std::array<std::vector<double>, 9> f_;
  std::size_t n_ = 0;
};

/// sample_sensitivity at many samples of a trajectory, side by side in SIMD lanes (a sample per
/// lane, the best target of this CPU): bit for bit the same values and partials. Evaluates the
/// samples `where` (increasing; every sample where it is empty) into their slots of `out`:
/// ok[k] = 1 where sample k is regular (its slot written, the partials of axes not in `moving`
/// zero), 0 where sample_sensitivity would return false (its slot unspecified). The design's
/// offsets are ignored (the axes' column s gives them). path, axes, out and ok hold the
/// trajectory's samples. Allocation-free.
void sample_sensitivities(const Design& design, WorkingMode mode, const SensitivityPath& path, const AxisSeries& axes,
                          std::span<const std::uint32_t> where, SensitivityTable& out, std::span<std::uint8_t> ok,
                          unsigned moving = 7U);

}  // namespace pkmx
