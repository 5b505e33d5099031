#include "optimise/online_nlp.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <map>
#include <stdexcept>

#include "engine/online_gradient.hpp"

namespace pkmx::opt {

namespace {

/// How far inside their values the rows put the limits, margins and bounds (relative), and the
/// row value (normalised) up to which a point counts as on the rows: a point within kTolerance
/// of every row is inside the true limits. SLSQP's iterates on fine paths end ~1e-6 off its
/// rows; its own tolerance (NlpSettings::constraint_tol) is far smaller.
constexpr double kInside = 1e-5;
constexpr double kTolerance = 0.5 * kInside;

/// A per-sample quantity of the program.
enum class Quantity : std::uint8_t { tau, force, accel, speed, gap, type2, rms, energy };

/// What a row does with its quantity q (value <= 0 is satisfied).
enum class Role : std::uint8_t {
  objective,  ///< sign q / scale - t
  bound,      ///< sign q / epsilon - 1
  limit,      ///< sign q / limit - 1
  margin,     ///< 1 - sign q / margin
};

struct Row {
  std::uint32_t sample = 0;  ///< unused for rms / energy
  Quantity quantity = Quantity::tau;
  std::uint8_t index = 0;    ///< motor, axis or leg
  std::int8_t sign = 1;
  Role role = Role::limit;
  double unit = 1.0;         ///< scale, epsilon, limit or margin
};

bool is_peak(OnlineCost c) {
  return c == OnlineCost::peak_torque || c == OnlineCost::peak_force || c == OnlineCost::peak_axis_acceleration;
}

/// One sample's values and partials in the program's table.
struct SampleView {
  const SensitivityTable& t;
  std::size_t k;
  double tau(int i) const { return t.tau(k, i); }
  double force(int i) const { return t.force(k, i); }
  double theta_dot(int i) const { return t.theta_dot(k, i); }
  double sin_gap(int i) const { return t.sin_gap(k, i); }
  double type2() const { return t.type2(k); }
  double dtau(int i, int c) const { return t.dtau(k, i, c); }
  double dforce(int i, int c) const { return t.dforce(k, i, c); }
  double dtheta_dot(int i, int d) const { return t.dtheta_dot(k, i, d); }
  double dsin_gap(int i, int d) const { return t.dsin_gap(k, i, d); }
  double dtype2(int c) const { return t.dtype2(k, c); }
};

/// The epigraph program of one online problem (SmoothProblem for solve_nlp), with the rows of
/// the current screening round.
class OnlineProgram : public SmoothProblem {
 public:
  /// With rows = false, no constraint rows (torque_jacobian needs none: the program's 20,000
  /// row descriptions took a sixth of its time).
  OnlineProgram(const OnlineProblem& problem, OnlineCost cost, const OnlineNlpSettings& settings, double scale,
                std::span<const double> x0, bool rows = true)
      : problem_(problem), cost_(cost), settings_(settings), scale_(scale) {
    const std::size_t n_samples = problem.trajectory().size();
    n_samples_ = n_samples;
    sens_ = SensitivityTable(n_samples);
    ok_.assign(n_samples, 0);
    axes_ = AxisSeries(n_samples);
    where_.reserve(n_samples);
    for (std::size_t i = 0; i < 3; ++i) {
      const double offset = problem.design().legs[i].offset;
      std::fill_n(axes_.column(3 * static_cast<int>(i)), n_samples, offset);
    }
    needed_.assign(n_samples, 0);
    n_c_ = problem.info().dimension();
    // The far rows' grid: a row every 0.6 knot spans of a family (the basis has knots + 4
    // functions over the samples; each control value's support spans about six), so every
    // control value is watched, and no denser than every fourth sample. Measured on
    // jobs/cobem2013-online.toml (same optima to 1e-6): a grid of 16 samples, 13 s; 33 (this
    // rule at 12 knots), 6.3 s; 64, 10 s; at 24 knots 19 samples (this rule), 44 s against 61 s.
    const std::size_t knots = static_cast<std::size_t>(std::max(problem.settings().knots, 1));
    sparse_ = std::max<std::size_t>(4, 3 * n_samples / (5 * (knots + 4)));
    epigraph_ = cost != OnlineCost::energy;
    for (const int a : problem.active()) moving_ |= 1U << a;
    if (rows) all_rows_ = build_rows(x0);
  }

  std::size_t dimension() const override { return n_c_ + (epigraph_ ? 1 : 0); }
  std::size_t constraint_count() const override { return rows_.size(); }
  std::vector<double> lower() const override {
    std::vector<double> lo = problem_.info().lower;
    for (std::size_t j = 0; j < n_c_ && !centre_.empty(); ++j) lo[j] = std::max(lo[j], centre_[j] - radius_[j]);
    if (epigraph_) lo.push_back(0.0);
    return lo;
  }
  std::vector<double> upper() const override {
    std::vector<double> hi = problem_.info().upper;
    for (std::size_t j = 0; j < n_c_ && !centre_.empty(); ++j) hi[j] = std::min(hi[j], centre_[j] + radius_[j]);
    if (epigraph_) hi.push_back(100.0);
    return hi;
  }
  /// The round's trust region: |x_j - centre_j| <= fraction x (bound width)_j.
  void trust(std::span<const double> centre, double fraction) {
    centre_.assign(centre.begin(), centre.end());
    radius_.resize(n_c_);
    for (std::size_t j = 0; j < n_c_; ++j) radius_[j] = fraction * (problem_.info().upper[j] - problem_.info().lower[j]);
  }

