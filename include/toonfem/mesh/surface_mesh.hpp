// A triangle surface: the input to tetrahedralisation and (later) the render layer.
#pragma once

#include <vector>

#include "toonfem/math/types.hpp"

namespace toonfem {

struct SurfaceMesh {
  Matrix3X vertices;             ///< m
  std::vector<Tri> triangles;    ///< counter-clockwise seen from outside for closed surfaces
  Index num_vertices() const { return static_cast<Index>(vertices.cols()); }
};

/// Signed volume enclosed by a closed, outward-wound surface (negative if wound inward), m³.
Real enclosed_volume(const SurfaceMesh& s);
/// Boundary edges: edges used by exactly one triangle (zero for a closed surface).
Index open_edge_count(const SurfaceMesh& s);

}  // namespace toonfem
