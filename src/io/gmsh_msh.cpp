// Gmsh MSH ASCII, versions 2.2 and 4.1 (https://gmsh.info/doc/texinfo/gmsh.html#MSH-file-format).
// Only 4-node (type 4) and 10-node (type 11, corners kept) tetrahedra are read; other elements
// (points, lines, triangles) are skipped. Node tags may be sparse.
#include <cmath>
#include <sstream>
#include <unordered_map>

#include "io/line_reader.hpp"
#include "toonfem/io/mesh_io.hpp"

namespace toonfem::io {
namespace {

struct MshData {
  std::vector<long> node_tags;
  std::vector<Vec3> points;
  std::vector<std::array<long, 4>> tets;  // node tags
};

using Tokens = std::vector<std::string_view>;

Status expect_line(LineReader& r, Tokens& tok, const char* what) {
  if (!r.next(tok)) return r.error(std::string("file ends; expected ") + what);
  return Ok{};
}

Status skip_section(LineReader& r, std::string_view name) {
  Tokens tok;
  const std::string end = "$End" + std::string(name.substr(1));
  while (r.next(tok))
    if (tok[0] == end) return Ok{};
  return r.error("section " + std::string(name) + " has no " + end);
}

template <class T>
Result<T> num(const LineReader& r, const Tokens& tok, std::size_t i, const char* what) {
  if (i >= tok.size()) return r.error(std::string("missing ") + what);
  return r.number<T>(tok[i], what);
}

#define TRY_ASSIGN(var, expr)            \
  auto var##_r = (expr);                 \
  if (!var##_r) return var##_r.take_error(); \
  auto var = *var##_r

Status read_point(LineReader& r, const Tokens& tok, std::size_t first, Vec3& p) {
  for (int c = 0; c < 3; ++c) {
    TRY_ASSIGN(v, num<double>(r, tok, first + c, "a coordinate"));
    if (!std::isfinite(v)) return r.error("coordinate is not finite");
    p[c] = v;
  }
  return Ok{};
}

Status read_nodes_v22(LineReader& r, MshData& d) {
  Tokens tok;
  if (auto s = expect_line(r, tok, "the number of nodes"); !s) return s;
  TRY_ASSIGN(n, num<long>(r, tok, 0, "the number of nodes"));
  if (n < 0) return r.error("negative node count");
  for (long i = 0; i < n; ++i) {
    if (auto s = expect_line(r, tok, "a node"); !s) return s;
    TRY_ASSIGN(tag, num<long>(r, tok, 0, "a node tag"));
    Vec3 p;
    if (auto s = read_point(r, tok, 1, p); !s) return s;
    d.node_tags.push_back(tag);
    d.points.push_back(p);
  }
  if (auto s = expect_line(r, tok, "$EndNodes"); !s) return s;
  if (tok[0] != "$EndNodes") return r.error("expected $EndNodes after " + std::to_string(n) + " nodes");
  return Ok{};
}

Status read_elements_v22(LineReader& r, MshData& d) {
  Tokens tok;
  if (auto s = expect_line(r, tok, "the number of elements"); !s) return s;
  TRY_ASSIGN(n, num<long>(r, tok, 0, "the number of elements"));
  for (long i = 0; i < n; ++i) {
    if (auto s = expect_line(r, tok, "an element"); !s) return s;
    TRY_ASSIGN(type, num<int>(r, tok, 1, "an element type"));
    TRY_ASSIGN(ntags, num<int>(r, tok, 2, "the number of tags"));
    if (type != 4 && type != 11) continue;
    std::array<long, 4> t;
    for (int k = 0; k < 4; ++k) {
      TRY_ASSIGN(id, num<long>(r, tok, 3 + ntags + k, "a node tag"));
      t[k] = id;
    }
    d.tets.push_back(t);
  }
  if (auto s = expect_line(r, tok, "$EndElements"); !s) return s;
  if (tok[0] != "$EndElements") return r.error("expected $EndElements");
  return Ok{};
}

Status read_nodes_v41(LineReader& r, MshData& d) {
  Tokens tok;
  if (auto s = expect_line(r, tok, "'numEntityBlocks numNodes minNodeTag maxNodeTag'"); !s) return s;
  TRY_ASSIGN(blocks, num<long>(r, tok, 0, "the number of entity blocks"));
  for (long b = 0; b < blocks; ++b) {
    if (auto s = expect_line(r, tok, "'entityDim entityTag parametric numNodesInBlock'"); !s) return s;
    TRY_ASSIGN(parametric, num<int>(r, tok, 2, "the parametric flag"));
    TRY_ASSIGN(count, num<long>(r, tok, 3, "the number of nodes in the block"));
    (void)parametric;
    const std::size_t first = d.node_tags.size();
    for (long i = 0; i < count; ++i) {
      if (auto s = expect_line(r, tok, "a node tag"); !s) return s;
      TRY_ASSIGN(tag, num<long>(r, tok, 0, "a node tag"));
      d.node_tags.push_back(tag);
    }
    for (long i = 0; i < count; ++i) {
      if (auto s = expect_line(r, tok, "node coordinates"); !s) return s;
      Vec3 p;
      if (auto s = read_point(r, tok, 0, p); !s) return s;
      d.points.push_back(p);
    }
    if (d.points.size() != d.node_tags.size() || d.points.size() != first + count)
      return r.error("node block has mismatched tags and coordinates");
  }
  if (auto s = expect_line(r, tok, "$EndNodes"); !s) return s;
  if (tok[0] != "$EndNodes") return r.error("expected $EndNodes");
  return Ok{};
}

Status read_elements_v41(LineReader& r, MshData& d) {
  Tokens tok;
  if (auto s = expect_line(r, tok, "'numEntityBlocks numElements minTag maxTag'"); !s) return s;
  TRY_ASSIGN(blocks, num<long>(r, tok, 0, "the number of entity blocks"));
  for (long b = 0; b < blocks; ++b) {
    if (auto s = expect_line(r, tok, "'entityDim entityTag elementType numElementsInBlock'"); !s) return s;
    TRY_ASSIGN(type, num<int>(r, tok, 2, "an element type"));
    TRY_ASSIGN(count, num<long>(r, tok, 3, "the number of elements in the block"));
    for (long i = 0; i < count; ++i) {
      if (auto s = expect_line(r, tok, "an element"); !s) return s;
      if (type != 4 && type != 11) continue;
      std::array<long, 4> t;
      for (int k = 0; k < 4; ++k) {
        TRY_ASSIGN(id, num<long>(r, tok, 1 + k, "a node tag"));
        t[k] = id;
      }
      d.tets.push_back(t);
    }
  }
  if (auto s = expect_line(r, tok, "$EndElements"); !s) return s;
  if (tok[0] != "$EndElements") return r.error("expected $EndElements");
  return Ok{};
}

// Node and element arrays grow as the sections are read: no count in the file sizes anything.
Result<TetMesh> read_msh(LineReader& r) {
  const std::string& path = r.path();
  Tokens tok;
  if (!r.next(tok) || tok[0] != "$MeshFormat") return r.error("not a Gmsh .msh file: expected $MeshFormat");
  if (auto s = expect_line(r, tok, "'version file-type data-size'"); !s) return s.take_error();
  const std::string version(tok[0]);
  const bool v2 = version.rfind("2.", 0) == 0, v4 = version == "4.1";
  if (!v2 && !v4) return r.error("unsupported .msh version " + version + " (2.2 and 4.1 are read)");
  if (tok.size() < 2 || tok[1] != "0") return r.error("binary .msh files are not read; save as ASCII");
  if (auto s = skip_section(r, "$MeshFormat"); !s) return s.take_error();
  MshData d;
  bool have_nodes = false, have_elements = false;
  while (r.next(tok)) {
    if (tok[0] == "$Nodes") {
      if (auto s = v2 ? read_nodes_v22(r, d) : read_nodes_v41(r, d); !s) return s.take_error();
      have_nodes = true;
    } else if (tok[0] == "$Elements") {
      if (auto s = v2 ? read_elements_v22(r, d) : read_elements_v41(r, d); !s) return s.take_error();
      have_elements = true;
    } else if (tok[0].size() > 1 && tok[0][0] == '$') {
      if (auto s = skip_section(r, tok[0]); !s) return s.take_error();
    } else {
      return r.error("unexpected '" + std::string(tok[0]) + "' between sections");
    }
  }
  if (!have_nodes) return Error{"no $Nodes section", path};
  if (!have_elements) return Error{"no $Elements section", path};
  if (d.tets.empty()) return Error{"the file has no tetrahedra (a surface mesh? use 'toonfem mesh' first)", path};
  std::unordered_map<long, Index> index;
  Matrix3X nodes(3, d.points.size());
  for (std::size_t i = 0; i < d.points.size(); ++i) {
    if (!index.emplace(d.node_tags[i], static_cast<Index>(i)).second)
      return Error{"node tag " + std::to_string(d.node_tags[i]) + " appears twice", path};
    nodes.col(i) = d.points[i];
  }
  std::vector<Tet> tets(d.tets.size());
  for (std::size_t e = 0; e < d.tets.size(); ++e)
    for (int k = 0; k < 4; ++k) {
      auto it = index.find(d.tets[e][k]);
      if (it == index.end())
        return Error{"tetrahedron " + std::to_string(e) + " refers to node tag " + std::to_string(d.tets[e][k]) +
                     ", which is not in $Nodes", path};
      tets[e][k] = it->second;
    }
  auto mesh = make_tet_mesh(std::move(nodes), std::move(tets));
  if (!mesh) return mesh.take_error().in_file(path);
  return mesh;
}

}  // namespace

Result<TetMesh> read_msh(const std::string& path) {
  auto reader = LineReader::open(path);
  if (!reader) return reader.take_error();
  return read_msh(*reader);
}

Result<TetMesh> parse_msh(std::string text, const std::string& name) {
  LineReader r = LineReader::from_string(std::move(text), name);
  return read_msh(r);
}

Status write_msh(const TetMesh& mesh, const std::string& path, MshVersion version) {
  std::ostringstream s;
  s.precision(17);
  const Index n = mesh.num_nodes(), t = mesh.num_tets();
  if (version == MshVersion::v22) {
    s << "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n" << n << '\n';
    for (Index i = 0; i < n; ++i) s << i + 1 << ' ' << mesh.nodes(0, i) << ' ' << mesh.nodes(1, i) << ' ' << mesh.nodes(2, i) << '\n';
    s << "$EndNodes\n$Elements\n" << t << '\n';
    for (Index e = 0; e < t; ++e) {
      const Tet& k = mesh.tets[e];
      s << e + 1 << " 4 2 1 1 " << k[0] + 1 << ' ' << k[1] + 1 << ' ' << k[2] + 1 << ' ' << k[3] + 1 << '\n';
    }
    s << "$EndElements\n";
  } else {
    const Vec3 lo = mesh.nodes.rowwise().minCoeff(), hi = mesh.nodes.rowwise().maxCoeff();
    s << "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Entities\n0 0 0 1\n1 " << lo.x() << ' ' << lo.y() << ' ' << lo.z()
      << ' ' << hi.x() << ' ' << hi.y() << ' ' << hi.z() << " 0 0\n$EndEntities\n";
    s << "$Nodes\n1 " << n << " 1 " << n << "\n3 1 0 " << n << '\n';
    for (Index i = 0; i < n; ++i) s << i + 1 << '\n';
    for (Index i = 0; i < n; ++i) s << mesh.nodes(0, i) << ' ' << mesh.nodes(1, i) << ' ' << mesh.nodes(2, i) << '\n';
    s << "$EndNodes\n$Elements\n1 " << t << " 1 " << t << "\n3 1 4 " << t << '\n';
    for (Index e = 0; e < t; ++e) {
      const Tet& k = mesh.tets[e];
      s << e + 1 << ' ' << k[0] + 1 << ' ' << k[1] + 1 << ' ' << k[2] + 1 << ' ' << k[3] + 1 << '\n';
    }
    s << "$EndElements\n";
  }
  return write_file_atomic(path, s.str());
}

}  // namespace toonfem::io