  /// The axis rows of quantity q (speed or accel) twice as far inside their limits.
  void widen_axis_margins(Quantity q) {
    const AxisLimits& ax = problem_.settings().axis_limits;
    const double limit = q == Quantity::speed ? ax.max_speed : ax.max_acceleration;
    for (Row& r : all_rows_)
      if (r.role == Role::limit && r.quantity == q) r.unit = limit - 2.0 * (limit - r.unit);
    select();
  }

  bool evaluate(std::span<const double> z, double& f, std::span<double> c, bool gradients, std::span<double> grad,
                std::span<double> jac) const override {
    const std::span<const double> x = z.first(n_c_);
    if (on_point_) on_point_(x);
    if (!compute(x, rows_, gradients)) {
      f = 0.0;
      return false;
    }
    const std::size_t n = dimension();
    if (gradients) {
      std::fill(grad.begin(), grad.end(), 0.0);
      std::fill(jac.begin(), jac.end(), 0.0);
    }
    const double t = epigraph_ ? z[n_c_] : 0.0;
    if (epigraph_) {
      f = t;
      if (gradients) grad[n_c_] = 1.0;
    } else {
      f = global_value(Quantity::energy, 0, gradients ? grad.first(n_c_) : std::span<double>{}) / scale_;
      if (gradients)
        for (std::size_t j = 0; j < n_c_; ++j) grad[j] /= scale_;
    }
    for (std::size_t r = 0; r < rows_.size(); ++r) {
      std::span<double> g = gradients ? jac.subspan(r * n, n_c_) : std::span<double>{};
      c[r] = row_value(rows_[r], t, g);
      if (gradients && rows_[r].role == Role::objective) jac[r * n + n_c_] = -1.0;
    }
    return true;
  }

  /// Values of every row (not only this round's) at x with t; false when x cannot be evaluated.
  bool all_values(std::span<const double> x, double t, std::vector<double>& values) const {
    if (!compute(x, all_rows_, false)) return false;
    values.resize(all_rows_.size());
    for (std::size_t r = 0; r < all_rows_.size(); ++r) values[r] = row_value(all_rows_[r], t, {});
    return true;
  }
  /// The epigraph's t at x: the largest objective quantity (0 without an epigraph).
  double objective_level(std::span<const double> x) const {
    if (!epigraph_) return 0.0;
    if (!compute(x, all_rows_, false)) return 1.0;
    double t = 0.0;
    for (const Row& row : all_rows_)
      if (row.role == Role::objective) t = std::max(t, row_value(row, 0.0, {}));
    return t;
  }
  /// Adds to the rows kept: of those whose value at x (with t) is at least -screen, every
  /// kStride-th sample's and those that peak among their family's rows within +-kWindow samples
  /// (a family: one quantity, index, sign and role along the samples), with their neighbours;
  /// with violated_only, the violated rows and their neighbours. The constraints of a smooth
  /// series are its local peaks: a few rows per peak, not one per sample, keep SLSQP's dense QP
  /// small. Rows of neighbouring samples near a flat peak are all but parallel, and SLSQP's
  /// least-squares steps (NNLS) slow down on them: measured on jobs/cobem2013-online-fine.toml
  /// (25 values per axis), keeping every sample within 0.1 screen of active (the tenth stop's
  /// rule) took 3,400 rows and about 100 ms an evaluation, against 2,000-2,500 rows and 55-95 ms
  /// without, the same optimum (docs/performance.md). The set only grows within a solve.
  void screen(const std::vector<double>& values, bool violated_only = false) {
    constexpr std::size_t kWindow = 8, kStride = 4;
    for (const std::vector<std::uint32_t>& family : families_) {
      const std::size_t n = family.size();
      for (std::size_t p = 0; p < n; ++p) {
        const double v = values[family[p]];
        if (violated_only) {
          if (v > 0.0)
            for (std::size_t q = p > 2 ? p - 2 : 0; q < std::min(n, p + 3); ++q) kept_[family[q]] = forced_[family[q]] = 1;
          continue;
        }
        if (v < -settings_.screen) {
          // Far from active: a sparse grid still, so that no control value is left free to
          // move a part of the motion no kept row watches (with fine paths each value moves
          // only the samples under its short support).
          if (p % sparse_ == 0) kept_[family[p]] = 1;
          continue;
        }
        if (p % kStride == 0) {  // on the coarse grid
          kept_[family[p]] = 1;
          continue;
        }
        bool peak = true;
        const std::size_t lo = p > kWindow ? p - kWindow : 0, hi = std::min(n, p + kWindow + 1);
        for (std::size_t q = lo; q < hi && peak; ++q) peak = !(values[family[q]] > v) || q == p;
        if (!peak) continue;
        for (std::size_t q = p > 1 ? p - 1 : 0; q < std::min(n, p + 2); ++q) kept_[family[q]] = 1;
      }
    }
    select();
  }
  /// Narrows the kept rows (screen) to those that can be active somewhere in the round's trust
  /// region (set by trust()) around x, by their linearisation at x: a row's value there reaches
  /// at most v_r + G_r, G_r = sum_j |dv_r/dx_j| w_j, w_j the farthest the region lets x_j move
  /// (widened by `slack`, relative, against the rows' curvature). For the objective's rows
  /// (v_r = sign q / scale - t) the round's optimum has t >= L = max_r (v_r + t - G_r), so a row
  /// whose v_r + t + G_r stays below L is not one the optimum rests on; a limit, bound or margin
  /// row whose v_r + G_r stays below 0 cannot be reached. A row broken at a round's result joins
  /// whatever its reach (screen, violated_only). Measured on jobs/cobem2013-online-fine.toml
  /// (7 -> 13 -> 25 values per axis): 25-30 % fewer rows at 25 values, the same optimum.
  /// Where x cannot be evaluated, every kept row is in the round.
  void focus(std::span<const double> x, double slack) {
    focus_.clear();
    if (!compute(x, all_rows_, true)) {
      select();
      return;
    }
    const std::vector<double> lo = lower(), hi = upper();
    std::vector<double> reach(n_c_), g(n_c_);
    for (std::size_t j = 0; j < n_c_; ++j) reach[j] = (1.0 + slack) * std::max(x[j] - lo[j], hi[j] - x[j]);
    std::vector<double> top(all_rows_.size(), 0.0);
    double floor_level = -std::numeric_limits<double>::infinity();
    for (std::size_t r = 0; r < all_rows_.size(); ++r) {
      if (!kept_[r]) continue;
      std::fill(g.begin(), g.end(), 0.0);
      const double v = row_value(all_rows_[r], 0.0, g);  // with t = 0: v + t for the objective's rows
      double reach_r = 0.0;
      for (std::size_t j = 0; j < n_c_; ++j) reach_r += std::abs(g[j]) * reach[j];
      top[r] = v + reach_r;
      if (all_rows_[r].role == Role::objective) floor_level = std::max(floor_level, v - reach_r);
    }
    focus_.assign(all_rows_.size(), 0);
    for (std::size_t r = 0; r < all_rows_.size(); ++r)
      if (kept_[r]) focus_[r] = top[r] >= (all_rows_[r].role == Role::objective ? floor_level : 0.0);
    select();
  }
  /// The round's rows: those kept, within the focus, and every row broken at a result.
  void select() {
    rows_.clear();
    for (std::size_t r = 0; r < all_rows_.size(); ++r)
      if (kept_[r] && (focus_.empty() || focus_[r] || forced_[r])) rows_.push_back(all_rows_[r]);
  }
  /// Whether a row broken in `values` (every row's) is a nonlinear one: the torques, forces,
  /// margins, RMS or energy. The axis speed and acceleration rows are linear in the control
  /// values, so SLSQP's model of them is exact: a result that breaks only those broke rows the
  /// round left out, not its trust region.
  bool nonlinear_violation(const std::vector<double>& values, double tol) const {
    for (std::size_t r = 0; r < all_rows_.size(); ++r) {
      const Quantity q = all_rows_[r].quantity;
      if (values[r] > tol && q != Quantity::accel && q != Quantity::speed) return true;
    }
    return false;
  }
  std::string breakdown() const {
    std::size_t n[8] = {};
    for (const Row& r : rows_) ++n[static_cast<int>(r.quantity)];
    return "tau " + std::to_string(n[0]) + " force " + std::to_string(n[1]) + " accel " + std::to_string(n[2]) +
           " speed " + std::to_string(n[3]) + " gap " + std::to_string(n[4]) + " type2 " + std::to_string(n[5]);
  }
  bool epigraph() const { return epigraph_; }
  std::size_t controls() const { return n_c_; }
  void on_point(std::function<void(std::span<const double>)> f) { on_point_ = std::move(f); }

