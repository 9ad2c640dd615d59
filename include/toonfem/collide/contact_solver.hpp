// The contact solver: what phase 6 of the step does (DESIGN §7), behind one interface, so the
// world's step reads as the list of phases and contact handling can be tested (and replaced) alone.
//
// Contacts are constraints and impulses of the bodies' own implicit solves (docs/collision.md):
//   - obstacles: a node whose motion over the step reaches an obstacle gets a velocity constraint
//     (normal, and two tangents while it sticks: implicit Coulomb friction); an active set releases
//     pulling contacts and adds crossings, re-solving while it changes;
//   - bodies: node against triangle, both ways, found by sphere trees; equal and opposite impulses
//     enter the two bodies' right-hand sides and the bodies are re-solved until the contacts' relative
//     normal velocities reach their targets; a projected Gauss–Seidel pass lands what is left;
//   - events: one per touching (body, obstacle) or (body, body) pair, with begin/persist/end stages.
//
// The world fills each body's ContactBodyStep (rhs, warm start) and calls first_solve() per body in
// phase 5, solve() in phase 6 and refit() once positions have moved.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <map>
#include <optional>
#include <span>
#include <string>
#include <tuple>
#include <vector>

#include "toonfem/collide/body_contact.hpp"
#include "toonfem/collide/contact_event.hpp"
#include "toonfem/collide/obstacle.hpp"
#include "toonfem/collide/sphere_tree.hpp"
#include "toonfem/math/disjoint_sets.hpp"
#include "toonfem/math/mass_properties.hpp"
#include "toonfem/solve/constraints.hpp"
#include "toonfem/solve/solver.hpp"
#include "toonfem/world/body.hpp"

namespace toonfem {

class Executor;

/// Wall times of the collision phase's parts, ms, and the body–body rounds it ran.
struct ContactTimes {
  double refit_ms = 0;     ///< sphere-tree refits
  double broad_ms = 0;     ///< bounding spheres of bodies against each other
  double narrow_ms = 0;    ///< sphere tree against sphere tree, node against triangles
  double response_ms = 0;  ///< obstacle re-solves, body–body impulses, friction, events
  int rounds = 0;          ///< body–body re-solve rounds run (solve_rounds at most; 0: none needed)
  int space_rounds = 0;    ///< of them, solved in contact space (DeformableSolver::contact_compliance)
};

/// One body's solve in a step, as the contact solver drives it.
struct ContactBodyStep {
  VecX rhs;             ///< in: M v(n) + h f of the step; contact impulses are added to it
  VecX v_new;           ///< in: the warm start; out: the velocities the positions advance with
  VecX v_keep;          ///< out: the velocities kept for the next step (restitution applied)
  SolveReport report;   ///< the step's solves of this body, accumulated
  bool skip = false;    ///< in: the body's solver could not be prepared, so it is not solved
};

class ContactSolver {
 public:
  explicit ContactSolver(BodyContactSettings settings = {}) : settings_(settings) {}
  void set_settings(const BodyContactSettings& settings) { settings_ = settings; }
  const BodyContactSettings& settings() const { return settings_; }

  /// A new body; its sphere tree is shared with an earlier body of the same rest model. The body
  /// must outlive the solver (the world owns both).
  void add_body(Body& body, const SphereTreeSettings& tree_settings);
  Index num_bodies() const { return static_cast<Index>(bodies_.size()); }
  ContactBodyStep& body_step(Index b) { return scratch_[b]; }
  const ContactBodyStep& body_step(Index b) const { return scratch_[b]; }
  /// Body b's sphere tree, refit to its positions at the end of the last step (or when added).
  const SphereTree& tree(Index b) const { return trees_[b]; }

