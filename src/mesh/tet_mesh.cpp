#include "toonfem/mesh/tet_mesh.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numbers>

namespace toonfem {

Real signed_volume(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  return (b - a).cross(c - a).dot(d - a) / 6.0;
}

VecX flatten(const Matrix3X& nodes) {
  return Eigen::Map<const VecX>(nodes.data(), nodes.size());
}

namespace {

Real mean_edge_length(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  return ((a - b).norm() + (a - c).norm() + (a - d).norm() + (b - c).norm() + (b - d).norm() +
          (c - d).norm()) / 6.0;
}

Real regular_tet_volume(Real edge) { return edge * edge * edge / (6.0 * std::numbers::sqrt2); }

}  // namespace

Result<TetMesh> make_tet_mesh(Matrix3X nodes, std::vector<Tet> tets, const MeshBuildOptions& opt) {
  const Index n = static_cast<Index>(nodes.cols());
  if (n == 0) return Error{"mesh has no nodes"};
  if (tets.empty()) return Error{"mesh has no tetrahedra"};
  if (!nodes.allFinite()) {
    for (Index i = 0; i < n; ++i)
      if (!nodes.col(i).allFinite())
        return Error{"node " + std::to_string(i) + " has a non-finite coordinate"};
  }
  for (std::size_t e = 0; e < tets.size(); ++e) {
    Tet& t = tets[e];
    for (Index k = 0; k < 4; ++k) {
      if (t[k] < 0 || t[k] >= n)
        return Error{"tet " + std::to_string(e) + " refers to node " + std::to_string(t[k]) +
                     ", but the mesh has nodes 0.." + std::to_string(n - 1)};
      for (Index l = 0; l < k; ++l)
        if (t[k] == t[l])
          return Error{"tet " + std::to_string(e) + " uses node " + std::to_string(t[k]) + " twice"};
    }
    const Vec3 a = nodes.col(t[0]), b = nodes.col(t[1]), c = nodes.col(t[2]), d = nodes.col(t[3]);
    const Real v = signed_volume(a, b, c, d);
    const Real threshold = opt.degenerate_volume_fraction * regular_tet_volume(mean_edge_length(a, b, c, d));
    if (!(std::abs(v) > threshold))
      return Error{"tet " + std::to_string(e) + " is degenerate (volume " + std::to_string(v) + " m³)"};
    if (v < 0) {
      if (!opt.fix_orientation) return Error{"tet " + std::to_string(e) + " is inverted"};
      std::swap(t[2], t[3]);
    }
  }
  TetMesh mesh;
  mesh.nodes = std::move(nodes);
  mesh.tets = std::move(tets);
  mesh.boundary = boundary_triangles(mesh.tets);
  return mesh;
}

std::vector<Tri> boundary_triangles(const std::vector<Tet>& tets) {
  // The four outward faces of a positive tet (a, b, c, d); see the derivation in docs/model.md.
  static constexpr int kFaces[4][3] = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  struct Entry { Tri face; int count; };
  std::map<std::array<Index, 3>, Entry> faces;
  for (const Tet& t : tets) {
    for (const auto& f : kFaces) {
      Tri tri{t[f[0]], t[f[1]], t[f[2]]};
      std::array<Index, 3> key = tri;
      std::sort(key.begin(), key.end());
      auto [it, inserted] = faces.try_emplace(key, Entry{tri, 0});
      ++it->second.count;
    }
  }
  std::vector<Tri> out;
  for (const auto& [key, entry] : faces)  // sorted by key: deterministic order
    if (entry.count == 1) out.push_back(entry.face);
  return out;
}

std::array<Real, 6> dihedral_angles(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  const Vec3 p[4] = {a, b, c, d};
  // Edge (i, j) is shared by the faces opposite the two other vertices k, l.
  static constexpr int kEdges[6][4] = {{0, 1, 2, 3}, {0, 2, 1, 3}, {0, 3, 1, 2},
                                       {1, 2, 0, 3}, {1, 3, 0, 2}, {2, 3, 0, 1}};
  std::array<Real, 6> out{};
  for (int e = 0; e < 6; ++e) {
    const auto [i, j, k, l] = kEdges[e];
    const Vec3 axis = (p[j] - p[i]).normalized();
    Vec3 u = p[k] - p[i], w = p[l] - p[i];
    u -= axis * axis.dot(u);
    w -= axis * axis.dot(w);
    const Real nu = u.norm(), nw = w.norm();
    out[e] = (nu > 0 && nw > 0) ? std::acos(std::clamp(u.dot(w) / (nu * nw), -1.0, 1.0)) : 0.0;
  }
  return out;
}

MeshQuality mesh_quality(const TetMesh& mesh, const VecX& x_in) {
  const VecX x = x_in.size() ? x_in : flatten(mesh.nodes);
  MeshQuality q;
  q.nodes = mesh.num_nodes();
  q.tets = mesh.num_tets();
  q.boundary_faces = static_cast<Index>(mesh.boundary.size());
  q.min_tet_volume = std::numeric_limits<Real>::infinity();
  q.max_tet_volume = -std::numeric_limits<Real>::infinity();
  q.min_dihedral_deg = 180.0;
  q.max_dihedral_deg = 0.0;
  std::vector<char> used(mesh.num_nodes(), 0);
  for (const Tet& t : mesh.tets) {
    const Vec3 a = node(x, t[0]), b = node(x, t[1]), c = node(x, t[2]), d = node(x, t[3]);
    const Real v = signed_volume(a, b, c, d);
    q.volume += v;
    q.min_tet_volume = std::min(q.min_tet_volume, v);
    q.max_tet_volume = std::max(q.max_tet_volume, v);
    if (v < 0) ++q.inverted;
    if (std::abs(v) <= 1e-10 * regular_tet_volume(mean_edge_length(a, b, c, d))) ++q.degenerate;
    for (Real angle : dihedral_angles(a, b, c, d)) {
      q.min_dihedral_deg = std::min(q.min_dihedral_deg, angle * 180.0 / std::numbers::pi);
      q.max_dihedral_deg = std::max(q.max_dihedral_deg, angle * 180.0 / std::numbers::pi);
    }
    for (Index k : t) used[k] = 1;
  }
  q.unreferenced_nodes = static_cast<Index>(std::count(used.begin(), used.end(), 0));
  if (q.nodes > 0) {
    const Eigen::Map<const Matrix3X> X(x.data(), 3, q.nodes);
    q.bbox_min = X.rowwise().minCoeff();
    q.bbox_max = X.rowwise().maxCoeff();
  }
  std::map<std::pair<Index, Index>, int> edges;
  for (const Tri& f : mesh.boundary)
    for (int k = 0; k < 3; ++k) {
      Index i = f[k], j = f[(k + 1) % 3];
      ++edges[{std::min(i, j), std::max(i, j)}];
    }
  for (const auto& [e, count] : edges)
    if (count != 2) ++q.boundary_edges_not_manifold;
  return q;
}

}  // namespace toonfem