  /// Per-sample partials of the value function of the cost (tests): see online_cost_gradient.
  bool cost_gradient(std::span<const double> x, double& value, std::span<double> gradient) const {
    std::fill(gradient.begin(), gradient.end(), 0.0);
    const bool global = cost_ == OnlineCost::energy || cost_ == OnlineCost::rms_torque;
    if (!compute(x, all_rows_, true, global)) return false;
    if (cost_ == OnlineCost::energy) {
      value = global_value(Quantity::energy, 0, gradient);
      return true;
    }
    if (cost_ == OnlineCost::rms_torque) {
      std::size_t best = 0;
      double v = -1.0;
      for (std::size_t i = 0; i < 3; ++i) {
        const double r = global_value(Quantity::rms, static_cast<std::uint8_t>(i), {});
        if (r > v) {
          v = r;
          best = i;
        }
      }
      value = global_value(Quantity::rms, static_cast<std::uint8_t>(best), gradient);
      return true;
    }
    const Row* peak = nullptr;
    double v = -1.0;
    for (const Row& row : all_rows_) {
      if (row.role != Role::objective) continue;
      const double q = row_value(row, 0.0, {});
      if (q > v) {
        v = q;
        peak = &row;
      }
    }
    if (!peak) return false;
    value = row_value(*peak, 0.0, gradient) * scale_;
    for (double& g : gradient) g *= scale_;
    return true;
  }

