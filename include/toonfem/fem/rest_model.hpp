// What never changes about a deformable object: rest positions, tets, Dm⁻¹, volumes, Ke, the
// control matrices and the lumped masses. Immutable and shared (std::shared_ptr<const RestModel>)
// between all instances of the same object; per-instance state lives in Body.
#pragma once

#include <memory>
#include <vector>

#include "toonfem/fem/material.hpp"
#include "toonfem/mesh/tet_mesh.hpp"

namespace toonfem {

struct RestModel {
  TetMesh mesh;                       ///< rest mesh (nodes are X)
  Material material;
  VecX X;                             ///< rest positions as a 3N vector, m
  std::vector<Mat3> Dm_inv;           ///< per tet, 1/m
  std::vector<Real> volume;           ///< per tet, m³
  std::vector<Mat12> Ke;              ///< (4) per tet, N/m
  std::vector<Mat12x6> control;       ///< V Beᵀ E per tet, for (16) fc = R V Beᵀ σc = R (V Beᵀ E) ξc
  VecX mass;                          ///< lumped, per node (N values), kg: ρV/4 from every incident tet
  Real total_mass = 0;                ///< kg
  Vec3 rest_com = Vec3::Zero();       ///< mass-weighted centre of the rest shape, m

  Index num_nodes() const { return mesh.num_nodes(); }
  Index num_tets() const { return mesh.num_tets(); }
  Vec12 rest_element(Index e) const;  ///< X restricted to tet e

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
