// World::step, in the order of DESIGN §7. Each phase is one parallel loop over bodies, timed as a
// whole, so StepProfile columns are wall times of phases (the paper's Table 1 columns).
#include "toonfem/world/world.hpp"

#include "solve/global_rotation_system.hpp"
#include "world/energy_monitor.hpp"
#include "toonfem/control/body_control.hpp"
#include "toonfem/control/deformation_control.hpp"
#include "world/phase_timer.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

namespace toonfem {

const char* to_string(StepCode code) {
  switch (code) {
    case StepCode::ok: return "ok";
    case StepCode::not_converged: return "not_converged";
    case StepCode::non_finite: return "non_finite";
    case StepCode::out_of_bounds: return "out_of_bounds";
    case StepCode::solver_failed: return "solver_failed";
    case StepCode::energy_growth: return "energy_growth";
  }
  return "?";
}

Status validate(const WorldSettings& s) {
  if (!(s.time_step > 0) || !std::isfinite(s.time_step))
    return Error{"time step must be a positive number of seconds", "", 0, "time_step"};
  if (!s.gravity.allFinite()) return Error{"gravity must be finite", "", 0, "gravity"};
  if (!(s.max_coordinate > 0) || !std::isfinite(s.max_coordinate))
    return Error{"must be a positive distance in m", "", 0, "max_coordinate"};
  if (!(s.max_speed > 0) || !std::isfinite(s.max_speed)) return Error{"must be a positive speed in m/s", "", 0, "max_speed"};
  if (auto st = validate(s.body_contact); !st) return st.take_error().at_field("body_contact");
  if (auto st = validate(s.sphere_tree); !st) return st.take_error().at_field("sphere_tree");
  return Ok{};
}

StepProfile& StepProfile::operator+=(const StepProfile& o) {
  external_ms += o.external_ms;
  control_ms += o.control_ms;
  rotations_ms += o.rotations_ms;
  forces_ms += o.forces_ms;
  solve_ms += o.solve_ms;
  collision_ms += o.collision_ms;
  refit_ms += o.refit_ms;
  broad_ms += o.broad_ms;
  narrow_ms += o.narrow_ms;
  response_ms += o.response_ms;
  integrate_ms += o.integrate_ms;
  factor_ms += o.factor_ms;
  total_ms += o.total_ms;
  iterations += o.iterations;
  direct_solves += o.direct_solves;
  unconverged_solves += o.unconverged_solves;
  factorizations += o.factorizations;
  worst_residual = std::max(worst_residual, o.worst_residual);
  return *this;
}

StepProfile StepProfile::scaled(double f) const {
  StepProfile p = *this;
  for (double* v : {&p.external_ms, &p.control_ms, &p.factor_ms, &p.rotations_ms, &p.forces_ms, &p.solve_ms, &p.collision_ms,
                    &p.refit_ms, &p.broad_ms, &p.narrow_ms, &p.response_ms, &p.integrate_ms, &p.total_ms})
    *v *= f;
  p.iterations = std::lround(p.iterations * f);
  return p;
}

World::World(WorldSettings settings, std::unique_ptr<Executor> executor)
    : settings_(settings), executor_(executor ? std::move(executor) : make_serial_executor()), contact_(settings.body_contact) {}

Body& World::add_body(std::string name, std::shared_ptr<const RestModel> rest, const SolverSettings& solver) {
  bodies_.push_back(std::make_unique<Body>(std::move(name), std::move(rest), solver));
  scratch_.emplace_back();
  contact_.add_body(*bodies_.back(), settings_.sphere_tree);
  return *bodies_.back();
}

StepStatus World::step() {
  const Real h = settings_.time_step;
  const Vec3 g = settings_.gravity;
  const Index nb = num_bodies();
  StepProfile prof;
  solves_.assign(nb, SolveReport{});
  failures_.assign(nb, std::string());
  const auto t0 = std::chrono::steady_clock::now();
  contact_.begin_step(obstacles_, time_, h, steps_, executor_.get());

  {  // 1. external forces: gravity and user forces
    PhaseTimer timer(prof.external_ms);
    executor_->parallel_for(nb, [&](Index b) {
      Body& body = *bodies_[b];
      Scratch& s = scratch_[b];
      s.x_prev = body.x;
      s.v_prev = body.v;
      s.f_ext = body.user_force;
      for (Index i = 0; i < body.num_nodes(); ++i) node(s.f_ext, i) += body.rest().mass[i] * g;
      // A drag: its implicit spring as the grabbed node's velocity in every solve of the step.
      body.solver().set_prescribed_velocities(drag_constraints(body, h));
    });
  }
  {  // 2. control: the squash-and-stretch controller sets the control strain of bodies that have
     //    settings (others keep the user's); the control forces follow the rotations, after phase 3
    PhaseTimer timer(prof.control_ms);
    executor_->parallel_for(nb, [&](Index b) {
      Body& body = *bodies_[b];
      Scratch& s = scratch_[b];
      s.f_control.setZero(body.x.size());
      s.f_momentum.setZero(body.x.size());
      update_body_control(*this, b, s.f_momentum);  // squash, anticipation, stretch, follow-through, goals
    });
  }
  {  // 3a. factorisations: each solver gets the factor for this (h, fixed set), built by the
     //     first body of its rest model that needs it (usually only at the first step)
    PhaseTimer timer(prof.factor_ms);
    configured_.resize(bodies_.size(), nullptr);
    executor_->parallel_for(nb, [&](Index b) {
      Body& body = *bodies_[b];
      configure_solver(b);
      if (auto st = body.solver().prepare(h, body.fixed); !st) failures_[b] = st.error().reason;
      contact_.body_step(b).skip = !failures_[b].empty();
    });
  }
  {  // 3. rotations (split: the start of its step at x(n), v(n))
    PhaseTimer timer(prof.rotations_ms);
    executor_->parallel_for(nb, [&](Index b) {
      if (!failures_[b].empty()) return;
      bodies_[b]->solver().update_rotations(bodies_[b]->x, bodies_[b]->v);
    });
  }
  {  // 2 (cont.). control forces (15)(16) with this step's rotations, the same the elastic forces
     //    use: with last step's, a rotating body's control forces lag its elastic forces by ω h,
     //    which pumps energy into strongly controlled bodies. Net force zero; net torque removed
     //    on free bodies (momentum correction). The split solver fits the control strain in its
     //    local step instead (the target R (I + ε_c)).
    PhaseTimer timer(prof.control_ms);
    executor_->parallel_for(nb, [&](Index b) {
      Body& body = *bodies_[b];
      if (body.solver().handles_control()) {
        body.solver().set_control_strain(&body.control_strain);
        return;
      }
      if (body.control_strain.empty() || !failures_[b].empty()) return;
      VecX& fc = scratch_[b].f_control;
      add_control_forces(body.rest(), body.solver(), body.control_strain, fc);
      if (!body.has_pinned_nodes()) remove_net_torque(body.rest().mass, body.x, fc);
    });
  }
  {  // 4. internal forces and rotated stiffness
    PhaseTimer timer(prof.forces_ms);
    executor_->parallel_for(nb, [&](Index b) {
      if (failures_[b].empty()) bodies_[b]->solver().internal_forces(bodies_[b]->x, scratch_[b].f_in);
      else scratch_[b].f_in.setZero(bodies_[b]->x.size());
    });
  }
  {  // 5. implicit solve: (M + hD + h²K) v(n+1) = M v(n) + h (f_in + f_ext + f_c)      (5)(6)
    PhaseTimer timer(prof.solve_ms);
    executor_->parallel_for(nb, [&](Index b) {
      Body& body = *bodies_[b];
      Scratch& s = scratch_[b];
      ContactBodyStep& c = contact_.body_step(b);
      c.rhs = h * (s.f_in + s.f_ext + s.f_control + s.f_momentum);
      for (Index i = 0; i < body.num_nodes(); ++i) node(c.rhs, i) += body.rest().mass[i] * node(body.v, i);
      // Warm start: v(n) plus the external impulse, exact for uniform fields such as gravity.
      c.v_new = body.v;
      for (Index i = 0; i < body.num_nodes(); ++i) node(c.v_new, i) += (h / body.rest().mass[i]) * node(s.f_ext, i);
      // Solved under the contacts this warm start predicts (and last step's body contact impulses).
      contact_.first_solve(b);
      // A controlled body is prestressed, and the linearised step's h²K, which annihilates spins
      // of the rotated rest shape but not of the deformed one, spins a free controlled body up
      // (a stretched ball in flight gained angular momentum without bound). Momentum correction:
      // only external forces change its angular momentum (control forces' torque is removed).
      const bool controlled = std::any_of(body.control_strain.begin(), body.control_strain.end(),
                                          [](const Vec6& xi) { return !xi.isZero(0); });
      if (controlled && !contact_.touches_obstacle(b) && !body.has_pinned_nodes())
        detail::keep_angular_momentum_of_external_forces(body.rest().mass, body.rest().material.mass_damping, h, body.x,
                                                         s.f_in, c.rhs, c.v_new);
    });
  }
  {  // 6. collision over the step: obstacle contacts become constraints of a re-solve (per body),
     //    then contacts between bodies get momentum-conserving impulses, then the events
    PhaseTimer timer(prof.collision_ms);
    contact_.solve();
  }
  StepStatus status;
  {  // 7. integrate positions; a non-finite body is restored and reported
    PhaseTimer timer(prof.integrate_ms);
    executor_->parallel_for(nb, [&](Index b) {
      Body& body = *bodies_[b];
      const ContactBodyStep& c = contact_.body_step(b);
      body.x += h * c.v_new;
      body.v = c.v_keep;
    });
    for (Index b = 0; b < nb; ++b) {
      Body& body = *bodies_[b];
      const SolveReport& r = solves_[b] = contact_.body_step(b).report;
      const std::string bad = !failures_[b].empty() ? failures_[b] : state_problem(body);
      if (!bad.empty()) {
        body.x = scratch_[b].x_prev;
        body.v = scratch_[b].v_prev;
        if (!status.failed()) {
          const StepCode code = !failures_[b].empty() ? StepCode::solver_failed
                                : body.finite()        ? StepCode::out_of_bounds
                                                       : StepCode::non_finite;
          status = {code, b, "body '" + body.name() + "' " + bad + "; its state was restored"};
        }
      } else if (!r.converged && status.ok()) {
        status = {StepCode::not_converged, b,
                  "body '" + body.name() + "': the solver stopped at relative residual " + std::to_string(r.relative_residual) +
                      " (no direct fallback for it)"};
      }
      prof.iterations += r.iterations;
      prof.worst_residual = std::max(prof.worst_residual, r.relative_residual);
      prof.direct_solves += r.direct ? 1 : 0;
      prof.unconverged_solves += r.converged ? 0 : 1;
      prof.factorizations += r.factorizations;
      prof.factor_ms += r.factor_ms;  // direct fallbacks: timed as factor, not as solve
      prof.solve_ms -= std::min(prof.solve_ms, r.factor_ms);
    }
  }
  {  // 6 (cont.). sphere trees refit to the new positions, for queries and the next step
    PhaseTimer timer(prof.collision_ms);
    contact_.refit();
  }
  prof.refit_ms = contact_.times().refit_ms;
  prof.broad_ms = contact_.times().broad_ms;
  prof.narrow_ms = contact_.times().narrow_ms;
  prof.response_ms = contact_.times().response_ms;
  prof.total_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  profile_ = prof;
  time_ += h;
  ++steps_;
  // Energy that grew without a source is reported (the step is kept).
  if (!energy_monitor_) energy_monitor_ = std::make_shared<EnergyMonitor>();
  if (status.ok())
    if (auto grew = energy_monitor_->observe(*this)) status = *grew;
  return status;
}

void World::configure_solver(Index b) {
  DeformableSolver& solver = bodies_[b]->solver();
  if (configured_[b] == &solver) return;
  solver.set_executor(executor_.get());
  if (settings_.factor_progress) solver.set_factor_progress(settings_.factor_progress, "body '" + bodies_[b]->name() + "'");
  configured_[b] = &solver;
}

std::string World::state_problem(const Body& body) const {
  if (!body.finite()) return "became non-finite";
  const auto bounds = body.bounds();
  if (bounds.min().cwiseAbs().maxCoeff() > settings_.max_coordinate || bounds.max().cwiseAbs().maxCoeff() > settings_.max_coordinate)
    return "left the world bounds (|coordinate| > " + std::to_string(settings_.max_coordinate) + " m)";
  Real vmax = 0;
  for (Index i = 0; i < body.num_nodes(); ++i) vmax = std::max(vmax, Vec3(node(body.v, i)).squaredNorm());
  if (std::sqrt(vmax) > settings_.max_speed)
    return "moved faster than the world's speed bound (" + std::to_string(settings_.max_speed) + " m/s)";
  return {};
}

Real World::penetration(Index i) const {
  const Body& body = *bodies_[i];
  Real depth = 0;
  for (const Obstacle& o : obstacles_) depth = std::max(depth, obstacle_penetration(o, time_, body.x));
  const SphereTree& tree = contact_.tree(i);
  if (tree.empty()) return depth;
  const std::vector<Index>& surface = tree.vertices();
  const Sphere& ri = tree.root();
  for (Index j = 0; j < num_bodies(); ++j) {
    const SphereTree& other = contact_.tree(j);
    if (j == i || other.empty() || !other.closed()) continue;
    const Sphere& rj = other.root();
    if ((ri.center - rj.center).norm() > ri.radius + rj.radius) continue;
    for (Index v : surface) {
      const Vec3 p = node(body.x, v);
      if ((p - rj.center).norm() > rj.radius) continue;
      const Real sd = other.signed_distance(bodies_[j]->x, p, 2 * rj.radius);
      depth = std::max(depth, -sd);
    }
  }
  return depth;
}

Real World::total_energy() const {
  Real e = 0;
  for (const auto& b : bodies_) e += b->kinetic_energy() + b->elastic_energy() + b->gravity_potential(settings_.gravity);
  return e;
}

}  // namespace toonfem