  /// tau at every sample and its Jacobian, banded.
  bool torque_jacobian(std::span<const double> x, std::vector<double>& tau, BandedJacobian& jac) const {
    if (!compute(x, {}, true, true)) return false;
    const AxisPathTable& table = problem_.table();
    const std::vector<int>& active = problem_.active();
    const std::size_t n = n_samples_, na = active.size(), band = BandedJacobian::kBand;
    jac.rows = 3 * n;
    jac.columns = n_c_;
    jac.axes = na;
    jac.knots = static_cast<std::size_t>(table.knots());
    tau.resize(jac.rows);
    jac.first.resize(jac.rows);
    jac.values.resize(jac.rows * na * band);
    for (std::size_t k = 0; k < n; ++k) {
      const int first = table.first(k), count = table.count(k);
      if (count > static_cast<int>(band)) throw std::logic_error("torque_jacobian: a sample under more than kBand values");
      const double* w0 = table.weights(k, 0) + first;
      const double* w1 = table.weights(k, 1) + first;
      const double* w2 = table.weights(k, 2) + first;
      for (int i = 0; i < 3; ++i) {
        const std::size_t r = 3 * k + static_cast<std::size_t>(i);
        tau[r] = sens_.tau(k, i);
        jac.first[r] = first;
        double* row = &jac.values[r * na * band];
        for (std::size_t v = 0; v < na; ++v, row += band) {
          const int c = 3 * active[v];
          const double c0 = sens_.dtau(k, i, c), c1 = sens_.dtau(k, i, c + 1), c2 = sens_.dtau(k, i, c + 2);
          std::size_t j = 0;
          for (; j < static_cast<std::size_t>(count); ++j) row[j] = c0 * w0[j] + c1 * w1[j] + c2 * w2[j];
          for (; j < band; ++j) row[j] = 0.0;
        }
      }
    }
    return true;
  }

 private:
  std::vector<Row> build_rows(std::span<const double> x0) {
    // Limits, margins and bounds a little inside their values (kInside): SLSQP ends on active
    // rows, which must pass the ordinary evaluation's strict checks, not miss them by a rounding.
    std::vector<Row> rows;
    const std::size_t n = n_samples_;
    const StudyLimits& lim = problem_.limits();
    const AxisLimits& ax = problem_.settings().axis_limits;
    const std::vector<int>& active = problem_.active();
    // Margin signs from the start's first sample.
    std::array<std::int8_t, 3> gap_sign{1, 1, 1};
    std::int8_t type2_sign = 1;
    {
      std::vector<Row> probe{{0, Quantity::gap, 0, 1, Role::limit, 1.0}};
      if (compute(x0, probe, false)) {
        for (std::size_t i = 0; i < 3; ++i) gap_sign[i] = sens_.sin_gap(0, static_cast<int>(i)) < 0.0 ? -1 : 1;
        type2_sign = sens_.type2(0) < 0.0 ? -1 : 1;
      }
    }
    auto both = [&](std::uint32_t k, Quantity q, std::uint8_t i, Role role, double unit) {
      rows.push_back({k, q, i, 1, role, unit});
      rows.push_back({k, q, i, -1, role, unit});
    };
    auto peak_rows = [&](OnlineCost c, Role role, double unit) {
      for (std::uint32_t k = 0; k < n; ++k) {
        if (c == OnlineCost::peak_torque)
          for (std::uint8_t i = 0; i < 3; ++i) both(k, Quantity::tau, i, role, unit);
        if (c == OnlineCost::peak_force)
          for (std::uint8_t i = 0; i < 3; ++i) both(k, Quantity::force, i, role, unit);
        if (c == OnlineCost::peak_axis_acceleration)
          for (const int a : active) both(k, Quantity::accel, static_cast<std::uint8_t>(a), role, unit);
      }
    };
    if (is_peak(cost_)) peak_rows(cost_, Role::objective, scale_);
    if (cost_ == OnlineCost::rms_torque)
      for (std::uint8_t i = 0; i < 3; ++i) rows.push_back({0, Quantity::rms, i, 1, Role::objective, scale_});
    if (settings_.bound) {
      const auto [c, eps] = *settings_.bound;
      const double unit = std::max(eps * (1.0 - kInside), 1e-12);
      if (is_peak(c)) peak_rows(c, Role::bound, unit);
      if (c == OnlineCost::rms_torque)
        for (std::uint8_t i = 0; i < 3; ++i) rows.push_back({0, Quantity::rms, i, 1, Role::bound, unit});
      if (c == OnlineCost::energy) rows.push_back({0, Quantity::energy, 0, 1, Role::bound, unit});
    }
    // The axis rows hold at the samples, the ordinary evaluation also between them
    // (AxisPathTable::continuous_extremes). A path at its limit overshoots the samples by about
    // 1 / (2 q^2) of the limit, q sample steps per knot interval (a peak's curvature over an
    // interval; 0.3-0.7 / q^2 measured at q = 18 and 77): the rows start 1 / (4 q^2) inside,
    // and move further in where a round's result still overshoots (widen_axis_margins).
    // Measured on jobs/cobem2013-online*.toml, one thread for the fine job: 1 / (4 q^2) with
    // the retries, the online job's optima in 1.35 s (2 threads), the fine job 2.0420 N m in
    // 14.5 s; 1 / q^2, 1.54 s and 2.0426 N m in 13.7 s; fixed 2 / q^2 (no retries), 2.0434 N m
    // in 16 s; per-interval margins of twice the round start's own overshoot, 2.0441 N m in 17 s.
    // Before (rows at the samples only): 2.0418 N m in 11.6 s, over the limits between the
    // samples by up to 0.13 %.
    const double q = static_cast<double>(n - 1) / std::max(1.0, static_cast<double>(problem_.settings().knots - 1));
    const double axis_inside = std::min(0.05, std::max(kInside, 0.25 / (q * q)));
    for (std::uint32_t k = 0; k < n; ++k) {
      for (const int a : active) {
        const auto ua = static_cast<std::uint8_t>(a);
        if (std::isfinite(ax.max_speed)) both(k, Quantity::speed, ua, Role::limit, ax.max_speed * (1.0 - axis_inside));
        if (std::isfinite(ax.max_acceleration))
          both(k, Quantity::accel, ua, Role::limit, ax.max_acceleration * (1.0 - axis_inside));
      }
      if (std::isfinite(ax.max_force))
        for (std::uint8_t i = 0; i < 3; ++i) both(k, Quantity::force, i, Role::limit, ax.max_force * (1.0 - kInside));
      if (std::isfinite(lim.max_torque))
        for (std::uint8_t i = 0; i < 3; ++i) both(k, Quantity::tau, i, Role::limit, lim.max_torque * (1.0 - kInside));
      if (lim.min_type1_margin > 0.0)
        for (std::uint8_t i = 0; i < 3; ++i)
          rows.push_back({k, Quantity::gap, i, gap_sign[i], Role::margin, lim.min_type1_margin * (1.0 + kInside)});
      if (lim.min_type2_margin > 0.0)
        rows.push_back({k, Quantity::type2, 0, type2_sign, Role::margin, lim.min_type2_margin * (1.0 + kInside)});
    }
    kept_.assign(rows.size(), 0);
    forced_.assign(rows.size(), 0);
    // Families: rows of one quantity, index, sign and role, in sample order.
    std::map<std::uint64_t, std::size_t> family_index;
    families_.clear();
    for (std::size_t r = 0; r < rows.size(); ++r) {
      const Row& row = rows[r];
      const std::uint64_t key = static_cast<std::uint64_t>(row.quantity) | (static_cast<std::uint64_t>(row.index) << 8) |
                                (static_cast<std::uint64_t>(row.sign + 1) << 16) | (static_cast<std::uint64_t>(row.role) << 24);
      auto [it, fresh] = family_index.try_emplace(key, families_.size());
      if (fresh) families_.emplace_back();
      families_[it->second].push_back(static_cast<std::uint32_t>(r));
    }
    return rows;
  }

