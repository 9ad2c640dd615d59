// Legacy VTK ASCII unstructured grids (DATASET UNSTRUCTURED_GRID, POINTS / CELLS / CELL_TYPES),
// the classic layout of file versions 2.0–4.2. Cells other than tetrahedra (type 10) are skipped.
#include <cmath>
#include <sstream>

#include "io/line_reader.hpp"
#include "toonfem/io/mesh_io.hpp"

namespace toonfem::io {
namespace {

/// Tokens across line breaks, keeping the line of the last token for errors.
class TokenStream {
 public:
  explicit TokenStream(LineReader& r) : r_(r) {}
  bool next(std::string_view& token) {
    while (i_ >= tokens_.size()) {
      if (!r_.next(tokens_)) return false;
      i_ = 0;
    }
    token = tokens_[i_++];
    return true;
  }
  template <class T>
  Result<T> number(const char* what) {
    std::string_view t;
    if (!next(t)) return r_.error(std::string("file ends; expected ") + what);
    return r_.number<T>(t, what);
  }
  /// Drops the rest of the current line.
  void end_line() { i_ = tokens_.size(); }
  LineReader& reader() { return r_; }

 private:
  LineReader& r_;
  std::vector<std::string_view> tokens_;
  std::size_t i_ = 0;
};

// Shortest records, for reserving no more than the file can back: "0 " per number.
constexpr std::size_t kMinNumberBytes = 2;

// Arrays grow as the sections are read: no count in the file sizes anything before its data.
Result<TetMesh> read_vtk(LineReader& r) {
  const std::string& path = r.path();
  std::string_view line;
  if (!r.next_raw(line) || line.rfind("# vtk DataFile", 0) != 0) return r.error("not a legacy VTK file: expected '# vtk DataFile Version'");
  if (!r.next_raw(line)) return r.error("file ends after the header");  // title
  std::vector<std::string_view> tok;
  if (!r.next(tok)) return r.error("file ends; expected ASCII");
  if (tok[0] == "BINARY") return r.error("binary VTK files are not read; save as ASCII");
  if (tok[0] != "ASCII") return r.error("expected ASCII, found '" + std::string(tok[0]) + "'");
  if (!r.next(tok) || tok.size() < 2 || tok[0] != "DATASET") return r.error("expected 'DATASET UNSTRUCTURED_GRID'");
  if (tok[1] != "UNSTRUCTURED_GRID") return r.error("only UNSTRUCTURED_GRID datasets hold tetrahedra (found " + std::string(tok[1]) + ")");
  TokenStream ts(r);
  std::vector<Real> coords;  // x y z per point
  std::vector<std::vector<long>> cells;
  std::vector<int> types;
  std::string_view key;
  while (ts.next(key)) {
    if (key == "POINTS") {
      auto n = ts.number<long>("the number of points");
      if (!n) return n.take_error();
      if (*n <= 0) return r.error("the number of points must be positive");
      ts.end_line();  // data type
      coords.clear();
      coords.reserve(r.plausible_count(*n, 3 * kMinNumberBytes));
      for (long i = 0; i < *n; ++i)
        for (int c = 0; c < 3; ++c) {
          auto v = ts.number<double>("a coordinate");
          if (!v) return v.take_error();
          if (!std::isfinite(*v)) return r.error("coordinate is not finite");
          coords.push_back(*v);
        }
    } else if (key == "CELLS") {
      auto n = ts.number<long>("the number of cells");
      if (!n) return n.take_error();
      auto size = ts.number<long>("the cell list size");
      if (!size) return size.take_error();
      cells.clear();
      cells.reserve(r.plausible_count(*n, 2 * kMinNumberBytes));
      for (long c = 0; c < *n; ++c) {
        auto k = ts.number<long>("a cell's point count");
        if (!k) return k.take_error();
        if (*k < 1 || *k > 1000) return r.error("implausible cell point count " + std::to_string(*k));
        std::vector<long>& cell = cells.emplace_back();
        for (long j = 0; j < *k; ++j) {
          auto id = ts.number<long>("a point index");
          if (!id) return id.take_error();
          cell.push_back(*id);
        }
      }
    } else if (key == "CELL_TYPES") {
      auto n = ts.number<long>("the number of cell types");
      if (!n) return n.take_error();
      if (*n != static_cast<long>(cells.size())) return r.error("CELL_TYPES count differs from CELLS count");
      types.resize(*n);
      for (long c = 0; c < *n; ++c) {
        auto t = ts.number<int>("a cell type");
        if (!t) return t.take_error();
        types[c] = *t;
      }
    } else if (key == "POINT_DATA" || key == "CELL_DATA" || key == "FIELD") {
      break;  // attributes are not needed for the mesh
    } else {
      return r.error("unexpected '" + std::string(key) + "'");
    }
  }
  const Matrix3X nodes = Eigen::Map<const Matrix3X>(coords.data(), 3, static_cast<Eigen::Index>(coords.size() / 3));
  if (nodes.cols() == 0) return Error{"no POINTS section", path};
  if (cells.empty()) return Error{"no CELLS section", path};
  if (types.size() != cells.size()) return Error{"no CELL_TYPES section", path};
  std::vector<Tet> tets;
  for (std::size_t c = 0; c < cells.size(); ++c) {
    if (types[c] != 10) continue;
    if (cells[c].size() != 4) return Error{"cell " + std::to_string(c) + " is a tetrahedron with " + std::to_string(cells[c].size()) + " points", path};
    Tet t;
    for (int k = 0; k < 4; ++k) {
      if (cells[c][k] < 0 || cells[c][k] >= nodes.cols())
        return Error{"cell " + std::to_string(c) + " refers to point " + std::to_string(cells[c][k]) + ", which does not exist", path};
      t[k] = static_cast<Index>(cells[c][k]);
    }
    tets.push_back(t);
  }
  if (tets.empty()) return Error{"the file has no tetrahedra (cell type 10)", path};
  auto mesh = make_tet_mesh(nodes, std::move(tets));
  if (!mesh) return mesh.take_error().in_file(path);
  return mesh;
}

}  // namespace

Result<TetMesh> read_vtk(const std::string& path) {
  auto reader = LineReader::open(path);
  if (!reader) return reader.take_error();
  return read_vtk(*reader);
}

Result<TetMesh> parse_vtk(std::string text, const std::string& name) {
  LineReader r = LineReader::from_string(std::move(text), name);
  return read_vtk(r);
}

Status write_vtk(const TetMesh& mesh, const std::string& path, const VecX* x) {
  std::ostringstream s;
  s.precision(17);
  const Index n = mesh.num_nodes(), t = mesh.num_tets();
  s << "# vtk DataFile Version 3.0\ntoonfem tetrahedral mesh\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS " << n << " double\n";
  for (Index i = 0; i < n; ++i) {
    const Vec3 p = x ? Vec3(node(*x, i)) : Vec3(mesh.nodes.col(i));
    s << p.x() << ' ' << p.y() << ' ' << p.z() << '\n';
  }
  s << "CELLS " << t << ' ' << 5 * t << '\n';
  for (const Tet& k : mesh.tets) s << "4 " << k[0] << ' ' << k[1] << ' ' << k[2] << ' ' << k[3] << '\n';
  s << "CELL_TYPES " << t << '\n';
  for (Index e = 0; e < t; ++e) s << "10\n";
  return write_file_atomic(path, s.str());
}

}  // namespace toonfem::io
