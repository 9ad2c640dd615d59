// Contact between deformable bodies (DESIGN §5): broad phase over bodies, sphere tree against
// sphere tree, narrow phase surface node against the other body's surface triangles, and a
// momentum-conserving velocity-level response.
//
// Narrow phase (swept): a node and a triangle move over the step with their velocities; relative
// to the triangle (which moves with the mean of its nodes' velocities) the node travels a segment.
// The node is in contact if that segment reaches the triangle's plane inside the triangle within
// the step, or if the node already lies just behind it; of all candidate triangles the earliest
// crossing wins (then the shallowest). Two balls closing at 40 m/s at h = 1/60 travel 0.67 m per
// step relative to each other: the swept test finds the faces they meet, not the far side.
//
// Response: the node and the point of the triangle it hits (barycentric weights w) receive equal
// and opposite impulses along the triangle normal, sized by the effective mass
// 1/m_eff = 1/m_node + Σ wₖ²/mₖ so that the relative normal velocity lands the node on the
// triangle (gap + h vₙ ≥ 0). Projected Gauss–Seidel over all contacts, accumulated impulses ≥ 0,
// then Coulomb friction bounded by μ times the normal impulse. Every impulse has its opposite, so
// the total linear momentum of the bodies is unchanged (pinned nodes are immovable and excepted).
#pragma once

#include <vector>

#include "toonfem/collide/contact_event.hpp"
#include "toonfem/collide/sphere_tree.hpp"
#include "toonfem/math/types.hpp"

namespace toonfem {

class Executor;

struct BodyContactSettings {
  bool enabled = true;
  Real friction = 0.3;             ///< Coulomb μ between bodies
  Real restitution = 0;            ///< per-node restitution in [0, 1] (bodies bounce elastically anyway)
  int solve_rounds = 4;            ///< implicit re-solves with contact impulses per step (0: impulses on nodes only)
  int iterations = 12;             ///< projected Gauss–Seidel sweeps
  Real max_separation_speed = 2;   ///< m/s: cap on the speed that pushes penetrated nodes apart
  Real skin = 1e-4;                ///< m: nodes this close stay in contact
};

Status validate(const BodyContactSettings& settings);

/// What the contact code needs of a body: positions at the start of the step, the velocities the
/// step will integrate (changed in place), masses, pinned nodes and its refit sphere tree.
struct ContactBody {
  const VecX* x = nullptr;
  VecX* v = nullptr;        ///< v(n+1) used for positions
  VecX* v_keep = nullptr;   ///< the velocity kept for the next step (receives the same impulses)
  const VecX* mass = nullptr;
  const std::vector<char>* fixed = nullptr;
  const SphereTree* tree = nullptr;
  /// Per tree triangle at x: unit normal and the mean velocity of its nodes (set by
  /// prepare_contact_body; the narrow phase reads them many times). The velocity is rounded to
  /// single precision: it only sets how far a node moves against the face within the step (1e-7
  /// of it, against a contact skin of 1e-4 m), and a 1000-ball pile holds 80 of them per ball.
  std::vector<Vec3> triangle_normal;
  std::vector<Eigen::Vector3f> triangle_velocity;
  /// Per node: the unit area-weighted normal of the tree triangles around it (zero off the
  /// surface), rounded to single precision: it only tells which faces a node can touch (facing,
  /// side-on), never a contact's normal.
  std::vector<Eigen::Vector3f> vertex_normal;
};

/// Fills the body's per-triangle normals and velocities and its vertex normals from x and v.
void prepare_contact_body(ContactBody& body);

/// Node `node` of body a against the point Σ wₖ x[tri[k]] of body b's surface.
struct BodyContact {
  Index body_a = -1, node = -1, body_b = -1;
  Tri triangle{};
  Vec3 weights = Vec3::Zero();
  Vec3 normal = Vec3::UnitY();  ///< unit, out of body b
  Real gap = 0;                 ///< normal distance at the start of the step (< 0: penetrating), m
  Real toi = 0;                 ///< fraction of the step at which the node reaches the surface
  Real approach = 0;            ///< relative normal speed towards b before the response, m/s
  Real impulse = 0;             ///< accumulated normal impulse, N·s
  Vec3 friction = Vec3::Zero(); ///< friction impulse applied inside the solves (tangential, |·| ≤ μ impulse), N·s
};

/// Pairs of bodies whose root spheres, grown by how far each moves in the step, overlap
/// (sweep and prune along x). margins[i] = h · (largest node speed of body i) + skin.
std::vector<std::pair<Index, Index>> broad_phase(const std::vector<Sphere>& roots, const std::vector<Real>& margins);
/// The same into `pairs`, with `order` as scratch (no allocation once both have grown); empty
/// margins are zero.
void broad_phase(const std::vector<Sphere>& roots, const std::vector<Real>& margins, std::vector<std::pair<Index, Index>>& pairs,
                 std::vector<Index>& order);

/// Contacts of body a's surface nodes against body b's surface triangles and of b's nodes against
/// a's, over a step of h; one contact per node. The other body's tree leaves near the overlap of
/// the two root spheres (grown by margin_a + margin_b) are found once; each surface node in that
/// overlap tests the triangles of the leaves within the margin once; contacts come out ordered by
/// (body_a, node).
void find_body_contacts(Index a, const ContactBody& A, Real margin_a, Index b, const ContactBody& B, Real margin_b,
                        Real h, const BodyContactSettings& settings, std::vector<BodyContact>& out);

/// Relative velocity v_node − Σ wₖ v_k of a contact, m/s.
Vec3 relative_velocity(const BodyContact& contact, const std::vector<ContactBody>& bodies);
/// Relative normal velocity n·(v_node − Σ wₖ v_k) of a contact (> 0 separating), m/s.
Real relative_normal_velocity(const BodyContact& contact, const std::vector<ContactBody>& bodies);
/// The relative normal velocity that ends the step with the node on the triangle (penetration
/// pushed out at most at max_separation_speed), m/s.
Real contact_target(const BodyContact& contact, Real h, const BodyContactSettings& settings);
/// 1/m_eff = 1/m_node + Σ wₖ²/mₖ (pinned nodes count as infinitely heavy), 1/kg.
Real inverse_effective_mass(const BodyContact& contact, const std::vector<ContactBody>& bodies);

/// Projected Gauss–Seidel response of all contacts, warm-started from the impulses already in the
/// contacts (already applied to the velocities), then friction, then sweeps that push the contacts
/// the friction left approaching (it moved triangle vertices they lean on), then restitution.
/// Contacts that share no node cannot affect each other: each group of contacts joined by shared
/// nodes is resolved on its own, in contact order, its normal sweeps stopping once one changes no
/// contact's relative normal velocity by more than 1 µm/s; the groups run over the executor
/// (null: serial), with results independent of the thread count. Impulses are stored in the contacts.
void resolve_body_contacts(std::vector<BodyContact>& contacts, std::vector<ContactBody>& bodies, Real h,
                           const BodyContactSettings& settings, Executor* executor = nullptr);

}  // namespace toonfem
