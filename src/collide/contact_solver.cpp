// The contact solver (collide/contact_solver.hpp): phase 6 of the step, moved out of World.
#include "toonfem/collide/contact_solver.hpp"

#include <algorithm>
#include <cstdint>
#include <limits>
#include <cmath>
#include <map>
#include <optional>
#include <tuple>

#include <Eigen/Geometry>

#include "math/buckets.hpp"
#include "math/storage.hpp"
#include "toonfem/parallel/executor.hpp"
#include "world/phase_timer.hpp"

namespace toonfem {

void ContactSolver::add_body(Body& body, const SphereTreeSettings& tree_settings) {
  bodies_.push_back(&body);
  scratch_.emplace_back();
  // Bodies sharing a rest model share one tree structure (each refits its own spheres).
  SphereTree tree;
  for (std::size_t i = 0; i + 1 < bodies_.size(); ++i)
    if (bodies_[i]->rest_ptr() == body.rest_ptr() && !trees_[i].empty()) {
      tree = trees_[i];
      break;
    }
  if (tree.empty()) {
    auto built = SphereTree::build(body.rest().X, body.rest().mesh.boundary, tree_settings);
    if (built) tree = std::move(*built);
  }
  if (!tree.empty()) tree.refit(body.x);
  trees_.push_back(std::move(tree));
}

void ContactSolver::begin_step(std::span<const Obstacle> obstacles, Real t, Real h, long step, Executor* executor,
                               std::span<const char> active_flags) {
  obstacles_ = obstacles;
  active_.assign(active_flags.begin(), active_flags.end());
  body_steps_.resize(bodies_.size(), 0);
  h_ = h;
  (void)step;  // stages count each body's own steps (body_steps_): a sub-stepped island takes more
  executor_ = executor;
  times_ = {};
  pose_now_.resize(obstacles_.size());
  pose_next_.resize(obstacles_.size());
  for (std::size_t o = 0; o < obstacles_.size(); ++o) {
    pose_now_[o] = obstacles_[o].pose_at(t);
    pose_next_[o] = obstacles_[o].pose_at(t + h);
  }
  // Each body's contacts of last step that pushed, for its first solve (one pass, not one per body).
  pushed_by_.resize(bodies_.size());
  for (auto& list : pushed_by_) list.clear();
  for (std::size_t k = 0; k < body_contacts_.size(); ++k) {
    const BodyContact& c = body_contacts_[k];
    if (c.impulse <= 0) continue;
    pushed_by_[c.body_a].push_back(static_cast<Index>(k));
    if (c.body_b != c.body_a) pushed_by_[c.body_b].push_back(static_cast<Index>(k));
  }
  for (Index b = 0; b < num_bodies(); ++b) {
    if (!active(b)) continue;
    scratch_[b].report = SolveReport{};
    scratch_[b].skip = false;
    ++body_steps_[b];
  }
}

void ContactSolver::first_solve(Index b) {
  Scratch& s = scratch_[b];
  s.limit_ready = false;
  // Last step's contact impulses from other bodies enter this solve too: a box resting on
  // another is then solved supported, as it will be once this step's contacts are found (phase
  // 6 replaces them by this step's and re-solves; it drops them where the contact ended).
  s.rhs_free = s.rhs;
  s.warm_supported = add_last_contact_impulses(b, s.rhs);
  // Contacts predicted from the warm start enter this solve, so that usually one solve is all a
  // step needs; phase 6 corrects the set.
  find_contacts(b);
  if (!s.skip) resolve_under_contacts(b);
}

void ContactSolver::solve() {
  const Index nb = num_bodies();
  {
    PhaseTimer part(times_.response_ms);
    executor_->parallel_for(nb, [&](Index b) {
      if (active(b)) solve_obstacle_contacts(b);
    });
  }
  collide_active_bodies();
  PhaseTimer part(times_.response_ms);
  collect_events();
}

void ContactSolver::refit_all() {
  for (Index b = 0; b < num_bodies(); ++b)
    if (!trees_[b].empty()) refit_tree(b);
}

void ContactSolver::refit_tree(Index b) {
  trees_[b].refit(bodies_[b]->x);  // (which returns at once where the surface has not moved since)
}

void ContactSolver::refit() {
  PhaseTimer part(times_.refit_ms);
  executor_->parallel_for(num_bodies(), [&](Index b) {
    if (!trees_[b].empty() && active(b)) refit_tree(b);
  });
}

namespace {

constexpr Real kSkin = 1e-4;  // m: contacts this close persist
// The narrow phase's pairs are searched in fixed chunks, each writing its own list (in pair order:
// their concatenation does not depend on the thread count). A list per pair, with room for a
// typical pair, held 8.8 MB in a 1000-ball pile; a chunk's count varies less than a pair's.
constexpr Index kPairGrain = 8;
constexpr std::size_t kChunkContactsReserved = 32;  // node-level contacts a chunk's list has room for at first

/// Sizes a per-step pool to n, growing it by an eighth beyond what is asked when it must grow, its
/// old storage released first (a pool's contents do not carry over from step to step).
template <class T>
void grow_pool(std::vector<T>& pool, std::size_t n) {
  if (n > pool.capacity()) {
    std::vector<T>().swap(pool);
    pool.reserve(n + n / 8);
  }
  pool.resize(n);
}

}  // namespace

std::optional<ObstacleContact> ContactSolver::node_contact(Index b, Index o, Index i, Real skin) const {
  auto c = obstacle_contact(obstacles_[o], pose_now_[o], pose_next_[o], node(bodies_[b]->x, i), node(scratch_[b].v_new, i), h_, skin);
  if (!c) return c;
  c->node = i;
  // A node that starts the step inside the obstacle leaves it at a bounded speed, as penetrated
  // nodes between bodies do (a body started deep in the ground is not shot out).
  const Real surface = c->normal.dot(c->surface_velocity);
  c->landing = surface + std::min(c->landing - surface, settings_.max_separation_speed);
  return c;
}

namespace {

Real max_node_speed(const VecX& v) {
  Real v2 = 0;
  for (Index i = 0; i < v.size() / 3; ++i) v2 = std::max(v2, Vec3(node(v, i)).squaredNorm());
  return std::sqrt(v2);
}

/// f(obstacle, node) for each obstacle a body's scratch says it can reach and each node that can.
template <class Scratch, class F>
void for_each_near_node(const Scratch& s, F&& f) {
  for (std::size_t k = 0; k < s.near.size(); ++k)
    for (const Index i : s.near_nodes[k]) f(s.near[k], i);
}

}  // namespace

void ContactSolver::find_reachable_obstacles(Index b) {
  const Body& body = *bodies_[b];
  Scratch& s = scratch_[b];
  Sphere reach{body.bounds().center(), 0.5 * body.bounds().sizes().norm()};
  if (!trees_[b].empty()) reach = trees_[b].root();
  // Every node, not only the surface the tree holds: a collapsed body's interior nodes can poke out.
  for (Index i = 0; i < body.num_nodes(); ++i) reach.radius = std::max(reach.radius, (Vec3(node(body.x, i)) - reach.center).norm());
  s.reach_speed = max_node_speed(s.v_new);
  const Real motion = 2 * h_ * s.reach_speed + kSkin;  // v_new changes during the step's re-solves: a margin
  reach.radius += motion;
  // The body's bounding sphere against the obstacle's exact distance, grown by how far the
  // obstacle's surface can move within the step; then the nodes within that reach of the obstacle
  // (on a resting body, the few near the ground; every node of a body collapsed into it).
  s.near.clear();
  std::size_t used = 0;
  for (Index o = 0; o < static_cast<Index>(obstacles_.size()); ++o) {
    const Pose& now = pose_now_[o];
    const Pose& next = pose_next_[o];
    const Vec3 q = now.inverse(reach.center);
    const Real sweep = surface_sweep(now, next, reach.center, reach.radius);
    if (closest_surface_point(obstacles_[o].shape, q).distance > reach.radius + sweep) continue;
    s.near.push_back(o);
    if (s.near_nodes.size() <= used) s.near_nodes.emplace_back();
    std::vector<Index>& nodes = s.near_nodes[used++];
    nodes.clear();
    for (Index i = 0; i < body.num_nodes(); ++i)
      if (!body.fixed[i] && closest_surface_point(obstacles_[o].shape, now.inverse(node(body.x, i))).distance <= motion + sweep)
        nodes.push_back(i);
  }
}

void ContactSolver::check_reachable_obstacles(Index b) {
  // The candidates assumed no node moves faster than twice the step's first warm start: a re-solve
  // that sped the body up past that (a hard hit from another body) finds them again.
  Scratch& s = scratch_[b];
  if (max_node_speed(s.v_new) > 2 * s.reach_speed + kSkin / h_) find_reachable_obstacles(b);
}

void ContactSolver::find_contacts(Index b) {
  Body& body = *bodies_[b];
  Scratch& s = scratch_[b];
  find_reachable_obstacles(b);
  // Last step's contacts that still touch (within a contact skin) start the set too: a resting
  // body then keeps one stable set and needs a single solve per step.
  std::vector<Scratch::Hit>& previous = s.previous_hits;  // last step's; s.hits is refilled
  previous.swap(s.hits);
  s.hits.clear();
  s.slot.assign(body.num_nodes(), -1);
  s.released.assign(body.num_nodes(), 0);
  s.pulled.resize(body.num_nodes(), 0);  // (find_contacts runs first in every step: its per-node state)
  for (const Scratch::Hit& old : previous) {
    const Index i = old.contact.node;
    if (body.fixed[i] || s.slot[i] >= 0) continue;
    const Index o = old.obstacle;
    const auto c = node_contact(b, o, i, kSkin);
    if (!c) continue;
    s.slot[i] = static_cast<Index>(s.hits.size());
    Scratch::Hit hit = old;  // keeps its friction state: sticking stays, sliding keeps its impulse
    hit.contact = *c;
    hit.secant_ready = false;  // last step's slip is of another state
    if (hit.sticking && !can_grip(b, *c, o)) hit.sticking = false;  // set sliding since (a kick, a drag): no push yet
    if (!hit.sticking) {
      hit.friction -= c->normal * c->normal.dot(hit.friction);  // tangential to the new normal
      // A push along the node's slip now is of another state, not an overshoot of this one (which
      // the passes would take for one and stick): the passes aim it afresh.
      if (hit.friction.dot(slip(b, *c)) > 0) hit.friction.setZero();
    }
    s.hits.push_back(hit);
  }
  add_new_contacts(b, true);
}

bool ContactSolver::add_new_contacts(Index b, bool predicting) {
  Scratch& s = scratch_[b];
  if (s.near.empty()) return false;
  check_reachable_obstacles(b);
  bool added = false;
  // One constraint per node: the obstacle it would go deepest into. Every node near it, not only
  // the surface: a jelly body that cannot carry its weight flattens until interior nodes reach the ground.
  for_each_near_node(s, [&](Index o, Index i) {
    if (s.released[i]) return;
    const auto c = node_contact(b, o, i);
    if (!c) return;
    if (predicting && s.pulled[i]) return;
    Index& k = s.slot[i];
    if (k < 0) {
      k = static_cast<Index>(s.hits.size());
      s.hits.push_back(new_hit(b, *c, o));
      added = true;
    } else if (s.hits[k].obstacle != o && c->depth > s.hits[k].contact.depth) {
      s.hits[k] = new_hit(b, *c, o);
      added = true;
    }
  });
  return added;
}

ContactSolver::Scratch::Hit ContactSolver::new_hit(Index b, const ObstacleContact& c, Index o) const {
  Scratch::Hit hit{c, o};
  hit.sticking = can_grip(b, c, o);  // a new contact grips unless it slides too fast; the solve's impulse decides
  return hit;
}

bool ContactSolver::can_grip(Index b, const ObstacleContact& c, Index o) const {
  // A contact can only stick if its friction can stop its slip within the step: at most μ times
  // the normal speed the node brings into the obstacle (what its normal impulse takes out, per
  // unit mass), taken twice over (the body around the node can lend it more). A fast-sliding
  // node set sticking instead grips with an impulse far outside its cone, which tips the body
  // within the solve: the nodes behind it pull, are released for the step and lose their
  // friction (a box sliding at 3 m/s braked at 0.59 μ g so, step after step).
  const Real mu = obstacles_[o].friction;
  if (!(mu > 0)) return false;
  constexpr Real kLend = 2, kStoppedSlip = 1e-3;  // m/s
  return slip(b, c).norm() <= kLend * mu * std::max<Real>(c.approach, 0) + kStoppedSlip;
}

Vec3 ContactSolver::slip(Index b, const ObstacleContact& c) const {
  const Vec3 u = Vec3(node(scratch_[b].v_new, c.node)) - c.surface_velocity;
  return u - c.normal * c.normal.dot(u);
}

namespace {

/// Two unit tangents completing n to a right-handed orthonormal frame.
std::pair<Vec3, Vec3> tangents(const Vec3& n) {
  const Vec3 a = std::abs(n.x()) < 0.57 ? Vec3::UnitX() : (std::abs(n.y()) < 0.57 ? Vec3::UnitY() : Vec3::UnitZ());
  const Vec3 t1 = n.cross(a).normalized();
  return {t1, n.cross(t1)};
}

/// Where each run of equal keys (first) of a sorted list begins, then its size: a run is
/// [starts[i], starts[i + 1]).
void run_starts(const std::vector<std::pair<Index, Index>>& sorted, std::vector<Index>& starts) {
  starts.clear();
  for (std::size_t q = 0; q < sorted.size(); ++q)
    if (q == 0 || sorted[q].first != sorted[q - 1].first) starts.push_back(static_cast<Index>(q));
  starts.push_back(static_cast<Index>(sorted.size()));
}

}  // namespace

const VelocityConstraints& ContactSolver::contact_constraints(Index b) {
  Scratch& s = scratch_[b];
  VelocityConstraints& c = s.constraints;  // refilled in place: no allocation once it has grown
  c.fixed_nodes.assign(bodies_[b]->fixed.begin(), bodies_[b]->fixed.end());
  c.normals.clear();
  for (const Scratch::Hit& hit : s.hits) {
    const ObstacleContact& k = hit.contact;
    c.normals.push_back({k.node, k.normal, k.landing});
    if (!hit.sticking) continue;
    const auto [t1, t2] = tangents(k.normal);
    c.normals.push_back({k.node, t1, t1.dot(k.surface_velocity)});
    c.normals.push_back({k.node, t2, t2.dot(k.surface_velocity)});
  }
  return c;
}

bool ContactSolver::resolve_under_contacts(Index b, SolveScope scope) {
  Scratch& s = scratch_[b];
  const VelocityConstraints& c = contact_constraints(b);
  // Sliding contacts push against their slip with μ λ (λ from the previous solve).
  const bool sliding = std::any_of(s.hits.begin(), s.hits.end(), [](const Scratch::Hit& h) { return !h.friction.isZero(0); });
  struct FrictionScratch {
    VecX rhs;  // the rhs with those pushes
  };
  VecX& rhs_friction = detail::thread_scratch<FrictionScratch>(s.rhs.size()).rhs;
  if (sliding) {
    rhs_friction = s.rhs;
    for (const Scratch::Hit& hit : s.hits)
      if (!hit.sticking) node(rhs_friction, hit.contact.node) += hit.friction;
  }
  const SolveReport r = bodies_[b]->solver().solve(sliding ? rhs_friction : s.rhs, s.v_new, c, &s.solve_impulses, scope);
  // Each hit's impulses: G v = rhs + Σ λ n on its rows (λ > 0 along n pushes).
  std::size_t row = 0;
  for (Scratch::Hit& hit : s.hits) {
    const auto impulse = [&](std::size_t k) { return k < s.solve_impulses.size() ? s.solve_impulses[k] : 0.0; };
    hit.lambda = impulse(row++);
    hit.tangential.setZero();
    if (!hit.sticking) continue;
    for (int j = 0; j < 2; ++j, ++row) hit.tangential += impulse(row) * c.normals[row].normal;
  }
  SolveReport& total = scratch_[b].report;
  total.iterations += r.iterations;
  ++total.solves;
  total.converged = total.converged && r.converged;
  total.direct = total.direct || r.direct;
  total.relative_residual = std::max(total.relative_residual, r.relative_residual);
  total.factorizations += r.factorizations;
  total.factor_ms += r.factor_ms;
  return r.constrained_nodes_only;
}

void ContactSolver::solve_obstacle_contacts(Index b) {
  Body& body = *bodies_[b];
  Scratch& s = scratch_[b];
  auto& hits = s.hits;
  auto& slot = s.slot;
  s.landed.assign(body.num_nodes(), 0);
  if (!s.limit_ready) {  // once per step, from the step's rhs before any contact impulse
    s.limit_ready = true;
    s.bounded = !body.has_pinned_nodes() &&
                std::any_of(s.near.begin(), s.near.end(), [&](Index o) { return obstacles_[o].friction > 0; });
    if (s.bounded) s.predicted = rigid_motion_of_momenta(body.rest().mass, body.x, s.rhs_free);
  }
  // Active set: a contact whose normal impulse pulls (adhesion) is released and not taken back
  // within the step, which rules out cycling; every node the new solution drives into an obstacle
  // is added; solve again while the set changes (a few passes at most).
  // Friction joins the same passes: a sticking contact whose tangential impulse leaves the
  // Coulomb cone |J_t| ≤ μ λ slides with μ λ against it; a sliding one whose slip the friction
  // stopped or reversed sticks; a sliding one's impulse follows λ and the slip direction.
  // The passes read the contact nodes' velocities only (their impulses, their slip): a solver on
  // a factor gives just those, and the whole body is solved once the set and the friction stand;
  // that solve is the one that looks for nodes driven into an obstacle, as every solve does when
  // the solver gives the whole body each time. A new contact found there makes another pass (of the six).
  bool need_solve = add_new_contacts(b);
  bool rows_only = false;  // the last solve found the contact nodes' velocities only
  constexpr int kPasses = 6;
  for (int pass = 0; pass < kPasses; ++pass) {
    if (need_solve) {
      rows_only = resolve_under_contacts(b, SolveScope::constrained_nodes);
      need_solve = false;
      if (!rows_only && pass < kPasses - 1 && add_new_contacts(b)) {
        need_solve = true;
        continue;
      }
    }
    if (hits.empty()) break;
    const bool last = pass == kPasses - 1;
    std::size_t kept = 0;
    bool friction_changed = false;
    for (std::size_t k = 0; k < hits.size(); ++k) {
      Scratch::Hit hit = hits[k];
      const Index i = hit.contact.node;
      if (hit.lambda < 0 && !last) {
        slot[i] = -1;
        s.released[i] = 1;
        s.pulled[i] = 1;
        continue;
      }
      if (!last) friction_changed |= update_friction(b, hit);
      hits[kept] = hit;
      slot[i] = static_cast<Index>(kept);
      ++kept;
    }
    need_solve = kept < hits.size() || friction_changed;
    hits.resize(kept);
    if (need_solve) continue;
    if (rows_only) {  // the set stands: the whole body, then the nodes it drives into an obstacle
      rows_only = resolve_under_contacts(b, SolveScope::all_nodes);
      need_solve = pass < kPasses - 1 && add_new_contacts(b);
    }
    if (!need_solve) break;
  }
  if (rows_only) resolve_under_contacts(b, SolveScope::all_nodes);  // the passes ran out
  // Nodes the passes left crossing an obstacle (released ones, or ones the last solve drove in)
  // join as frictionless contacts of one more solve: landing them one by one moves single nodes of
  // the body, which in a stiff body is elastic energy (a 0.04 m/s landing put 23 J into a 14 kg
  // ball at E = 1e9 Pa, which then exploded); the solve moves the body instead.
  for (const Scratch::Hit& hit : hits) s.pulled[hit.contact.node] = 0;
  check_reachable_obstacles(b);
  bool crossing = false;
  for_each_near_node(s, [&](Index o, Index i) {
    if (slot[i] >= 0 && !s.released[i]) return;
    const auto c = node_contact(b, o, i);
    if (!c) return;
    crossing = true;
    slot[i] = static_cast<Index>(hits.size());
    hits.push_back(Scratch::Hit{*c, o});  // frictionless: sliding, no push
    s.released[i] = 0;
  });
  if (!crossing) return;  // then nothing is left to land either
  resolve_under_contacts(b);
  // Whatever that solve left crossing lands on the obstacle (position correction, no bounce).
  check_reachable_obstacles(b);
  for_each_near_node(s, [&](Index o, Index i) {
    if (slot[i] >= 0 && !s.released[i]) return;
    const auto c = node_contact(b, o, i);
    if (!c) return;
    node(s.v_new, i) += (c->landing - c->normal.dot(node(s.v_new, i))) * c->normal;
    s.landed[i] = 1;  // moved after the solve: no impulse of the solve to read
    if (slot[i] < 0) {
      slot[i] = static_cast<Index>(hits.size());
      hits.push_back(new_hit(b, *c, o));
    }
  });
}

bool ContactSolver::update_friction(Index b, Scratch::Hit& hit) const {
  const Real mu = obstacles_[hit.obstacle].friction;
  if (!(mu > 0)) return false;
  const ObstacleContact& c = hit.contact;
  const Real bound = mu * std::max<Real>(hit.lambda, 0);
  // What a sliding contact pushes with: μ λ, at most what stops the node were the body rigid.
  const Real push = std::min(bound, friction_limit(b, c));
  // A sticking contact leaves its cone only when its grip exceeds μ λ by more than a hundredth, as
  // a sliding one counts as stopped when its slip is a hundredth of what its friction can change.
  // Without that margin a contact on the rim of its cone flipped between the two states pass after
  // pass: the rim nodes of a resting box hold its bottom face's Poisson spread with exactly μ λ
  // (it spread until they did), and a resting box took all six passes every step (element and
  // hybrid, whose solves are inexact, always; global often) instead of one. A thousandth was
  // within the solves' round-off (an AVX2 build flipped where an AVX-512 one did not).
  constexpr Real kRim = 1e-2;
  if (hit.sticking) {
    const Real jt = hit.tangential.norm();
    if (jt <= bound * (1 + kRim)) return false;
    hit.sticking = false;  // leaves the cone: slides, pushed back along the grip
    hit.friction = hit.tangential * (push / jt);
    // The sticking pass is the secant's first point: no slip under the whole grip.
    hit.last_slip.setZero(), hit.last_push = hit.tangential, hit.secant_ready = true;
    return true;
  }
  const Vec3 ut = slip(b, c);
  const Real ut_norm = ut.norm();
  const Real m = bodies_[b]->rest().mass[c.node];
  const bool pushing = !hit.friction.isZero(0);
  // The node's tangential compliance w (slip per unit push): its own 1 / m (the most it can be:
  // the body around it holds it) until two passes of a step give a secant of slip against push,
  // kept for the contact's later steps. A contact that has just left its cone has one already,
  // from its sticking pass (no slip under the whole grip) and this one.
  if (pushing && hit.secant_ready) {
    const Vec3 df = hit.friction - hit.last_push;
    const Real d2 = df.squaredNorm();
    if (d2 > 1e-12 * hit.friction.squaredNorm()) hit.compliance = std::clamp(df.dot(ut - hit.last_slip) / d2, Real(0), 1 / m);
  }
  const Real w = hit.compliance >= 0 ? hit.compliance : 1 / m;
  // The slip's scale below which it counts as stopped: what the friction impulse changes in it, a
  // hundredth of w μλ. (With 1 / m for w, a stiff body's contact just outside its cone, whose slip
  // is the grip it lacks times a compliance far below 1 / m, counted as stopped, stuck, left its
  // cone again, and so on until the passes ran out: a rolling ball's lone contact at E = 1e7.)
  const Real stopped = 1e-6 + kRim * bound * w;
  if (ut_norm <= stopped || (pushing && ut.dot(hit.friction) > 0)) {
    hit.sticking = true;  // the friction stopped the slip or overshot: it grips
    hit.friction.setZero();
    hit.secant_ready = false;
    return true;
  }
  // Against what direction to push: the slip the node would have without this push, u_t − w f.
  // Once the passes agree the slip is along it, as Coulomb's law has it; but where the push itself
  // set most of a small slip (a rim node of a resting body's patch), pushing against the slip of
  // the last pass made the direction swing by up to 1.2 rad per pass, and the node slid, reversed,
  // stuck and slid again until the passes ran out.
  hit.last_slip = ut, hit.last_push = hit.friction, hit.secant_ready = pushing;
  Vec3 free = pushing ? Vec3(ut - w * hit.friction) : ut;
  if (!(free.norm() > 0)) free = ut;
  const Vec3 next = -push * free / free.norm();
  const bool changed = (next - hit.friction).norm() > 1e-3 * std::max(bound, hit.friction.norm()) + 1e-12;
  hit.friction = next;
  return changed;
}

Real ContactSolver::friction_limit(Index b, const ObstacleContact& c) const {
  const Scratch& s = scratch_[b];
  if (!s.bounded) return std::numeric_limits<Real>::infinity();
  const Body& body = *bodies_[b];
  const Vec3 u = Vec3(node(s.rhs_free, c.node)) / body.rest().mass[c.node] - c.surface_velocity;
  const Vec3 ut = u - c.normal * c.normal.dot(u);
  if (!(ut.norm() > 0)) return u.norm() * body.rest().total_mass;  // no slip predicted: no direction, bound by the body's mass
  const Vec3 rt = Vec3(node(body.x, c.node) - s.predicted.center).cross(ut.normalized());
  const Real effective_mass = 1 / (1 / body.rest().total_mass + rt.dot(spin_of(s.predicted.inertia, rt)));
  return effective_mass * u.norm();
}

void ContactSolver::apply_obstacle_friction(Index b) {
  // The solve included friction; what is left is the velocity kept for the next step: it leaves
  // with the obstacle's normal velocity plus e times the approach (bounce).
  Scratch& s = scratch_[b];
  const auto& hits = s.hits;
  s.v_keep = s.v_new;
  detail::assign_with_room(s.impulse, hits.size(), Real(0));
  for (std::size_t k = 0; k < hits.size(); ++k) {
    const ObstacleContact& c = hits[k].contact;
    const Index i = c.node;
    if (!s.landed[i]) s.impulse[k] = std::max<Real>(0, hits[k].lambda);
    const Real e = obstacles_[hits[k].obstacle].restitution;
    const Vec3 v = node(s.v_new, i);
    node(s.v_keep, i) = v + (c.normal.dot(c.surface_velocity) + (c.approach > 0 ? e * c.approach : 0.0) - c.normal.dot(v)) * c.normal;
  }
}

namespace {

/// A body–body contact's identity: (body a, node, body b), as warm_impulse_ keys it.
using ContactKey = std::tuple<Index, Index, Index>;

ContactKey key_of(const BodyContact& c) { return {c.body_a, c.node, c.body_b}; }

void sorted_keys(const std::vector<BodyContact>& contacts, std::vector<ContactKey>& keys) {
  keys.clear();
  for (const BodyContact& c : contacts) keys.push_back(key_of(c));
  std::sort(keys.begin(), keys.end());
}

}  // namespace

void ContactSolver::collide_active_bodies() {
  if (active_.empty()) return collide_bodies();
  // Contacts and warm starts of the bodies that sit this step out stay as their last step left them.
  const auto idle = [&](Index a, Index b) { return !active(a) || !active(b); };
  kept_contacts_.clear();
  for (const BodyContact& c : body_contacts_)
    if (idle(c.body_a, c.body_b)) kept_contacts_.push_back(c);
  std::erase_if(body_contacts_, [&](const BodyContact& c) { return idle(c.body_a, c.body_b); });
  kept_warm_.clear();
  for (const auto& e : warm_impulse_.items)
    if (idle(std::get<0>(e.first), std::get<2>(e.first))) kept_warm_.push_back(e);
  std::erase_if(warm_impulse_.items, [&](const auto& e) { return idle(std::get<0>(e.first), std::get<2>(e.first)); });
  kept_compliance_.clear();
  for (const auto& e : pair_compliance_.items)
    if (idle(e.first.first, e.first.second)) kept_compliance_.push_back(e);
  collide_bodies();
  body_contacts_.insert(body_contacts_.end(), kept_contacts_.begin(), kept_contacts_.end());
  // The kept entries are idle bodies', the step's are active ones': no key is in both.
  warm_impulse_.items.insert(warm_impulse_.items.end(), kept_warm_.begin(), kept_warm_.end());
  warm_impulse_.sort();
  pair_compliance_.items.insert(pair_compliance_.items.end(), kept_compliance_.begin(), kept_compliance_.end());
  pair_compliance_.sort();
}

void ContactSolver::collide_bodies() {
  body_contacts_.clear();
  if (num_bodies() < 2) warm_impulse_.items.clear();
  const Index nb = num_bodies();
  const auto finish_obstacles = [&] {
    executor_->parallel_for(nb, [&](Index b) {
      if (active(b)) apply_obstacle_friction(b);
    });
  };
  if (!settings_.enabled || nb < 2) {
    PhaseTimer response(times_.response_ms);
    work_.involved.assign(nb, 0);
    drop_ended_support(work_.involved);
    return finish_obstacles();
  }
  // The step's scratch lives in work_ (no allocation once it has grown).
  std::vector<Sphere>& roots = work_.roots;
  std::vector<Real>& margins = work_.margins;
  std::vector<ContactBody>& view = work_.view;
  roots.resize(nb);
  margins.resize(nb);
  view.resize(nb);  // each keeps its per-triangle storage
  auto refit = std::make_optional<PhaseTimer>(times_.refit_ms);
  executor_->parallel_for(nb, [&](Index b) {
    Body& body = *bodies_[b];
    Scratch& s = scratch_[b];
    ContactBody& cb = view[b];
    cb.x = &body.x, cb.v = &s.v_new, cb.v_keep = &s.v_keep, cb.mass = &body.rest().mass, cb.fixed = &body.fixed, cb.tree = &trees_[b];
    if (trees_[b].empty() || !active(b)) {
      roots[b] = {Vec3::Zero(), -1e30};  // never overlaps
      margins[b] = 0;
      return;
    }
    refit_tree(b);  // (unless the end of the last step already did at these positions)
    roots[b] = trees_[b].root();
    Real vmax = 0;
    for (Index i : trees_[b].vertices()) vmax = std::max(vmax, Vec3(node(s.v_new, i)).norm());
    margins[b] = h_ * vmax + settings_.skin;
  });
  refit.reset();
  auto broad = std::make_optional<PhaseTimer>(times_.broad_ms);
  broad_phase(roots, margins, work_.pairs, work_.order);
  const std::vector<std::pair<Index, Index>>& pairs = work_.pairs;
  broad.reset();
  auto narrow = std::make_optional<PhaseTimer>(times_.narrow_ms);
  std::vector<char>& paired = work_.paired;
  paired.assign(nb, 0);
  for (const auto& [a, b] : pairs) paired[a] = paired[b] = 1;
  executor_->parallel_for(nb, [&](Index b) {
    if (!paired[b]) return;
    prepare_contact_body(view[b]);
    scratch_[b].v_narrow = scratch_[b].v_new.cast<float>();
  });
  // Narrow phase per pair in parallel, response in pair order.
  for (const auto& f : find_pair_contacts(pairs, margins, view)) body_contacts_.insert(body_contacts_.end(), f.begin(), f.end());
  keep_deep_contacts(view);
  orient_deep_contacts();
  narrow.reset();
  PhaseTimer response(times_.response_ms);
  if (body_contacts_.empty()) {
    work_.involved.assign(nb, 0);
    drop_ended_support(work_.involved);
    return finish_obstacles();
  }
  auto& contacts = body_contacts_;
  for (BodyContact& c : contacts) c.approach = -relative_normal_velocity(c, view);

  // Contact impulses inside the implicit solves: equal and opposite impulses enter the two bodies'
  // right-hand sides, so the whole of each body responds in this step (a node-only impulse stops
  // the surface while the rest of a fast body flies on through it). Each contact's impulse starts
  // from last step's (persisting contacts) and is corrected by the velocity it still lacks over
  // its pair's compliance (relative normal velocity per unit impulse of every contact of the
  // pair): first the rigid estimate N (1/M_a + 1/M_b), then the pair's measured response
  // (a secant on the pair's collective mode), bounded by the rigid and the free-node values.
  std::vector<char>& involved = work_.involved;
  involved.assign(nb, 0);
  for (const BodyContact& c : contacts) involved[c.body_a] = involved[c.body_b] = 1;
  drop_ended_support(involved);
  std::vector<Index>& bodies = work_.bodies;
  bodies.clear();
  for (Index b = 0; b < nb; ++b)
    if (involved[b]) bodies.push_back(b);
  const std::size_t nc = contacts.size();
  // The pairs of bodies in contact, sorted, and each contact's pair (an index: the rounds look a
  // contact's pair up several times per round).
  std::vector<std::pair<Index, Index>>& body_pairs = work_.body_pairs;
  body_pairs.clear();
  const auto pair_of = [](const BodyContact& c) { return std::pair{std::min(c.body_a, c.body_b), std::max(c.body_a, c.body_b)}; };
  for (const BodyContact& c : contacts) body_pairs.push_back(pair_of(c));
  std::sort(body_pairs.begin(), body_pairs.end());
  body_pairs.erase(std::unique(body_pairs.begin(), body_pairs.end()), body_pairs.end());
  std::vector<std::size_t>& pair_index = work_.pair_index;
  detail::resize_with_room(pair_index, nc);
  for (std::size_t k = 0; k < nc; ++k)
    pair_index[k] = static_cast<std::size_t>(std::lower_bound(body_pairs.begin(), body_pairs.end(), pair_of(contacts[k])) - body_pairs.begin());
  std::vector<PairState>& pair_state = work_.pair_state;
  detail::assign_with_room(pair_state, body_pairs.size(), PairState{});
  const auto inverse_mass = [&](Index b) { return bodies_[b]->has_pinned_nodes() ? 0.0 : 1.0 / bodies_[b]->rest().total_mass; };
  // Each contact's warm start (a search of last step's impulses) and free-node compliance in
  // parallel, then each pair's sums in contact order.
  std::vector<Real>& free_node = work_.free_node;
  detail::resize_with_room(free_node, nc);
  for_chunks(executor_, static_cast<Index>(nc), 256, [&](Index begin, Index end, Index) {
    for (std::size_t k = static_cast<std::size_t>(begin); k < static_cast<std::size_t>(end); ++k) {
      BodyContact& c = contacts[k];
      free_node[k] = inverse_effective_mass(c, view);
      if (const auto* warm = warm_impulse_.find(key_of(c))) {
        c.impulse = warm->first;
        c.friction = warm->second - c.normal.dot(warm->second) * c.normal;  // tangential to today's normal
      }
    }
  });
  for (std::size_t k = 0; k < nc; ++k) {
    PairState& ps = pair_state[pair_index[k]];
    ++ps.contacts;
    ps.free_node += free_node[k];
  }
  for_chunks(executor_, static_cast<Index>(body_pairs.size()), 256, [&](Index begin, Index end, Index) {
    for (std::size_t p = static_cast<std::size_t>(begin); p < static_cast<std::size_t>(end); ++p) {
      PairState& ps = pair_state[p];
      const auto& key = body_pairs[p];
      ps.free_node /= ps.contacts;
      ps.rigid = ps.contacts * (inverse_mass(key.first) + inverse_mass(key.second));
      const Real* last = pair_compliance_.find(key);
      ps.compliance = last ? *last : ps.rigid;
      ps.compliance = std::clamp(ps.compliance, std::min(ps.rigid, ps.free_node), ps.free_node);
      ps.tangential = ps.compliance;
    }
  });
  std::vector<Real>&need = work_.need, &vn = work_.vn, &delta = work_.delta, &dvn = work_.dvn;
  for (auto* v : {&need, &vn, &delta, &dvn}) detail::resize_with_room(*v, nc);
  std::vector<Vec3>&ut_before = work_.ut, &dft = work_.dft;
  detail::resize_with_room(ut_before, nc), detail::resize_with_room(dft, nc);
  std::vector<Real>& dtn = work_.dtn;  // per contact: a round's Δu_t·ΔJ_t
  detail::resize_with_room(dtn, nc);
  std::vector<std::pair<Real, Real>>& tangential_secant = work_.tangential_secant;  // per pair: Σ Δu_t·ΔJ_t, Σ |ΔJ_t|²
  std::vector<std::pair<Real, Real>>& secant = work_.secant;  // per pair: Σ Δvₙ, Σ ΔJ of a round
  // Islands: the bodies joined by contacts. Each island's rounds stop on its own convergence (a
  // settled heap is not re-solved because a ball landing elsewhere still needs rounds).
  work_.islands.reset(nb);
  for (const auto& [a, b] : body_pairs) work_.islands.join(a, b);
  std::vector<Index>& island = work_.island;  // per body in contact: its island's root
  island.resize(nb);
  for (Index b : bodies) island[b] = work_.islands.find(b);
  std::vector<Real>& island_worst = work_.island_worst;  // per island root: its worst contact's lack of velocity
  island_worst.assign(nb, 0);
  std::vector<char>& unsettled = work_.unsettled;  // per body: its island still needs rounds
  unsettled.assign(nb, 1);
  std::vector<Index>& solved = work_.solved;  // the bodies of the islands still unsettled
  solved = bodies;
  std::vector<char>& touched = work_.touched;
  touched.assign(nb, 0);
  std::vector<char>& moved = work_.moved;
  detail::resize_with_room(moved, nc);
  // Each body's sides of the contacts, items 2k (it is contact k's body_a) and 2k + 1 (its body_b)
  // in contact order: a body gathers its own impulses, in the order a loop over the contacts
  // would add them, so the re-solves' right-hand sides are set in parallel.
  std::vector<Index>&side_starts = work_.side_starts, &sides = work_.sides;
  detail::group_by_key(
      static_cast<Index>(2 * nc), nb,
      [&](Index i) { return i % 2 ? contacts[static_cast<std::size_t>(i / 2)].body_b : contacts[static_cast<std::size_t>(i / 2)].body_a; },
      side_starts, sides);
  // Re-solves the bodies of `list` with their contacts' impulses.
  const auto apply_impulses_to = [&](const std::vector<Index>& list) {
    executor_->parallel_for(static_cast<Index>(list.size()), [&](Index q) {
      const Index b = list[q];
      VecX& rhs = scratch_[b].rhs;
      rhs = scratch_[b].rhs_free;
      for (Index j = side_starts[b]; j < side_starts[b + 1]; ++j) {
        const BodyContact& c = contacts[static_cast<std::size_t>(sides[j] / 2)];
        const Vec3 J = c.impulse * c.normal + c.friction;
        if (sides[j] % 2 == 0) node(rhs, c.node) += J;
        else
          for (int t = 0; t < 3; ++t) node(rhs, c.triangle[t]) -= c.weights[t] * J;
      }
      resolve_with_contact_impulses(b);
    });
  };
  const auto apply_impulses = [&] { apply_impulses_to(solved); };  // every body of the unsettled islands
  // The per-contact loops of the rounds run over fixed chunks of the contacts (each writes its own
  // entries); what they add up is summed in contact order afterwards.
  constexpr Index kContactGrain = 128;
  const auto for_contacts = [&](const auto& fn) {
    for_chunks(executor_, static_cast<Index>(nc), kContactGrain, [&](Index begin, Index end, Index) {
      for (Index k = begin; k < end; ++k) fn(static_cast<std::size_t>(k));
    });
  };
  constexpr Real kTolerance = 1e-3;  // m/s of relative normal velocity
  constexpr Real kSettled = 0.5 * kTolerance;  // a secant round leaves a contact this close alone
  // Measures every contact of the islands still unsettled, settles those whose worst contact is
  // within the tolerance, and lists the bodies of the rest in `solved`; false when none is left.
  const auto measure = [&] {
    for_contacts([&](std::size_t k) {
      if (!unsettled[contacts[k].body_a]) return;
      vn[k] = relative_normal_velocity(contacts[k], view);
      need[k] = contact_target(contacts[k], h_, settings_) - vn[k];
    });
    for (Index b : solved) island_worst[island[b]] = 0;
    for (std::size_t k = 0; k < nc; ++k) {
      const Index r = island[contacts[k].body_a];
      if (unsettled[r] && (need[k] > 0 || contacts[k].impulse > 0)) island_worst[r] = std::max(island_worst[r], std::abs(need[k]));
    }
    for (Index b : solved) unsettled[b] = island_worst[island[b]] > kTolerance;
    std::erase_if(solved, [&](Index b) { return !unsettled[b]; });
    return !solved.empty();
  };
  if (std::any_of(contacts.begin(), contacts.end(), [](const BodyContact& c) { return c.impulse > 0; })) apply_impulses();
  bool open = measure();
  int round = 0;
  // The first round in contact space where every body can give its compliance (exact for a
  // linear solve: a heap then settles in one re-solve); the secant rounds go on from there.
  if (open && settings_.solve_rounds > 0 && solve_in_contact_space(view)) {
    apply_impulses();
    open = measure();
    ++round;
  }
  times_.space_rounds = round;
  for (; round < settings_.solve_rounds && open; ++round, open = measure()) {
    for_contacts([&](std::size_t k) {
      moved[k] = 0;
      dft[k].setZero();
      if (!unsettled[contacts[k].body_a]) return delta[k] = 0, void();
      BodyContact& c = contacts[k];
      const Vec3 u = relative_velocity(c, view);
      const Vec3 ut = u - c.normal.dot(u) * c.normal;
      ut_before[k] = ut;
      // A contact already within the tolerance, normal and tangential, is left as it is.
      if (std::abs(need[k]) <= kSettled && ut.squaredNorm() <= kSettled * kSettled) return delta[k] = 0, void();
      const Real compliance = pair_state[pair_index[k]].compliance;
      const Real total = std::max<Real>(0, contacts[k].impulse + need[k] / compliance);
      delta[k] = total - contacts[k].impulse;
      contacts[k].impulse = total;
      // Coulomb friction inside the solves too: the tangential impulse that would stop the
      // relative sliding, limited to the friction cone μ J.
      Vec3 jt = c.friction - ut / std::max(compliance, pair_state[pair_index[k]].tangential);
      const Real limit = settings_.friction * total;
      const bool sliding = jt.norm() > limit;
      if (sliding) jt *= limit / jt.norm();
      dft[k] = sliding ? Vec3::Zero() : Vec3(jt - c.friction);  // measured on the gripping contacts only
      moved[k] = delta[k] != 0 || jt != c.friction;
      c.friction = jt;
    });
    // Only the bodies with a contact the round changed are solved again: the others' velocities
    // depend on their own contacts' impulses only (a settled corner of a large heap is not
    // re-solved because its far side still moves).
    work_.resolving.clear();
    for (std::size_t k = 0; k < nc; ++k)
      if (moved[k]) touched[contacts[k].body_a] = touched[contacts[k].body_b] = 1;
    for (Index b : solved)
      if (touched[b]) work_.resolving.push_back(b);
    apply_impulses_to(work_.resolving);
    for (Index b : work_.resolving) touched[b] = 0;
    // The friction changes' own response: the Rayleigh quotient Σ Δu_t·ΔJ_t / Σ |ΔJ_t|² of each
    // pair's round. Updating every contact with the compliance of the pair's collective (sliding)
    // mode is a Jacobi step that does not converge where another mode is more compliant: the
    // torsion of a stiff box standing on its base (2.25 against 1.125 for sliding, per unit
    // impulse at every contact) oscillated for ever, the box's nodes shaking at up to 4 cm/s.
    detail::assign_with_room(tangential_secant, body_pairs.size(), std::pair<Real, Real>{0, 0});
    detail::assign_with_room(secant, body_pairs.size(), std::pair<Real, Real>{0, 0});
    for_contacts([&](std::size_t k) {
      if (!unsettled[contacts[k].body_a]) return dvn[k] = dtn[k] = 0, void();
      const BodyContact& c = contacts[k];
      const Vec3 u = relative_velocity(c, view);
      const Real un = c.normal.dot(u);
      dvn[k] = un - vn[k];
      dtn[k] = dft[k].dot(u - un * c.normal - ut_before[k]);
    });
    for (std::size_t k = 0; k < nc; ++k) {
      if (!unsettled[contacts[k].body_a]) continue;
      auto &r = secant[pair_index[k]], &t = tangential_secant[pair_index[k]];
      r.first += dvn[k];
      r.second += delta[k];
      t.first += dtn[k];
      t.second += dft[k].squaredNorm();
    }
    for (std::size_t p = 0; p < body_pairs.size(); ++p) {
      const auto &r = secant[p], &t = tangential_secant[p];
      PairState& ps = pair_state[p];
      // Never below the collective compliance (this round's, before its secant): this only ever damps the updates.
      if (t.second > 0 && t.first > 0) ps.tangential = std::clamp(t.first / t.second, ps.compliance, std::max(ps.compliance, ps.free_node));
      if (std::abs(r.second) > 0 && r.first / r.second > 0)
        ps.compliance = std::clamp(r.first / r.second, std::min(ps.rigid, ps.free_node), ps.free_node);
    }
  }
  times_.rounds = round;
  pair_compliance_.items.clear();  // body_pairs is sorted and unique
  for (std::size_t p = 0; p < body_pairs.size(); ++p) pair_compliance_.items.emplace_back(body_pairs[p], pair_state[p].compliance);
  redetect_body_contacts(pairs, margins, paired, view);
  finish_obstacles();
  // What the solves left: node-level projected Gauss–Seidel from the impulses found (lands every
  // node on its triangle), then friction, then obstacles the impulses pushed nodes into.
  resolve_body_contacts(contacts, view, h_, settings_, executor_);
  executor_->parallel_for(nb, [&](Index b) {
    if (active(b)) land_on_obstacles(b);
  });
  warm_impulse_.items.clear();
  for (const BodyContact& c : contacts)
    if (c.impulse > 0 || c.gap < 0) warm_impulse_.items.push_back({key_of(c), {c.impulse, c.friction}});
  warm_impulse_.sort();
}

bool ContactSolver::solve_in_contact_space(const std::vector<ContactBody>& view) {
  std::vector<BodyContact>& contacts = body_contacts_;
  const std::vector<char>& unsettled = work_.unsettled;
  const std::size_t nc = contacts.size();
  std::vector<Index>& bodies = work_.solved;  // the unsettled islands' bodies
  for (Index b : bodies) scratch_[b].space_count = 0;
  detail::resize_with_room(work_.slot_a, nc), detail::resize_with_room(work_.slot_b, nc), detail::resize_with_room(work_.basis, nc);
  detail::resize_with_room(work_.u0, nc), detail::resize_with_room(work_.lambda, nc);
  for (std::size_t k = 0; k < nc; ++k) {
    const BodyContact& c = contacts[k];
    if (!unsettled[c.body_a]) continue;
    if (c.body_a == c.body_b) return false;
    work_.slot_a[k] = static_cast<Index>(scratch_[c.body_a].space_count++);
    work_.slot_b[k] = static_cast<Index>(scratch_[c.body_b].space_count++);
    const auto [t1, t2] = tangents(c.normal);
    work_.basis[k].row(0) = c.normal;
    work_.basis[k].row(1) = t1;
    work_.basis[k].row(2) = t2;
  }
  std::size_t points = 0, packed = 0;
  for (Index b : bodies) {
    Scratch& s = scratch_[b];
    s.space_first = points, s.space_packed = packed;
    points += s.space_count, packed += PackedCompliance::size(s.space_count);
  }
  grow_pool(work_.space_contacts, points), grow_pool(work_.space_compliance, packed);
  grow_pool(work_.space_dv, 3 * points);
  std::fill(work_.space_dv.begin(), work_.space_dv.end(), Real(0));
  for (std::size_t k = 0; k < nc; ++k) {
    const BodyContact& c = contacts[k];
    if (!unsettled[c.body_a]) continue;
    work_.space_contacts[scratch_[c.body_a].space_first + work_.slot_a[k]] = static_cast<Index>(k);
    work_.space_contacts[scratch_[c.body_b].space_first + work_.slot_b[k]] = static_cast<Index>(k);
  }
  // Each body's compliance at its rows: body_a's node moves with +v, body_b's triangle with
  // −Σ wⱼ vⱼ (the relative velocity), and an impulse along a row enters the rhs the same way.
  executor_->parallel_for(static_cast<Index>(bodies.size()), [&](Index q) {
    const Index b = bodies[q];
    Scratch& s = scratch_[b];
    // The points are the compliance's input only: a buffer of the thread's.
    struct PointScratch {
      std::vector<ContactPoint> points;
    };
    std::vector<ContactPoint>& body_points = detail::thread_scratch<PointScratch>(0).points;
    detail::resize_with_room(body_points, s.space_count);
    for (std::size_t j = 0; j < s.space_count; ++j) {
      const Index k = work_.space_contacts[s.space_first + j];
      const BodyContact& c = contacts[k];
      ContactPoint& p = body_points[j];
      p.basis = work_.basis[k];
      if (c.body_a == b) {
        p.nodes = {c.node, c.node, c.node};
        p.weights = Vec3(1, 0, 0);
      } else {
        p.nodes = c.triangle;
        p.weights = -c.weights;
      }
    }
    s.space_ok = bodies_[b]->solver().contact_compliance(contact_constraints(b), body_points, work_.space_compliance.data() + s.space_packed);
  });
  if (!std::all_of(bodies.begin(), bodies.end(), [&](Index b) { return scratch_[b].space_ok; })) return false;
  const auto diagonal_block = [&](const Scratch& s, Index j) {
    return Mat3(Eigen::Map<const Eigen::Matrix3f>(work_.space_compliance.data() + s.space_packed + PackedCompliance::block(j, j)).cast<Real>());
  };
  detail::resize_with_room(work_.diag, nc), detail::resize_with_room(work_.space_rows, nc);
  // Each contact's rows, over fixed chunks of the contacts (each writes its own entries).
  for_chunks(executor_, static_cast<Index>(nc), 128, [&](Index begin, Index end, Index) {
    for (auto k = static_cast<std::size_t>(begin); k < static_cast<std::size_t>(end); ++k) {
      const BodyContact& c = contacts[k];
      if (!unsettled[c.body_a]) continue;
      work_.u0[k] = work_.basis[k] * relative_velocity(c, view);
      work_.lambda[k] = work_.basis[k] * (c.impulse * c.normal + c.friction);
      const Mat3 W = diagonal_block(scratch_[c.body_a], work_.slot_a[k]) + diagonal_block(scratch_[c.body_b], work_.slot_b[k]);
      work_.diag[k] = W;
      // What a relaxation of the contact needs of W, found once: the sweeps are a chain in which
      // each contact waits for the one before, and a division or a square root in it is felt.
      SpaceRow& row = work_.space_rows[k];
      // A contact whose points the obstacles hold on both sides (every node sticking) has no
      // compliance along its normal, or none across it: it takes no impulse, or no friction.
      row.inverse_normal = W(0, 0) > 1e-12 * W.trace() ? 1 / W(0, 0) : 0;
      row.target = contact_target(c, h_, settings_);
      row.coupling = W.block<2, 1>(1, 0);
      const Eigen::Matrix<Real, 2, 2> Wt = W.block<2, 2>(1, 1);
      row.tangential_inverse = Wt.determinant() > 1e-12 * W.trace() * W.trace() ? Eigen::Matrix<Real, 2, 2>(Wt.inverse())
                                                                              : Eigen::Matrix<Real, 2, 2>::Zero();
    }
  });
  // Projected Gauss–Seidel, each island on its own (they share no body: in parallel, and
  // deterministic) in contact order: the normal impulse towards the contact's target, then
  // friction towards sticking, inside the cone μ λₙ. A dozen sweeps at most: a heap's impulses
  // converge slowly under Gauss–Seidel (30 sweeps on average to 0.1 mm/s in a 40-ball pile), and
  // what is left goes to the secant rounds, which also take up what the compliance leaves out
  // (contacts the impulses add against obstacles).
  constexpr int kSweeps = 12;
  constexpr Real kSweepTolerance = 1e-4;  // m/s: the largest velocity change of a sweep
  std::vector<std::pair<Index, Index>>& by_island = work_.by_island;  // (island, contact), sorted
  by_island.clear();
  for (std::size_t k = 0; k < nc; ++k)
    if (unsettled[contacts[k].body_a]) by_island.push_back({work_.island[contacts[k].body_a], static_cast<Index>(k)});
  std::sort(by_island.begin(), by_island.end());
  std::vector<Index>& starts = work_.island_starts;  // where each island's contacts begin in by_island
  run_starts(by_island, starts);
  const auto relax = [&](std::size_t k) {
    const BodyContact& c = contacts[k];
    const Scratch &sa = scratch_[c.body_a], &sb = scratch_[c.body_b];
    const Index ja = 3 * work_.slot_a[k], jb = 3 * work_.slot_b[k];
    Real* const dva = work_.space_dv.data() + 3 * sa.space_first;
    Real* const dvb = work_.space_dv.data() + 3 * sb.space_first;
    const SpaceRow& row = work_.space_rows[k];
    if (row.inverse_normal == 0) return Real(0);
    // In scalars: the rows of dv this reads were just written, entry by entry, by the contacts
    // relaxed before it, and a vector load of entries stored one by one waits for the stores to
    // drain (a Vec3 load here cost a 200-ball heap's sweeps a fifth of their time).
    const Real* const ua = dva + ja;
    const Real* const ub = dvb + jb;
    const Real* const u0 = work_.u0[k].data();
    Real* const lambda = work_.lambda[k].data();
    const Real u_n = u0[0] + ua[0] + ub[0], u_1 = u0[1] + ua[1] + ub[1], u_2 = u0[2] + ua[2] + ub[2];
    const Real normal = std::max<Real>(0, lambda[0] + (row.target - u_n) * row.inverse_normal);
    const Real d0 = normal - lambda[0];
    // The tangential velocity after the normal change, stopped by the 2 × 2 tangential block.
    const Real t1 = u_1 + row.coupling[0] * d0, t2 = u_2 + row.coupling[1] * d0;
    const auto& T = row.tangential_inverse;
    Real j1 = lambda[1] - (T(0, 0) * t1 + T(0, 1) * t2), j2 = lambda[2] - (T(1, 0) * t1 + T(1, 1) * t2);
    const Real limit = settings_.friction * normal;
    if (const Real jt2 = j1 * j1 + j2 * j2; jt2 > limit * limit) {
      const Real scale = limit / std::sqrt(jt2);
      j1 *= scale, j2 *= scale;
    }
    const Real d1 = j1 - lambda[1], d2 = j2 - lambda[2];
    if (d0 == 0 && d1 == 0 && d2 == 0) return Real(0);
    lambda[0] = normal, lambda[1] = j1, lambda[2] = j2;
    // Both bodies' rows move by their compliance columns at this contact: block column j is
    // block row j of the lower triangle, transposed, then the blocks below the diagonal.
    const auto add_column = [&](const Scratch& s, Real* dv, Index j) {
      const std::size_t np = s.space_count;
      const float* W = work_.space_compliance.data() + s.space_packed;
      const float* B = W + PackedCompliance::block(j, 0);
      for (Index p = 0; p < j; ++p, B += 9, dv += 3)
        for (int r = 0; r < 3; ++r) dv[r] += B[3 * r] * d0 + B[3 * r + 1] * d1 + B[3 * r + 2] * d2;
      for (std::size_t p = static_cast<std::size_t>(j); p < np; ++p, dv += 3) {
        B = W + PackedCompliance::block(p, static_cast<std::size_t>(j));
        for (int r = 0; r < 3; ++r) dv[r] += B[r] * d0 + B[r + 3] * d1 + B[r + 6] * d2;
      }
    };
    add_column(sa, dva, work_.slot_a[k]);
    add_column(sb, dvb, work_.slot_b[k]);
    const Mat3& W = work_.diag[k];
    Real change = 0;
    for (int r = 0; r < 3; ++r) change = std::max(change, std::abs(W(r, 0) * d0 + W(r, 1) * d1 + W(r, 2) * d2));
    return change;
  };
  // Each island in contact order, the small ones in parallel. (Colouring a large island, so that
  // the contacts of a colour, which share no body, relax in parallel, converged more slowly per
  // sweep: on two threads a 1000-ball heap took as long as in order, and one thread 1.2 times as
  // long.) A large island is cut instead into a few slabs of its bodies (cut_into_slabs): each
  // sweep relaxes the contacts inside each slab, the slabs in parallel, then the seams between
  // them. Slabs share no body, so this is one Gauss–Seidel sweep in the order slab by slab, then
  // the seams, whatever the thread count, and an order as local as contact order.
  const Index islands = static_cast<Index>(starts.size()) - 1;
  constexpr Index kSlabContacts = 256;  // a slab holds this many contacts at least
  constexpr Index kMaxSlabs = 8;        // fixed by the island, never by the thread count
  const auto slabs_of = [&](Index i) {  // a power of two
    const Index most = std::min<Index>(kMaxSlabs, (starts[i + 1] - starts[i]) / kSlabContacts);
    Index slabs = 1;
    while (2 * slabs <= most) slabs *= 2;
    return slabs;
  };
  executor_->parallel_for(islands, [&](Index i) {
    if (slabs_of(i) >= 2) return;
    for (int sweep = 0; sweep < kSweeps; ++sweep) {
      Real change = 0;
      for (Index q = starts[i]; q < starts[i + 1]; ++q) change = std::max(change, relax(static_cast<std::size_t>(by_island[q].second)));
      if (change < kSweepTolerance) break;
    }
  });
  for (Index i = 0; i < islands; ++i) {
    if (slabs_of(i) < 2) continue;
    const std::span<const std::pair<Index, Index>> island(by_island.data() + starts[i], static_cast<std::size_t>(starts[i + 1] - starts[i]));
    const Index slabs = cut_into_slabs(island, slabs_of(i));
    const std::vector<Index>& order = work_.slab_order;
    const std::vector<Index>& slab_starts = work_.slab_starts;
    std::vector<Real>& slab_change = work_.slab_change;
    slab_change.assign(static_cast<std::size_t>(slabs), 0);
    const auto relax_range = [&](Index begin, Index end) {
      Real change = 0;
      for (Index q = begin; q < end; ++q) change = std::max(change, relax(static_cast<std::size_t>(order[q])));
      return change;
    };
    for (int sweep = 0; sweep < kSweeps; ++sweep) {
      executor_->parallel_for(slabs, [&](Index k) { slab_change[k] = relax_range(slab_starts[k], slab_starts[k + 1]); });
      Real change = relax_range(slab_starts[slabs], slab_starts[slabs + 1]);
      for (const Real c : slab_change) change = std::max(change, c);
      if (change < kSweepTolerance) break;
    }
  }
  for (std::size_t k = 0; k < nc; ++k) {
    BodyContact& c = contacts[k];
    if (!unsettled[c.body_a]) continue;
    const Vec3 J = work_.basis[k].transpose() * work_.lambda[k];
    c.impulse = work_.lambda[k][0];
    c.friction = J - c.impulse * c.normal;
  }
  return true;
}

Index ContactSolver::cut_into_slabs(std::span<const std::pair<Index, Index>> island, Index slabs) {
  // The island's bodies by their centre along the axis of its largest extent (ties by index).
  std::vector<std::pair<Real, Index>>& ranked = work_.slab_bodies;
  std::vector<Index>& slab_of = work_.slab_of;  // per body: its slab, −1 outside the island
  slab_of.assign(num_bodies(), -1);
  ranked.clear();
  Eigen::AlignedBox<Real, 3> extent;
  for (const auto& [root, k] : island) {
    const BodyContact& c = body_contacts_[static_cast<std::size_t>(k)];
    for (const Index b : {c.body_a, c.body_b})
      if (slab_of[b] < 0) {
        slab_of[b] = 0;
        ranked.push_back({0, b});
        extent.extend(work_.roots[b].center);
      }
  }
  Index axis = 0;
  extent.sizes().maxCoeff(&axis);
  for (auto& [key, b] : ranked) key = work_.roots[b].center[axis];
  std::sort(ranked.begin(), ranked.end());
  const Index nb_island = static_cast<Index>(ranked.size());
  for (Index r = 0; r < nb_island; ++r) slab_of[ranked[r].second] = r * slabs / nb_island;
  // Fewer, thicker slabs while the seams hold more than an eighth of the contacts (a 1000-ball
  // heap in eight slabs: a fifth; in four, a tenth). Halving the count merges neighbouring
  // slabs (r·K/n halved, rounded down, is r·(K/2)/n).
  int shift = 0;
  for (; (slabs >> shift) > 2; ++shift) {
    Index seams = 0;
    for (const auto& [root, k] : island) {
      const BodyContact& c = body_contacts_[static_cast<std::size_t>(k)];
      seams += (slab_of[c.body_a] >> shift) != (slab_of[c.body_b] >> shift);
    }
    if (8 * seams <= static_cast<Index>(island.size())) break;
  }
  slabs >>= shift;
  for (const auto& [key, b] : ranked) slab_of[b] >>= shift;
  // The contacts slab by slab (in contact order within each), then the seams (key `slabs`).
  std::vector<Index>& order = work_.slab_order;
  detail::group_by_key(
      static_cast<Index>(island.size()), slabs + 1,
      [&](Index q) {
        const BodyContact& c = body_contacts_[static_cast<std::size_t>(island[q].second)];
        return slab_of[c.body_a] == slab_of[c.body_b] ? slab_of[c.body_a] : slabs;
      },
      work_.slab_starts, order);
  for (Index& q : order) q = island[q].second;  // island positions to contacts
  return slabs;
}

const std::vector<std::vector<BodyContact>>& ContactSolver::find_pair_contacts(const std::vector<std::pair<Index, Index>>& pairs,
                                                                              const std::vector<Real>& margins,
                                                                              const std::vector<ContactBody>& view) {
  std::vector<std::vector<BodyContact>>& found = work_.found;  // each chunk of pairs writes its own list
  const Index np = static_cast<Index>(pairs.size());
  const std::size_t chunks = static_cast<std::size_t>(chunk_count(np, kPairGrain));
  if (found.size() < chunks) {
    // Each list starts with room for a typical chunk's contacts: lists are reused by whichever
    // pairs land in them, so small first capacities would grow again whenever the pairs reorder.
    const std::size_t from = found.size();
    found.resize(chunks);
    for (std::size_t k = from; k < found.size(); ++k) found[k].reserve(kChunkContactsReserved);
  }
  for_chunks(executor_, np, kPairGrain, [&](Index begin, Index end, Index chunk) {
    std::vector<BodyContact>& list = found[static_cast<std::size_t>(chunk)];
    list.clear();
    for (Index k = begin; k < end; ++k) {
      const auto [a, b] = pairs[k];
      find_body_contacts(a, view[a], margins[a], b, view[b], margins[b], h_, settings_, list);
    }
  });
  for (std::size_t k = chunks; k < found.size(); ++k) found[k].clear();  // lists past this call's chunks are empty
  return found;
}

void ContactSolver::redetect_body_contacts(const std::vector<std::pair<Index, Index>>& pairs, const std::vector<Real>& margins,
                                           const std::vector<char>& paired, std::vector<ContactBody>& view) {
  // The narrow phase predicted each node's motion with the velocities of the bodies' first
  // solves; the rounds changed them (supports moved or withdrew, impacts arrived). Where a body's
  // nodes now move differently by more than a millimetre over the step, its pairs are searched
  // again at the final velocities, and nodes those drive into the other body join the contacts
  // for the node-level pass to land them.
  const Index nb = num_bodies();
  std::vector<Real>& change = work_.change;  // largest change of a node's motion over the step, m
  change.assign(nb, 0);
  // (A body whose motion changed less keeps the triangle velocities of the narrow phase.)
  executor_->parallel_for(nb, [&](Index b) {
    if (!paired[b]) return;
    const Scratch& s = scratch_[b];
    change[b] = h_ * std::sqrt((s.v_new - s.v_narrow.cast<Real>()).reshaped(3, s.v_new.size() / 3).colwise().squaredNorm().maxCoeff());
    if (change[b] > kRedetectMotion) prepare_contact_body(view[b]);
  });
  std::vector<std::pair<Index, Index>>& again_pairs = work_.again_pairs;
  again_pairs.clear();
  for (const auto& [a, b] : pairs)
    if (change[a] + change[b] > kRedetectMotion) again_pairs.push_back({a, b});
  if (again_pairs.empty()) return;
  const auto& again = find_pair_contacts(again_pairs, margins, view);
  std::vector<ContactKey>& known = keys_found_;
  sorted_keys(body_contacts_, known);
  const std::size_t before = body_contacts_.size();
  for (const auto& found : again)
    for (BodyContact c : found)
      if (!std::binary_search(known.begin(), known.end(), key_of(c))) {
        c.approach = -relative_normal_velocity(c, view);
        body_contacts_.push_back(c);
      }
  if (body_contacts_.size() > before) orient_deep_contacts();  // pairs separated from a deep start push along their line
}

bool ContactSolver::add_last_contact_impulses(Index b, VecX& rhs) const {
  if (static_cast<std::size_t>(b) >= pushed_by_.size()) return false;
  for (const Index k : pushed_by_[b]) {
    const BodyContact& c = body_contacts_[k];
    const Vec3 J = c.impulse * c.normal + c.friction;
    if (c.body_a == b) node(rhs, c.node) += J;
    if (c.body_b == b)
      for (int j = 0; j < 3; ++j) node(rhs, c.triangle[j]) -= c.weights[j] * J;
  }
  return !pushed_by_[b].empty();
}

void ContactSolver::drop_ended_support(const std::vector<char>& involved) {
  std::vector<Index>& ended = work_.ended;
  ended.clear();
  for (Index b = 0; b < num_bodies(); ++b)
    if (scratch_[b].warm_supported && !involved[b] && active(b)) ended.push_back(b);
  executor_->parallel_for(static_cast<Index>(ended.size()), [&](Index k) {
    Scratch& s = scratch_[ended[k]];
    s.rhs = s.rhs_free;
    s.warm_supported = false;
    resolve_with_contact_impulses(ended[k]);
  });
}

void ContactSolver::keep_deep_contacts(const std::vector<ContactBody>& view) {
  // A node that was in contact last step and is not found now may have been pushed deeper than the
  // narrow phase looks behind a face (soft bodies in a pile, hard impacts): find it by the signed
  // distance to the other body's surface and keep pushing it out.
  std::vector<ContactKey>& found = keys_found_;
  sorted_keys(body_contacts_, found);
  // Over fixed chunks of last step's contacts (a signed distance each), each chunk writing its own
  // list; the lists are appended in chunk order.
  const auto& items = warm_impulse_.items;
  constexpr Index kGrain = 64;
  const Index n = static_cast<Index>(items.size());
  std::vector<std::vector<BodyContact>>& kept = work_.deep_kept;
  if (kept.size() < static_cast<std::size_t>(chunk_count(n, kGrain))) kept.resize(static_cast<std::size_t>(chunk_count(n, kGrain)));
  for_chunks(executor_, n, kGrain, [&](Index begin, Index end, Index chunk) {
    std::vector<BodyContact>& out = kept[static_cast<std::size_t>(chunk)];
    out.clear();
    for (Index k = begin; k < end; ++k) keep_deep_contact(view, found, items[static_cast<std::size_t>(k)].first, items[static_cast<std::size_t>(k)].second.first, out);
  });
  for (Index chunk = 0; chunk < chunk_count(n, kGrain); ++chunk)
    body_contacts_.insert(body_contacts_.end(), kept[static_cast<std::size_t>(chunk)].begin(), kept[static_cast<std::size_t>(chunk)].end());
}

void ContactSolver::keep_deep_contact(const std::vector<ContactBody>& view, const std::vector<ContactKey>& found, const ContactKey& key,
                                      Real impulse, std::vector<BodyContact>& out) const {
  const auto [a, i, b] = key;
  if (std::binary_search(found.begin(), found.end(), key) || a >= num_bodies() || b >= num_bodies() || !active(a) || !active(b) || trees_[b].empty() ||
      !trees_[b].closed())
    return;
  const VecX& xb = *view[b].x;
  const Vec3 p = node(*view[a].x, i);
  NearestTriangle nt;
  const Real sd = trees_[b].signed_distance(xb, p, 2 * trees_[b].root().radius, &nt);
  // A node a little in front stays too, while the support it gave last step would close its gap
  // if it were withdrawn: the narrow phase predicts with the velocity that support gave, so a
  // resting contact that hovers a fraction of a millimetre apart predicts separation, and
  // dropping every such contact of a pair lets the two bodies fall into each other for a step.
  // (Not for pairs being separated from a deep start: their contacts all push at the bounded
  // speed, and a band would widen the set to nodes far from the overlap.)
  const Real* compliance = pair_compliance_.find({std::min(a, b), std::max(a, b)});
  bool deep = false;
  for (const DeepPair& d : deep_pairs_) deep = deep || (d.a == a && d.b == b) || (d.a == b && d.b == a);
  const Real band = 0.02 * std::min(trees_[a].root().radius, trees_[b].root().radius);  // a hover, not a gap
  const Real support = compliance && !deep ? std::min(band, h_ * impulse * *compliance) : 0;
  if (nt.triangle < 0 || sd >= settings_.skin + support) return;
  const Tri& tri = trees_[b].triangles()[nt.triangle];
  BodyContact c;
  c.body_a = a;
  c.node = i;
  c.body_b = b;
  c.triangle = tri;
  c.weights = nt.weights;
  c.normal = trees_[b].pseudo_normal(xb, nt.triangle, nt.feature);
  c.gap = sd;
  out.push_back(c);
}

void ContactSolver::orient_deep_contacts() {
  for (const DeepPair& p : deep_pairs_)
    for (BodyContact& c : body_contacts_) {
      // The normal points out of body_b, towards body_a's node.
      Real sign = 0;
      if (c.body_a == p.a && c.body_b == p.b) sign = -1;
      if (c.body_a == p.b && c.body_b == p.a) sign = 1;
      if (sign == 0) continue;
      c.normal = sign * p.n;
      c.gap = std::min(c.gap, -settings_.max_separation_speed * h_);  // leaves at the bounded speed
    }
}

void ContactSolver::resolve_with_contact_impulses(Index b) {
  for (int pass = 0; pass < 2; ++pass) {
    resolve_under_contacts(b);
    if (!add_new_contacts(b)) break;
  }
}

void ContactSolver::land_on_obstacles(Index b) {
  Scratch& s = scratch_[b];
  check_reachable_obstacles(b);
  for_each_near_node(s, [&](Index o, Index i) {
    const auto c = node_contact(b, o, i);
    if (!c) return;
    const Real dv = c->landing - c->normal.dot(node(s.v_new, i));
    node(s.v_new, i) += dv * c->normal;
    node(s.v_keep, i) += std::max<Real>(0, c->normal.dot(c->surface_velocity) - c->normal.dot(node(s.v_keep, i))) * c->normal;
  });
}

void ContactSolver::hold_events(std::span<const char> awake) {
  const auto held = [&](const ContactEvent& ev) {
    return ev.body >= 0 && static_cast<std::size_t>(ev.body) < awake.size() && !awake[ev.body];
  };
  std::erase_if(events_, [&](const ContactEvent& ev) { return held(ev) && ev.stage == ContactStage::end; });
  for (ContactEvent& ev : events_) {
    if (!held(ev)) continue;
    if (ev.stage == ContactStage::begin) ev.stage = ContactStage::persist;
    ev.approach_speed = 0;
    ev.separating = false;
  }
}

void ContactSolver::collect_events() {
  std::erase_if(events_, [&](const ContactEvent& ev) { return active(ev.body); });
  const std::size_t first_new = events_.size();
  for (Index b = 0; b < num_bodies(); ++b) {
    if (!active(b)) continue;
    const Scratch& s = scratch_[b];
    std::vector<ContactEvent>& events = body_events_;
    events.assign(obstacles_.size(), ContactEvent{});
    for (std::size_t k = 0; k < s.hits.size(); ++k) {
      const ObstacleContact& c = s.hits[k].contact;
      ContactEvent& ev = events[s.hits[k].obstacle];
      ev.point += node(bodies_[b]->x, c.node);
      ev.normal = ev.nodes == 0 ? c.normal : Vec3(ev.normal + c.normal);
      ev.approach_speed = std::max(ev.approach_speed, c.approach);
      ev.impulse += k < s.impulse.size() ? std::max<Real>(s.impulse[k], 0) : 0;
      ev.max_penetration = std::max(ev.max_penetration, c.depth);
      ev.separating = ev.separating || c.landing - c.normal.dot(c.surface_velocity) > kSkin / h_;
      ++ev.nodes;
    }
    for (std::size_t o = 0; o < obstacles_.size(); ++o) {
      ContactEvent& ev = events[o];
      if (ev.nodes == 0) continue;
      ev.body = b;
      ev.obstacle = obstacles_[o].name;
      ev.normal.normalize();
      ev.point /= ev.nodes;
      events_.push_back(ev);
    }
  }
  // Body–body: both bodies get an event with the other as the obstacle. Each contact's two sides
  // (self, other, contact), sorted, are summed per (self, other) in contact order.
  // (Sorted by a counting pass on the body, then each body's few sides by the other body and the
  // contact: one sort of a 200-ball pile's 2200 sides took most of the events' time.)
  std::vector<std::array<Index, 3>>&found = pair_sides_found_, &sides = pair_sides_;
  found.clear();
  for (std::size_t k = 0; k < body_contacts_.size(); ++k) {
    const BodyContact& c = body_contacts_[k];
    if (c.impulse <= 0 || !active(c.body_a) || !active(c.body_b)) continue;  // a candidate that never pushed; kept ones
    const Index lo = std::min(c.body_a, c.body_b), hi = std::max(c.body_a, c.body_b);
    found.push_back({lo, hi, static_cast<Index>(k)});
    found.push_back({hi, lo, static_cast<Index>(k)});
  }
  std::vector<Index>& starts = side_starts_;
  detail::group_by_key(static_cast<Index>(found.size()), num_bodies(), [&](Index q) { return found[q][0]; }, starts, side_order_);
  sides.resize(found.size());
  for (std::size_t q = 0; q < found.size(); ++q) sides[q] = found[side_order_[q]];
  for (Index b = 0; b < num_bodies(); ++b) std::sort(sides.begin() + starts[b], sides.begin() + starts[b + 1]);
  std::vector<std::pair<std::pair<Index, Index>, ContactEvent>>& pair_events = pair_events_;
  pair_events.clear();
  for (const auto& [self, other, k] : sides) {
    const BodyContact& c = body_contacts_[k];
    if (pair_events.empty() || pair_events.back().first != std::pair{self, other}) pair_events.push_back({{self, other}, ContactEvent{}});
    ContactEvent& ev = pair_events.back().second;
    // Normal towards the body with the lower index.
    const Vec3 n = c.body_a == std::min(self, other) ? c.normal : Vec3(-c.normal);
    const Real sign = self < other ? 1.0 : -1.0;
    ev.point += node(bodies_[c.body_a]->x, c.node);
    ev.normal += sign * (c.impulse + 1e-9) * n;  // impulse-weighted: the middle of a patch carries it
    ev.approach_speed = std::max(ev.approach_speed, c.approach);
    ev.impulse += c.impulse;
    ev.max_penetration = std::max(ev.max_penetration, std::max<Real>(0, -c.gap));
    ++ev.nodes;
  }
  for (auto& [key, ev] : pair_events) {
    ev.body = key.first;
    ev.other_body = key.second;
    ev.obstacle = bodies_[key.second]->name();
    ev.normal = ev.normal.norm() > 0 ? Vec3(ev.normal.normalized()) : Vec3::UnitY();
    ev.point /= ev.nodes;
    events_.push_back(std::move(ev));
  }
  // Stages, with a little hysteresis: a contact lives while its pair touched within the last
  // kContactMemory steps, so a contact that flickers for a step (a resting or jostling body) is
  // one contact, not a string of new impacts: begin when it was not alive, end once it lapses.
  constexpr long kContactMemory = 3;
  for (std::size_t k = first_new; k < events_.size(); ++k) {
    ContactEvent& ev = events_[k];
    // Keyed by the body, the other body (−1: an obstacle) and the name, compared in that order:
    // names are compared only between a body's obstacles.
    const auto at = std::lower_bound(touching_.begin(), touching_.end(), ev, [](const Touch& t, const ContactEvent& e) {
      return std::tie(t.body, t.other, t.name) < std::tie(e.body, e.other_body, e.obstacle);
    });
    const bool alive = at != touching_.end() && at->body == ev.body && at->other == ev.other_body && at->name == ev.obstacle;
    ev.stage = alive ? ContactStage::persist : ContactStage::begin;
    if (alive)
      at->step = body_steps_[ev.body];
    else
      touching_.insert(at, Touch{ev.body, ev.other_body, ev.obstacle, body_steps_[ev.body]});
  }
  std::size_t kept = 0;
  for (std::size_t k = 0; k < touching_.size(); ++k) {
    Touch& t = touching_[k];
    if (!active(t.body) || body_steps_[t.body] - t.step < kContactMemory) {
      if (kept != k) touching_[kept] = std::move(t);
      ++kept;
      continue;
    }
    ContactEvent ev;
    ev.body = t.body;
    ev.obstacle = t.name;
    ev.other_body = t.other;
    ev.stage = ContactStage::end;
    ev.nodes = 0;
    events_.push_back(ev);
  }
  touching_.resize(kept);
}

}  // namespace toonfem
