// Surfaces through assimp: every mesh of the scene merged, node transforms applied
// (aiProcess_PreTransformVertices), polygons triangulated, coincident vertices joined.
#include <assimp/cimport.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <array>
#include <cmath>
#include <filesystem>
#include <map>
#include <stdexcept>
#include <sstream>

#include "toonfem/io/mesh_io.hpp"

// Debian's assimp is built with its assertions on, and a failed one calls abort(): a malformed
// OFF file (found by the surface fuzzer, tests/fuzz/regressions/surface/) took the whole program
// down. assimp calls this function through the dynamic linker, so this definition takes the place
// of the library's: it throws, assimp's importer catches the exception like any import error,
// frees the scene it was building and returns null with the message, and the caller reports it.
namespace Assimp {
void aiAssertViolation(const char* failed, const char* file, int line) {
  throw std::runtime_error(std::string("assimp's check failed: ") + failed + " (" + file + ":" + std::to_string(line) + ")");
}
}  // namespace Assimp

namespace toonfem::io {

namespace {

constexpr unsigned kImportFlags = aiProcess_Triangulate | aiProcess_JoinIdenticalVertices | aiProcess_PreTransformVertices |
                                  aiProcess_FindDegenerates | aiProcess_SortByPType;

/// The triangles of every mesh of an imported scene, merged and welded; name is used in messages.
Result<SurfaceMesh> merged_surface(const aiScene& scene, const std::string& name) {
  SurfaceMesh s;
  std::vector<Vec3> vertices;
  // Weld by exact position: formats with per-face normals (STL) keep corners apart otherwise.
  std::map<std::array<Real, 3>, Index> welded;
  std::vector<Index> remap;
  for (unsigned m = 0; m < scene.mNumMeshes; ++m) {
    const aiMesh* mesh = scene.mMeshes[m];
    if (!(mesh->mPrimitiveTypes & aiPrimitiveType_TRIANGLE)) continue;
    const Index offset = static_cast<Index>(remap.size());
    for (unsigned v = 0; v < mesh->mNumVertices; ++v) {
      const std::array<Real, 3> p{mesh->mVertices[v].x, mesh->mVertices[v].y, mesh->mVertices[v].z};
      // Before welding: a NaN compares equal to every key of the map and would be welded onto
      // some finite vertex, silently (`v nan 0 0` in an OBJ).
      if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2]))
        return Error{"a vertex has a non-finite coordinate (nan or inf)", name};
      auto [it, inserted] = welded.try_emplace(p, static_cast<Index>(vertices.size()));
      if (inserted) vertices.emplace_back(p[0], p[1], p[2]);
      remap.push_back(it->second);
    }
    for (unsigned f = 0; f < mesh->mNumFaces; ++f) {
      const aiFace& face = mesh->mFaces[f];
      if (face.mNumIndices != 3) continue;
      const Tri t{remap[offset + face.mIndices[0]], remap[offset + face.mIndices[1]], remap[offset + face.mIndices[2]]};
      if (t[0] != t[1] && t[1] != t[2] && t[0] != t[2]) s.triangles.push_back(t);
    }
  }
  if (s.triangles.empty()) return Error{"the file has no triangles", name};
  s.vertices.resize(3, vertices.size());
  for (std::size_t i = 0; i < vertices.size(); ++i) s.vertices.col(i) = vertices[i];
  return s;
}

/// Takes the scene assimp returned (or its error) and releases it.
Result<SurfaceMesh> finish_import(const aiScene* scene, const std::string& name) {
  if (!scene) return Error{std::string("cannot read surface: ") + aiGetErrorString(), name};
  auto s = merged_surface(*scene, name);
  aiReleaseImport(scene);
  return s;
}

}  // namespace

Result<SurfaceMesh> read_surface(const std::string& path) {
  if (auto s = check_input_file(path); !s) return s.take_error();
  return finish_import(aiImportFile(path.c_str(), kImportFlags), path);
}

Result<SurfaceMesh> parse_surface(const std::string& bytes, const std::string& hint, const std::string& name) {
  if (bytes.empty()) return Error{"the file is empty", name};
  return finish_import(aiImportFileFromMemory(bytes.data(), static_cast<unsigned>(bytes.size()), kImportFlags, hint.c_str()), name);
}

Status write_obj(const SurfaceMesh& surface, const std::string& path) {
  std::ostringstream s;
  s.precision(9);
  s << "# toonfem surface\n";
  for (Index i = 0; i < surface.num_vertices(); ++i)
    s << "v " << surface.vertices(0, i) << ' ' << surface.vertices(1, i) << ' ' << surface.vertices(2, i) << '\n';
  for (const Tri& t : surface.triangles) s << "f " << t[0] + 1 << ' ' << t[1] + 1 << ' ' << t[2] + 1 << '\n';
  return write_file_atomic(path, s.str());
}

}  // namespace toonfem::io
