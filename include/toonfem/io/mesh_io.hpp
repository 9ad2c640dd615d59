// Reading and writing tet meshes (TetGen .node/.ele/.face, Gmsh .msh 2.2 and 4.1 ASCII, legacy
// VTK unstructured grids) and reading surfaces (OBJ, PLY, STL, OFF, glTF, … through assimp).
// Every reader returns an Error naming the file, the line and the reason; every writer writes a
// temporary file and renames it, so an output file is never left half-written.
#pragma once

#include <string>

#include "toonfem/io/atomic_file.hpp"
#include "toonfem/math/result.hpp"
#include "toonfem/mesh/surface_mesh.hpp"
#include "toonfem/mesh/tet_mesh.hpp"

namespace toonfem::io {

enum class MshVersion { v22, v41 };

/// path: the .node or the .ele file; the other is found beside it. A .face file is not needed
/// (the boundary is recomputed). Indices may start at 0 or 1; 10-node tets keep their corners.
Result<TetMesh> read_tetgen(const std::string& path);
/// Writes BASE.node, BASE.ele and BASE.face (0-based, boundary faces outward); path may end in .node.
Status write_tetgen(const TetMesh& mesh, const std::string& path);
/// Writes only a .node file of positions x (3N), 0-based.
Status write_tetgen_nodes(const std::string& path, const VecX& x);
/// The text of that .node file (for writing it as part of a set of files).
std::string tetgen_nodes_text(const VecX& x);

Result<TetMesh> read_msh(const std::string& path);
Status write_msh(const TetMesh& mesh, const std::string& path, MshVersion version = MshVersion::v41);

Result<TetMesh> read_vtk(const std::string& path);
/// Legacy VTK 3.0 ASCII unstructured grid; x (3N) replaces the rest positions when given.
Status write_vtk(const TetMesh& mesh, const std::string& path, const VecX* x = nullptr);

/// By extension: .node/.ele → TetGen, .msh → Gmsh, .vtk → VTK.
bool is_tet_mesh_path(const std::string& path);
Result<TetMesh> read_tet_mesh(const std::string& path);
Status write_tet_mesh(const TetMesh& mesh, const std::string& path);

/// Any surface format assimp reads; all meshes of the file are merged, transforms applied,
/// coincident vertices joined.
Result<SurfaceMesh> read_surface(const std::string& path);
/// The readers on text already in memory (name is used in messages); tests and fuzzers call these.
Result<TetMesh> parse_tetgen(std::string node_text, std::string ele_text, const std::string& base);
Result<TetMesh> parse_msh(std::string text, const std::string& name);
Result<TetMesh> parse_vtk(std::string text, const std::string& name);
/// hint: the format's extension without the dot ("obj", "ply", "stl", "off", "gltf", …).
Result<SurfaceMesh> parse_surface(const std::string& bytes, const std::string& hint, const std::string& name);

/// An input file that can be read: it exists and is a regular file (a folder is reported as
/// "is a directory"; devices and pipes, which may never end, are refused).
Status check_input_file(const std::string& path);

/// Wavefront OBJ of a surface (used for exports and tests).
Status write_obj(const SurfaceMesh& surface, const std::string& path);

}  // namespace toonfem::io
