// Velocity constraints inside the implicit solve (Baraff & Witkin 1998 "filter" style): pinned
// nodes (v = 0) and contact nodes whose normal velocity is prescribed (n·v = target). A post-solve
// projection of contacts fails for stiff bodies: the solve relaxes a deformation by moving the
// light contact nodes, the projection undoes it, and the deformation stays locked in. With the
// constraint inside the solve, the rest of the body moves instead.
#pragma once

#include <cstddef>
#include <array>
#include <vector>

#include "toonfem/math/types.hpp"

namespace toonfem {

struct NormalConstraint {
  Index node = -1;
  Vec3 normal = Vec3::UnitY();  ///< unit
  Real velocity = 0;            ///< prescribed n·v, m/s
};

/// A node's whole velocity prescribed (a drag), m/s.
struct PrescribedVelocity {
  Index node = -1;
  Vec3 velocity = Vec3::Zero();
};

/// A contact point of a body for DeformableSolver::contact_compliance: it moves with
/// Σ wᵢ v(nodeᵢ) (a node: one weight 1; a point of a triangle: its barycentric weights, signed as
/// the caller reads them), and its three rows are that velocity along the rows of `basis`. An
/// impulse p (in the basis) at the point adds wᵢ basisᵀ p to the right-hand side at each node.
struct ContactPoint {
  std::array<Index, 3> nodes{};
  Vec3 weights = Vec3::Zero();  ///< zero weights: unused nodes
  Mat3 basis = Mat3::Identity();
};

/// Where DeformableSolver::contact_compliance puts a symmetric compliance over P contact points:
/// its lower block triangle, the 3 × 3 blocks (p, q ≤ p) of block row p after those of row p − 1,
/// each column-major, in single precision. (A 1000-ball pile holds one per body in contact: as
/// full double matrices they took 38 MB, a third of the run.)
struct PackedCompliance {
  /// Entries of the compliance over `points` points.
  static constexpr std::size_t size(std::size_t points) { return 9 * (points * (points + 1) / 2); }
  /// Offset of block (p, q), p ≥ q.
  static constexpr std::size_t block(std::size_t p, std::size_t q) { return 9 * (p * (p + 1) / 2 + q); }
};

/// What a solve must find: every node's velocity, or only those of the nodes its constraints
/// name (the contact phase's active-set passes read nothing else between their solves).
enum class SolveScope { all_nodes, constrained_nodes };

struct VelocityConstraints {
  std::vector<char> fixed_nodes;          ///< per node (may be empty: none fixed)
  std::vector<NormalConstraint> normals;  ///< rows at one node are orthonormal (at most three)

  bool empty() const { return normals.empty() && !any_fixed(); }
  bool any_fixed() const;
  /// v ← S v: removes the constrained components.
  void project(VecX& v) const;
  /// v ← S v + z: sets the constrained components to their prescribed values.
  void impose(VecX& v) const;
};

}  // namespace toonfem
