// The tetrahedral mesh that is simulated (layer 1 of DESIGN §6), and its quality figures.
//
// make_tet_mesh() is the only way to get a TetMesh: it checks indices, orients every tet
// positively, rejects degenerate elements and extracts the outward-oriented boundary, so every
// consumer can rely on those invariants.
#pragma once

#include <string>
#include <vector>

#include "toonfem/math/result.hpp"
#include "toonfem/math/types.hpp"

namespace toonfem {

struct TetMesh {
  Matrix3X nodes;               ///< rest positions, m; column i is node i
  std::vector<Tet> tets;        ///< positively oriented
  std::vector<Tri> boundary;    ///< faces used by exactly one tet, wound outward

  Index num_nodes() const { return static_cast<Index>(nodes.cols()); }
  Index num_tets() const { return static_cast<Index>(tets.size()); }
};

struct MeshBuildOptions {
  /// A tet whose |volume| is below this fraction of (mean edge length)³/6√2 (a regular tet's
  /// volume) is degenerate and rejected.
  Real degenerate_volume_fraction = 1e-10;
  /// Flip negatively oriented tets instead of reporting them (files from other tools differ).
  bool fix_orientation = true;
};

/// Validates and orients a mesh. Errors name the element and the reason.
Result<TetMesh> make_tet_mesh(Matrix3X nodes, std::vector<Tet> tets, const MeshBuildOptions& = {});

/// Faces used by exactly one tet, wound so their normal points out of the tet that owns them.
std::vector<Tri> boundary_triangles(const std::vector<Tet>& tets);

/// Signed volume of the tet (a, b, c, d): det[b-a, c-a, d-a] / 6.
Real signed_volume(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d);

struct MeshQuality {
  Index nodes = 0, tets = 0, boundary_faces = 0;
  Real volume = 0;                       ///< total, m³
  Vec3 bbox_min = Vec3::Zero(), bbox_max = Vec3::Zero();
  Real min_tet_volume = 0, max_tet_volume = 0;
  Real min_dihedral_deg = 0, max_dihedral_deg = 0;
  Index inverted = 0;                    ///< tets with negative volume (at the given positions)
  Index degenerate = 0;                  ///< tets with |volume| below the degenerate threshold
  Index unreferenced_nodes = 0;
  Index boundary_edges_not_manifold = 0; ///< boundary edges not shared by exactly two boundary faces
};

/// Quality of the mesh at positions x (3N; the rest nodes when empty).
MeshQuality mesh_quality(const TetMesh& mesh, const VecX& x = VecX());

/// Dihedral angles (radians) of a tet at its six edges.
std::array<Real, 6> dihedral_angles(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d);

/// The mesh without nodes that no tet uses; old_to_new (optional) maps old indices (−1: removed).
TetMesh remove_unreferenced_nodes(const TetMesh& mesh, std::vector<Index>* old_to_new = nullptr);

/// The mesh with nodes mapped by p ↦ linear p + translation (orientation kept positive).
TetMesh transformed(const TetMesh& mesh, const Mat3& linear, const Vec3& translation);

/// Rest nodes as one 3N vector.
VecX flatten(const Matrix3X& nodes);

}  // namespace toonfem
