// The World owns bodies and obstacles and advances them by one implicit-Euler step in the named
// phases of DESIGN §7, each timed into a StepProfile. Bodies are independent linear systems and are
// stepped in parallel through the Executor; the step never throws, it returns a StepStatus.
#pragma once

#include <memory>
#include <set>
#include <span>
#include <string>
#include <vector>

#include "toonfem/collide/body_contact.hpp"
#include "toonfem/collide/contact_solver.hpp"
#include "toonfem/collide/ground_plane.hpp"
#include "toonfem/collide/obstacle.hpp"
#include "toonfem/collide/sphere_tree.hpp"
#include "toonfem/math/disjoint_sets.hpp"
#include "toonfem/world/body.hpp"
#include "toonfem/world/executor.hpp"

namespace toonfem {

/// Adaptive sub-steps for fast impacts between bodies (docs/collision.md). Before a step the world
/// groups bodies into islands (bodies whose bounding spheres, grown by their motion, can meet within
/// the step). An island with a pair that closes faster than its elastic wave speed, or by more than
/// the smaller body's radius within the step, makes k steps of h/k, k = ⌈closing motion /
/// (motion_fraction · radius)⌉ ≤ max_substeps; the rest of the world makes one step of h.
struct SubstepSettings {
  int max_substeps = 32;       ///< 1: never sub-step
  Real motion_fraction = 0.4;  ///< closing motion per sub-step, in radii of the smaller body (0, 1]
};

Status validate(const SubstepSettings& settings);

/// Sleeping (docs/collision.md, "Sleeping"): bodies at rest stop being stepped until something
/// disturbs them, as in game physics engines. Before each step the world groups bodies into islands
/// (those whose bounding spheres, grown by their motion, can meet within the step, as for
/// sub-steps). An island falls asleep once every one of its bodies has been quiet for `time`:
/// no node faster than `speed` (and no drag, no goal shapes, no squash in progress or control
/// strain still changing, no moving obstacle within reach). A sleeping body keeps its shape and
/// contacts and has zero velocity; it wakes with its island when an awake body can reach it, a
/// moving obstacle comes within reach, or its state is changed from outside (x, v, user_force,
/// fixed, control strain, squash_stretch, its solver, a drag, goal shapes; the world's gravity,
/// obstacles or clock; World::wake does it explicitly).
struct SleepSettings {
  bool enabled = true;
  Real speed = 0.01;  ///< m/s (≥ 0): a body is quiet while no node moves faster
  Real time = 0.5;    ///< s (≥ 0): how long an island's bodies must all be quiet before it sleeps
};

Status validate(const SleepSettings& settings);

struct WorldSettings {
  Vec3 gravity = Vec3(0, -9.81, 0);  ///< m/s²
  Real time_step = 1.0 / 60.0;       ///< h, s (> 0)
  BodyContactSettings body_contact;  ///< deformable–deformable contact
  SphereTreeSettings sphere_tree;    ///< how each body's sphere tree is built
  SubstepSettings substeps;          ///< sub-steps for islands of fast-colliding bodies
  SleepSettings sleep;               ///< islands of bodies at rest stop being stepped
  /// A body with a node farther than this from the origin has left the world: the step fails
  /// (status out_of_bounds) instead of simulating it into overflow, m.
  Real max_coordinate = 1e6;
  /// A node faster than this fails the step the same way, m/s.
  Real max_speed = 1e5;
  /// Told about factorisations that take longer than a second (body rest systems, direct solves).
  FactorProgressFn factor_progress;
};

Status validate(const WorldSettings& settings);

/// Milliseconds spent in each phase of one step (or the mean over several), the paper's Table 1
/// columns. Summed over bodies where bodies run in parallel: the wall time of the phase.
struct StepProfile {
  double external_ms = 0;   ///< 1. gravity and user forces
  double control_ms = 0;    ///< 2. squash-and-stretch control forces
  double factor_ms = 0;     ///< 3a. sparse factorisations (first step, changes of h or pins; direct fallbacks)
  double rotations_ms = 0;  ///< 3. element or body rotations
  double forces_ms = 0;     ///< 4. internal forces and rotated stiffness
  double solve_ms = 0;      ///< 5. implicit solve
  double collision_ms = 0;  ///< 6. collision detection and response, made of:
  double refit_ms = 0;      ///<    sphere-tree refits
  double broad_ms = 0;      ///<    broad phase over bodies and obstacles
  double narrow_ms = 0;     ///<    sphere tree against sphere tree, node against triangles
  double response_ms = 0;   ///<    obstacle re-solves, body–body impulses, friction, events
  double integrate_ms = 0;  ///< 7. position update and checks
  double total_ms = 0;
  long iterations = 0;      ///< PCG iterations (split: passes) summed over bodies
  long solves = 0;          ///< linear solves summed over bodies: each body's first solve and its contact re-solves
  Real worst_residual = 0;  ///< largest relative residual of any body's solve
  long direct_solves = 0;   ///< solves PCG did not converge on, redone by the direct fallback
  long unconverged_solves = 0;  ///< solves that missed their tolerance and were kept as they were
  long factorizations = 0;  ///< factorisations done
  int substeps = 1;         ///< the most steps an island of bodies made within this step (max, not summed)
  long substepped_bodies = 0;  ///< bodies that were sub-stepped
  long sleeping_bodies = 0;    ///< bodies asleep in this step (not stepped; SleepSettings)
  double contact_rounds = 0;   ///< body–body re-solve rounds (BodyContactSettings::solve_rounds at most), summed over sub-steps
  double contact_space_rounds = 0;  ///< of them, solved in contact space on the bodies' compliance (docs/collision.md)

