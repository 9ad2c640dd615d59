// Surfaces through assimp, in a child process (import_isolated): every mesh of the scene merged,
// node transforms applied (aiProcess_PreTransformVertices), polygons triangulated, coincident
// vertices welded (by exact position, merged_surface).
#include <assimp/cimport.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <functional>
#include <filesystem>
#include <map>
#include <stdexcept>
#include <sstream>

#include "toonfem/io/mesh_io.hpp"

// Debian's assimp is built with its assertions on, and a failed one calls abort(): a malformed
// OFF file (found by the surface fuzzer, tests/fuzz/regressions/surface/) took the whole program
// down. assimp calls this function through the dynamic linker, so this definition takes the place
// of the library's: it throws, assimp's importer catches the exception like any import error and
// returns null with the message, which names the check (better than the child's bare crash).
namespace Assimp {
void aiAssertViolation(const char* failed, const char* file, int line) {
  throw std::runtime_error(std::string("assimp's check failed: ") + failed + " (" + file + ":" + std::to_string(line) + ")");
}
}  // namespace Assimp

namespace toonfem::io {

namespace {

// No aiProcess_JoinIdenticalVertices: its tolerance is absolute, and it joined two corners of a
// cube 1e-7 m across (the surface left kept gmsh busy for minutes). merged_surface welds by exact
// position instead.
constexpr unsigned kImportFlags =
    aiProcess_Triangulate | aiProcess_PreTransformVertices | aiProcess_FindDegenerates | aiProcess_SortByPType;

/// One triangle mesh of an imported file, as the importer's child process sends it back.
struct RawMesh {
  std::vector<float> xyz;              // 3 per vertex
  std::vector<std::uint32_t> corners;  // 3 per triangle
};

template <class T>
void put(std::string& out, const T& v) { out.append(reinterpret_cast<const char*>(&v), sizeof v); }

/// 'S', then per triangle mesh: vertex count, coordinates, triangle count, corners.
std::string serialise(const aiScene& scene) {
  std::string out = "S";
  for (unsigned m = 0; m < scene.mNumMeshes; ++m) {
    const aiMesh* mesh = scene.mMeshes[m];
    if (!(mesh->mPrimitiveTypes & aiPrimitiveType_TRIANGLE)) continue;
    put(out, std::uint32_t{mesh->mNumVertices});
    for (unsigned v = 0; v < mesh->mNumVertices; ++v) put(out, mesh->mVertices[v]);
    std::string corners;
    std::uint32_t tris = 0;
    for (unsigned f = 0; f < mesh->mNumFaces; ++f)
      if (mesh->mFaces[f].mNumIndices == 3) {
        for (int k = 0; k < 3; ++k) put(corners, std::uint32_t{mesh->mFaces[f].mIndices[k]});
        ++tris;
      }
    put(out, tris);
    out += corners;
  }
  return out;
}

Result<std::vector<RawMesh>> deserialise(const std::string& in, const std::string& name) {
  std::vector<RawMesh> meshes;
  std::size_t at = 1;
  const auto take = [&](void* dst, std::size_t n) {
    if (in.size() - at < n) return false;
    std::memcpy(dst, in.data() + at, n);
    at += n;
    return true;
  };
  while (at < in.size()) {
    RawMesh& m = meshes.emplace_back();
    std::uint32_t count = 0;
    if (!take(&count, 4) || (in.size() - at) / 12 < count) return Error{"the importer's answer is truncated", name};
    m.xyz.resize(3 * std::size_t{count});
    take(m.xyz.data(), 12 * std::size_t{count});
    if (!take(&count, 4) || (in.size() - at) / 12 < count) return Error{"the importer's answer is truncated", name};
    m.corners.resize(3 * std::size_t{count});
    take(m.corners.data(), 12 * std::size_t{count});
  }
  return meshes;
}

/// Runs assimp in a child process, as gmsh is: assimp's importers can crash or abort on a
/// malformed file (the surface fuzzer found a SEGV in 5.2.5 on an OFF file), and that must be an
/// error naming the file, not the end of toonfem. The child dies with its parent.
Result<std::vector<RawMesh>> import_isolated(const std::function<const aiScene*()>& import, const std::string& name) {
  int fds[2];
  if (::pipe(fds) != 0) return Error{"cannot create a pipe for the importer: " + os_error(errno), name};
  const pid_t parent = ::getpid(), child = ::fork();
  if (child < 0) {
    ::close(fds[0]);
    ::close(fds[1]);
    return Error{"cannot start the importer: " + os_error(errno), name};
  }
  if (child == 0) {
    ::close(fds[0]);
    ::prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (::getppid() != parent) ::_exit(1);
    const aiScene* scene = import();
    const std::string bytes = scene ? serialise(*scene) : "E" + std::string(aiGetErrorString());
    for (std::size_t done = 0; done < bytes.size();) {
      const ssize_t n = ::write(fds[1], bytes.data() + done, bytes.size() - done);
      if (n <= 0) break;
      done += static_cast<std::size_t>(n);
    }
    ::_exit(0);  // no exit handlers: the leak checker and assimp's own teardown stay out of it
  }
  ::close(fds[1]);
  std::string bytes;
  char buf[65536];
  for (;;) {
    const ssize_t n = ::read(fds[0], buf, sizeof buf);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    bytes.append(buf, static_cast<std::size_t>(n));
  }
  ::close(fds[0]);
  int status = 0;
  while (::waitpid(child, &status, 0) < 0 && errno == EINTR) {
  }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0 || bytes.empty())
    return Error{"the surface importer (assimp) crashed on this file" +
                 (WIFSIGNALED(status) ? " (" + std::string(strsignal(WTERMSIG(status))) + ")" : std::string()), name};
  if (bytes[0] == 'E') return Error{"cannot read surface: " + bytes.substr(1), name};
  return deserialise(bytes, name);
}

/// The triangles of every mesh, merged and welded; name is used in messages.
Result<SurfaceMesh> merged_surface(const std::vector<RawMesh>& meshes, const std::string& name) {
  SurfaceMesh s;
  std::vector<Vec3> vertices;
  // Weld by exact position: formats with per-face normals (STL) keep corners apart otherwise.
  std::map<std::array<Real, 3>, Index> welded;
  for (const RawMesh& mesh : meshes) {
    std::vector<Index> remap;
    for (std::size_t v = 0; v + 2 < mesh.xyz.size(); v += 3) {
      const std::array<Real, 3> p{mesh.xyz[v], mesh.xyz[v + 1], mesh.xyz[v + 2]};
      // Before welding: a NaN compares equal to every key of the map and would be welded onto
      // some finite vertex, silently (`v nan 0 0` in an OBJ).
      if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2]))
        return Error{"a vertex has a non-finite coordinate (nan or inf)", name};
      auto [it, inserted] = welded.try_emplace(p, static_cast<Index>(vertices.size()));
      if (inserted) vertices.emplace_back(p[0], p[1], p[2]);
      remap.push_back(it->second);
    }
    for (std::size_t c = 0; c + 2 < mesh.corners.size(); c += 3) {
      const std::uint32_t a = mesh.corners[c], b = mesh.corners[c + 1], d = mesh.corners[c + 2];
      if (a >= remap.size() || b >= remap.size() || d >= remap.size()) return Error{"a triangle refers to a missing vertex", name};
      const Tri t{remap[a], remap[b], remap[d]};
      if (t[0] != t[1] && t[1] != t[2] && t[0] != t[2]) s.triangles.push_back(t);
    }
  }
  if (s.triangles.empty()) return Error{"the file has no triangles", name};
  s.vertices.resize(3, vertices.size());
  for (std::size_t i = 0; i < vertices.size(); ++i) s.vertices.col(i) = vertices[i];
  return s;
}

/// Imports in the child, merges here (the fuzzer sees this side's coverage).
Result<SurfaceMesh> import_surface(const std::function<const aiScene*()>& import, const std::string& name) {
  auto meshes = import_isolated(import, name);
  if (!meshes) return meshes.take_error();
  return merged_surface(*meshes, name);
}

}  // namespace

Result<SurfaceMesh> read_surface(const std::string& path) {
  if (auto s = check_input_file(path); !s) return s.take_error();
  return import_surface([&] { return aiImportFile(path.c_str(), kImportFlags); }, path);
}

Result<SurfaceMesh> parse_surface(const std::string& bytes, const std::string& hint, const std::string& name) {
  if (bytes.empty()) return Error{"the file is empty", name};
  return import_surface(
      [&] { return aiImportFileFromMemory(bytes.data(), static_cast<unsigned>(bytes.size()), kImportFlags, hint.c_str()); }, name);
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
