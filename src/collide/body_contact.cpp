#include "toonfem/collide/body_contact.hpp"

#include <algorithm>
#include <cmath>
#include <span>

#include "math/buckets.hpp"
#include "toonfem/collide/geometry.hpp"
#include "toonfem/parallel/executor.hpp"

namespace toonfem {

Status validate(const BodyContactSettings& s) {
  if (!(s.friction >= 0) || !std::isfinite(s.friction)) return Error{"friction must be ≥ 0", "", 0, "friction"};
  if (!(s.restitution >= 0 && s.restitution <= 1)) return Error{"restitution must be in [0, 1]", "", 0, "restitution"};
  if (s.iterations < 1 || s.iterations > 1000) return Error{"iterations must be between 1 and 1000", "", 0, "iterations"};
  if (s.solve_rounds < 0 || s.solve_rounds > 100) return Error{"solve_rounds must be between 0 and 100", "", 0, "solve_rounds"};
  if (!(s.max_separation_speed > 0) || !std::isfinite(s.max_separation_speed))
    return Error{"max_separation_speed must be positive", "", 0, "max_separation_speed"};
  if (!(s.skin >= 0) || !std::isfinite(s.skin)) return Error{"skin must be ≥ 0", "", 0, "skin"};
  return Ok{};
}

void prepare_contact_body(ContactBody& body) {
  const auto& tris = body.tree->triangles();
  body.triangle_normal.resize(tris.size());
  body.triangle_velocity.resize(tris.size());
  body.vertex_normal.assign(static_cast<std::size_t>(body.x->size() / 3), Eigen::Vector3f::Zero());
  for (std::size_t t = 0; t < tris.size(); ++t) {
    const Tri& tri = tris[t];
    const Vec3 a = node(*body.x, tri[0]), b = node(*body.x, tri[1]), c = node(*body.x, tri[2]);
    const Vec3 area = (b - a).cross(c - a);  // twice the area, along the normal (triangle_normal's)
    const Real twice_area = area.norm();
    body.triangle_normal[t] = twice_area > 0 ? Vec3(area / twice_area) : Vec3::Zero();
    body.triangle_velocity[t] = ((node(*body.v, tri[0]) + node(*body.v, tri[1]) + node(*body.v, tri[2])) / 3).cast<float>();
    for (int k = 0; k < 3; ++k) body.vertex_normal[tri[k]] += area.cast<float>();
  }
  for (Eigen::Vector3f& n : body.vertex_normal)
    if (!n.isZero(0)) n.normalize();
}

std::vector<std::pair<Index, Index>> broad_phase(const std::vector<Sphere>& roots, const std::vector<Real>& margins) {
  std::vector<std::pair<Index, Index>> pairs;
  std::vector<Index> order;
  broad_phase(roots, margins, pairs, order);
  return pairs;
}

void broad_phase(const std::vector<Sphere>& roots, const std::vector<Real>& margins, std::vector<std::pair<Index, Index>>& pairs,
                 std::vector<Index>& order) {
  const Index n = static_cast<Index>(roots.size());
  // Sweep and prune along x over each sphere's interval, the spheres laid out in sweep order
  // (centre and grown radius side by side: the inner loop reads nothing else), then the pairs
  // sorted by a counting pass on their first body. (Buffers of the thread's, grown once.)
  thread_local std::vector<Real> lo;
  thread_local std::vector<Eigen::Vector4d> sphere;  // x, y, z, grown radius, in sweep order
  thread_local std::vector<Index> starts, grouped;
  thread_local std::vector<std::pair<Index, Index>> found;
  lo.resize(n);
  order.resize(n);
  for (Index i = 0; i < n; ++i) {
    order[i] = i;
    lo[i] = roots[i].center.x() - roots[i].radius - (margins.empty() ? 0.0 : margins[i]);
  }
  std::sort(order.begin(), order.end(), [&](Index a, Index b) { return lo[a] < lo[b] || (lo[a] == lo[b] && a < b); });
  sphere.resize(n);
  for (Index k = 0; k < n; ++k) {
    const Index i = order[k];
    const Real grown = roots[i].radius + (margins.empty() ? 0.0 : margins[i]);
    sphere[k] = Eigen::Vector4d(roots[i].center.x(), roots[i].center.y(), roots[i].center.z(), grown);
  }
  found.clear();
  for (Index k = 0; k < n; ++k) {
    const Eigen::Vector4d& a = sphere[k];
    const Real hi = a[0] + a[3];
    for (Index m = k + 1; m < n; ++m) {
      const Eigen::Vector4d& b = sphere[m];
      if (b[0] - b[3] > hi) break;
      const Real dx = a[0] - b[0], dy = a[1] - b[1], dz = a[2] - b[2], r = a[3] + b[3];
      if (dx * dx + dy * dy + dz * dz <= r * r) found.push_back({std::min(order[k], order[m]), std::max(order[k], order[m])});
    }
  }
  detail::group_by_key(static_cast<Index>(found.size()), n, [&](Index q) { return found[q].first; }, starts, grouped);
  pairs.resize(found.size());
  for (std::size_t q = 0; q < found.size(); ++q) pairs[q] = found[grouped[q]];
  for (Index i = 0; i < n; ++i) std::sort(pairs.begin() + starts[i], pairs.begin() + starts[i + 1]);
}

namespace {

constexpr Real kSideOn = 0.1;  // cos 84°: normals nearer than this to perpendicular meet side-on

/// Whether a node whose surface around it faces na can touch a face (or point) of the other body
/// whose outward normal is n: the two surfaces must face each other. A node of a flat surface lies
/// in the plane of the bottom of a body sliding on it, on the bottom edge of its front face: the
/// front face, side-on to the flat surface, caught the nodes it came to and stopped the slide in
/// one step (a box sliding at 3 m/s on a slab body hopped, 9 times its weight in one step).
/// Asked of nodes in front by more than the skin: a node on the surface or behind it (touching,
/// penetrating, two coincident bodies) keeps every face.
bool facing(const Vec3& na, const Vec3& n) { return na.isZero(0) || na.dot(n) < -kSideOn; }

/// Whether a's surface at a node (normal na) meets a face of the other body (normal n) side-on,
/// at more than 84° from both facing it and lying along it.
bool side_on(const Vec3& na, const Vec3& n) { return !na.isZero(0) && std::abs(na.dot(n)) < kSideOn; }

/// Whether a contact at (gap, toi) is a better choice than `best` for the same node: the earliest
/// crossing from in front, else the shallowest behind.
bool better_contact(Real gap, Real toi, const BodyContact& best) {
  const bool front = gap >= 0, best_front = best.gap >= 0;
  if (front != best_front) return front;
  if (front) return toi < best.toi || (toi == best.toi && gap < best.gap);
  return gap > best.gap;
}

/// A sphere holding the intersection of two spheres (whose centres need not be apart): the
/// sphere on the circle where their surfaces meet, if the lens fits in it, else the smaller one.
Sphere lens_bound(const Sphere& s1, const Sphere& s2) {
  const Real d = (s2.center - s1.center).norm();
  const Sphere& small = s1.radius <= s2.radius ? s1 : s2;
  if (!(d > 0) || d + small.radius <= std::max(s1.radius, s2.radius)) return small;
  const Real x = (d * d + s1.radius * s1.radius - s2.radius * s2.radius) / (2 * d);  // c1 to the circle's plane
  const Real a2 = s1.radius * s1.radius - x * x;
  if (!(a2 > 0)) return small;
  const Real a = std::sqrt(a2);
  if (s1.radius - x > a || s2.radius - (d - x) > a) return small;  // a cap pokes out of the circle's sphere
  return {s1.center + (x / d) * (s2.center - s1.center), a};
}

/// Body a's surface nodes against body b's surface triangles (see the header for the test). The
/// leaves of b within reach of a sphere around the overlap of the two roots are found once; each
/// node of a inside that sphere tests the triangles of those leaves it can reach and keeps its best
/// contact, so every (node, triangle) pair is tested once and no list needs sorting.
void node_side_contacts(Index a, const ContactBody& A, Index b, const ContactBody& B, Real margin, Real h,
                        const BodyContactSettings& settings, std::vector<BodyContact>& out) {
  const VecX& xa = *A.x;
  const VecX& va = *A.v;
  const VecX& xb = *B.x;
  const SphereTree& tree = *B.tree;
  const auto& triangles = tree.triangles();
  const auto& tree_nodes = tree.nodes();
  // The nodes of a that matter lie in a's root sphere and within the margin of b's; the leaves of
  // b that matter within the margin of them. Both lie in one sphere around the two roots' overlap.
  const Sphere& ra = A.tree->root();
  const Sphere& rb = tree.root();
  if ((ra.center - rb.center).norm() > ra.radius + rb.radius + margin) return;
  const Sphere region = lens_bound(ra, {rb.center, rb.radius + margin});
  const Real reach = region.radius;
  thread_local std::vector<Index> leaves;
  leaves.clear();
  // Room for every leaf of the tree at once: a thread's first pair then allocates once, not at
  // every doubling (seven times for a small ball's 60 leaves, in the step a thread first meets one).
  if (leaves.capacity() < tree.nodes().size()) leaves.reserve(tree.nodes().size());
  tree.for_each_leaf_near(region.center, region.radius + margin, [&](Index lb) { leaves.push_back(lb); });
  if (leaves.empty()) return;
  for (const Index i : A.tree->vertices()) {
    const Vec3 p0 = node(xa, i);
    if ((p0 - region.center).squaredNorm() > reach * reach) continue;
    const Vec3 vi = node(va, i);
    const Vec3 na = A.vertex_normal[i].cast<Real>();
    BodyContact best;
    bool found = false;
    // The nearest point of b's triangles in reach: a node over an edge or a vertex of b (coarse
    // round bodies rest vertex on vertex) touches no face, and a resting pair whose nodes all sit
    // so would lose its support.
    Index nearest_triangle = -1;
    TrianglePoint nearest_point;
    // Behind a face is inside b only if the node is inside b's closed surface: a node above a thin
    // body with large faces lies behind its far face too, within the leaf's reach (a box resting
    // on a slab of 0.5 m triangles was pushed down through it by its bottom face). Asked once per
    // node, of the first face it lies behind by more than the skin; a node found outside takes no
    // face it lies behind, only the nearest point of the surface (below) with its own normal.
    enum class Inside { unknown, yes, no } inside = Inside::unknown;
    Real nearest_distance = (settings.skin + margin) * (settings.skin + margin);  // squared; farther cannot be reached
    for (const Index lb : leaves) {
      const Sphere& sb = tree.sphere(lb);
      const Real leaf_reach = sb.radius + margin;
      if ((p0 - sb.center).squaredNorm() > leaf_reach * leaf_reach) continue;
      const Real depth_limit = std::max(sb.radius, 4 * settings.skin);  // how far behind a face still counts as touching it
      const Index* tris = tree.leaf_triangles(lb);
      const Index n_tris = tree_nodes[lb].count;
      for (Index k = 0; k < n_tris; ++k) {
        const Index t = tris[k];
        const Vec3& n = B.triangle_normal[t];
        if (n.isZero(0)) continue;
        const Tri& tri = triangles[t];
        const Vec3 P0 = node(xb, tri[0]);
        const Real s0 = n.dot(p0 - P0);
        if (s0 < -depth_limit) continue;  // far behind: another part of b
        const Vec3 d = h * (vi - B.triangle_velocity[t].cast<Real>());
        const Real nd = n.dot(d);
        if (!found && s0 * s0 < nearest_distance) {  // the plane is no farther than the triangle
          const TrianglePoint cp = closest_point_on_triangle(p0, P0, node(xb, tri[1]), node(xb, tri[2]));
          const Real dist = (p0 - cp.point).squaredNorm();
          if (dist < nearest_distance) {
            nearest_distance = dist;
            nearest_point = cp;
            nearest_triangle = t;
          }
        }
        if (s0 + nd >= settings.skin && s0 >= settings.skin) continue;  // ends in front, and starts in front
        if (s0 > settings.skin && !facing(na, n)) continue;  // in front of a face side-on to a's surface here
        // On a face within the skin and side-on to it: a node of a flat surface that touches a
        // sliding box's front face touches it at its bottom edge, where the box's bottom holds
        // it, and taking the face stopped the slide (3 m/s to 0.8 in a step; the box hopped at
        // 1.1 m/s). Coincident surfaces (normals alike) and facing ones keep the face.
        if (std::abs(s0) <= settings.skin && side_on(na, n)) continue;
        Real toi = 0;
        Vec3 q = p0 - s0 * n;  // behind (or touching): its projection onto the face
        if (s0 > 0 && nd < 0) {
          toi = std::min<Real>(1, s0 / -nd);
          q = p0 + toi * d - (s0 + toi * nd) * n;
        }
        if (found && !better_contact(s0, toi, best)) continue;  // before the barycentric weights: cheap
        Vec3 w = barycentric(q, P0, node(xb, tri[1]), node(xb, tri[2]));
        constexpr Real kEdge = 1e-3;
        if (w.minCoeff() < -kEdge) continue;
        if (s0 < -settings.skin && tree.closed()) {
          if (inside == Inside::unknown)
            inside = tree.signed_distance(xb, p0, 2 * -s0 + settings.skin) < 0 ? Inside::yes : Inside::no;
          if (inside == Inside::no) continue;
        }
        w = w.cwiseMax(0);
        w /= w.sum();
        best.triangle = tri;
        best.weights = w;
        best.normal = n;
        best.gap = s0;
        best.toi = toi;
        found = true;
      }
    }
    if (!found && nearest_triangle >= 0) {
      // Against the nearest point: the distance to it, along the direction from it to the node,
      // if the node is outside and reaches it within the step. (Also where the node crosses a face
      // but each face's own motion carries the crossing point off it, sliding past an edge.)
      const Real dist = std::sqrt(nearest_distance);
      const Vec3 pn = tree.pseudo_normal(xb, nearest_triangle, static_cast<int>(nearest_point.feature));
      const Tri& tri = triangles[nearest_triangle];
      const Vec3 n = dist > 0 ? Vec3((p0 - nearest_point.point) / dist) : Vec3::Zero();
      if (pn.dot(p0 - nearest_point.point) > 0 && dist > 0 && (dist <= settings.skin || facing(na, n))) {
        Vec3 vb = Vec3::Zero();
        for (int k = 0; k < 3; ++k) vb += nearest_point.weights[k] * Vec3(node(*B.v, tri[k]));
        const Real nd = h * n.dot(vi - vb);
        if (dist < settings.skin || dist + nd < settings.skin) {
          best.triangle = tri;
          best.weights = nearest_point.weights;
          best.normal = n;
          best.gap = dist;
          best.toi = nd < 0 ? std::min<Real>(1, dist / -nd) : 0;
          found = true;
        }
      }
    }
    if (!found) continue;
    best.body_a = a;
    best.node = i;
    best.body_b = b;
    out.push_back(best);
  }
}

}  // namespace

void find_body_contacts(Index a, const ContactBody& A, Real margin_a, Index b, const ContactBody& B, Real margin_b,
                        Real h, const BodyContactSettings& settings, std::vector<BodyContact>& out) {
  if (A.tree->empty() || B.tree->empty()) return;
  const Real margin = margin_a + margin_b;
  node_side_contacts(a, A, b, B, margin, h, settings, out);
  node_side_contacts(b, B, a, A, margin, h, settings, out);
}

namespace {

// The node-level sweeps stop once a sweep changes no contact's relative normal velocity by more
// than this, m/s (a micrometre per second).
constexpr Real kSweepConverged = 1e-6;

struct Lever {
  Real inv_a = 0;
  Vec3 inv_b = Vec3::Zero();  // wₖ / mₖ
  Real inv_eff = 0;           // 1/m_a + Σ wₖ²/mₖ
};

Lever lever(const BodyContact& c, const std::vector<ContactBody>& bodies) {
  const ContactBody& A = bodies[c.body_a];
  const ContactBody& B = bodies[c.body_b];
  Lever l;
  l.inv_a = (*A.fixed)[c.node] ? 0 : 1 / (*A.mass)[c.node];
  for (int k = 0; k < 3; ++k) l.inv_b[k] = (*B.fixed)[c.triangle[k]] ? 0 : c.weights[k] / (*B.mass)[c.triangle[k]];
  l.inv_eff = l.inv_a + c.weights.dot(l.inv_b);
  return l;
}

Vec3 relative_velocity(const BodyContact& c, const VecX& va, const VecX& vb) {
  Vec3 v = node(va, c.node);
  for (int k = 0; k < 3; ++k) v -= c.weights[k] * node(vb, c.triangle[k]);
  return v;
}

void apply(const BodyContact& c, const Lever& l, const Vec3& impulse, VecX& va, VecX& vb) {
  node(va, c.node) += l.inv_a * impulse;
  for (int k = 0; k < 3; ++k) node(vb, c.triangle[k]) -= l.inv_b[k] * impulse;
}

}  // namespace

Vec3 relative_velocity(const BodyContact& c, const std::vector<ContactBody>& bodies) {
  return relative_velocity(c, *bodies[c.body_a].v, *bodies[c.body_b].v);
}

Real relative_normal_velocity(const BodyContact& c, const std::vector<ContactBody>& bodies) {
  return c.normal.dot(relative_velocity(c, *bodies[c.body_a].v, *bodies[c.body_b].v));
}

Real contact_target(const BodyContact& c, Real h, const BodyContactSettings& s) {
  return c.gap >= 0 ? -c.gap / h : std::min(-c.gap / h, s.max_separation_speed);
}

Real inverse_effective_mass(const BodyContact& c, const std::vector<ContactBody>& bodies) {
  return lever(c, bodies).inv_eff;
}

namespace {

/// The contacts of one group (they share no node with the contacts of any other group) resolved
/// as resolve_body_contacts says, in the group's order.
void resolve_group(std::vector<BodyContact>& contacts, std::span<const Index> group, const std::vector<Lever>& levers,
                   std::vector<ContactBody>& bodies, Real h, const BodyContactSettings& s) {
  // Normal impulses: land every node on its triangle (gap + h vₙ ≥ 0); penetration from earlier
  // steps is pushed out at most at max_separation_speed.
  const auto apply_both = [&](const BodyContact& c, const Lever& l, const Vec3& impulse) {
    apply(c, l, impulse, *bodies[c.body_a].v, *bodies[c.body_b].v);
    apply(c, l, impulse, *bodies[c.body_a].v_keep, *bodies[c.body_b].v_keep);
  };
  const auto normal_sweeps = [&](bool only_push) {
    for (int it = 0; it < s.iterations; ++it) {
      Real change = 0;  // the largest change of a contact's relative normal velocity in this sweep
      for (const Index k : group) {
        BodyContact& c = contacts[k];
        const Lever& l = levers[k];
        if (!(l.inv_eff > 0)) continue;
        const Real target = contact_target(c, h, s);
        const Real vn = relative_normal_velocity(c, bodies);
        if (only_push && vn >= target) continue;
        const Real total = std::max<Real>(0, c.impulse + (target - vn) / l.inv_eff);
        const Real delta = total - c.impulse;
        if (delta == 0) continue;
        c.impulse = total;
        apply_both(c, l, delta * c.normal);
        change = std::max(change, std::abs(delta) * l.inv_eff);
      }
      if (change <= kSweepConverged) break;  // the sweeps after it would change less still
    }
  };
  normal_sweeps(false);
  // Coulomb friction on the relative tangential velocity.
  for (const Index k : group) {
    BodyContact& c = contacts[k];
    const Lever& l = levers[k];
    if (!(l.inv_eff > 0) || c.impulse <= 0) continue;
    const Vec3 u = relative_velocity(c, *bodies[c.body_a].v, *bodies[c.body_b].v);
    const Vec3 ut = u - c.normal.dot(u) * c.normal;
    const Real ut_norm = ut.norm();
    if (ut_norm > 0) {
      // What the solves applied (c.friction) already uses part of the cone.
      const Real jt = std::min(ut_norm / l.inv_eff, std::max<Real>(0, s.friction * c.impulse - c.friction.norm()));
      apply_both(c, l, -jt * ut / ut_norm);
    }
  }
  // The friction impulses moved triangle vertices that other contacts lean on, along those
  // contacts' normals (curved surfaces): the contacts they left approaching faster than their
  // target are pushed again, and none is pulled (sweeping every contact again made a head-on
  // impact's contact impulses fight, 1.27 times its momentum change). Without this the friction
  // of a pile's impacts left nodes up to 1.8% of a ball's radius inside their neighbours.
  normal_sweeps(true);
  // The normals are the contacts' at the start of the step. A soft body's faces also turn within
  // it (7.9° in a step at a 1000-ball pile's impacts), and a node landed on the start plane then
  // ends up to 1.3% of a ball's radius behind its face as it is at the end. Last, each contact's
  // normal is turned as its triangle turns over the step (from the face at x to the face at
  // x + h v, the least rotation), and the contact is pushed (never pulled) along it until its end
  // gap, the start gap plus the node's motion relative to the triangle's point along the turned
  // normal, meets the target the sweeps above met along the start normal (zero, or no deeper than
  // a start inside allows at max_separation_speed). Where the triangle does not turn this asks
  // nothing more of them. The normal moves with every push: a few sweeps, each with the normals
  // of the velocities as they stand.
  for (int it = 0; it < s.iterations; ++it) {
    Real change = 0;
    for (const Index k : group) {
      BodyContact& c = contacts[k];
      const Lever& l = levers[k];
      if (!(l.inv_eff > 0)) continue;
      const ContactBody& A = bodies[c.body_a];
      const ContactBody& B = bodies[c.body_b];
      const auto start = [&](const ContactBody& body, Index i) { return Vec3(node(*body.x, i)); };
      const auto end = [&](const ContactBody& body, Index i) { return Vec3(node(*body.x, i) + h * node(*body.v, i)); };
      const Tri& t = c.triangle;
      const Vec3 s0 = start(B, t[0]), s1 = start(B, t[1]), s2 = start(B, t[2]);
      const Vec3 e0 = end(B, t[0]), e1 = end(B, t[1]), e2 = end(B, t[2]);
      const Vec3 n0 = triangle_normal(s0, s1, s2), n1 = triangle_normal(e0, e1, e2);
      const Real turn_cos = n0.dot(n1);
      if (n0.isZero(0) || n1.isZero(0) || !(turn_cos > -0.5)) continue;  // degenerate, or folded over
      const Vec3 w = n0.cross(n1);  // the least rotation taking n0 to n1, applied to the normal
      const Vec3 n = (c.normal + w.cross(c.normal) + w.cross(w.cross(c.normal)) / (1 + turn_cos)).normalized();
      const Vec3 q0 = c.weights[0] * s0 + c.weights[1] * s1 + c.weights[2] * s2;
      const Vec3 q1 = c.weights[0] * e0 + c.weights[1] * e1 + c.weights[2] * e2;
      const Real gap = c.gap + n.dot(end(A, c.node) - q1) - c.normal.dot(start(A, c.node) - q0);
      const Real target = c.gap + h * contact_target(c, h, s);  // the end gap the sweeps above aimed at
      if (gap >= target) continue;
      const Real J = (target - gap) / (h * l.inv_eff);
      apply_both(c, l, J * n);
      const Real along = J * n.dot(c.normal);  // kept as the contact's normal impulse and friction
      c.impulse += along;
      c.friction += J * n - along * c.normal;
      change = std::max(change, (target - gap) / h);
    }
    if (change <= kSweepConverged) break;
  }
  // Restitution (kept velocity only).
  for (const Index k : group) {
    BodyContact& c = contacts[k];
    const Lever& l = levers[k];
    if (!(l.inv_eff > 0) || c.impulse <= 0) continue;
    if (s.restitution > 0 && c.approach > 0)
      apply(c, l, (s.restitution * c.approach / l.inv_eff) * c.normal, *bodies[c.body_a].v_keep, *bodies[c.body_b].v_keep);
  }
}

}  // namespace

void resolve_body_contacts(std::vector<BodyContact>& contacts, std::vector<ContactBody>& bodies, Real h,
                           const BodyContactSettings& s, Executor* executor) {
  // The storage stays (a step allocates nothing here once it has grown); the lambdas below
  // capture the calling thread's by reference.
  struct Storage {
    std::vector<Lever> levers;
    std::vector<Index> first_node, owner, parent, order, starts, groups;
  };
  thread_local Storage storage;
  const Index nc = static_cast<Index>(contacts.size());
  std::vector<Lever>& levers = storage.levers;
  levers.resize(contacts.size());
  for (Index k = 0; k < nc; ++k) levers[k] = lever(contacts[k], bodies);
  // Groups: contacts joined by a shared node (a body's node, or a vertex of a triangle a node
  // leans on). A contact's impulses move only its four nodes, so two groups never see each other:
  // each is resolved on its own, with its own stop, and the groups run in parallel with results
  // that do not depend on how they are shared out. (A 200-ball pile's 1150 contacts form ~350
  // groups of at most ~20.) Union by the smaller index: each group's root is its first contact.
  std::vector<Index>& first_node = storage.first_node;  // per body: its nodes' offset in `owner`
  first_node.resize(bodies.size() + 1);
  first_node[0] = 0;
  for (std::size_t b = 0; b < bodies.size(); ++b) first_node[b + 1] = first_node[b] + static_cast<Index>(bodies[b].v->size() / 3);
  std::vector<Index>& owner = storage.owner;  // per node: the first contact that moves it, else −1
  if (owner.size() < static_cast<std::size_t>(first_node.back())) owner.assign(static_cast<std::size_t>(first_node.back()), -1);
  std::vector<Index>& parent = storage.parent;
  parent.resize(contacts.size());
  const auto find = [&](Index k) {
    while (parent[k] != k) k = parent[k] = parent[parent[k]];
    return k;
  };
  const auto nodes_of = [&](const BodyContact& c, auto&& fn) {
    fn(first_node[c.body_a] + c.node);
    for (int j = 0; j < 3; ++j) fn(first_node[c.body_b] + c.triangle[j]);
  };
  for (Index k = 0; k < nc; ++k) {
    parent[k] = k;
    nodes_of(contacts[k], [&](Index n) {
      if (owner[n] < 0) return void(owner[n] = k);
      const Index a = find(owner[n]), b = find(k);
      if (a != b) parent[std::max(a, b)] = std::min(a, b);
    });
  }
  for (Index k = 0; k < nc; ++k) nodes_of(contacts[k], [&](Index n) { owner[n] = -1; });
  // The groups' contacts side by side in contact order, the groups in the order of their first.
  for (Index k = 0; k < nc; ++k) parent[k] = find(k);
  std::vector<Index>&starts = storage.starts, &order = storage.order;  // per root: where its contacts begin in `order`
  detail::group_by_key(nc, nc, [&](Index k) { return parent[k]; }, starts, order);
  std::vector<Index>& groups = storage.groups;  // the roots
  groups.clear();
  for (Index k = 0; k < nc; ++k)
    if (parent[k] == k) groups.push_back(k);
  constexpr Index kGroupGrain = 16;
  for_chunks(executor, static_cast<Index>(groups.size()), kGroupGrain, [&](Index g0, Index g1, Index) {
    for (Index g = g0; g < g1; ++g) {
      const Index r = groups[g];
      resolve_group(contacts, std::span<const Index>(order.data() + starts[r], static_cast<std::size_t>(starts[r + 1] - starts[r])), levers,
                    bodies, h, s);
    }
  });
}

}  // namespace toonfem