  /// Evaluates the samples the rows need (every sample for rms and energy); false when one of
  /// them cannot be evaluated.
  bool compute(std::span<const double> x, std::span<const Row> rows, bool /*gradients*/, bool every = false) const {
    bool all = every;
    std::fill(needed_.begin(), needed_.end(), 0);
    for (const Row& r : rows) {
      if (r.quantity == Quantity::rms || r.quantity == Quantity::energy) all = true;
      else needed_[r.sample] = 1;
    }
    if (!epigraph_) all = true;
    const AxisPaths paths = problem_.paths(x);
    where_.clear();
    for (std::size_t i = 0; i < 3; ++i) {
      if (paths.values[i].empty()) continue;  // at its offset, at rest: set once
      const int c = 3 * static_cast<int>(i);
      double *s = axes_.column(c), *s_dot = axes_.column(c + 1), *s_ddot = axes_.column(c + 2);
      const std::span<const double> v = paths.values[i];
      const bool finite = std::all_of(v.begin(), v.end(), [](double a) { return std::isfinite(a); });
      if (all && finite) {  // blocks of samples side by side, at()'s bits
        for (std::size_t k = 0; k < n_samples_; k += AxisPathTable::kMaxBlock) {
          const std::size_t m = std::min(AxisPathTable::kMaxBlock, n_samples_ - k);
          paths.table->at_block(k, m, v, s + k, s_dot + k, s_ddot + k);
        }
        continue;
      }
      for (std::size_t k = 0; k < n_samples_; ++k) {
        if (!all && !needed_[k]) continue;
        const AxisState st = paths.table->at(k, v);
        s[k] = st.s, s_dot[k] = st.s_dot, s_ddot[k] = st.s_ddot;
      }
    }
    if (!all)
      for (std::size_t k = 0; k < n_samples_; ++k)
        if (needed_[k]) where_.push_back(static_cast<std::uint32_t>(k));
    sample_sensitivities(problem_.design(), problem_.mode(), problem_.sensitivity_path(), axes_, where_, sens_, ok_,
                         moving_);
    for (std::size_t k = 0; k < n_samples_; ++k)
      if ((all || needed_[k]) && !ok_[k]) return false;
    return true;
  }

  /// Adds factor * dq/dc (q with partials dq over the 9 axis states at sample k) to g.
  void chain(std::size_t k, const double* dq, double factor, std::span<double> g) const {
    const AxisPathTable& table = problem_.table();
    const std::size_t K = static_cast<std::size_t>(table.knots());
    const int first = table.first(k), count = table.count(k);
    const std::vector<int>& active = problem_.active();
    for (std::size_t v = 0; v < active.size(); ++v) {
      const int a = active[v];
      for (int d = 0; d < 3; ++d) {
        const double coeff = dq[3 * a + d] * factor;
        if (coeff == 0.0) continue;
        const double* w = table.weights(k, d);
        for (int j = first; j < first + count; ++j) g[v * K + static_cast<std::size_t>(j)] += coeff * w[j];
      }
    }
  }

  /// The quantity q of a sample row and its 9 partials.
  double sample_quantity(const Row& r, std::array<double, 9>& dq) const {
    const SampleView ss{sens_, r.sample};
    const int i = r.index;
    dq.fill(0.0);
    switch (r.quantity) {
      case Quantity::tau:
        for (int c = 0; c < 9; ++c) dq[static_cast<std::size_t>(c)] = ss.dtau(i, c);
        return ss.tau(i);
      case Quantity::force:
        for (int c = 0; c < 9; ++c) dq[static_cast<std::size_t>(c)] = ss.dforce(i, c);
        return ss.force(i);
      case Quantity::accel:
        dq[static_cast<std::size_t>(3 * i + 2)] = 1.0;
        return axes_.column(3 * i + 2)[r.sample];
      case Quantity::speed:
        dq[static_cast<std::size_t>(3 * i + 1)] = 1.0;
        return axes_.column(3 * i + 1)[r.sample];
      case Quantity::gap:
        for (int c = 0; c < 3; ++c) dq[static_cast<std::size_t>(3 * i + c)] = ss.dsin_gap(i, c);
        return ss.sin_gap(i);
      case Quantity::type2:
        for (int c = 0; c < 9; ++c) dq[static_cast<std::size_t>(c)] = ss.dtype2(c);
        return ss.type2();
      case Quantity::rms:
      case Quantity::energy: break;
    }
    return 0.0;
  }