  StepProfile& operator+=(const StepProfile& o);
  StepProfile scaled(double factor) const;
};

/// ok; invalid_input: the world's settings, an obstacle or a body's state do not hold together
/// (a vector of the wrong size, a setting its validate() rejects): nothing was stepped;
/// not_converged: a solve missed its tolerance and had no fallback (the step is kept);
/// non_finite, out_of_bounds (past max_coordinate or max_speed), solver_failed (a system could not
/// be factored): the body was restored to its state before the step and the run should stop;
/// energy_growth: a body's energy grew without an external source (no drag, control, moving
/// obstacle or other body touching it) over the last steps (world/energy_monitor.hpp): reported,
/// the step is kept.
enum class StepCode { ok, not_converged, non_finite, out_of_bounds, solver_failed, energy_growth, invalid_input };
const char* to_string(StepCode code);

struct StepStatus {
  StepCode code = StepCode::ok;
  Index body = -1;          ///< the body concerned, if any
  std::string message;
  bool ok() const { return code == StepCode::ok; }
  /// A non-finite, out-of-bounds or unsolvable state is a failure; a solve that missed its
  /// tolerance is reported but the step kept.
  bool failed() const { return code != StepCode::ok && code != StepCode::not_converged && code != StepCode::energy_growth; }
};

class EnergyMonitor;
class SleepTracker;

class World {
 public:
  explicit World(WorldSettings settings = {}, std::unique_ptr<Executor> executor = nullptr);

  const WorldSettings& settings() const { return settings_; }
  /// Changing h makes GRS and hybrid refactor G0 at the next step.
  void set_time_step(Real h) { settings_.time_step = h; }
  void set_gravity(const Vec3& g) { settings_.gravity = g; }
  /// Sleeping from the next step on (turning it off wakes every body).
  void set_sleep(const SleepSettings& s) { settings_.sleep = s; }
  /// Told about factorisations that take longer than a second (from the next step on).
  void set_factor_progress(FactorProgressFn fn) {
    settings_.factor_progress = std::move(fn);
    configured_.assign(configured_.size(), nullptr);
  }

  Body& add_body(std::string name, std::shared_ptr<const RestModel> rest, const SolverSettings& solver = {});
  /// Adds the plane as an obstacle (collide/obstacle.hpp).
  void add_plane(const GroundPlane& plane) { add_obstacle(make_obstacle(plane)); }
  /// Adds a static or kinematic obstacle; validate(obstacle) must hold.
  void add_obstacle(Obstacle obstacle) { obstacles_.push_back(std::move(obstacle)); }

