// Surfaces through assimp: every mesh of the scene merged, node transforms applied
// (aiProcess_PreTransformVertices), polygons triangulated, coincident vertices joined.
#include <assimp/cimport.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <array>
#include <filesystem>
#include <map>
#include <sstream>

#include "toonfem/io/mesh_io.hpp"

namespace toonfem::io {

Result<SurfaceMesh> read_surface(const std::string& path) {
  if (!std::filesystem::exists(path)) return Error{"cannot open file", path};
  const unsigned flags = aiProcess_Triangulate | aiProcess_JoinIdenticalVertices | aiProcess_PreTransformVertices |
                         aiProcess_FindDegenerates | aiProcess_SortByPType;
  const aiScene* scene = aiImportFile(path.c_str(), flags);
  if (!scene) return Error{std::string("cannot read surface: ") + aiGetErrorString(), path};
  SurfaceMesh s;
  std::vector<Vec3> vertices;
  // Weld by exact position: formats with per-face normals (STL) keep corners apart otherwise.
  std::map<std::array<Real, 3>, Index> welded;
  std::vector<Index> remap;
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    const aiMesh* mesh = scene->mMeshes[m];
    if (!(mesh->mPrimitiveTypes & aiPrimitiveType_TRIANGLE)) continue;
    const Index offset = static_cast<Index>(remap.size());
    for (unsigned v = 0; v < mesh->mNumVertices; ++v) {
      const std::array<Real, 3> p{mesh->mVertices[v].x, mesh->mVertices[v].y, mesh->mVertices[v].z};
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
  aiReleaseImport(scene);
  if (s.triangles.empty()) return Error{"the file has no triangles", path};
  s.vertices.resize(3, vertices.size());
  for (std::size_t i = 0; i < vertices.size(); ++i) s.vertices.col(i) = vertices[i];
  if (!s.vertices.allFinite()) return Error{"a vertex has a non-finite coordinate", path};
  return s;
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
