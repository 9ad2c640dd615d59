// TetGen .node/.ele/.face (https://wias-berlin.de/software/tetgen/fformats.html).
#include <cmath>
#include <cstdio>
#include <sstream>

#include "io/line_reader.hpp"
#include "toonfem/io/mesh_io.hpp"

namespace toonfem::io {
namespace {

std::string base_of(const std::string& path) {
  for (const char* ext : {".node", ".ele", ".face"}) {
    const std::string e(ext);
    if (path.size() > e.size() && path.compare(path.size() - e.size(), e.size(), e) == 0)
      return path.substr(0, path.size() - e.size());
  }
  return path;
}

struct NodeBlock {
  std::vector<Real> coords;  // x y z per point, grown as the file is read
  int base = 0;
};

// Shortest records, for checking header counts against the file: "i x y z\n", "e a b c d\n".
constexpr std::size_t kMinPointBytes = 8, kMinTetBytes = 10;

Result<NodeBlock> read_nodes(LineReader& r) {
  std::vector<std::string_view> tok;
  if (!r.next(tok)) return r.error("empty .node file: expected '<points> <dimension> <attributes> <markers>'");
  auto count = r.number<long>(tok[0], "the number of points");
  if (!count) return count.take_error();
  if (*count <= 0) return r.error("the number of points must be positive");
  if (tok.size() >= 2 && tok[1] != "3") return r.error("only 3-dimensional .node files are supported");
  NodeBlock block;
  block.coords.reserve(3 * r.plausible_count(*count, kMinPointBytes));
  for (long i = 0; i < *count; ++i) {
    if (!r.next(tok)) return r.error("file ends after " + std::to_string(i) + " of " + std::to_string(*count) + " points");
    if (tok.size() < 4) return r.error("a point needs an index and three coordinates");
    auto id = r.number<long>(tok[0], "a point index");
    if (!id) return id.take_error();
    if (i == 0) {
      if (*id != 0 && *id != 1) return r.error("point indices must start at 0 or 1");
      block.base = static_cast<int>(*id);
    }
    if (*id != i + block.base) return r.error("point index " + std::to_string(*id) + " out of sequence");
    for (int c = 0; c < 3; ++c) {
      auto v = r.number<double>(tok[1 + c], "a coordinate");
      if (!v) return v.take_error();
      if (!std::isfinite(*v)) return r.error("coordinate is not finite");
      block.coords.push_back(*v);
    }
  }
  return block;
}

Result<TetMesh> read_tetgen(LineReader& node_reader, LineReader& r) {
  auto nodes = read_nodes(node_reader);
  if (!nodes) return nodes.take_error();
  std::vector<std::string_view> tok;
  if (!r.next(tok)) return r.error("empty .ele file: expected '<tetrahedra> <nodes per tet> <attributes>'");
  auto count = r.number<long>(tok[0], "the number of tetrahedra");
  if (!count) return count.take_error();
  if (*count <= 0) return r.error("the number of tetrahedra must be positive");
  long per = 4;
  if (tok.size() >= 2) {
    auto p = r.number<long>(tok[1], "nodes per tetrahedron");
    if (!p) return p.take_error();
    per = *p;
    if (per != 4 && per != 10) return r.error("nodes per tetrahedron must be 4 or 10");
  }
  std::vector<Tet> tets;
  tets.reserve(r.plausible_count(*count, kMinTetBytes));
  const long n = static_cast<long>(nodes->coords.size() / 3);
  for (long e = 0; e < *count; ++e) {
    if (!r.next(tok)) return r.error("file ends after " + std::to_string(e) + " of " + std::to_string(*count) + " tetrahedra");
    if (static_cast<long>(tok.size()) < 1 + per) return r.error("a tetrahedron needs an index and " + std::to_string(per) + " nodes");
    Tet& t = tets.emplace_back();
    for (int k = 0; k < 4; ++k) {
      auto id = r.number<long>(tok[1 + k], "a node index");
      if (!id) return id.take_error();
      const long local = *id - nodes->base;
      if (local < 0 || local >= n) return r.error("node index " + std::to_string(*id) + " is not in the .node file");
      t[k] = static_cast<Index>(local);
    }
  }
  const Matrix3X points = Eigen::Map<const Matrix3X>(nodes->coords.data(), 3, n);
  auto mesh = make_tet_mesh(points, std::move(tets));
  if (!mesh) return mesh.take_error().in_file(r.path());
  return mesh;
}

}  // namespace

Result<TetMesh> read_tetgen(const std::string& path) {
  const std::string base = base_of(path);
  auto nodes = LineReader::open(base + ".node", '#');
  if (!nodes) return nodes.take_error();
  auto ele = LineReader::open(base + ".ele", '#');
  if (!ele) return ele.take_error();
  return read_tetgen(*nodes, *ele);
}

Result<TetMesh> parse_tetgen(std::string node_text, std::string ele_text, const std::string& base) {
  LineReader nodes = LineReader::from_string(std::move(node_text), base + ".node", '#');
  LineReader ele = LineReader::from_string(std::move(ele_text), base + ".ele", '#');
  return read_tetgen(nodes, ele);
}

std::string tetgen_nodes_text(const VecX& x) {
  std::ostringstream s;
  s.precision(17);
  const long n = x.size() / 3;
  s << n << " 3 0 0\n";
  for (long i = 0; i < n; ++i) s << i << ' ' << x[3 * i] << ' ' << x[3 * i + 1] << ' ' << x[3 * i + 2] << '\n';
  return s.str();
}

Status write_tetgen_nodes(const std::string& path, const VecX& x) { return write_file_atomic(path, tetgen_nodes_text(x)); }

Status write_tetgen(const TetMesh& mesh, const std::string& path) {
  const std::string base = base_of(path);
  std::ostringstream ele, face;
  ele << mesh.num_tets() << " 4 0\n";
  for (Index e = 0; e < mesh.num_tets(); ++e) {
    const Tet& t = mesh.tets[e];
    ele << e << ' ' << t[0] << ' ' << t[1] << ' ' << t[2] << ' ' << t[3] << '\n';
  }
  face << mesh.boundary.size() << " 0\n";
  for (std::size_t f = 0; f < mesh.boundary.size(); ++f)
    face << f << ' ' << mesh.boundary[f][0] << ' ' << mesh.boundary[f][1] << ' ' << mesh.boundary[f][2] << '\n';
  // A set: the three files are all replaced or none is (a reader would pair a new .node with an old .ele).
  return write_files_atomic({{base + ".node", tetgen_nodes_text(flatten(mesh.nodes))}, {base + ".ele", ele.str()}, {base + ".face", face.str()}});
}

}  // namespace toonfem::io