  /// rms_i or the energy over every sample, with its gradient added to g when given.
  double global_value(Quantity q, std::uint8_t index, std::span<double> g) const {
    const SampledTrajectory& traj = problem_.trajectory();
    const std::size_t n = n_samples_;
    std::array<double, 9> dq{};
    if (q == Quantity::rms) {
      const int i = index;
      double sum = 0.0;
      for (std::size_t k = 0; k < n; ++k) sum += sens_.tau(k, i) * sens_.tau(k, i);
      const double rms = std::sqrt(sum / static_cast<double>(n));
      if (!g.empty() && rms > 0.0) {
        for (std::size_t k = 0; k < n; ++k) {
          for (int c = 0; c < 9; ++c) dq[static_cast<std::size_t>(c)] = sens_.dtau(k, i, c);
          chain(k, dq.data(), sens_.tau(k, i) / (static_cast<double>(n) * rms), g);
        }
      }
      return rms;
    }
    const std::vector<int>& active = problem_.active();
    double energy = 0.0;
    for (std::size_t k = 0; k < n; ++k) {
      const double lo = traj.t[k > 0 ? k - 1 : k], hi = traj.t[k + 1 < n ? k + 1 : k];
      const double w = 0.5 * (hi - lo);
      const SampleView ss{sens_, k};
      // The sample's terms' partials summed, then taken through the basis once.
      std::array<double, 9> total{};
      bool any = false;
      for (int i = 0; i < 3; ++i) {
        const double p = ss.tau(i) * ss.theta_dot(i);
        energy += w * std::abs(p);
        if (g.empty() || p == 0.0) continue;
        const double sg = p > 0.0 ? w : -w;
        for (int c = 0; c < 9; ++c) total[static_cast<std::size_t>(c)] += sg * (ss.theta_dot(i) * ss.dtau(i, c));
        for (int c = 0; c < 3; ++c) total[static_cast<std::size_t>(3 * i + c)] += sg * (ss.tau(i) * ss.dtheta_dot(i, c));
        any = true;
      }
      for (const int a : active) {
        const double sdot = axes_.column(3 * a + 1)[k];
        const double p = ss.force(a) * sdot;
        energy += w * std::abs(p);
        if (g.empty() || p == 0.0) continue;
        const double sg = p > 0.0 ? w : -w;
        for (int c = 0; c < 9; ++c) total[static_cast<std::size_t>(c)] += sg * (sdot * ss.dforce(a, c));
        total[static_cast<std::size_t>(3 * a + 1)] += sg * ss.force(a);
        any = true;
      }
      if (any) chain(k, total.data(), 1.0, g);
    }
    return energy;
  }

  /// A row's value (and gradient over the control values added to g when given).
  double row_value(const Row& r, double t, std::span<double> g) const {
    double q = 0.0;
    double factor = 0.0;
    std::array<double, 9> dq{};
    const bool global = r.quantity == Quantity::rms || r.quantity == Quantity::energy;
    auto scaled = [&](double qv) -> std::pair<double, double> {  // value, factor on dq
      const double s = static_cast<double>(r.sign);
      switch (r.role) {
        case Role::objective: return {s * qv / r.unit - t, s / r.unit};
        case Role::bound:
        case Role::limit: return {s * qv / r.unit - 1.0, s / r.unit};
        case Role::margin: return {1.0 - s * qv / r.unit, -s / r.unit};
      }
      return {0.0, 0.0};
    };
    if (global) {
      std::vector<double>& tmp = scratch_;
      if (!g.empty()) tmp.assign(g.size(), 0.0);
      q = global_value(r.quantity, r.index, g.empty() ? std::span<double>{} : std::span<double>(tmp));
      const auto [value, f] = scaled(q);
      if (!g.empty())
        for (std::size_t j = 0; j < g.size(); ++j) g[j] += f * tmp[j];
      return value;
    }
    q = sample_quantity(r, dq);
    const auto [value, f] = scaled(q);
    factor = f;
    if (!g.empty()) chain(r.sample, dq.data(), factor, g);
    return value;
  }