  /// Starts a step from time t over h: the obstacles' poses at t and t + h; reports cleared. With
  /// `active` (one flag per body), only the flagged bodies take part: the others keep their
  /// contacts, events and warm starts from their own last step (the world sub-steps an island of
  /// fast bodies while the rest of it makes one step; no contact joins the two groups).
  void begin_step(std::span<const Obstacle> obstacles, Real t, Real h, long step, Executor* executor,
                  std::span<const char> active = {});
  /// Bodies a and b deep in each other, to be separated along n (unit, from a towards b): their
  /// contacts push along the line of the centres, not out of the nearest face (often the far one),
  /// at body_contact.max_separation_speed. Set before each step; empty: none.
  struct DeepPair {
    Index a = -1, b = -1;
    Vec3 n = Vec3::UnitX();
  };
  void set_deep_pairs(const std::vector<DeepPair>& pairs) { deep_pairs_.assign(pairs.begin(), pairs.end()); }
  /// Whether body b takes part in the current step.
  bool active(Index b) const { return active_.empty() || active_[b] != 0; }
  /// Phase 5 for body b (bodies in parallel): last step's body-contact impulses join its rhs, the
  /// obstacle contacts its warm start predicts become constraints, and it is solved under them.
  void first_solve(Index b);
  /// Whether body b has obstacle contacts in this step.
  bool touches_obstacle(Index b) const { return !scratch_[b].hits.empty(); }
  /// Phase 6: each body's obstacle contact set corrected and re-solved, contacts between bodies
  /// resolved, friction and restitution applied (v_keep), and the step's events collected.
  void solve();
  /// The trees of this step's bodies refit to their current positions (after the positions moved).
  void refit();
  /// Every body's tree refit to its current positions (bodies placed or moved by hand).
  void refit_all();
  const ContactTimes& times() const { return times_; }

  /// The events of bodies that sleep (awake[b] == 0) as they stand while held: their contacts go
  /// on (begin becomes persist, nothing approaches, ends are dropped) until they wake.
  void hold_events(std::span<const char> awake);
  /// Contact events of the last step (see World::contacts()).
  const std::vector<ContactEvent>& events() const { return events_; }
  /// The node-level body–body contacts of the last step, with their impulses.
  const std::vector<BodyContact>& body_contacts() const { return body_contacts_; }

 private:
  struct Scratch : ContactBodyStep {
    VecX rhs_free;                // the rhs without body–body contact impulses
    std::vector<Real> impulse;    // normal impulse of each hit, N·s
    struct Hit {
      ObstacleContact contact;
      Index obstacle;
      // Coulomb friction, implicit: a sticking contact is three velocity rows (normal and two
      // tangents at the obstacle's surface velocity); a sliding one is the normal row plus a
      // tangential impulse of magnitude μ λ in the solve's rhs, against the slip.
      bool sticking = false;
      Vec3 friction = Vec3::Zero();     // sliding: the tangential impulse in the rhs, N s
      Real lambda = 0;                  // normal impulse of the last solve, N s (> 0 pushes)
      Vec3 tangential = Vec3::Zero();   // sticking: tangential impulse of the last solve, N s
      // Sliding: the node's tangential compliance (slip per unit push, s/kg; < 0 until measured),
      // from the slip and push of this step's last pass (secant_ready once there is one).
      Real compliance = -1;
      Vec3 last_slip = Vec3::Zero(), last_push = Vec3::Zero();
      bool secant_ready = false;
    };
    std::vector<Index> near;      // obstacles the body can reach this step
    std::vector<std::vector<Index>> near_nodes;  // per near obstacle: the (free) nodes that can reach it
    Real reach_speed = 0;         // the node speed near_nodes assumed, m/s
    std::vector<Hit> hits;        // the contact constraints of this step
    std::vector<Hit> previous_hits;  // last step's (find_contacts), kept for its storage
    std::vector<Index> slot;      // per node: index into hits, or −1
    std::vector<char> released;   // per node: released within this step
    // Per node: released because it pulled, and not in contact since. A step's first solve does
    // not predict such a node from its warm start: the warm start carries a whole step of
    // gravity, and a node hovering within g h² of the ground, held up by the body, would otherwise
    // join every first solve, pull, and be released by a second solve. Should the first solve
    // drive it in, the contact passes add it as any other.
    std::vector<char> pulled;
    std::vector<char> landed;     // per node: landed on an obstacle after the solve
    std::vector<Real> solve_impulses;  // of the last solve, per velocity row
    VelocityConstraints constraints;   // the rows of the last solve (contact_constraints)
    bool warm_supported = false;  // this step's first solve had last step's body contact impulses
    Eigen::VectorXf v_narrow;     // v_new the body–body narrow phase predicted with (rounded: it is compared with kRedetectMotion only)
    // The bound on friction impulses (friction_limit), set once per step: the rigid motion of
    // M⁻¹ rhs_free (its centre and inertia); bounded is false for a pinned body, or one near no
    // obstacle with friction (no bound).
    RigidMotion predicted;
    bool bounded = false;
    bool limit_ready = false;
    // solve_in_contact_space: where the body's contacts begin in the step's pools (Workspace's
    // space_*: contact indices and velocity rows from space_first, its packed compliance from
    // space_packed), and how many there are.
    std::size_t space_first = 0, space_count = 0, space_packed = 0;
    bool space_ok = false;
  };

