#pragma once
/// @file trajectory.hpp
/// Rest-to-rest platform trajectories: time scalings (profiles), straight lines and multi-segment
/// waypoint paths between poses, and pose trajectories read from CSV. Sampled into
/// structure-of-arrays form, the layout every evaluator consumes.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "core/types.hpp"

namespace pkmx {

/// Normalised time scaling s(tau), tau in [0, 1]: s(0) = 0, s(1) = 1, s'(0) = s'(1) = 0.
enum class Profile { quintic, cycloidal, trapezoidal };

std::optional<Profile> parse_profile(std::string_view name);
std::string_view to_string(Profile profile);

class TimeScaling {
 public:
  /// ramp: for the trapezoidal-acceleration profile, the fraction of the motion spent in each of
  /// the four linear jerk ramps (0 < ramp <= 0.25; 0.25 gives a triangular acceleration).
  explicit TimeScaling(Profile profile, double ramp = 0.125);

  double s(double tau) const;
  double ds(double tau) const;   ///< ds/dtau
  double dds(double tau) const;  ///< d2s/dtau2
  /// max |d2s/dtau2| over [0, 1] (quintic: 10/sqrt(3); cycloidal: 2 pi).
  double peak_dds() const;
  Profile profile() const;

 private:
  Profile profile_;
  double ramp_;
  double peak_;  // trapezoidal: the plateau acceleration that makes s(1) = 1
};

/// Sampled trajectory, structure of arrays. Sample k at time t[k].
struct SampledTrajectory {
  std::string name;
  std::vector<double> t;
  std::vector<Pose> p;
  std::vector<Vec3> pdot;
  std::vector<Vec3> pddot;
  std::size_t size() const { return t.size(); }
  double duration() const { return t.empty() ? 0.0 : t.back(); }
};

/// cos and sin of every sample's orientation (std::cos, std::sin of p[k].z()), computed once for
/// a caller that evaluates one trajectory many times (every mode of a design, many axis paths).
struct OrientationTrig {
  std::vector<double> cos_phi, sin_phi;
  OrientationTrig() = default;
  explicit OrientationTrig(const SampledTrajectory& traj) : cos_phi(traj.size()), sin_phi(traj.size()) {
    for (std::size_t k = 0; k < traj.size(); ++k) {
      cos_phi[k] = std::cos(traj.p[k].z());
      sin_phi[k] = std::sin(traj.p[k].z());
    }
  }
};

/// A trajectory's samples as a structure of arrays (x, y, cos and sin of phi, the rates),
/// padded with kPadding copies of the last sample: what a SIMD block of poses loads, built once
/// for a caller that evaluates one trajectory many times (the online evaluation's axis paths).
/// cos_phi and sin_phi are std::cos and std::sin of p[k].z().
struct TrajectoryLanes {
  static constexpr std::size_t kPadding = 64;
  std::vector<double> x, y, cos_phi, sin_phi, xd, yd, phid, xdd, ydd, phidd;
  TrajectoryLanes() = default;
  explicit TrajectoryLanes(const SampledTrajectory& traj) {
    const std::size_t n = traj.size() + (traj.size() > 0 ? kPadding : 0);
    for (std::vector<double>* v : {&x, &y, &cos_phi, &sin_phi, &xd, &yd, &phid, &xdd, &ydd, &phidd}) v->resize(n);
    for (std::size_t m = 0; m < n; ++m) {
      const std::size_t k = std::min(m, traj.size() - 1);
      x[m] = traj.p[k].x(), y[m] = traj.p[k].y();
      cos_phi[m] = std::cos(traj.p[k].z()), sin_phi[m] = std::sin(traj.p[k].z());
      xd[m] = traj.pdot[k].x(), yd[m] = traj.pdot[k].y(), phid[m] = traj.pdot[k].z();
      xdd[m] = traj.pddot[k].x(), ydd[m] = traj.pddot[k].y(), phidd[m] = traj.pddot[k].z();
    }
  }
};

/// How long one rest-to-rest segment lasts: a fixed duration, or the shortest duration that keeps
/// max |(xdd, ydd)| <= peak_linear_acceleration and max |phidd| <= peak_angular_acceleration.
struct SegmentTiming {
  std::optional<double> duration;                   ///< s
  std::optional<double> peak_linear_acceleration;   ///< m/s^2
  std::optional<double> peak_angular_acceleration;  ///< rad/s^2
};

/// Duration of the segment start -> end under the timing rule (throws std::invalid_argument if
/// neither a duration nor a peak is given, or the motion is zero with only peaks given).
double segment_duration(const Pose& start, const Pose& end, const TimeScaling& scaling,
                        const SegmentTiming& timing);

/// Straight line p(t) = start + s(t/T) (end - start), sampled at t = k / rate for
/// k = 0 .. floor(T rate), plus t = T if that is not already a sample.
SampledTrajectory sample_line(const Pose& start, const Pose& end, const TimeScaling& scaling,
                              const SegmentTiming& timing, double rate);

/// Waypoint path: rest-to-rest straight segments w0 -> w1 -> ... , each timed by its own rule
/// (one rule for all, or one per segment), one time base sampled at `rate` across the whole path
/// (segment ends included as samples).
SampledTrajectory sample_waypoints(const std::vector<Pose>& waypoints, const TimeScaling& scaling,
                                   const std::vector<SegmentTiming>& timings, double rate);

/// Error in a trajectory CSV file: names the file, the line and what was expected.
class TrajectoryFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Bounds on a CSV trajectory (jobs/README.md, "Limits"), the job's own bounds on a sampled one:
/// a regular file of at most 128 MiB, at most 1e6 data rows, t rising by at least 1e-6 s per row
/// and spanning at most 1e6 s, every value of magnitude at most 1e9 and not denormal, an odd
/// window of at most 1001 samples.
inline constexpr std::uintmax_t kMaxCsvBytes = std::uintmax_t{128} << 20;
inline constexpr std::size_t kMaxCsvSamples = 1'000'000;
inline constexpr double kMinCsvStep = 1e-6;
inline constexpr double kMaxCsvDuration = 1e6;
inline constexpr double kMaxCsvMagnitude = 1e9;
inline constexpr int kMaxCsvWindow = 1001;

/// Pose trajectory from CSV with header "t,x,y,phi" (SI units), t strictly increasing.
/// Velocities and accelerations by local quadratic least-squares fits over `window` samples
/// (odd, 3..kMaxCsvWindow; window = 3 is exact non-uniform central differencing), see
/// jobs/README.md. Throws TrajectoryFileError naming the file and line for any fault, bounds
/// above included.
SampledTrajectory load_csv_trajectory(const std::filesystem::path& path, int window = 5);

}  // namespace pkmx