  Index num_bodies() const { return static_cast<Index>(bodies_.size()); }
  Body& body(Index i) { return *bodies_[i]; }
  const Body& body(Index i) const { return *bodies_[i]; }
  const std::vector<Obstacle>& obstacles() const { return obstacles_; }
  std::vector<Obstacle>& obstacles() { return obstacles_; }
  /// Body i's sphere tree, refit to its positions at the end of the last step (or when added).
  const SphereTree& sphere_tree(Index i) const { return contact_.tree(i); }

  /// Advances every body by h = settings().time_step. A body whose state would become non-finite
  /// is restored to its state before the step and the status says which. Checked first, and not
  /// stepped if it fails (status invalid_input, naming what): the settings, the time, the
  /// obstacles, and each body's x, v, user_force, fixed and control_strain sizes, solver,
  /// squash-and-stretch and goal settings.
  StepStatus step();

  const StepProfile& last_profile() const { return profile_; }
  const std::vector<SolveReport>& last_solves() const { return solves_; }
  /// Contact events of the last step: one per (body, obstacle) and per (body, other body) pair that
  /// touched (stage begin or persist), and one with stage end for each pair that stopped touching
  /// (a contact lives while its pair touched within the last 3 steps: one-step flicker is no new impact).
  /// A sub-stepped body's events sum its sub-steps: impulses added, the deepest penetration and
  /// fastest approach kept, `begin` if the contact began in any of them.
  const std::vector<ContactEvent>& contacts() const { return merged_events_ ? step_events_ : contact_.events(); }
  /// The node-level body–body contacts of the last step, with their impulses.
  const std::vector<BodyContact>& body_contacts() const { return contact_.body_contacts(); }
  Real time() const { return time_; }
  /// Sets the clock (kinematic obstacles move by it): a world rebuilt from its scene continues at
  /// the time it was (the viewer's "apply material"); frames taken between two steps are drawn at
  /// their own time (scene/run.hpp).
  void set_time(Real t) { time_ = t; }
  long steps() const { return steps_; }
  /// The executor the world steps its bodies with (for per-body work of its users, e.g. a run's checks).
  Executor& executor() const { return *executor_; }

  /// Deepest penetration of body i's surface into any obstacle or other body at the positions of
  /// the last step's end (or when added), m.
  Real penetration(Index i) const;
  /// penetration() of every body, testing only the pairs of bodies whose bounding spheres meet.
  std::vector<Real> penetrations() const;
  /// Body i's penetration from its last step's contact events: into the obstacles it touched at
  /// the step's end, and the deepest body–body contact's gap the contact solver measured at the
  /// step's start (the step before's end). A fraction of penetration()'s cost in a pile: a run's
  /// per-step diagnostics use it; the start and end of a run use penetrations().
  Real penetration_in_contact(Index i) const;
  /// penetration_in_contact() of every body, from one pass over the events (a per-body call reads
  /// every event: 1000 balls spent 18 ms per step on it).
  std::vector<Real> penetrations_in_contact() const;
  /// A body overlapping an obstacle or another body (other_body ≥ 0) by `depth` m at the current
  /// positions (positions before any step: the scene starts them overlapping).
  struct Overlap {
    Index body = -1;
    Index other_body = -1;
    std::string other;  ///< the obstacle's or other body's name
    Real depth = 0;     ///< m
  };
  /// Every overlap deeper than `tolerance`, m; each pair of bodies once. The contact solver pushes
  /// overlapping nodes apart at up to body_contact.max_separation_speed.
  /// Refits the sphere trees to the current positions first (bodies placed after add_body()).
  std::vector<Overlap> overlaps(Real tolerance);
  /// Total energy: kinetic + elastic + gravitational potential, J.
  Real total_energy() const;

  /// Whether body i sleeps (was not stepped in the last step and will not be in the next unless
  /// woken; SleepSettings).
  bool asleep(Index i) const;
  /// Wakes body i, and with it its island, at the next step (and keeps it awake for at least
  /// SleepSettings::time). Changing a body's state wakes it too (SleepSettings); this is for
  /// anything else a caller knows should move it.
  void wake(Index i);
  /// How many bodies sleep.
  Index num_asleep() const;

 private:
  WorldSettings settings_;
  std::unique_ptr<Executor> executor_;
  std::vector<std::unique_ptr<Body>> bodies_;
  std::vector<Obstacle> obstacles_;
  ContactSolver contact_;  // phase 6, with the bodies' sphere trees and contact state

