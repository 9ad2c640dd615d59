#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <filesystem>

#include "toonfem/io/mesh_io.hpp"

namespace toonfem::io {
namespace {
std::string extension(const std::string& path) {
  std::string e = std::filesystem::path(path).extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return std::tolower(c); });
  return e;
}
}  // namespace

Status check_input_file(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return Error{"cannot open file: " + os_error(errno), path};
  if (S_ISDIR(st.st_mode)) return Error{"is a directory, not a file", path};
  if (!S_ISREG(st.st_mode)) return Error{"is not a regular file (a device or a pipe is not read)", path};
  return Ok{};
}

bool is_tet_mesh_path(const std::string& path) {
  const std::string e = extension(path);
  return e == ".node" || e == ".ele" || e == ".msh" || e == ".vtk";
}

Result<TetMesh> read_tet_mesh(const std::string& path) {
  const std::string e = extension(path);
  if (e == ".node" || e == ".ele") return read_tetgen(path);
  if (e == ".msh") return read_msh(path);
  if (e == ".vtk") return read_vtk(path);
  return Error{"not a tet mesh format (expected .node, .ele, .msh or .vtk)", path};
}

Status write_tet_mesh(const TetMesh& mesh, const std::string& path) {
  const std::string e = extension(path);
  if (e == ".node" || e == ".ele") return write_tetgen(mesh, path);
  if (e == ".msh") return write_msh(mesh, path);
  if (e == ".vtk") return write_vtk(mesh, path);
  return Error{"cannot write this tet mesh format (use .msh, .node or .vtk)", path};
}

}  // namespace toonfem::io
