#include "toonfem/mesh/embedding.hpp"

#include <algorithm>
#include <cmath>

#include "toonfem/collide/geometry.hpp"

namespace toonfem {
namespace {

Eigen::Vector4d tet_barycentric(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  Mat3 T;
  T << b - a, c - a, d - a;
  const Vec3 w = T.partialPivLu().solve(p - a);
  return {1 - w.sum(), w[0], w[1], w[2]};
}

/// Distance from p to the tet (0 inside): the nearest of its four faces when outside.
Real distance_to_tet(const Vec3& p, const Vec3 v[4], const Eigen::Vector4d& w) {
  if (w.minCoeff() >= 0) return 0;
  Real best = std::numeric_limits<Real>::max();
  constexpr int faces[4][3] = {{1, 2, 3}, {0, 3, 2}, {0, 1, 3}, {0, 2, 1}};
  for (const auto& f : faces)
    best = std::min(best, (closest_point_on_triangle(p, v[f[0]], v[f[1]], v[f[2]]).point - p).norm());
  return best;
}

}  // namespace

Result<SurfaceEmbedding> embed_surface(const TetMesh& tets, const SurfaceMesh& surface) {
  if (surface.num_vertices() == 0 || surface.triangles.empty()) return Error{"the render surface is empty"};
  for (const Tri& t : surface.triangles)
    for (Index v : t)
      if (v < 0 || v >= surface.num_vertices()) return Error{"a render-surface triangle uses a vertex out of range"};
  // A uniform grid over the tets' bounding boxes.
  Eigen::AlignedBox<Real, 3> box;
  for (Index i = 0; i < tets.num_nodes(); ++i) box.extend(Vec3(tets.nodes.col(i)));
  const Vec3 lo = box.min(), size = box.sizes().cwiseMax(1e-9);
  const int n = std::clamp(static_cast<int>(std::cbrt(static_cast<double>(tets.num_tets()))), 1, 64);
  const auto cell_of = [&](const Vec3& p) -> Eigen::Array3i {  // a value, not an expression of the local
    const Eigen::Array3i c = (((p - lo).array() / size.array()) * n).floor().cast<int>();
    return c.max(0).min(n - 1);
  };
  std::vector<std::vector<Index>> grid(static_cast<std::size_t>(n) * n * n);
  const auto at = [&](int x, int y, int z) -> std::vector<Index>& { return grid[(static_cast<std::size_t>(z) * n + y) * n + x]; };
  for (Index e = 0; e < tets.num_tets(); ++e) {
    Eigen::AlignedBox<Real, 3> tb;
    for (Index k : tets.tets[e]) tb.extend(Vec3(tets.nodes.col(k)));
    const Eigen::Array3i a = cell_of(tb.min()), b = cell_of(tb.max());
    for (int z = a.z(); z <= b.z(); ++z)
      for (int y = a.y(); y <= b.y(); ++y)
        for (int x = a.x(); x <= b.x(); ++x) at(x, y, z).push_back(e);
  }
  SurfaceEmbedding emb;
  emb.triangles = surface.triangles;
  emb.tet.resize(surface.num_vertices());
  emb.weights.resize(surface.num_vertices());
  for (Index i = 0; i < surface.num_vertices(); ++i) {
    const Vec3 p = surface.vertices.col(i);
    const Eigen::Array3i c = cell_of(p);
    Index best = -1;
    Real best_d = std::numeric_limits<Real>::max();
    Eigen::Vector4d best_w;
    // Search rings of cells outwards until a containing tet is found or the ring is farther than
    // the best distance so far.
    const Real cell = size.minCoeff() / n;
    for (int ring = 0; ring <= n; ++ring) {
      for (int z = c.z() - ring; z <= c.z() + ring; ++z)
        for (int y = c.y() - ring; y <= c.y() + ring; ++y)
          for (int x = c.x() - ring; x <= c.x() + ring; ++x) {
            if (x < 0 || y < 0 || z < 0 || x >= n || y >= n || z >= n) continue;
            if (std::max({std::abs(x - c.x()), std::abs(y - c.y()), std::abs(z - c.z())}) != ring) continue;
            for (Index e : at(x, y, z)) {
              Vec3 v[4];
              for (int k = 0; k < 4; ++k) v[k] = tets.nodes.col(tets.tets[e][k]);
              const Eigen::Vector4d w = tet_barycentric(p, v[0], v[1], v[2], v[3]);
              const Real d = distance_to_tet(p, v, w);
              if (d < best_d) best_d = d, best = e, best_w = w;
            }
          }
      if (best >= 0 && (best_d == 0 || best_d < (ring - 1) * cell)) break;
    }
    emb.tet[i] = best;
    emb.weights[i] = best_w;
    if (best_d > 0) {
      ++emb.outside;
      emb.max_outside_distance = std::max(emb.max_outside_distance, best_d);
    }
  }
  return emb;
}

Matrix3X embedded_positions(const SurfaceEmbedding& emb, const TetMesh& tets, const VecX& x) {
  Matrix3X out(3, emb.num_vertices());
  for (Index i = 0; i < emb.num_vertices(); ++i) {
    const Tet& t = tets.tets[emb.tet[i]];
    Vec3 p = Vec3::Zero();
    for (int k = 0; k < 4; ++k) p += emb.weights[i][k] * node(x, t[k]);
    out.col(i) = p;
  }
  return out;
}

Matrix3X vertex_normals(const Matrix3X& positions, const std::vector<Tri>& triangles) {
  Matrix3X n = Matrix3X::Zero(3, positions.cols());
  for (const Tri& t : triangles) {
    const Vec3 a = positions.col(t[0]), b = positions.col(t[1]), c = positions.col(t[2]);
    const Vec3 area = (b - a).cross(c - a);  // twice the area, along the normal
    for (Index v : t) n.col(v) += area;
  }
  for (Index i = 0; i < n.cols(); ++i) {
    const Real len = n.col(i).norm();
    if (len > 0) n.col(i) /= len;
  }
  return n;
}

}  // namespace toonfem
