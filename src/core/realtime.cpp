#include "core/realtime.hpp"

#include <cmath>

namespace pkmx::rt {

const char* to_string(Status status) noexcept {
  switch (status) {
    case Status::ok: return "ok";
    case Status::unreachable: return "unreachable";
    case Status::type1_singular: return "type1_singular";
    case Status::type2_singular: return "type2_singular";
    case Status::invalid_input: return "invalid_input";
    case Status::not_prepared: return "not_prepared";
    case Status::invalid_design: return "invalid_design";
  }
  return "unknown";
}

namespace {

bool finite(const Vec3& v) noexcept { return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z()); }
bool finite(const Vec2& v) noexcept { return std::isfinite(v.x()) && std::isfinite(v.y()); }
bool non_negative(double x) noexcept { return std::isfinite(x) && x >= 0.0; }
bool positive(double x) noexcept { return std::isfinite(x) && x > 0.0; }

bool valid_link(const LinkInertia& link) noexcept {
  return non_negative(link.mass) && std::isfinite(link.com) && non_negative(link.inertia);
}

bool valid_design(const Design& d) noexcept {
  for (const Leg& leg : d.legs) {
    if (!finite(leg.base0) || !finite(leg.rail) || !finite(leg.platform_joint)) return false;
    if (std::abs(leg.rail.norm() - 1.0) > 1e-9) return false;
    if (!std::isfinite(leg.offset) || !non_negative(leg.stroke)) return false;
    if (!positive(leg.crank_length) || !positive(leg.coupler_length)) return false;
    if (!valid_link(leg.crank) || !valid_link(leg.coupler)) return false;
    if (!non_negative(leg.rotor_inertia) || !non_negative(leg.carriage_mass)) return false;
  }
  return non_negative(d.platform.mass) && non_negative(d.platform.inertia) && finite(d.gravity) &&
         positive(d.characteristic_length);
}

/// The Result of an evaluation: evaluate_pose's numbers copied, nothing recomputed.
Result result_of(const PoseEvaluation& ev) noexcept {
  Result r;
  r.status = static_cast<Status>(ev.status);
  if (ev.status == PoseStatus::unreachable) return r;
  r.theta = ev.ik.theta();
  r.margins = {ev.jac.type1_margin, ev.jac.type2_margin, ev.jac.det_Jp};
  if (ev.status == PoseStatus::ok) {
    r.tau = ev.tau;
    r.force = ev.force;
  }
  return r;
}

Result with_status(Status status) noexcept {
  Result r;
  r.status = status;
  return r;
}

}  // namespace

Status prepare(const Design& design, WorkingMode mode, PreparedDesign& out) noexcept {
  out.evaluator_.reset();
  if (!valid_design(design) || mode.bits > 7) return Status::invalid_design;
  out.evaluator_.emplace(design);
  out.mode_ = mode;
  // The first evaluation resolves Highway's dispatch (an atomic store) outside the loop.
  const Pose centre(0.0, 0.0, 0.0);
  volatile double sink = out.evaluator_->evaluate(centre, Vec3::Zero(), Vec3::Zero(), mode).tau.x();
  (void)sink;
  return Status::ok;
}

Result inverse_dynamics(const PreparedDesign& prepared, const Pose& p, const Vec3& pdot,
                        const Vec3& pddot) noexcept {
  if (!prepared.evaluator_) return with_status(Status::not_prepared);
  if (!finite(p) || !finite(pdot) || !finite(pddot)) return with_status(Status::invalid_input);
  return result_of(prepared.evaluator_->evaluate(p, pdot, pddot, prepared.mode_));
}

Result inverse_dynamics(const PreparedDesign& prepared, const Pose& p, const Vec3& pdot, const Vec3& pddot,
                        const AxisState& axes) noexcept {
  if (!prepared.evaluator_) return with_status(Status::not_prepared);
  if (!finite(p) || !finite(pdot) || !finite(pddot) || !finite(axes.s) || !finite(axes.s_dot) ||
      !finite(axes.s_ddot)) {
    return with_status(Status::invalid_input);
  }
  Design moved = prepared.evaluator_->design();  // plain data on the stack: no allocation
  for (int i = 0; i < 3; ++i) moved.legs[static_cast<std::size_t>(i)].offset = axes.s(i);
  const AxisMotion motion{axes.s_dot, axes.s_ddot};
  return result_of(evaluate_pose(moved, p, pdot, pddot, prepared.mode_, false, &motion));
}

}  // namespace pkmx::rt