#include "toonfem/mesh/surface_mesh.hpp"

namespace toonfem {

Real enclosed_volume(const SurfaceMesh& s) {
  Real v = 0;
  for (const Tri& t : s.triangles)
    v += s.vertices.col(t[0]).dot(s.vertices.col(t[1]).cross(s.vertices.col(t[2]))) / 6.0;
  return v;
}

Index open_edge_count(const SurfaceMesh& s) {
  std::map<std::pair<Index, Index>, int> edges;
  for (const Tri& t : s.triangles)
    for (int k = 0; k < 3; ++k) {
      const Index i = t[k], j = t[(k + 1) % 3];
      ++edges[{std::min(i, j), std::max(i, j)}];
    }
  Index open = 0;
  for (const auto& [e, c] : edges) open += (c == 1);
  return open;
}

TetMesh remove_unreferenced_nodes(const TetMesh& mesh, std::vector<Index>* old_to_new) {
  std::vector<Index> map(mesh.num_nodes(), -1);
  Index next = 0;
  for (const Tet& t : mesh.tets)
    for (Index k : t)
      if (map[k] < 0) map[k] = 0;
  for (Index i = 0; i < mesh.num_nodes(); ++i)
    if (map[i] == 0) map[i] = next++;
  TetMesh out;
  out.nodes.resize(3, next);
  for (Index i = 0; i < mesh.num_nodes(); ++i)
    if (map[i] >= 0) out.nodes.col(map[i]) = mesh.nodes.col(i);
  out.tets = mesh.tets;
  for (Tet& t : out.tets)
    for (Index& k : t) k = map[k];
  out.boundary = mesh.boundary;
  for (Tri& f : out.boundary)
    for (Index& k : f) k = map[k];
  if (old_to_new) *old_to_new = std::move(map);
  return out;
}

TetMesh transformed(const TetMesh& mesh, const Mat3& linear, const Vec3& translation) {
  TetMesh out = mesh;
  out.nodes = (linear * mesh.nodes).colwise() + translation;
  if (linear.determinant() < 0) {
    for (Tet& t : out.tets) std::swap(t[2], t[3]);
    for (Tri& f : out.boundary) std::swap(f[1], f[2]);
  }
  return out;
}

}  // namespace toonfem
