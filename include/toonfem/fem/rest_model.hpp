// What never changes about a deformable object: rest positions, tets, Dm⁻¹, volumes, the
// material and the lumped masses, plus what the solvers derive from them once (element data in
// SIMD lanes, rest stiffness, factorisations). Immutable and shared (std::shared_ptr<const
// RestModel>) between all instances of the same object — a pile of 1000 balls made from one rest
// model stores one of each; per-instance state lives in Body.
#pragma once

#include <memory>
#include <vector>

#include "toonfem/fem/material.hpp"
#include "toonfem/mesh/tet_mesh.hpp"

namespace toonfem {

namespace detail {
struct ElementLanes;
class SharedSolverData;
}  // namespace detail

struct RestModel {
  TetMesh mesh;                       ///< rest mesh (nodes are X)
  Material material;
  Real mu = 0, lambda = 0;            ///< Lamé parameters of the material, Pa
  VecX X;                             ///< rest positions as a 3N vector, m
  std::vector<Mat3> Dm_inv;           ///< per tet, 1/m
  std::vector<Real> volume;           ///< per tet, m³
  VecX mass;                          ///< lumped, per node (N values), kg: ρV/4 from every incident tet
  Real total_mass = 0;                ///< kg
  Vec3 rest_com = Vec3::Zero();       ///< mass-weighted centre of the rest shape, m
  /// The tets in blocks of SIMD lanes, with node gathers (fem/element_lanes.hpp).
  std::shared_ptr<const detail::ElementLanes> lanes;
  /// Rest stiffness, system matrices and factorisations the solvers build on first use and every
  /// body of this rest model shares (internally synchronised).
  std::shared_ptr<detail::SharedSolverData> shared;

  Index num_nodes() const { return mesh.num_nodes(); }
  Index num_tets() const { return mesh.num_tets(); }
  Vec12 rest_element(Index e) const;  ///< X restricted to tet e
  /// (4) Ke = V Beᵀ E Be of tet e, N/m (computed on demand: it is not stored).
  Mat12 stiffness(Index e) const;
  /// V Beᵀ E of tet e, for (16) fc = R V Beᵀ σc = R (V Beᵀ E) ξc (computed on demand).
  Mat12x6 control_matrix(Index e) const;

  /// Builds the rest model; fails on an invalid material or a node no tet uses (it would have no mass).
  static Result<std::shared_ptr<const RestModel>> create(TetMesh mesh, const Material& material);
};

/// Gathers the 12 entries of a 3N vector belonging to tet t.
inline Vec12 gather(const VecX& x, const Tet& t) {
  Vec12 e;
  for (int a = 0; a < 4; ++a) e.segment<3>(3 * a) = node(x, t[a]);
  return e;
}

}  // namespace toonfem
