// World::step, in the order of DESIGN §7. Each phase is one parallel loop over bodies, timed as a
// whole, so StepProfile columns are wall times of phases (the paper's Table 1 columns).
#include "toonfem/world/world.hpp"

#include "solve/global_rotation_system.hpp"
#include "toonfem/control/deformation_control.hpp"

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
  {  // 2. control: the squash-and-stretch controller sets the control strain of bodies that have
     //    settings (others keep the user's); the control forces follow the rotations, after phase 3
    PhaseTimer timer(prof.control_ms);
    executor_->parallel_for(nb, [&](Index b) {
      Body& body = *bodies_[b];
      Scratch& s = scratch_[b];
      s.f_control.setZero(body.x.size());
      s.f_momentum.setZero(body.x.size());
      if (!body.squash_stretch) return;
      // Last step's contacts of this body are the squash's trigger; squash overrides stretch.
      std::vector<ContactEvent> mine;
      for (const ContactEvent& ev : contacts_)
        if (ev.body == b) mine.push_back(ev);
      if (update_squash(*body.squash_stretch, body.squash_timing, h, mine, body, body.squash_state, s.f_momentum))
        body.stretch_state.initialised = false;  // the stretch starts afresh from the outgoing velocity
      else
        update_stretch(*body.squash_stretch, h, body, body.stretch_state);
    });
  }
  {  // 3. rotations
    PhaseTimer timer(prof.rotations_ms);
    executor_->parallel_for(nb, [&](Index b) {
      Body& body = *bodies_[b];
      body.solver().prepare(h, body.fixed);
      body.solver().update_rotations(body.x);
    });
  }
  {  // 2 (cont.). control forces (15)(16) with this step's rotations, the same the elastic forces
     //    use: with last step's, a rotating body's control forces lag its elastic forces by ω h,
     //    which pumps energy into strongly controlled bodies. Net force zero; net torque removed
     //    on free bodies (momentum correction).
    PhaseTimer timer(prof.control_ms);
    executor_->parallel_for(nb, [&](Index b) {
      Body& body = *bodies_[b];
      if (body.control_strain.empty()) return;
      VecX& fc = scratch_[b].f_control;
      add_control_forces(body.rest(), body.solver(), body.control_strain, fc);
      if (!body.has_pinned_nodes()) remove_net_torque(body.rest().mass, body.x, fc);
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
      s.rhs = h * (s.f_in + s.f_ext + s.f_control + s.f_momentum);
      for (Index i = 0; i < body.num_nodes(); ++i) node(s.rhs, i) += body.rest().mass[i] * node(body.v, i);
      // Warm start: v(n) plus the external impulse, exact for uniform fields such as gravity.
      s.v_new = body.v;
      for (Index i = 0; i < body.num_nodes(); ++i) node(s.v_new, i) += (h / body.rest().mass[i]) * node(s.f_ext, i);
      // Contacts predicted from the warm start enter this solve, so that usually one solve is all a
      // step needs; phase 6 corrects the set.
      find_contacts(b, h);
      solves_[b] = body.solver().solve(s.rhs, s.v_new, contact_constraints(b));
      // A controlled body is prestressed, and the linearised step's h²K, which annihilates spins
      // of the rotated rest shape but not of the deformed one, spins a free controlled body up
      // (a stretched ball in flight gained angular momentum without bound). Momentum correction:
      // only external forces change its angular momentum (control forces' torque is removed).
      const bool controlled = std::any_of(body.control_strain.begin(), body.control_strain.end(),
                                          [](const Vec6& xi) { return !xi.isZero(0); });
      if (controlled && s.hits.empty() && !body.has_pinned_nodes())
        detail::keep_angular_momentum_of_external_forces(body.rest().mass, body.rest().material.mass_damping, h, body.x,
                                                         s.f_in, s.rhs, s.v_new);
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

void World::find_contacts(Index b, Real h) {
  Body& body = *bodies_[b];
  Scratch& s = scratch_[b];
  // Last step's contacts that still touch (within a contact skin) start the set too: a resting
  // body then keeps one stable set and needs a single solve per step.
  std::vector<Scratch::Hit> previous;
  previous.swap(s.hits);
  s.slot.assign(body.num_nodes(), -1);
  s.released.assign(body.num_nodes(), 0);
  constexpr Real kSkin = 1e-4;  // m
  for (const Scratch::Hit& old : previous) {
    const GroundPlane& plane = planes_[old.plane];
    const Index i = old.contact.node;
    const Real height = plane.normal.dot(node(body.x, i)) - plane.offset;
    if (height > kSkin || body.fixed[i]) continue;
    const Real vn = plane.normal.dot(node(s.v_new, i));
    s.slot[i] = static_cast<Index>(s.hits.size());
    s.hits.push_back({PlaneContact{i, std::max<Real>(0, -(height + h * vn)), -vn, -height / h}, old.plane});
  }
  add_new_contacts(b, h);
}

bool World::add_new_contacts(Index b, Real h) {
  Body& body = *bodies_[b];
  Scratch& s = scratch_[b];
  bool added = false;
  // One constraint per node: the deepest plane it is predicted to cross.
  for (Index p = 0; p < static_cast<Index>(planes_.size()); ++p)
    for (const PlaneContact& c : find_plane_contacts(planes_[p], body.x, s.v_new, h)) {
      if (body.fixed[c.node] || s.released[c.node]) continue;
      Index& k = s.slot[c.node];
      if (k < 0) {
        k = static_cast<Index>(s.hits.size());
        s.hits.push_back({c, p});
        added = true;
      } else if (c.depth > s.hits[k].contact.depth && s.hits[k].plane != p) {
        s.hits[k] = {c, p};
      }
    }
  return added;
}

VelocityConstraints World::contact_constraints(Index b) const {
  const Scratch& s = scratch_[b];
  VelocityConstraints c{bodies_[b]->fixed, {}};
  for (const Scratch::Hit& hit : s.hits) c.normals.push_back({hit.contact.node, planes_[hit.plane].normal, hit.contact.landing});
  return c;
}

void World::respond_to_contacts(Index b, Real h) {
  Body& body = *bodies_[b];
  Scratch& s = scratch_[b];
  s.contacts.clear();
  auto& hits = s.hits;
  auto& slot = s.slot;
  std::vector<Real> impulse;
  VecX Gv;
  // Active set: a contact whose normal impulse pulls (adhesion) is released and not taken back
  // within the step, which rules out cycling; every node the new solution drives into a plane is
  // added; solve again while the set changes (a few passes at most).
  bool need_solve = add_new_contacts(b, h);
  constexpr int kPasses = 4;
  for (int pass = 0; pass < kPasses; ++pass) {
    if (need_solve) {
      const SolveReport r = body.solver().solve(s.rhs, s.v_new, contact_constraints(b));
      solves_[b].iterations += r.iterations;
      solves_[b].converged = solves_[b].converged && r.converged;
      solves_[b].relative_residual = std::max(solves_[b].relative_residual, r.relative_residual);
      need_solve = false;
      if (pass < kPasses - 1 && add_new_contacts(b, h)) {
        need_solve = true;
        continue;
      }
    }
    if (hits.empty()) break;
    body.solver().apply_system(s.v_new, Gv);
    impulse.assign(hits.size(), 0);
    std::size_t kept = 0;
    for (std::size_t k = 0; k < hits.size(); ++k) {
      const Index i = hits[k].contact.node;
      // G v = rhs + λ n on a constrained node: λ is the normal impulse the plane applies (> 0 pushes).
      const Real lambda = planes_[hits[k].plane].normal.dot(Vec3(node(Gv, i) - node(s.rhs, i)));
      if (lambda < 0 && pass < kPasses - 1) {
        slot[i] = -1;
        s.released[i] = 1;
        continue;
      }
      hits[kept] = hits[k];
      impulse[kept] = lambda;
      slot[i] = static_cast<Index>(kept);
      ++kept;
    }
    need_solve = kept < hits.size();
    hits.resize(kept);
    impulse.resize(kept);
    if (!need_solve) break;
  }
  impulse.resize(hits.size(), 0);
  // Whatever the passes left crossing a plane lands on it (position correction, no bounce).
  for (Index p = 0; p < static_cast<Index>(planes_.size()); ++p)
    for (const PlaneContact& c : find_plane_contacts(planes_[p], body.x, s.v_new, h))
      if (!body.fixed[c.node] && (slot[c.node] < 0 || s.released[c.node])) {
        node(s.v_new, c.node) += (c.landing + c.approach) * planes_[p].normal;
        slot[c.node] = static_cast<Index>(hits.size());
        hits.push_back({c, p});
        impulse.push_back(0);
      }
  s.v_keep = s.v_new;
  std::vector<ContactEvent> events(planes_.size());
  for (std::size_t k = 0; k < hits.size(); ++k) {
    const GroundPlane& plane = planes_[hits[k].plane];
    const Index i = hits[k].contact.node;
    const Vec3 n = plane.normal;
    const Real m = body.rest().mass[i];
    const Vec3 vi = node(s.v_new, i);
    const Real vn = n.dot(vi);
    Vec3 vt = vi - vn * n;
    const Real vt_norm = vt.norm();
    const Real friction_dv = plane.friction * std::max<Real>(impulse[k], 0) / m;  // Coulomb: |Δvt| ≤ μ λ / m
    vt = (vt_norm <= friction_dv) ? Vec3::Zero() : Vec3(vt * (1 - friction_dv / vt_norm));
    node(s.v_new, i) = vt + vn * n;
    const Real approach = hits[k].contact.approach;
    node(s.v_keep, i) = vt + (approach > 0 ? plane.restitution * approach : 0.0) * n;
    ContactEvent& ev = events[hits[k].plane];
    ev.point += node(body.x, i);
    ev.approach_speed = std::max(ev.approach_speed, approach);
    ev.impulse += std::max<Real>(impulse[k], 0);
    ev.max_penetration = std::max(ev.max_penetration, hits[k].contact.depth);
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
