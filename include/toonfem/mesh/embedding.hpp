// A render surface of any resolution embedded in the tets (layer 3 of DESIGN §6): every vertex is
// bound to the tet that contains it (or the nearest, for vertices outside) by its barycentric
// coordinates at rest, so it follows the deformation exactly: x_v = Σ wₖ x[tet[k]].
#pragma once

#include <vector>

#include "toonfem/math/result.hpp"
#include "toonfem/mesh/surface_mesh.hpp"
#include "toonfem/mesh/tet_mesh.hpp"

namespace toonfem {

struct SurfaceEmbedding {
  std::vector<Index> tet;                 ///< per surface vertex
  std::vector<Eigen::Vector4d> weights;   ///< per surface vertex, barycentric in its tet (sum 1)
  std::vector<Tri> triangles;             ///< the render surface's triangles
  Index num_vertices() const { return static_cast<Index>(tet.size()); }
  Index outside = 0;                      ///< vertices outside every tet (bound to the nearest)
  Real max_outside_distance = 0;          ///< how far the farthest of them lies from its tet, m
};

/// Embeds the surface (rest coordinates, the same frame as the tet mesh's nodes).
Result<SurfaceEmbedding> embed_surface(const TetMesh& tets, const SurfaceMesh& surface);

/// Positions of the embedded vertices for tet-node positions x (3N).
Matrix3X embedded_positions(const SurfaceEmbedding& embedding, const TetMesh& tets, const VecX& x);

/// Area-weighted vertex normals of a triangle mesh, unit (zero for unused vertices).
Matrix3X vertex_normals(const Matrix3X& positions, const std::vector<Tri>& triangles);

}  // namespace toonfem