  /// Refits body b's sphere tree to its positions, unless it was last refit to the same ones.
  void refit_tree(Index b);
  /// The narrow phase of each pair, in parallel: one list per chunk of pairs (kPairGrain), each in
  /// pair order and ordered within a pair as find_body_contacts orders it.
  const std::vector<std::vector<BodyContact>>& find_pair_contacts(const std::vector<std::pair<Index, Index>>& pairs,
                                                                  const std::vector<Real>& margins,
                                                                  const std::vector<ContactBody>& view);
  /// After the secant rounds: the pairs whose bodies' motion changed since the narrow phase are
  /// searched again at the final velocities; new contacts are appended to body_contacts_.
  void redetect_body_contacts(const std::vector<std::pair<Index, Index>>& pairs, const std::vector<Real>& margins,
                              const std::vector<char>& paired, std::vector<ContactBody>& view);
  static constexpr Real kRedetectMotion = 1e-3;  ///< m over the step: smaller changes are not searched again

  /// Starts body b's contact set: nodes whose motion over the step reaches an obstacle.
  void find_contacts(Index b);
  /// Adds the nodes v_new now drives into an obstacle (not released ones; when predicting a first
  /// solve's set, not pulled ones either); true if any was added.
  bool add_new_contacts(Index b, bool predicting = false);
  /// Contact of body b's node i with obstacle o over the step at its current v_new.
  std::optional<ObstacleContact> node_contact(Index b, Index o, Index i, Real skin = -1) const;
  /// The obstacles body b can reach in this step (bounding spheres of both, grown by their motion)
  /// and, for each, the nodes that can: near and near_nodes.
  void find_reachable_obstacles(Index b);
  /// find_reachable_obstacles() again if a re-solve made body b faster than it assumed.
  void check_reachable_obstacles(Index b);
  /// A contact found this step: it sticks where the obstacle has friction.
  Scratch::Hit new_hit(Index b, const ObstacleContact& c, Index o) const;
  /// Whether body b's contact c with obstacle o can stick: its slip is no more than its friction can stop in the step.
  bool can_grip(Index b, const ObstacleContact& c, Index o) const;
  /// The tangential velocity of c's node relative to the obstacle's surface (body b's v_new).
  Vec3 slip(Index b, const ObstacleContact& c) const;
  /// Body b's pins and obstacle contacts as the rows of its solve (in its scratch).
  const VelocityConstraints& contact_constraints(Index b);
  /// Solves body b again under its current obstacle contacts; the report adds to the step's. True
  /// when the solver found the constrained nodes' velocities only (scope: SolveScope::constrained_nodes).
  bool resolve_under_contacts(Index b, SolveScope scope = SolveScope::all_nodes);
  /// Corrects body b's obstacle contact set (adds crossings, releases pulling contacts, updates
  /// stick/slide, re-solves); what it leaves crossing lands on the obstacle.
  void solve_obstacle_contacts(Index b);
  /// One active-set update of a contact's friction from the last solve; true if it changed.
  bool update_friction(Index b, Scratch::Hit& hit) const;
  /// The largest tangential impulse friction can usefully give at contact c of body b along the
  /// slip: the impulse that stops the node's predicted velocity relative to the obstacle (M⁻¹ of
  /// the step's rhs before contact impulses) were the body rigid. A rigid body's effective mass at a point bounds a
  /// deformable one's, so this never holds back friction a body can take; it stops a sliding
  /// contact from pushing with μ λ of a normal impulse that stiff constraints inflated. N s.
  Real friction_limit(Index b, const ObstacleContact& c) const;
  /// The velocity body b keeps for the next step (restitution at its obstacle contacts) and the
  /// contacts' normal impulses; friction is in the solves.
  void apply_obstacle_friction(Index b);
  /// Contacts between bodies: broad, mid and narrow phase, momentum-conserving response.
  void collide_bodies();
  /// The body–body impulses of the unsettled islands (work_.island, work_.unsettled) found in
  /// contact space: each body's compliance at its contact rows (DeformableSolver::
  /// contact_compliance) and projected Gauss–Seidel on the contacts' normal and Coulomb friction
  /// impulses, without a solve per sweep. false (nothing changed) where a body cannot give its compliance.
  bool solve_in_contact_space(const std::vector<ContactBody>& view);
  /// Cuts a large island ((island root, contact) pairs, in contact order) into at most `slabs`
  /// (a power of two) slabs of its bodies, by their centres along the island's longest extent,
  /// fewer while the contacts between slabs are more than an eighth of all: work_.slab_order
  /// lists the contacts slab by slab, then those between slabs, each run starting at
  /// work_.slab_starts. Returns the number of slabs. Depends on the island only (never on threads).
  Index cut_into_slabs(std::span<const std::pair<Index, Index>> island, Index slabs);
  /// collide_bodies() for the active bodies; the body contacts of inactive ones are kept aside.
  void collide_active_bodies();
  /// Adds last step's body contact impulses on body b to rhs; true if there were any.
  bool add_last_contact_impulses(Index b, VecX& rhs) const;
  /// Bodies whose first solve had last step's contact impulses but that touch no body now: solved
  /// again without them.
  void drop_ended_support(const std::vector<char>& involved);
  /// Contacts of deep pairs point along the line of the pair's centres and ask for separation.
  void orient_deep_contacts();
  /// Adds the contacts of last step that went deeper than the narrow phase looks.
  void keep_deep_contacts(const std::vector<ContactBody>& view);
  /// The contact keep_deep_contacts keeps of last step's contact `key` (with impulse `impulse`), if any, added to out.
  void keep_deep_contact(const std::vector<ContactBody>& view, const std::vector<std::tuple<Index, Index, Index>>& found,
                         const std::tuple<Index, Index, Index>& key, Real impulse,
                         std::vector<BodyContact>& out) const;
  /// Re-solves body b with its rhs (which now holds body–body contact impulses) under its obstacle
  /// contacts, adding obstacle contacts the new velocities reach.
  void resolve_with_contact_impulses(Index b);
  /// Last resort after the body–body response: nodes it pushed into an obstacle land on it.
  void land_on_obstacles(Index b);
  /// Contact events from the hits and body contacts, with stages against last step's pairs.
  void collect_events();

