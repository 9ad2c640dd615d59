// Procedural tet meshes: a sphere and a box at a target element count. Pure core code (no gmsh),
// so embedding applications get them under the MIT licence.
#pragma once

#include "toonfem/mesh/surface_mesh.hpp"
#include "toonfem/mesh/tet_mesh.hpp"

namespace toonfem {

/// Largest element count the primitives build (about 5 GB of rest model): beyond it is a typo.
inline constexpr Index kMaxPrimitiveTets = 5'000'000;

/// Ball of the given radius centred at the origin, with the element count nearest target_tets
/// (in ratio) among two families: coarse geodesic shells around a centre node (80, 180, 320, 560,
/// 720, 1280, 2240 tets) and "O-grids" (an inner cube of m³ hexahedra and six caps of m×m×L hexahedra, each
/// split into 12 tets: 1620, 2268, 3072, 4224, 5376, ...). Surface nodes lie on the sphere. The
/// paper's 107-tet sphere comes out at 80; `toonfem mesh --tets` with gmsh hits counts exactly.
Result<TetMesh> make_sphere_mesh(Real radius, Index target_tets);

/// Axis-aligned box of the given size centred at the origin: a grid of nx×ny×nz cubes, each split
/// into 6 tets along its main diagonal (Kuhn), cells as cubical as the target count allows.
Result<TetMesh> make_box_mesh(const Vec3& size, Index target_tets);

/// Box with an explicit cell grid (cells ≥ 1 each way); 6·nx·ny·nz tets.
/// A tet cage that encloses a surface of any kind — open, multi-part, self-intersecting (the npm
/// teapot has 32 open parts): the cubes of a regular lattice that the surface passes through, and
/// those it encloses (not reachable from outside the lattice), 6 tets per cube, with a cube size
/// chosen to give about target_tets. Embed the surface in it (mesh/embedding.hpp) to simulate it.
Result<TetMesh> make_lattice_cage(const SurfaceMesh& surface, Index target_tets);

Result<TetMesh> make_box_mesh_cells(const Vec3& size, const std::array<Index, 3>& cells);

}  // namespace toonfem
