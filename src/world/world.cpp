// World::step, in the order of DESIGN §7. Each phase is one parallel loop over bodies, timed as a
// whole, so StepProfile columns are wall times of phases (the paper's Table 1 columns).
#include "toonfem/world/world.hpp"

#include <chrono>
#include <algorithm>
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
      // Warm start: v(n) plus the external impulse, exact for uniform fields such as gravity.
      s.v_new = body.v;
      for (Index i = 0; i < body.num_nodes(); ++i) node(s.v_new, i) += (h / body.rest().mass[i]) * node(s.f_ext, i);
      solves_[b] = body.solver().solve(s.rhs, s.v_new, VelocityConstraints{body.fixed, {}});
    });
  }
  {  // 6. collision at the predicted positions x + h v(n+1): contacts become constraints of a re-solve
    PhaseTimer timer(prof.collision_ms);
    executor_->parallel_for(nb, [&](Index b) { respond_to_contacts(b, h); });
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

void World::respond_to_contacts(Index b, Real h) {
  Body& body = *bodies_[b];
  Scratch& s = scratch_[b];
  s.contacts.clear();
  s.v_keep = s.v_new;
  // One constraint per node: the deepest plane it is predicted to cross.
  struct Hit { PlaneContact c; Index plane; };
  std::vector<Hit> hits;
  std::vector<Index> slot(body.num_nodes(), -1);
  for (Index p = 0; p < static_cast<Index>(planes_.size()); ++p)
    for (const PlaneContact& c : find_plane_contacts(planes_[p], body.x, s.v_new, h)) {
      if (body.fixed[c.node]) continue;
      if (slot[c.node] < 0) {
        slot[c.node] = static_cast<Index>(hits.size());
        hits.push_back({c, p});
      } else if (c.depth > hits[slot[c.node]].c.depth) {
        hits[slot[c.node]] = {c, p};
      }
    }
  if (hits.empty()) return;

  VelocityConstraints constraints{body.fixed, {}};
  VecX Gv;
  std::vector<Real> impulse;
  // Active set: re-solve with the contacts as constraints; add every node the new solution drives
  // into a plane; when none is added, release the one contact that pulls hardest (adhesion) and
  // solve again. A released node is not taken back within the step, which rules out cycling;
  // what is left crossing a plane at the end gets the position fallback below.
  std::vector<char> released(body.num_nodes(), 0);
  constexpr int kPasses = 12;
  for (int pass = 0; pass < kPasses; ++pass) {
    constraints.normals.clear();
    for (const Hit& hit : hits) constraints.normals.push_back({hit.c.node, planes_[hit.plane].normal, hit.c.landing});
    const SolveReport r = body.solver().solve(s.rhs, s.v_new, constraints);
    solves_[b].iterations += r.iterations;
    solves_[b].converged = solves_[b].converged && r.converged;
    solves_[b].relative_residual = std::max(solves_[b].relative_residual, r.relative_residual);
    body.solver().apply_system(s.v_new, Gv);
    impulse.assign(hits.size(), 0);
    for (std::size_t k = 0; k < hits.size(); ++k) {
      const Index i = hits[k].c.node;
      // G v = rhs + λ n on a constrained node: λ is the normal impulse the plane applies (> 0 pushes).
      impulse[k] = planes_[hits[k].plane].normal.dot(Vec3(node(Gv, i) - node(s.rhs, i)));
    }
    if (pass == kPasses - 1) break;
    bool added = false;
    for (Index p = 0; p < static_cast<Index>(planes_.size()); ++p)
      for (const PlaneContact& c : find_plane_contacts(planes_[p], body.x, s.v_new, h))
        if (!body.fixed[c.node] && slot[c.node] < 0 && !released[c.node]) {
          slot[c.node] = static_cast<Index>(hits.size());
          hits.push_back({c, p});
          impulse.push_back(0);
          added = true;
        }
    if (added) continue;
    const auto worst = std::min_element(impulse.begin(), impulse.end());
    if (worst == impulse.end() || *worst >= 0) break;
    const std::size_t k = static_cast<std::size_t>(worst - impulse.begin());
    slot[hits[k].c.node] = -1;
    released[hits[k].c.node] = 1;
    hits.erase(hits.begin() + static_cast<std::ptrdiff_t>(k));
    impulse.erase(worst);
    for (std::size_t j = 0; j < hits.size(); ++j) slot[hits[j].c.node] = static_cast<Index>(j);
  }
  // Whatever the passes left crossing a plane lands on it (position correction, no bounce).
  for (Index p = 0; p < static_cast<Index>(planes_.size()); ++p)
    for (const PlaneContact& c : find_plane_contacts(planes_[p], body.x, s.v_new, h))
      if (!body.fixed[c.node] && slot[c.node] < 0) {
        node(s.v_new, c.node) += (c.landing + c.approach) * planes_[p].normal;
        slot[c.node] = static_cast<Index>(hits.size());
        hits.push_back({c, p});
        impulse.push_back(0);
      }
  if (hits.empty()) {
    s.v_keep = s.v_new;
    return;
  }
  s.v_keep = s.v_new;
  std::vector<ContactEvent> events(planes_.size());
  for (std::size_t k = 0; k < hits.size(); ++k) {
    const GroundPlane& plane = planes_[hits[k].plane];
    const Index i = hits[k].c.node;
    const Vec3 n = plane.normal;
    const Real m = body.rest().mass[i];
    const Vec3 vi = node(s.v_new, i);
    const Real vn = n.dot(vi);
    Vec3 vt = vi - vn * n;
    const Real vt_norm = vt.norm();
    const Real friction_dv = plane.friction * std::max<Real>(impulse[k], 0) / m;  // Coulomb: |Δvt| ≤ μ λ / m
    vt = (vt_norm <= friction_dv) ? Vec3::Zero() : Vec3(vt * (1 - friction_dv / vt_norm));
    node(s.v_new, i) = vt + vn * n;
    const Real approach = hits[k].c.approach;
    node(s.v_keep, i) = vt + (approach > 0 ? plane.restitution * approach : 0.0) * n;
    ContactEvent& ev = events[hits[k].plane];
    ev.point += node(body.x, i);
    ev.approach_speed = std::max(ev.approach_speed, approach);
    ev.impulse += std::max<Real>(impulse[k], 0);
    ev.max_penetration = std::max(ev.max_penetration, hits[k].c.depth);
    ++ev.nodes;
  }
  for (std::size_t p = 0; p < planes_.size(); ++p) {
    ContactEvent& ev = events[p];
    if (ev.nodes == 0) continue;
    ev.body = b;
    ev.obstacle = planes_[p].name;
    ev.normal = planes_[p].normal;
    ev.point /= ev.nodes;
    s.contacts.push_back(ev);
  }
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