  const OnlineProblem& problem_;
  OnlineCost cost_;
  const OnlineNlpSettings& settings_;
  double scale_ = 1.0;
  std::size_t n_c_ = 0;
  bool epigraph_ = true;
  unsigned moving_ = 0;
  std::vector<Row> all_rows_, rows_;
  std::vector<double> centre_, radius_;
  std::vector<std::vector<std::uint32_t>> families_;
  std::vector<char> kept_, focus_, forced_;
  std::size_t n_samples_ = 0;
  mutable SensitivityTable sens_;  ///< per sample: values and partials
  mutable std::vector<std::uint8_t> ok_;         ///< per sample: regular
  mutable AxisSeries axes_;                   ///< the axis states at the samples compute evaluates
  mutable std::vector<std::uint32_t> where_;  ///< those samples (none: all)
  std::size_t sparse_ = 16;  ///< far rows: every sparse_-th sample
  mutable std::vector<char> needed_;
  mutable std::vector<double> scratch_;
  std::function<void(std::span<const double>)> on_point_;
};

double start_scale(const OnlineProblem& problem, OnlineCost cost, std::span<const double> x0) {
  const double v = cost_value(problem.metrics(x0), cost);
  return std::isfinite(v) && v > 0.0 ? v : 1.0;
}

}  // namespace

OnlineNlpResult solve_online_nlp(const OnlineProblem& problem, std::span<const double> x0,
                                 const OnlineNlpSettings& settings, Trace* trace, int restart) {
  const OnlineCost cost = problem.settings().costs.at(settings.objective);
  const ProblemInfo& info = problem.info();
  OnlineNlpResult out;
  out.x.assign(x0.begin(), x0.end());
  // The ordinary evaluation of every point the solve visits: the record, and the judge.
  std::vector<double> objectives(info.objective_count()), extras(info.extra_count());
  double best = std::numeric_limits<double>::infinity();
  int visited = 0;
  auto judge = [&](std::span<const double> x) {
    const OnlineMetrics m = problem.metrics(x);
    const Outcome o = problem.describe(m, objectives, extras);
    if (trace) {
      const std::size_t row = trace->grow(1);
      std::copy(x.begin(), x.end(), trace->x.begin() + static_cast<std::ptrdiff_t>(row * info.dimension()));
      std::copy(objectives.begin(), objectives.end(), trace->f.begin() + static_cast<std::ptrdiff_t>(row * info.objective_count()));
      std::copy(extras.begin(), extras.end(), trace->extra.begin() + static_cast<std::ptrdiff_t>(row * info.extra_count()));
      trace->violation[row] = o.violation;
      trace->status[row] = o.status;
      trace->generation[row] = visited;
      trace->restart[row] = restart;
    }
    ++visited;
    const double v = cost_value(m, cost);
    bool ok = o.violation == 0.0 && std::isfinite(v);
    if (ok && settings.bound) ok = cost_value(m, settings.bound->first) <= settings.bound->second;
    const double judged = ok ? v : std::numeric_limits<double>::infinity();
    if (settings.progress) settings.progress(std::min(best, judged));
    return judged;
  };
  best = judge(x0);
  const double start = best;
  out.feasible = std::isfinite(best);
  out.cost = best;
  const double scale = start_scale(problem, cost, x0);
  OnlineProgram program(problem, cost, settings, scale, x0);
  program.on_point([&](std::span<const double> x) {
    const double v = judge(x);
    if (v < best) {
      best = v;
      out.x.assign(x.begin(), x.end());
      out.feasible = true;
    }
  });
  std::vector<double> z(x0.begin(), x0.end()), values;
  if (program.epigraph()) z.push_back(program.objective_level(x0));
  if (!program.all_values(std::span<const double>(z).first(program.controls()), program.epigraph() ? z.back() : 0.0, values)) {
    out.message = "start not evaluable";
    out.cost = start;
    out.value_evaluations = visited;
    return out;
  }
  program.screen(values);
  static const bool debug = std::getenv("PKMX_DEBUG_NLP") != nullptr;
  // Rounds: SLSQP inside a trust region around the round's start, on the screened rows; then
  // every row is checked at its result. A result that breaks a row left out (the linearisation
  // was trusted too far) is not taken: the row joins and the region halves. A clean result
  // becomes the next round's start, until a round gains less than ftol.
  double fraction = settings.trust;
  double level = program.epigraph() ? z.back() : 0.0;
  int stalled = 0;
  constexpr int kLinearRetries = 3;
  int linear_retries = 0;
  constexpr int kMarginRetries = 4;
  int margin_retries = 0;
  constexpr int kRestoreRetries = 3;  // per solve (FinePathsGainAtLeastWhatCoarseOnesGain: without, no gain)
  int restore_retries = 0;
  std::vector<double> from = z;  // SLSQP's start: the round's, or a retry's last result
  for (int round = 0; round < settings.rounds; ++round) {
    out.rounds = round + 1;
    const auto t0 = std::chrono::steady_clock::now();
    program.trust(std::span<const double>(z).first(program.controls()), fraction);
    if (settings.focus_slack) program.focus(std::span<const double>(z).first(program.controls()), *settings.focus_slack);
    const NlpResult r = solve_nlp(program, from, settings.nlp);
    out.evaluations += r.evaluations;
    out.message = r.message;
    if (debug) {
      std::fprintf(stderr, "rows by quantity: %s\n", program.breakdown().c_str());
      const OnlineMetrics m = problem.metrics(std::span<const double>(r.x).first(program.controls()));
      std::fprintf(stderr, "nlp: knots %d round %d: %zu of %zu rows, region %.3g, %d evaluations, %.3f s, %s, f %g viol %g (last %g, %g) -> status %d/%d peak %g; best %g (start %g)\n",
                   problem.settings().knots, round, program.constraint_count(), values.size(), fraction, r.evaluations,
                   std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), r.message.c_str(), r.f,
                   r.max_violation, r.last_f, r.last_violation, int(m.design.status), int(m.axis_status), m.design.peak_torque, best, start);
    }
    if (r.result == -5 /* forced stop */) break;
    {
      // Rows SLSQP's iterates broke without knowing them (left out of the round): they join,
      // whatever the round's result.
      std::vector<double> at_last;
      const auto xl = std::span<const double>(r.last).first(program.controls());
      if (program.all_values(xl, program.epigraph() ? program.objective_level(xl) : 0.0, at_last))
        program.screen(at_last, true);
    }
    // A last iterate better than SLSQP's result but off by more than kTolerance (SLSQP ended on its
    // step tolerance before it was feasible): the round is solved again from it, in the same
    // region, a few times at most per solve (SLSQP restores feasibility from there first).
    if (r.last_f < r.f && r.last_violation > kTolerance && restore_retries < kRestoreRetries) {
      ++restore_retries;
      --round;
      from = r.last;
      continue;
    }
    // SLSQP reports its best point within its constraint tolerance (1e-9), else its start; its
    // last iterate may be better and off by a rounding's worth (with fine paths, ~1e-6): within
    // kTolerance it is the trial, every row checked below and the ordinary evaluation judging it.
    std::vector<double> trial = r.last_f < r.f && r.last_violation <= kTolerance ? r.last : r.x;
    const auto x = std::span<const double>(trial).first(program.controls());
    if (program.epigraph()) trial.back() = program.objective_level(x);
    if (!program.all_values(x, program.epigraph() ? trial.back() : 0.0, values)) {
      fraction *= 0.5;
      from = z;
      continue;
    }
    bool violated = false;
    for (const double v : values) violated |= v > kTolerance;
    program.screen(values, violated);
    if (violated) {
      // Only linear rows broken: they join and the round is solved again in the same region
      // (a few times at most), from this result (it is off by those rows alone, so SLSQP's
      // restart costs a few evaluations, not the round's again); a nonlinear row broken: the
      // region halves and the round starts again from its start.
      if (!program.nonlinear_violation(values, kTolerance) && linear_retries < kLinearRetries) {
        ++linear_retries;
        --round;
        from = trial;
        continue;
      }
      fraction *= 0.5;
      if (fraction < 1e-4) break;
      from = z;
      continue;
    }
    linear_retries = 0;
    // Every row holds at the samples, but the path overshoots an axis speed or acceleration
    // limit between them (the ordinary evaluation's status; a sample over it would have broken
    // its row): those rows move twice as far inside and the round is solved again from this
    // result (a few times at most per solve).
    const OnlineMetrics at_trial = problem.metrics(x);
    if (margin_retries < kMarginRetries) {
      const AxisStatus st = at_trial.axis_status;
      if (st == AxisStatus::speed || st == AxisStatus::acceleration) {
        ++margin_retries;
        program.widen_axis_margins(st == AxisStatus::speed ? Quantity::speed : Quantity::accel);
        --round;
        from = trial;
        continue;
      }
    }
    // The best point the ordinary evaluation judged feasible may beat SLSQP's own (whose
    // feasibility test is stricter by the rows' margins): the next round starts from it.
    if (out.feasible && best < std::numeric_limits<double>::infinity()) {
      const double vr = cost_value(at_trial, cost);
      if (!(vr <= best)) {
        std::copy(out.x.begin(), out.x.end(), trial.begin());
        if (program.epigraph()) trial.back() = program.objective_level(std::span<const double>(trial).first(program.controls()));
        if (!program.all_values(std::span<const double>(trial).first(program.controls()), program.epigraph() ? trial.back() : 0.0, values))
          break;
        program.screen(values);
      }
    }
    const double new_level = program.epigraph() ? trial.back() : cost_value(problem.metrics(std::span<const double>(trial).first(program.controls())), cost) / scale;
    z = trial;
    from = z;
    const bool small = !(new_level < level * (1.0 - settings.round_gain));
    level = new_level;
    stalled = small ? stalled + 1 : 0;
    if (stalled >= 2) break;
    fraction = std::min(settings.trust, 2.0 * fraction);
  }
  out.cost = best;
  out.improved = best < start;
  out.value_evaluations = visited;
  return out;
}