  BodyContactSettings settings_;
  std::vector<Body*> bodies_;
  std::vector<SphereTree> trees_;
  std::vector<Scratch> scratch_;
  std::vector<DeepPair> deep_pairs_;
  std::vector<char> active_;       // per body: takes part in this step (empty: all do)
  std::vector<long> body_steps_;   // per body: steps it took part in (contact stages count these)
  std::span<const Obstacle> obstacles_;
  std::vector<Pose> pose_now_, pose_next_;  // obstacles' poses at t and t + h of this step
  Executor* executor_ = nullptr;
  Real h_ = 0;
  ContactTimes times_;
  std::vector<ContactEvent> events_;
  std::vector<BodyContact> body_contacts_;
  std::vector<std::vector<Index>> pushed_by_;  // per body: last step's body_contacts_ with an impulse on it (begin_step)
  /// A map kept as a vector sorted by key: rebuilt every step without allocating once it has grown.
  template <class Key, class Value>
  struct SortedTable {
    std::vector<std::pair<Key, Value>> items;
    const Value* find(const Key& key) const {
      const auto it = std::lower_bound(items.begin(), items.end(), key, [](const auto& e, const Key& k) { return e.first < k; });
      return it != items.end() && it->first == key ? &it->second : nullptr;
    }
    /// After appending in any order: sorted, one entry per key.
    void sort() {
      std::sort(items.begin(), items.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
      items.erase(std::unique(items.begin(), items.end(), [](const auto& a, const auto& b) { return a.first == b.first; }), items.end());
    }
  };
  SortedTable<std::tuple<Index, Index, Index>, std::pair<Real, Vec3>> warm_impulse_;  // (body a, node, body b) → last step's normal and friction impulse
  SortedTable<std::pair<Index, Index>, Real> pair_compliance_;    // body pair → last step's compliance
  // Storage kept between steps (contents are the current step's).
  std::vector<std::tuple<Index, Index, Index>> keys_found_;       // keep_deep_contacts: this step's contact keys, sorted
  decltype(warm_impulse_.items) kept_warm_;                       // collide_active_bodies: the idle bodies' entries
  decltype(pair_compliance_.items) kept_compliance_;
  std::vector<BodyContact> kept_contacts_;
  std::vector<ContactEvent> body_events_;                         // collect_events: one body's, per obstacle
  /// A pair of bodies in contact during the rounds: its compliance (relative normal velocity per
  /// unit impulse) and the bounds it is kept within.
  struct PairState {
    Real compliance = 0, rigid = 0, free_node = 0;
    Real tangential = 0;  ///< the compliance friction updates use (measured on the mode they excite)
    int contacts = 0;
  };
  /// What relaxing a contact in contact space needs of its compliance block W (normal, two tangents).
  struct SpaceRow {
    Real inverse_normal = 0;  ///< 1 / W₀₀; 0: no compliance along the normal (the contact is skipped)
    Real target = 0;          ///< the relative normal velocity the contact asks for
    Eigen::Matrix<Real, 2, 1> coupling = Eigen::Matrix<Real, 2, 1>::Zero();            ///< W's tangential rows at the normal
    Eigen::Matrix<Real, 2, 2> tangential_inverse = Eigen::Matrix<Real, 2, 2>::Zero();  ///< of W's tangential block; 0 if singular
  };
  /// collide_bodies' per-step scratch, kept for its storage.
  struct Workspace {
    std::vector<Sphere> roots;
    std::vector<Real> margins, need, vn, delta, dvn, dtn, change, free_node;
    std::vector<std::pair<Real, Real>> tangential_secant;
    std::vector<Vec3> ut, dft;  // per contact: relative tangential velocity before a round, its friction change
    std::vector<ContactBody> view;
    std::vector<std::pair<Index, Index>> pairs, body_pairs, again_pairs;
    std::vector<Index> order, bodies, ended, island, solved;  // island: per body in contact, its island's root
    DisjointSets islands;
    std::vector<Real> island_worst;
    std::vector<Index> slot_a, slot_b;        // solve_in_contact_space: per contact, its place in each body's list
    std::vector<Mat3> basis, diag;            // per contact: rows n, t1, t2; its compliance block
    std::vector<SpaceRow> space_rows;         // per contact: what relaxing it needs of diag
    std::vector<Vec3> u0, lambda;             // per contact, in its basis: relative velocity before, impulse
    std::vector<std::pair<Index, Index>> by_island;  // (island, contact) of the unsettled contacts, sorted
    std::vector<Index> island_starts;
    std::vector<Index> side_starts, sides;    // per body, its sides of the contacts (2k: body_a of contact k, 2k + 1: body_b)
    std::vector<std::pair<Real, Index>> slab_bodies;  // a large island's bodies, by their centre along its longest extent
    std::vector<Index> slab_of, slab_order, slab_starts;  // per body its slab; the contacts slab by slab, then the seams
    std::vector<Real> slab_change;
    std::vector<char> paired, involved, unsettled;
    std::vector<char> touched, moved;  // per body: a secant round changed one of its contacts; per contact: this round changed it
    std::vector<Index> resolving;      // the bodies a round re-solves
    std::vector<std::size_t> pair_index;
    std::vector<PairState> pair_state;
    std::vector<std::pair<Real, Real>> secant;
    std::vector<std::vector<BodyContact>> found;  // per chunk of the narrow phase's pairs (find_pair_contacts)
    std::vector<std::vector<BodyContact>> deep_kept;  // per chunk of last step's contacts (keep_deep_contacts)
    // solve_in_contact_space's pools, one stretch per body (Scratch::space_*): each body's
    // contacts (indices into body_contacts_), the velocity change of their rows (normal, two
    // tangents) so far, and the compliance at those rows (PackedCompliance). Pooled, not per body:
    // a pile's per-body buffers, each grown to its own high, held 10 MB more.
    std::vector<Index> space_contacts;
    std::vector<Real> space_dv;
    std::vector<float> space_compliance;
  } work_;
  std::vector<std::array<Index, 3>> pair_sides_;                  // collect_events: (body, other body, contact)
  std::vector<std::array<Index, 3>> pair_sides_found_;            // collect_events: the sides in contact order
  std::vector<Index> side_starts_, side_order_;                    // collect_events: where each body's sides begin; the grouping
  std::vector<std::pair<std::pair<Index, Index>, ContactEvent>> pair_events_;  // collect_events: per (body, other body)
  // Live contacts, sorted by (body, other body or −1 for an obstacle, obstacle or body name), with
  // the body's step it last touched (a sorted vector: a contact that begins takes no node of a map).
  struct Touch {
    Index body = 0;
    Index other = -1;
    std::string name;
    long step = 0;
  };
  std::vector<Touch> touching_;
};

}  // namespace toonfem
