// Surface → tetrahedra with gmsh's C++ API. This is the tool layer: it links libgmsh (GPL), so
// anything linking toonfem::mesher is GPL; toonfem::core and toonfem::io never do.
#pragma once

#include <functional>

#include "toonfem/math/result.hpp"
#include "toonfem/mesh/surface_mesh.hpp"
#include "toonfem/mesh/tet_mesh.hpp"

namespace toonfem::mesher {

struct TetrahedralizeOptions {
  Index target_tets = 1000;      ///< aim; the result is accepted within ±tolerance of it
  Real tolerance = 0.10;         ///< relative (0.1 = ±10%); `toonfem mesh` promises ±25%
  int max_attempts = 8;          ///< mesh-size corrections before giving the closest result
  /// Run gmsh in a child process, stopped after timeout_s: gmsh may loop or abort on surfaces it
  /// cannot handle, and a caller must get an error instead. The child is in a process group of
  /// its own (killed whole when stopped) and dies with its parent (PR_SET_PDEATHSIG), so a
  /// killed toonfem never leaves gmsh running.
  bool isolate = true;
  Real timeout_s = 300;          ///< s, in (0, 86400]
  /// Polled (every 0.2 s at most) while the child works: true stops it, and the call returns an
  /// error. `toonfem` passes "a SIGINT or SIGTERM arrived" (io::interrupted).
  std::function<bool()> cancelled;
  Real feature_angle_deg = 60;   ///< surface patches are split at sharper dihedral angles (smaller
                                 ///< values make many small patches that keep coarse meshes fine)
};

struct TetrahedralizeReport {
  int attempts = 0;
  Real mesh_size = 0;            ///< target edge length used by the accepted mesh, m
  bool within_tolerance = false;
};

/// The surface must be closed (every edge used twice). The surface is remeshed to a uniform size
/// chosen so the volume mesh has about target_tets tetrahedra.
Result<TetMesh> tetrahedralize_surface(const SurfaceMesh& surface, const TetrahedralizeOptions& options = {},
                                       TetrahedralizeReport* report = nullptr);

}  // namespace toonfem::mesher