bool online_cost_gradient(const OnlineProblem& problem, OnlineCost cost, std::span<const double> x, double& value,
                          std::span<double> gradient) {
  OnlineNlpSettings settings;
  // Energy and RMS are sums over every sample: no rows (the peaks find theirs among the rows).
  const bool rows = cost != OnlineCost::energy && cost != OnlineCost::rms_torque;
  const OnlineProgram program(problem, cost, settings, 1.0, x, rows);
  return program.cost_gradient(x, value, gradient);
}

double BandedJacobian::operator()(std::size_t r, std::size_t c) const {
  const std::size_t v = c / knots, j = c % knots, f = static_cast<std::size_t>(first[r]);
  return j >= f && j < f + kBand ? values[(r * axes + v) * kBand + (j - f)] : 0.0;
}

std::vector<double> BandedJacobian::dense() const {
  std::vector<double> out(rows * columns, 0.0);
  for (std::size_t r = 0; r < rows; ++r)
    for (std::size_t v = 0; v < axes; ++v)
      for (std::size_t j = 0; j < kBand; ++j) {
        const std::size_t c = v * knots + static_cast<std::size_t>(first[r]) + j;
        if (c < (v + 1) * knots) out[r * columns + c] = values[(r * axes + v) * kBand + j];
      }
  return out;
}

bool online_torque_jacobian(const OnlineProblem& problem, std::span<const double> x, std::vector<double>& tau,
                            BandedJacobian& jacobian) {
  OnlineNlpSettings settings;
  const OnlineProgram program(problem, OnlineCost::peak_torque, settings, 1.0, x, false);
  return program.torque_jacobian(x, tau, jacobian);
}

}  // namespace pkmx::opt