  /// Gives body b's solver the world's executor and progress callback (again when it was replaced).
  void configure_solver(Index b);
  /// Phases 1–7 of DESIGN §7 for the bodies flagged in `active` (all if empty), over h from time_.
  void advance(std::span<const char> active, Real h, StepProfile& prof, StepStatus& status);
  /// The islands' inputs for sleeping (SleepTracker::plan) and plan_substeps: each body's bounding sphere, the margin
  /// its motion can grow it by within the step, and the pairs that can meet (step_scratch_).
  void meeting_pairs();
  /// Per body: how many steps of h/k it makes in this step (1 for most; SubstepSettings), into
  /// substeps_ (which the plan reads as the last step's).
  void plan_substeps();
  /// Pairs of bodies deep in each other (the centre of mass of one inside the other: started
  /// overlapping, or coincident), which node contacts cannot untangle (a node is pushed out of the
  /// nearest face, often the far one): the contact solver separates them along the line of their
  /// centres (ContactSolver::set_deep_pairs).
  void separate_deep_overlaps();
  /// Why body b's state cannot be kept (non-finite, out of bounds), or empty.
  std::string state_problem(const Body& body) const;
  /// What step() refuses to step (see there), or ok.
  StepStatus input_problem() const;
  /// Deepest node of body i's surface (every node with all_nodes: bodies started on top of each
  /// other have their surfaces on each other's) inside body j's closed surface, m (0 if none or j
  /// is open).
  Real body_penetration(Index i, Index j, bool all_nodes = false) const;
  /// The same with the two bodies' bounding spheres given.
  Real body_penetration(Index i, Index j, const Sphere& ri, const Sphere& rj, bool all_nodes = false) const;
  /// The pairs of bodies with sphere trees whose bounding spheres (filled in; a body without a tree
  /// gets one that meets nothing) meet, sorted.
  /// Into pairs, with order as the sweep's scratch.
  void touching_pairs(std::vector<Sphere>& spheres, std::vector<std::pair<Index, Index>>& pairs, std::vector<Index>& order) const;

  // Per-body scratch of the step's phases 1–5, reused between steps (the solve's rhs and
  // velocities are in the contact solver's ContactBodyStep).
  struct Scratch {
    VecX f_control, f_momentum, f_in, x_prev, v_prev;
  };
  std::vector<Scratch> scratch_;
  std::vector<SolveReport> solves_;
  std::vector<std::string> failures_;               // per body: why its solver could not be prepared, or its state is bad
  std::vector<StepCode> problems_;                  // per body: what failures_ says (solver_failed, out_of_bounds, non_finite)
  std::vector<const DeformableSolver*> configured_;  // per body: the solver configure_solver() set up
  std::vector<std::pair<Index, Index>> deep_pairs_;  // pairs being separated (separate_deep_overlaps), sorted
  std::vector<int> substeps_;                       // per body: the sub-steps of this (or, while planning, the last) step
  // The step's own scratch (plan_substeps, separate_deep_overlaps), kept for its storage: a step
  // allocates nothing once these have grown.
  struct StepScratch {
    std::vector<Sphere> spheres;
    std::vector<Real> margins, spread, size;
    std::vector<Vec3> com, com_velocity;
    std::vector<Index> order;
    DisjointSets islands;
    std::vector<int> need;
    std::vector<std::pair<Index, Index>> pairs, still_deep;
    std::vector<ContactSolver::DeepPair> deep;
    std::vector<char> active;  // per body: steps in this advance()
    std::vector<Real> speed;   // per body: its fastest node over the step (sleeping)
  } step_scratch_;
  std::vector<ContactEvent> step_events_;           // the step's events when an island was sub-stepped
  bool merged_events_ = false;
  /// step_events_ from the events of the bodies that made one step and those of each sub-step.
  void merge_events(const std::vector<int>& substeps, const std::vector<ContactEvent>& island_events);
  std::shared_ptr<EnergyMonitor> energy_monitor_;  // energy that grows without a source
  std::shared_ptr<SleepTracker> sleep_;             // which bodies sleep (world/sleep.hpp)
  StepProfile profile_;
  Real time_ = 0;
  long steps_ = 0;
};

}  // namespace toonfem
