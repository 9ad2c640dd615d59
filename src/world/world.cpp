// World::step, in the order of DESIGN §7. Each phase is one parallel loop over bodies, timed as a
// whole, so StepProfile columns are wall times of phases (the paper's Table 1 columns).
#include "toonfem/world/world.hpp"

#include "math/storage.hpp"
#include "solve/global_rotation_system.hpp"
#include "world/energy_monitor.hpp"
#include "world/failure_message.hpp"
#include "world/sleep.hpp"
#include "toonfem/control/body_control.hpp"
#include "toonfem/control/deformation_control.hpp"
#include "toonfem/math/mass_properties.hpp"
#include "world/phase_timer.hpp"

#include <Eigen/QR>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <numbers>
#include <set>

namespace toonfem {
namespace {

/// A sphere around a body's current nodes: centred on their bounding box, through the farthest
/// (its sphere tree is refit at the end of a step, not when the body is placed). On a ball it is
/// the ball, where the box's own sphere is √3 times wider (three times the pairs in a pile).
Sphere bounding_sphere(const Body& body) {
  const Vec3 c = body.bounds().center();
  Real r2 = 0;
  for (Index i = 0; i < body.num_nodes(); ++i) r2 = std::max(r2, (Vec3(node(body.x, i)) - c).squaredNorm());
  return {c, std::sqrt(r2)};
}

/// The radius of the sphere of a body's rest volume, m: its size for contact decisions.
Real volume_radius(const Body& body) {
  return std::cbrt(3 * body.rest().total_mass / (4 * std::numbers::pi * body.rest().material.density));
}

/// The bar wave speed √(E/ρ) of a body's material, m/s.
Real wave_speed(const Body& body) {
  const Material& m = body.rest().material;
  return std::sqrt(m.young_modulus / m.density);
}

/// Whether phase 7 turns body b's rigid part exactly (advance_turning): a free body of a solver
/// that takes its rotations at x(n) (element, global, hybrid; split predicts the rigid motion),
/// stiff on the scale of the step: its elastic wave crosses it within h (c h ≥ its radius). Soft
/// bodies keep x + h v: for a body that deforms while it spins, turning the velocities errs by
/// about h ω times the deformation velocity, more than the linear update's stretch costs there.
bool turns_exactly(const Body& body, Real h) {
  return body.solver().kind() != SolverKind::split && !body.has_pinned_nodes() && wave_speed(body) * h >= volume_radius(body);
}

/// Phase 7 with the rigid part turned exactly (docs/model.md, "Stiff spinning bodies turn
/// exactly"). x + h v carries a spin along tangents and stretches the body radially by
/// √(1 + (ω h)²) per step: hundreds of joules in a stiff ball rolling at 10 rad/s, which then
/// explodes. With c, v_c and ω the rigid motion of v_new about x(n) and Q = exp(h [ω]×),
/// x(n+1) = x(n) + h v_new + (Q − I − h [ω]×)(x(n) − c); the kept velocities turn with the body,
/// v̄ + Q (v − v̄) (kinetic energy and linear momentum unchanged), and their angular momentum about
/// the centre is restored exactly (Q L ≠ L off a principal axis).
void advance_turning(Body& body, const VecX& v_new, const VecX& v_keep, Real h) {
  const VecX& mass = body.rest().mass;
  const RigidMotion step = rigid_motion(mass, body.x, v_new);
  const Mat3 Q = step.turn(h);
  if (Q == Mat3::Identity()) {
    body.x += h * v_new;
    body.v = v_keep;
    return;
  }
  const RigidMotion kept = rigid_motion(mass, body.x, v_keep);
  for (Index i = 0; i < body.num_nodes(); ++i) {
    const Vec3 r = node(body.x, i) - step.center;
    node(body.x, i) += h * node(v_new, i) + Q * r - r - h * step.spin.cross(r);
  }
  for (Index i = 0; i < body.num_nodes(); ++i) node(body.v, i) = kept.velocity + Q * (Vec3(node(v_keep, i)) - kept.velocity);
  const RigidMotion turned = rigid_motion(mass, body.x, body.v);
  const Vec3 dw = spin_of(turned.inertia, kept.inertia * kept.spin - turned.inertia * turned.spin);
  for (Index i = 0; i < body.num_nodes(); ++i) node(body.v, i) += dw.cross(Vec3(node(body.x, i)) - turned.center);
}

}  // namespace

const char* to_string(StepCode code) {
  switch (code) {
    case StepCode::ok: return "ok";
    case StepCode::not_converged: return "not_converged";
    case StepCode::non_finite: return "non_finite";
    case StepCode::out_of_bounds: return "out_of_bounds";
    case StepCode::solver_failed: return "solver_failed";
    case StepCode::energy_growth: return "energy_growth";
    case StepCode::invalid_input: return "invalid_input";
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
  if (auto st = validate(s.substeps); !st) return st.take_error().at_field("substeps");
  if (auto st = validate(s.sleep); !st) return st.take_error().at_field("sleep");
  return Ok{};
}

Status validate(const SubstepSettings& s) {
  if (s.max_substeps < 1 || s.max_substeps > 1024)
    return Error{"must be a whole number from 1 (never sub-step) to 1024", "", 0, "max_substeps"};
  if (!(s.motion_fraction > 0 && s.motion_fraction <= 1))
    return Error{"must be in (0, 1]: the closing motion per sub-step, in radii of the smaller body", "", 0, "motion_fraction"};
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
  solves += o.solves;
  direct_solves += o.direct_solves;
  unconverged_solves += o.unconverged_solves;
  factorizations += o.factorizations;
  substeps = std::max(substeps, o.substeps);
  substepped_bodies += o.substepped_bodies;
  sleeping_bodies += o.sleeping_bodies;
  contact_rounds += o.contact_rounds;
  contact_space_rounds += o.contact_space_rounds;
  worst_residual = std::max(worst_residual, o.worst_residual);
  return *this;
}

StepProfile StepProfile::scaled(double f) const {
  StepProfile p = *this;
  for (double* v : {&p.external_ms, &p.control_ms, &p.factor_ms, &p.rotations_ms, &p.forces_ms, &p.solve_ms, &p.collision_ms,
                    &p.refit_ms, &p.broad_ms, &p.narrow_ms, &p.response_ms, &p.integrate_ms, &p.total_ms, &p.contact_rounds,
                    &p.contact_space_rounds})
    *v *= f;
  p.iterations = std::lround(p.iterations * f);
  p.solves = std::lround(p.solves * f);
  p.sleeping_bodies = std::lround(p.sleeping_bodies * f);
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

StepStatus World::input_problem() const {
  // Messages are built only for a problem found: the check runs every step, without allocating.
  const auto bad = [](Index b, std::string what) { return StepStatus{StepCode::invalid_input, b, std::move(what) + "; nothing was stepped"}; };
  if (auto st = validate(settings_); !st) return bad(-1, "world settings: " + st.error().message());
  if (!std::isfinite(time_)) return bad(-1, "the world's time is not finite");
  for (const Obstacle& o : obstacles_)
    if (auto st = validate(o); !st) return bad(-1, "obstacle '" + o.name + "': " + st.error().message());
  for (Index b = 0; b < num_bodies(); ++b) {
    const Body& body = *bodies_[b];
    const auto who = [&] { return "body '" + body.name() + "': "; };
    const Index n = body.num_nodes(), tets = body.rest().num_tets();
    const auto wrong_size = [&](const char* field, Eigen::Index size, const std::string& want) {
      return bad(b, who() + field + " has " + std::to_string(size) + " entries, not " + want);
    };
    const auto three_n = [&] { return std::to_string(3 * n) + " (3 per node)"; };
    if (body.x.size() != 3 * n) return wrong_size("x", body.x.size(), three_n());
    if (body.v.size() != 3 * n) return wrong_size("v", body.v.size(), three_n());
    if (body.user_force.size() != 0 && body.user_force.size() != 3 * n)
      return wrong_size("user_force", body.user_force.size(), "0 or " + three_n());
    if (static_cast<Index>(body.fixed.size()) != n)
      return wrong_size("fixed", static_cast<Eigen::Index>(body.fixed.size()), std::to_string(n) + " (1 per node)");
    if (const auto c = static_cast<Index>(body.control_strain.size()); c > 1 && c != tets)
      return wrong_size("control_strain", c, "0, 1 or " + std::to_string(tets) + " (1 per tet)");
    if (auto st = validate(body.solver_settings()); !st) return bad(b, who() + "solver: " + st.error().message());
    if (body.squash_stretch)
      if (auto st = validate(*body.squash_stretch); !st) return bad(b, who() + "squash_stretch: " + st.error().message());
    if (auto st = validate(body.goals, n); !st) return bad(b, who() + "goals: " + st.error().message());
  }
  return {};
}

StepStatus World::step() {
  if (StepStatus st = input_problem(); !st.ok()) return st;
  const Real h = settings_.time_step;
  const Index nb = num_bodies();
  StepProfile prof;
  StepStatus status;
  solves_.assign(nb, SolveReport{});
  failures_.assign(nb, std::string());
  problems_.assign(nb, StepCode::ok);
  const auto t0 = std::chrono::steady_clock::now();
  if (steps_ == 0) contact_.refit_all();  // bodies placed after they were added
  merged_events_ = false;  // the squash of this step reads the last (sub-)step's events
  if (!sleep_) sleep_ = std::make_shared<SleepTracker>();
  const SleepTracker::View view{bodies_, obstacles_, time_, h, settings_.gravity};
  // Sleepers changed from outside wake first; a world with every body asleep has no islands to
  // plan (nothing can reach a sleeper but an awake body, and none is).
  sleep_->wake_disturbed(settings_.sleep, view);
  const bool all_asleep = nb > 0 && sleep_->count() == nb;
  if (!all_asleep) {
    separate_deep_overlaps();
    meeting_pairs();
  }
  const StepScratch& w = step_scratch_;
  const std::vector<char>& awake =
      all_asleep ? sleep_->awake() : sleep_->plan(settings_.sleep, view, w.spheres, w.margins, w.pairs);
  // Sleepers are held as the sub-steps' idle bodies are (their contacts and events kept).
  const bool sleeping = sleep_->any();
  if (sleeping) contact_.hold_events(awake);
  prof.sleeping_bodies = sleep_->count();
  if (sleep_->count() == nb && nb > 0) {
    substeps_.assign(nb, 1);
  } else {
    plan_substeps();
  }
  const std::vector<int>& k = substeps_;
  const int most = k.empty() ? 1 : *std::max_element(k.begin(), k.end());
  std::vector<char>& active = step_scratch_.active;
  if (most <= 1) {
    if (!sleeping) advance({}, h, prof, status);
    else if (sleep_->count() < nb) advance(awake, h, prof, status);
  } else {
    // The bodies that need no sub-steps make one step; each island that does makes its own, at
    // its own time (no contact joins an island to the rest of the world within this step).
    const Real start = time_;
    active.assign(nb, 0);
    for (Index b = 0; b < nb; ++b) active[b] = k[b] == 1 && awake[b];
    if (std::find(active.begin(), active.end(), 1) != active.end()) advance(active, h, prof, status);
    std::vector<ContactEvent> island_events;
    std::vector<int> counts(k.begin(), k.end());
    std::sort(counts.begin(), counts.end());
    counts.erase(std::unique(counts.begin(), counts.end()), counts.end());
    for (int n : counts) {
      if (n == 1) continue;
      for (Index b = 0; b < nb; ++b) active[b] = k[b] == n;
      for (int j = 0; j < n && !status.failed(); ++j) {
        time_ = start + h * j / n;
        advance(active, h / n, prof, status);
        for (const ContactEvent& ev : contact_.events())
          if (k[ev.body] == n) island_events.push_back(ev);
      }
    }
    time_ = start;
    merge_events(k, island_events);
    prof.substeps = most;
    prof.substepped_bodies = std::count_if(k.begin(), k.end(), [](int n) { return n > 1; });
  }
  time_ += h;
  ++steps_;
  // Which of the bodies that stepped were quiet: their fastest node over the step, of the
  // velocities they moved with and those they keep, and of how much its velocity changed (a body
  // at the top of its flight moves at nothing, but gravity changes its velocity by g h).
  if (settings_.sleep.enabled) {
    std::vector<Real>& speed = step_scratch_.speed;
    speed.assign(nb, 0);
    executor_->parallel_for(nb, [&](Index b) {
      if (!awake[b]) return;
      const VecX& v = bodies_[b]->v;
      const VecX& moved = contact_.body_step(b).v_new;
      const VecX& before = scratch_[b].v_prev;  // (the last sub-step's start, if it was sub-stepped)
      Real s2 = 0;
      for (Index i = 0; i < bodies_[b]->num_nodes(); ++i) {
        s2 = std::max(s2, Vec3(node(v, i)).squaredNorm());
        if (moved.size() == v.size()) s2 = std::max(s2, Vec3(node(moved, i)).squaredNorm());
        if (before.size() == v.size()) s2 = std::max(s2, (Vec3(node(v, i)) - Vec3(node(before, i))).squaredNorm());
      }
      speed[b] = std::sqrt(s2);
    });
    sleep_->observe(settings_.sleep, SleepTracker::View{bodies_, obstacles_, time_, h, settings_.gravity}, speed);
  }
  prof.total_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  profile_ = prof;
  // Energy that grew without a source is reported (the step is kept).
  if (!energy_monitor_) energy_monitor_ = std::make_shared<EnergyMonitor>();
  if (status.ok())
    if (auto grew = energy_monitor_->observe(*this)) status = *grew;
  return status;
}

bool World::asleep(Index i) const { return sleep_ && sleep_->asleep(i); }

void World::wake(Index i) {
  if (i < 0 || i >= num_bodies()) return;
  if (!sleep_) sleep_ = std::make_shared<SleepTracker>();
  sleep_->wake(i);
}

Index World::num_asleep() const { return sleep_ ? sleep_->count() : 0; }

void World::merge_events(const std::vector<int>& substeps, const std::vector<ContactEvent>& island_events) {
  step_events_.clear();
  for (const ContactEvent& ev : contact_.events())
    if (substeps[ev.body] == 1) step_events_.push_back(ev);
  // Per (body, other), in order of first appearance over the sub-steps.
  std::vector<std::pair<Index, std::string>> order;
  std::map<std::pair<Index, std::string>, std::vector<const ContactEvent*>> seen;
  for (const ContactEvent& ev : island_events) {
    auto& list = seen[{ev.body, ev.obstacle}];
    if (list.empty()) order.emplace_back(ev.body, ev.obstacle);
    list.push_back(&ev);
  }
  for (const auto& key : order) {
    const auto& list = seen[key];
    const ContactEvent* touching = nullptr;  // the last event with contact
    ContactEvent sum;
    bool began = false;
    for (const ContactEvent* ev : list) {
      began |= ev->stage == ContactStage::begin;
      if (ev->stage == ContactStage::end) continue;
      touching = ev;
      sum.impulse += ev->impulse;
      sum.approach_speed = std::max(sum.approach_speed, ev->approach_speed);
      sum.max_penetration = std::max(sum.max_penetration, ev->max_penetration);
      sum.separating = sum.separating || ev->separating;
    }
    if (touching) {
      ContactEvent ev = *touching;
      ev.impulse = sum.impulse;
      ev.approach_speed = sum.approach_speed;
      ev.max_penetration = sum.max_penetration;
      ev.separating = sum.separating;
      if (began) ev.stage = ContactStage::begin;
      step_events_.push_back(ev);
    }
    if (list.back()->stage == ContactStage::end) step_events_.push_back(*list.back());
  }
  merged_events_ = true;
}

void World::meeting_pairs() {
  const Index nb = num_bodies();
  const Real h = settings_.time_step;
  StepScratch& w = step_scratch_;
  std::vector<Sphere>& roots = w.spheres;
  std::vector<Real>& margins = w.margins;
  std::vector<Vec3>& com_velocity = w.com_velocity;
  std::vector<Real>& spread = w.spread;  // fastest surface node relative to the centre of mass, m/s
  std::vector<Real>& size = w.size;      // radius of the sphere of the body's rest volume, m
  roots.resize(nb);
  margins.assign(nb, 0);
  com_velocity.assign(nb, Vec3::Zero());
  spread.assign(nb, 0);
  size.assign(nb, 0);
  w.pairs.clear();
  const bool substeps = settings_.substeps.max_substeps > 1;
  if (!(substeps || settings_.sleep.enabled) || nb < 1) return;
  const bool obstacles_moving = std::any_of(obstacles_.begin(), obstacles_.end(), [](const Obstacle& o) { return o.motion.moving(); });
  for (Index b = 0; b < nb; ++b) {
    const SphereTree& tree = contact_.tree(b);
    const Body& body = *bodies_[b];
    if (tree.empty()) {
      roots[b] = {Vec3::Zero(), -1e30};  // never meets another body
      continue;
    }
    roots[b] = bounding_sphere(body);
    size[b] = std::min(roots[b].radius, volume_radius(body));
    com_velocity[b] = body.com_velocity();
    Real vmax = 0;
    for (Index i : tree.vertices()) {
      vmax = std::max(vmax, Vec3(node(body.v, i)).squaredNorm());
      spread[b] = std::max(spread[b], (Vec3(node(body.v, i)) - com_velocity[b]).norm());
    }
    // Twice the motion, as the contact solver grows the reach of obstacles: the step's solve can
    // speed a body up (gravity, contacts), and an island must hold every pair the step finds. A
    // user force speeds it up by up to |f|/m h, and a moving obstacle within reach can carry it
    // along with its surface (a paddle swatting one ball into the next).
    Real push = 0;  // the largest user-force acceleration of a node, m/s²
    if (body.user_force.size() == body.x.size())
      for (Index i = 0; i < body.num_nodes(); ++i) push = std::max(push, Vec3(node(body.user_force, i)).norm() / body.rest().mass[i]);
    margins[b] = 2 * h * std::sqrt(vmax) + (settings_.gravity.norm() + push) * h * h + settings_.body_contact.skin;
    if (obstacles_moving)
      margins[b] += 2 * moving_obstacle_sweep(obstacles_, {roots[b].center, roots[b].radius + margins[b]}, time_, h);
  }
  if (nb >= 2 && settings_.body_contact.enabled) broad_phase(roots, margins, w.pairs, w.order);
}

void World::plan_substeps() {
  const Index nb = num_bodies();
  const SubstepSettings& ss = settings_.substeps;
  if (ss.max_substeps <= 1 || nb < 2 || !settings_.body_contact.enabled) return substeps_.assign(nb, 1);
  const Real h = settings_.time_step;
  StepScratch& w = step_scratch_;
  const std::vector<Sphere>& roots = w.spheres;
  const std::vector<Vec3>& com_velocity = w.com_velocity;
  const std::vector<Real>& spread = w.spread;
  const std::vector<Real>& size = w.size;
  // Islands (union–find over the pairs that can meet), each with the sub-steps its fastest pair needs.
  DisjointSets& islands = w.islands;
  islands.reset(nb);
  std::vector<int>& need = w.need;
  need.assign(nb, 1);
  for (const auto& [a, b] : w.pairs) {
    const Vec3 d = roots[b].center - roots[a].center;
    const Vec3 dv = com_velocity[b] - com_velocity[a];
    // An impact starts sub-steps when the centres approach fast; it keeps them while the surfaces
    // close fast: the centres slow down while the far sides still fly on. (Jostling in a pile, fast
    // surface motion with the centres at rest, starts none.)
    const Real centres = d.norm() > 0 ? std::max<Real>(0, -dv.dot(d) / d.norm()) : 0;
    // (substeps_ still holds the last step's plan here.)
    const bool impact = substeps_.size() == static_cast<std::size_t>(nb) && (substeps_[a] > 1 || substeps_[b] > 1);
    const Real closing = centres + (impact ? spread[a] + spread[b] : 0);
    const Real radius = std::min(size[a], size[b]);
    const Real motion = h * closing;
    int n = 1;
    const Real gap = d.norm() - roots[a].radius - roots[b].radius;  // bounding spheres: at most
    if (radius > 0 && gap < motion && (motion > radius || closing > std::min(wave_speed(*bodies_[a]), wave_speed(*bodies_[b]))))
      n = static_cast<int>(std::min<Real>(ss.max_substeps, std::ceil(motion / (ss.motion_fraction * radius))));
    const Index ra = islands.find(a), rb = islands.join(a, b);
    need[rb] = std::max({need[rb], need[ra], n});
  }
  substeps_.resize(nb);
  for (Index b = 0; b < nb; ++b) substeps_[b] = std::max(1, need[islands.find(b)]);
}

void World::separate_deep_overlaps() {
  const Index nb = num_bodies();
  if (nb < 2 || !settings_.body_contact.enabled) return contact_.set_deep_pairs({});
  std::vector<Sphere>& spheres = step_scratch_.spheres;
  touching_pairs(spheres, step_scratch_.pairs, step_scratch_.order);
  const auto& pairs = step_scratch_.pairs;
  std::vector<Vec3>& com = step_scratch_.com;
  com.resize(nb);
  for (Index b = 0; b < nb; ++b) com[b] = bodies_[b]->center_of_mass();
  // A pair becomes deep when a's centre of mass is inside b's closed surface by more than a quarter
  // of b's size (the radius of the sphere of its volume), and stays deep until the centre is out: a
  // centre near b's surface is a pile's ordinary deep contact, which the node contacts resolve, and
  // pairwise separation along centre lines would accelerate a column of such contacts without bound.
  const auto inside = [&](Index a, Index b, Real depth) {
    const SphereTree& tree = contact_.tree(b);
    if (tree.empty() || !tree.closed() || (com[a] - spheres[b].center).norm() > spheres[b].radius) return false;
    return tree.signed_distance(bodies_[b]->x, com[a], 2 * spheres[b].radius) < -depth * volume_radius(*bodies_[b]);
  };
  // Coincident centres: a direction across gravity (sideways, not into the ground), fixed.
  const Vec3 g = settings_.gravity;
  Vec3 across = g.cross(Vec3::UnitZ());
  if (across.norm() < 1e-9 * std::max<Real>(1, g.norm())) across = Vec3::UnitX();
  across.normalize();
  std::vector<ContactSolver::DeepPair>& deep = step_scratch_.deep;
  std::vector<std::pair<Index, Index>>& still = step_scratch_.still_deep;  // sorted, as pairs are
  deep.clear();
  still.clear();
  for (const auto& [a, b] : pairs) {
    const Real depth = std::binary_search(deep_pairs_.begin(), deep_pairs_.end(), std::pair{a, b}) ? 0 : 0.25;
    if (!inside(a, b, depth) && !inside(b, a, depth)) continue;
    still.push_back({a, b});
    const Vec3 d = com[b] - com[a];
    deep.push_back({a, b, d.norm() > 1e-6 * spheres[a].radius ? Vec3(d.normalized()) : across});
  }
  contact_.set_deep_pairs(deep);
  deep_pairs_.swap(still);
}

void World::advance(std::span<const char> active, Real h, StepProfile& prof, StepStatus& status) {
  const Vec3 g = settings_.gravity;
  const Index nb = num_bodies();
  const auto on = [&](Index b) { return active.empty() || active[b] != 0; };
  for (Index b = 0; b < nb; ++b)
    if (on(b)) failures_[b].clear(), problems_[b] = StepCode::ok;
  contact_.begin_step(obstacles_, time_, h, steps_, executor_.get(), active);

  {  // 1. external forces: the step's start kept (for a non-finite body's restore) and drags;
     //    gravity and user forces enter the solve's right-hand side in 5
    PhaseTimer timer(prof.external_ms);
    executor_->parallel_for(nb, [&](Index b) {
      if (!on(b)) return;
      Body& body = *bodies_[b];
      Scratch& s = scratch_[b];
      s.x_prev = body.x;
      s.v_prev = body.v;
      // A drag: its implicit spring as the grabbed node's velocity in every solve of the step.
      body.solver().set_prescribed_velocities(drag_constraints(body, h));
    });
  }
  {  // 2. control: the squash-and-stretch controller sets the control strain of bodies that have
     //    settings (others keep the user's); the control forces follow the rotations, after phase 3
    PhaseTimer timer(prof.control_ms);
    executor_->parallel_for(nb, [&](Index b) {
      if (!on(b)) return;
      Body& body = *bodies_[b];
      Scratch& s = scratch_[b];
      // Empty for a body without the controller (a 1000-ball pile: 1.1 MB each).
      if (body.squash_stretch || !body.goals.empty()) s.f_momentum.setZero(body.x.size());
      else s.f_momentum.resize(0);
      update_body_control(*this, b, h, s.f_momentum);  // squash, anticipation, stretch, follow-through, goals
    });
  }
  {  // 3a. factorisations: each solver gets the factor for this (h, fixed set), built by the
     //     first body of its rest model that needs it (usually only at the first step)
    PhaseTimer timer(prof.factor_ms);
    configured_.resize(bodies_.size(), nullptr);
    executor_->parallel_for(nb, [&](Index b) {
      if (!on(b)) return;
      Body& body = *bodies_[b];
      configure_solver(b);
      if (auto st = body.solver().prepare(h, body.fixed); !st) failures_[b] = detail::solver_setup_failure(body.rest().material, h, st.error().reason);
      contact_.body_step(b).skip = !failures_[b].empty();
    });
  }
  {  // 3. rotations (split: the start of its step at x(n), v(n))
    PhaseTimer timer(prof.rotations_ms);
    executor_->parallel_for(nb, [&](Index b) {
      if (!on(b)) return;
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
      if (!on(b)) return;
      Body& body = *bodies_[b];
      VecX& fc = scratch_[b].f_control;  // empty for a body without control forces
      if (body.solver().handles_control()) {
        body.solver().set_control_strain(&body.control_strain);
        fc.resize(0);
        return;
      }
      if (body.control_strain.empty() || !failures_[b].empty()) {
        fc.resize(0);
        return;
      }
      fc.setZero(body.x.size());
      add_control_forces(body.rest(), body.solver(), body.control_strain, fc);
      if (!body.has_pinned_nodes()) remove_net_torque(body.rest().mass, body.x, fc);
    });
  }
  {  // 4. internal forces and rotated stiffness
    PhaseTimer timer(prof.forces_ms);
    executor_->parallel_for(nb, [&](Index b) {
      if (!on(b)) return;
      if (failures_[b].empty()) bodies_[b]->solver().internal_forces(bodies_[b]->x, scratch_[b].f_in);
      else scratch_[b].f_in.setZero(bodies_[b]->x.size());
    });
  }
  {  // 5. implicit solve: (M + hD + h²K) v(n+1) = M v(n) + h (f_in + f_ext + f_c)      (5)(6)
    PhaseTimer timer(prof.solve_ms);
    executor_->parallel_for(nb, [&](Index b) {
      if (!on(b)) return;
      Body& body = *bodies_[b];
      Scratch& s = scratch_[b];
      ContactBodyStep& c = contact_.body_step(b);
      // External forces, user forces and gravity (nothing between phase 1 and here changes them):
      // a buffer of the thread's, not one per body.
      struct ExternalScratch {
        VecX f;
      };
      VecX& f_ext = detail::thread_scratch<ExternalScratch>(body.x.size()).f;
      if (body.user_force.size() > 0) f_ext = body.user_force;
      else f_ext.setZero(body.x.size());  // (empty: no user forces)
      for (Index i = 0; i < body.num_nodes(); ++i) node(f_ext, i) += body.rest().mass[i] * g;
      c.rhs = s.f_in + f_ext;
      if (s.f_control.size() > 0) c.rhs += s.f_control;
      if (s.f_momentum.size() > 0) c.rhs += s.f_momentum;
      c.rhs *= h;
      for (Index i = 0; i < body.num_nodes(); ++i) node(c.rhs, i) += body.rest().mass[i] * node(body.v, i);
      // Warm start: v(n) plus the external impulse, exact for uniform fields such as gravity.
      c.v_new = body.v;
      for (Index i = 0; i < body.num_nodes(); ++i) node(c.v_new, i) += (h / body.rest().mass[i]) * node(f_ext, i);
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
  {  // 7. integrate positions; a non-finite body is restored and reported
    PhaseTimer timer(prof.integrate_ms);
    executor_->parallel_for(nb, [&](Index b) {
      if (!on(b)) return;
      Body& body = *bodies_[b];
      const ContactBodyStep& c = contact_.body_step(b);
      if (turns_exactly(body, h)) {
        advance_turning(body, c.v_new, c.v_keep, h);
      } else {
        body.x += h * c.v_new;
        body.v = c.v_keep;
      }
      // The state's checks (scans of x and v), per body in parallel; the kind of failure is told
      // before a restore makes the state finite again.
      if (!failures_[b].empty()) problems_[b] = StepCode::solver_failed;
      else if (failures_[b] = state_problem(body); !failures_[b].empty())
        problems_[b] = body.finite() ? StepCode::out_of_bounds : StepCode::non_finite;
    });
    for (Index b = 0; b < nb; ++b) {
      if (!on(b)) continue;
      Body& body = *bodies_[b];
      const SolveReport& r = solves_[b] = contact_.body_step(b).report;
      const std::string& bad = failures_[b];
      if (!bad.empty()) {
        body.x = scratch_[b].x_prev;
        body.v = scratch_[b].v_prev;
        if (!status.failed()) status = {problems_[b], b, "body '" + body.name() + "' " + bad + "; its state was restored"};
      } else if (!r.converged && status.ok()) {
        char text[160];
        std::snprintf(text, sizeof text, "': the %s solver stopped at relative residual %.3g after %d iterations (no direct fallback for it)",
                      std::string(to_string(body.solver().kind())).c_str(), r.relative_residual, r.iterations);
        status = {StepCode::not_converged, b, "body '" + body.name() + text};
      }
      prof.iterations += r.iterations;
      prof.solves += r.solves;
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
  prof.refit_ms += contact_.times().refit_ms;
  prof.broad_ms += contact_.times().broad_ms;
  prof.narrow_ms += contact_.times().narrow_ms;
  prof.response_ms += contact_.times().response_ms;
  prof.contact_rounds += contact_.times().rounds;
  prof.contact_space_rounds += contact_.times().space_rounds;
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
    return "left the world bounds (|coordinate| > " + figure(settings_.max_coordinate) + " m)";
  Real vmax = 0;
  for (Index i = 0; i < body.num_nodes(); ++i) vmax = std::max(vmax, Vec3(node(body.v, i)).squaredNorm());
  if (std::sqrt(vmax) > settings_.max_speed)
    return "moved faster than the world's speed bound (" + figure(settings_.max_speed) + " m/s)";
  return {};
}

Real World::penetration(Index i) const {
  const Body& body = *bodies_[i];
  Real depth = 0;
  for (const Obstacle& o : obstacles_) depth = std::max(depth, obstacle_penetration(o, time_, body.x));
  for (Index j = 0; j < num_bodies(); ++j)
    if (j != i) depth = std::max(depth, body_penetration(i, j));
  return depth;
}

namespace {

/// What one contact event says of its body's penetration (see World::penetration_in_contact).
Real event_penetration(const ContactEvent& ev, const std::vector<Obstacle>& obstacles, Real t, const VecX& x) {
  if (ev.stage == ContactStage::end) return 0;
  // Body contacts: the deepest contact's gap, measured by the contact solver at the step's start
  // (the last step's end); geometric queries per surface node were 15% of a pile run's wall time.
  if (ev.other_body >= 0) return ev.max_penetration;
  Real depth = 0;
  for (const Obstacle& o : obstacles)
    if (o.name == ev.obstacle) depth = std::max(depth, obstacle_penetration(o, t, x));
  return depth;
}

}  // namespace

Real World::penetration_in_contact(Index i) const {
  Real depth = 0;
  for (const ContactEvent& ev : contacts())
    if (ev.body == i) depth = std::max(depth, event_penetration(ev, obstacles_, time_, bodies_[i]->x));
  return depth;
}

std::vector<Real> World::penetrations_in_contact() const {
  std::vector<Real> depth(bodies_.size(), 0);
  for (const ContactEvent& ev : contacts())
    if (ev.body >= 0 && ev.body < num_bodies())
      depth[ev.body] = std::max(depth[ev.body], event_penetration(ev, obstacles_, time_, bodies_[ev.body]->x));
  return depth;
}

Real World::body_penetration(Index i, Index j, bool all_nodes) const {
  return body_penetration(i, j, bounding_sphere(*bodies_[i]), bounding_sphere(*bodies_[j]), all_nodes);
}

Real World::body_penetration(Index i, Index j, const Sphere& ri, const Sphere& rj, bool all_nodes) const {
  const SphereTree& tree = contact_.tree(i);
  const SphereTree& other = contact_.tree(j);
  if (tree.empty() || other.empty() || !other.closed()) return 0;
  if ((ri.center - rj.center).norm() > ri.radius + rj.radius) return 0;
  const VecX& x = bodies_[i]->x;
  Real depth = 0;
  const auto test = [&](Index v) {
    const Vec3 p = node(x, v);
    if ((p - rj.center).norm() > rj.radius) return;
    depth = std::max(depth, -other.signed_distance(bodies_[j]->x, p, 2 * rj.radius));
  };
  if (all_nodes)
    for (Index v = 0; v < bodies_[i]->num_nodes(); ++v) test(v);
  else
    for (Index v : tree.vertices()) test(v);
  return depth;
}

void World::touching_pairs(std::vector<Sphere>& spheres, std::vector<std::pair<Index, Index>>& pairs, std::vector<Index>& order) const {
  spheres.resize(bodies_.size());
  for (std::size_t b = 0; b < bodies_.size(); ++b)
    spheres[b] = contact_.tree(static_cast<Index>(b)).empty() ? Sphere{Vec3::Zero(), -1e30} : bounding_sphere(*bodies_[b]);
  broad_phase(spheres, {}, pairs, order);  // no margins: the spheres as they are
}

std::vector<Real> World::penetrations() const {
  std::vector<Real> depth(bodies_.size(), 0);
  for (std::size_t b = 0; b < bodies_.size(); ++b)
    for (const Obstacle& o : obstacles_) depth[b] = std::max(depth[b], obstacle_penetration(o, time_, bodies_[b]->x));
  // Only the pairs whose bounding spheres meet (a pile of 1000 bodies: a few thousand, not 10⁶).
  std::vector<Sphere> spheres;
  std::vector<std::pair<Index, Index>> pairs;
  std::vector<Index> order;
  touching_pairs(spheres, pairs, order);
  for (const auto& [i, j] : pairs) {
    depth[i] = std::max(depth[i], body_penetration(i, j, spheres[i], spheres[j]));
    depth[j] = std::max(depth[j], body_penetration(j, i, spheres[j], spheres[i]));
  }
  return depth;
}

std::vector<World::Overlap> World::overlaps(Real tolerance) {
  contact_.refit_all();
  std::vector<Sphere> spheres;
  std::vector<std::pair<Index, Index>> pairs;  // sorted by (i, j)
  std::vector<Index> order;
  touching_pairs(spheres, pairs, order);
  std::vector<Overlap> out;
  auto pair = pairs.begin();
  for (Index i = 0; i < num_bodies(); ++i) {
    for (const Obstacle& o : obstacles_)
      if (const Real d = obstacle_penetration(o, time_, bodies_[i]->x); d > tolerance) out.push_back({i, -1, o.name, d});
    for (; pair != pairs.end() && pair->first == i; ++pair) {
      const Index j = pair->second;
      const Real d = std::max(body_penetration(i, j, spheres[i], spheres[j], true), body_penetration(j, i, spheres[j], spheres[i], true));
      if (d > tolerance) out.push_back({i, j, bodies_[j]->name(), d});
    }
  }
  return out;
}

Real World::total_energy() const {
  Real e = 0;
  for (const auto& b : bodies_) e += b->kinetic_energy() + b->elastic_energy() + b->gravity_potential(settings_.gravity);
  return e;
}

}  // namespace toonfem
