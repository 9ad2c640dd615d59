// World::step, in the order of DESIGN §7. Each phase is one parallel loop over bodies, timed as a
// whole, so StepProfile columns are wall times of phases (the paper's Table 1 columns).
#include "toonfem/world/world.hpp"

#include <chrono>
#include <cmath>

namespace toonfem {
namespace {

class PhaseTimer {
 public:
  explicit PhaseTimer(double& out) : out_(out), start_(std::chrono::steady_clock::now()) {}
  ~PhaseTimer() {
    out_ += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start_).count();
  }

 private:
  double& out_;
  std::chrono::steady_clock::time_point start_;
};

}  // namespace

Status validate(const WorldSettings& s) {
  if (!(s.time_step > 0) || !std::isfinite(s.time_step))
    return Error{"time step must be a positive number of seconds", "", 0, "time_step"};
  if (!s.gravity.allFinite()) return Error{"gravity must be finite", "", 0, "gravity"};
  return Ok{};
}

StepProfile& StepProfile::operator+=(const StepProfile& o) {
  external_ms += o.external_ms;
  control_ms += o.control_ms;
  rotations_ms += o.rotations_ms;
  forces_ms += o.forces_ms;
  solve_ms += o.solve_ms;
  collision_ms += o.collision_ms;
  integrate_ms += o.integrate_ms;
  total_ms += o.total_ms;
  iterations += o.iterations;
  worst_residual = std::max(worst_residual, o.worst_residual);
  return *this;
}

StepProfile StepProfile::scaled(double f) const {
  StepProfile p = *this;
  for (double* v : {&p.external_ms, &p.control_ms, &p.rotations_ms, &p.forces_ms, &p.solve_ms,
                    &p.collision_ms, &p.integrate_ms, &p.total_ms})
    *v *= f;
  p.iterations = std::lround(p.iterations * f);
  return p;
}

World::World(WorldSettings settings, std::unique_ptr<Executor> executor)
    : settings_(settings), executor_(executor ? std::move(executor) : make_serial_executor()) {}

Body& World::add_body(std::string name, std::shared_ptr<const RestModel> rest, const SolverSettings& solver) {
  bodies_.push_back(std::make_unique<Body>(std::move(name), std::move(rest), solver));
  scratch_.emplace_back();
  return *bodies_.back();
}

StepStatus World::step() {
  const Real h = settings_.time_step;
  const Vec3 g = settings_.gravity;
  const Index nb = num_bodies();
  StepProfile prof;
  solves_.assign(nb, SolveReport{});
  const auto t0 = std::chrono::steady_clock::now();

  {  // 1. external forces: gravity and user forces
    PhaseTimer timer(prof.external_ms);
    executor_->parallel_for(nb, [&](Index b) {
      Body& body = *bodies_[b];
      Scratch& s = scratch_[b];
      s.x_prev = body.x;
      s.v_prev = body.v;
      s.f_ext = body.user_force;
      for (Index i = 0; i < body.num_nodes(); ++i) node(s.f_ext, i) += body.rest().mass[i] * g;
    });
  }
  {  // 2. control forces (squash and stretch): none yet, so fc = 0 and the solver is plain FEM
    PhaseTimer timer(prof.control_ms);
    executor_->parallel_for(nb, [&](Index b) { scratch_[b].f_control.setZero(bodies_[b]->x.size()); });
  }
  {  // 3. rotations
    PhaseTimer timer(prof.rotations_ms);
    executor_->parallel_for(nb, [&](Index b) {
      Body& body = *bodies_[b];
      body.solver().prepare(h, body.fixed);
      body.solver().update_rotations(body.x);
    });
  }
  {  // 4. internal forces and rotated stiffness
    PhaseTimer timer(prof.forces_ms);
    executor_->parallel_for(nb, [&](Index b) { bodies_[b]->solver().internal_forces(bodies_[b]->x, scratch_[b].f_in); });
  }
  {  // 5. implicit solve: (M + hD + h²K) v(n+1) = M v(n) + h (f_in + f_ext + f_c)      (5)(6)
    PhaseTimer timer(prof.solve_ms);
    executor_->parallel_for(nb, [&](Index b) {
      Body& body = *bodies_[b];
      Scratch& s = scratch_[b];
      s.rhs = h * (s.f_in + s.f_ext + s.f_control);
      for (Index i = 0; i < body.num_nodes(); ++i) node(s.rhs, i) += body.rest().mass[i] * node(body.v, i);
      s.v_new = body.v;  // warm start
      solves_[b] = body.solver().solve(s.rhs, s.v_new);
    });
  }
  {  // 6. collision at the predicted positions x + h v(n+1)
    PhaseTimer timer(prof.collision_ms);
    executor_->parallel_for(nb, [&](Index b) {
      Body& body = *bodies_[b];
      Scratch& s = scratch_[b];
      s.v_keep = s.v_new;
      s.contacts.clear();
      for (const GroundPlane& plane : planes_) {
        ContactEvent ev;
        if (resolve_plane_contact(plane, body.x, body.rest().mass, h, s.v_new, s.v_keep, ev)) {
          ev.body = b;
          s.contacts.push_back(ev);
        }
      }
    });
    contacts_.clear();
    for (Index b = 0; b < nb; ++b) contacts_.insert(contacts_.end(), scratch_[b].contacts.begin(), scratch_[b].contacts.end());
  }
  StepStatus status;
  {  // 7. integrate positions; a non-finite body is restored and reported
    PhaseTimer timer(prof.integrate_ms);
    executor_->parallel_for(nb, [&](Index b) {
      Body& body = *bodies_[b];
      Scratch& s = scratch_[b];
      body.x += h * s.v_new;
      body.v = s.v_keep;
    });
    for (Index b = 0; b < nb; ++b) {
      Body& body = *bodies_[b];
      if (!body.finite()) {
        body.x = scratch_[b].x_prev;
        body.v = scratch_[b].v_prev;
        if (!status.failed())
          status = {StepCode::non_finite, b, "body '" + body.name() + "' became non-finite; its state was restored"};
      } else if (!solves_[b].converged && status.ok()) {
        status = {StepCode::not_converged, b,
                  "body '" + body.name() + "': solver stopped at relative residual " +
                      std::to_string(solves_[b].relative_residual)};
      }
      prof.iterations += solves_[b].iterations;
      prof.worst_residual = std::max(prof.worst_residual, solves_[b].relative_residual);
    }
  }
  prof.total_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  profile_ = prof;
  time_ += h;
  ++steps_;
  return status;
}

Real World::penetration(Index i) const {
  Real depth = 0;
  for (const GroundPlane& p : planes_) depth = std::max(depth, plane_penetration(p, bodies_[i]->x));
  return depth;
}

Real World::total_energy() const {
  Real e = 0;
  for (const auto& b : bodies_) e += b->kinetic_energy() + b->elastic_energy() + b->gravity_potential(settings_.gravity);
  return e;
}

}  // namespace toonfem
