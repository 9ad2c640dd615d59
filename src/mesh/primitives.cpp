#include "toonfem/mesh/primitives.hpp"

#include "toonfem/collide/geometry.hpp"
#include "toonfem/mesh/surface_mesh.hpp"

#include <algorithm>
#include <cmath>
#include <map>

namespace toonfem {
namespace {

/// Collects nodes, welding coincident ones (positions quantised to 1e-9 of the object size).
class NodeWelder {
 public:
  explicit NodeWelder(Real scale) : quantum_(scale * 1e-9) {}
  Index add(const Vec3& p) {
    const std::array<long long, 3> key{std::llround(p.x() / quantum_), std::llround(p.y() / quantum_),
                                       std::llround(p.z() / quantum_)};
    auto [it, inserted] = index_.try_emplace(key, static_cast<Index>(points_.size()));
    if (inserted) points_.push_back(p);
    return it->second;
  }
  Index add_unique(const Vec3& p) {
    points_.push_back(p);
    return static_cast<Index>(points_.size() - 1);
  }
  Matrix3X nodes() const {
    Matrix3X m(3, points_.size());
    for (std::size_t i = 0; i < points_.size(); ++i) m.col(i) = points_[i];
    return m;
  }
  const Vec3& operator[](Index i) const { return points_[i]; }

 private:
  Real quantum_;
  std::map<std::array<long long, 3>, Index> index_;
  std::vector<Vec3> points_;
};

/// Hexahedron corners indexed by bits (x + 2y + 4z) of its local (u, v, w) corner.
using Hex = std::array<Index, 8>;

/// Splits a hex into 12 tets around a new centre node. Each quad face is cut along the diagonal
/// through its smallest global index, a rule both neighbours of the face agree on.
void split_hex_around_centre(const Hex& h, NodeWelder& nodes, std::vector<Tet>& tets) {
  Vec3 c = Vec3::Zero();
  for (Index k : h) c += nodes[k];
  const Index centre = nodes.add_unique(c / 8.0);
  static constexpr int kFaces[6][4] = {{0, 2, 6, 4}, {1, 3, 7, 5}, {0, 1, 5, 4},
                                       {2, 3, 7, 6}, {0, 1, 3, 2}, {4, 5, 7, 6}};  // cyclic order
  for (const auto& f : kFaces) {
    const Index q[4] = {h[f[0]], h[f[1]], h[f[2]], h[f[3]]};
    const int start = static_cast<int>(std::min_element(q, q + 4) - q);
    const Index a = q[start], b = q[(start + 1) % 4], c2 = q[(start + 2) % 4], d = q[(start + 3) % 4];
    tets.push_back({a, b, c2, centre});
    tets.push_back({a, c2, d, centre});
  }
}

/// Kuhn split of a grid cube into 6 tets along its main diagonal 000 → 111; conforming on a grid.
void split_cube_kuhn(const Hex& h, std::vector<Tet>& tets) {
  static constexpr int kAxes[6][3] = {{1, 2, 4}, {1, 4, 2}, {2, 1, 4}, {2, 4, 1}, {4, 1, 2}, {4, 2, 1}};
  for (const auto& p : kAxes) tets.push_back({h[0], h[p[0]], h[p[0] + p[1]], h[7]});
}

}  // namespace

Result<TetMesh> make_box_mesh_cells(const Vec3& size, const std::array<Index, 3>& n) {
  if (!(size.minCoeff() > 0) || !size.allFinite())
    return Error{"box size must be positive in every direction", "", 0, "size"};
  if (*std::min_element(n.begin(), n.end()) < 1) return Error{"a box needs at least one cell each way"};
  if (6.0 * n[0] * n[1] * n[2] > kMaxPrimitiveTets)
    return Error{"at most " + std::to_string(kMaxPrimitiveTets) + " tets", "", 0, "tets"};
  const auto id = [&](Index i, Index j, Index k) { return i + (n[0] + 1) * (j + (n[1] + 1) * k); };
  Matrix3X nodes(3, (n[0] + 1) * (n[1] + 1) * (n[2] + 1));
  for (Index k = 0; k <= n[2]; ++k)
    for (Index j = 0; j <= n[1]; ++j)
      for (Index i = 0; i <= n[0]; ++i)
        nodes.col(id(i, j, k)) =
            Vec3(size.x() * (Real(i) / n[0] - 0.5), size.y() * (Real(j) / n[1] - 0.5),
                 size.z() * (Real(k) / n[2] - 0.5));
  std::vector<Tet> tets;
  tets.reserve(6 * n[0] * n[1] * n[2]);
  for (Index k = 0; k < n[2]; ++k)
    for (Index j = 0; j < n[1]; ++j)
      for (Index i = 0; i < n[0]; ++i) {
        Hex h;
        for (int b = 0; b < 8; ++b) h[b] = id(i + (b & 1), j + ((b >> 1) & 1), k + ((b >> 2) & 1));
        split_cube_kuhn(h, tets);
      }
  return make_tet_mesh(std::move(nodes), std::move(tets));
}

namespace {

/// Cells (ix, iy, iz) of a lattice with origin lo and cell size c that the surface passes through.
std::vector<char> surface_cells(const SurfaceMesh& s, const Vec3& lo, Real c, const std::array<Index, 3>& n) {
  std::vector<char> hit(static_cast<std::size_t>(n[0]) * n[1] * n[2], 0);
  const Real reach = 0.5 * std::sqrt(3.0) * c;  // half the cell diagonal
  for (const Tri& t : s.triangles) {
    const Vec3 a = s.vertices.col(t[0]), b = s.vertices.col(t[1]), d = s.vertices.col(t[2]);
    const Vec3 tmin = a.cwiseMin(b).cwiseMin(d), tmax = a.cwiseMax(b).cwiseMax(d);
    std::array<Index, 3> c0, c1;
    for (int k = 0; k < 3; ++k) {
      c0[k] = std::clamp<Index>(static_cast<Index>(std::floor((tmin[k] - lo[k]) / c)), 0, n[k] - 1);
      c1[k] = std::clamp<Index>(static_cast<Index>(std::floor((tmax[k] - lo[k]) / c)), 0, n[k] - 1);
    }
    for (Index z = c0[2]; z <= c1[2]; ++z)
      for (Index y = c0[1]; y <= c1[1]; ++y)
        for (Index x = c0[0]; x <= c1[0]; ++x) {
          const Vec3 centre = lo + c * Vec3(x + 0.5, y + 0.5, z + 0.5);
          if ((closest_point_on_triangle(centre, a, b, d).point - centre).norm() <= reach)
            hit[(static_cast<std::size_t>(z) * n[1] + y) * n[0] + x] = 1;
        }
  }
  return hit;
}

}  // namespace

Result<TetMesh> make_lattice_cage(const SurfaceMesh& s, Index target_tets) {
  if (s.num_vertices() == 0 || s.triangles.empty()) return Error{"the surface is empty"};
  if (!s.vertices.allFinite()) return Error{"the surface has non-finite vertices"};
  if (target_tets < 6) return Error{"a cage needs at least 6 tets", "", 0, "tets"};
  if (target_tets > kMaxPrimitiveTets) return Error{"at most " + std::to_string(kMaxPrimitiveTets) + " tets", "", 0, "tets"};
  const Vec3 smin = s.vertices.rowwise().minCoeff(), smax = s.vertices.rowwise().maxCoeff();
  const Vec3 extent = (smax - smin).cwiseMax(1e-6 * (smax - smin).maxCoeff());
  // Cube size: start from the bounding box and correct by the cells actually kept (a few rounds).
  Real c = std::cbrt(6.0 * extent.prod() / target_tets);
  std::vector<char> keep;
  std::array<Index, 3> n{};
  Vec3 lo;
  for (int round = 0; round < 5; ++round) {
    for (int k = 0; k < 3; ++k) n[k] = std::max<Index>(1, static_cast<Index>(std::ceil(extent[k] / c)) + 2);
    if (6.0 * n[0] * n[1] * n[2] > 8.0 * kMaxPrimitiveTets) return Error{"the cage would be too large", "", 0, "tets"};
    lo = 0.5 * (smin + smax) - 0.5 * c * Vec3(n[0], n[1], n[2]);
    keep = surface_cells(s, lo, c, n);
    // Flood the empty cells from the lattice's border; empty cells it cannot reach are inside.
    const auto id = [&](Index x, Index y, Index z) { return (static_cast<std::size_t>(z) * n[1] + y) * n[0] + x; };
    std::vector<char> outside(keep.size(), 0);
    std::vector<std::array<Index, 3>> stack;
    for (Index z = 0; z < n[2]; ++z)
      for (Index y = 0; y < n[1]; ++y)
        for (Index x = 0; x < n[0]; ++x)
          if ((x == 0 || y == 0 || z == 0 || x == n[0] - 1 || y == n[1] - 1 || z == n[2] - 1) && !keep[id(x, y, z)]) {
            outside[id(x, y, z)] = 1;
            stack.push_back({x, y, z});
          }
    while (!stack.empty()) {
      const auto [x, y, z] = stack.back();
      stack.pop_back();
      const Index nb[6][3] = {{x - 1, y, z}, {x + 1, y, z}, {x, y - 1, z}, {x, y + 1, z}, {x, y, z - 1}, {x, y, z + 1}};
      for (const auto& q : nb) {
        if (q[0] < 0 || q[1] < 0 || q[2] < 0 || q[0] >= n[0] || q[1] >= n[1] || q[2] >= n[2]) continue;
        const std::size_t i = id(q[0], q[1], q[2]);
        if (keep[i] || outside[i]) continue;
        outside[i] = 1;
        stack.push_back({q[0], q[1], q[2]});
      }
    }
    Index count = 0;
    for (std::size_t i = 0; i < keep.size(); ++i) {
      keep[i] = keep[i] || !outside[i];
      count += keep[i];
    }
    const Real ratio = 6.0 * count / target_tets;
    if (std::abs(ratio - 1) < 0.1 || round == 4) break;
    c *= std::cbrt(ratio);
  }
  // Nodes at the corners of kept cells, 6 tets per cell.
  const auto corner = [&](Index x, Index y, Index z) { return (static_cast<std::size_t>(z) * (n[1] + 1) + y) * (n[0] + 1) + x; };
  std::vector<Index> node_of((n[0] + 1) * (n[1] + 1) * (n[2] + 1), -1);
  std::vector<Vec3> nodes;
  std::vector<Tet> tets;
  for (Index z = 0; z < n[2]; ++z)
    for (Index y = 0; y < n[1]; ++y)
      for (Index x = 0; x < n[0]; ++x) {
        if (!keep[(static_cast<std::size_t>(z) * n[1] + y) * n[0] + x]) continue;
        Hex h;
        for (int b = 0; b < 8; ++b) {
          const Index cx = x + (b & 1), cy = y + ((b >> 1) & 1), cz = z + ((b >> 2) & 1);
          Index& v = node_of[corner(cx, cy, cz)];
          if (v < 0) {
            v = static_cast<Index>(nodes.size());
            nodes.push_back(lo + c * Vec3(cx, cy, cz));
          }
          h[b] = v;
        }
        split_cube_kuhn(h, tets);
      }
  Matrix3X m(3, nodes.size());
  for (std::size_t i = 0; i < nodes.size(); ++i) m.col(i) = nodes[i];
  return make_tet_mesh(std::move(m), std::move(tets));
}

Result<TetMesh> make_box_mesh(const Vec3& size, Index target_tets) {
  if (target_tets < 6) return Error{"a box needs at least 6 tets", "", 0, "tets"};
  if (target_tets > kMaxPrimitiveTets)
    return Error{"at most " + std::to_string(kMaxPrimitiveTets) + " tets", "", 0, "tets"};
  if (!(size.minCoeff() > 0) || !size.allFinite())
    return Error{"box size must be positive in every direction", "", 0, "size"};
  // Cubical cells of edge c, 6 · Π (sᵢ / c) = target, over the axes that hold at least half a
  // cell; a thinner axis (it would round to no cell) is one cell thick and the others share the
  // count (a 1e4 × 1e-6 × 1e4 m slab asked for 6 tets made 2154 × 1 × 2154 cells).
  std::array<bool, 3> thin{false, false, false};
  Real c = 0;
  for (int round = 0; round < 3; ++round) {
    Real product = 1;
    int free = 0;
    for (int a = 0; a < 3; ++a)
      if (!thin[a]) product *= size[a], ++free;
    c = std::pow(6.0 * product / target_tets, 1.0 / free);
    bool changed = false;
    for (int a = 0; a < 3; ++a)
      if (!thin[a] && size[a] < 0.5 * c && free > 1) thin[a] = changed = true, --free;
    if (!changed) break;
  }
  std::array<Index, 3> n;
  for (int a = 0; a < 3; ++a) n[a] = thin[a] ? 1 : std::max<Index>(1, static_cast<Index>(std::lround(size[a] / c)));
  return make_box_mesh_cells(size, n);
}

namespace {

/// Class-I geodesic sphere of frequency f on the unit sphere: 20 f² triangles.
SurfaceMesh geodesic_sphere(Index f) {
  const Real p = (1 + std::sqrt(5.0)) / 2;
  const Vec3 ico[12] = {{-1, p, 0}, {1, p, 0}, {-1, -p, 0}, {1, -p, 0}, {0, -1, p}, {0, 1, p},
                        {0, -1, -p}, {0, 1, -p}, {p, 0, -1}, {p, 0, 1}, {-p, 0, -1}, {-p, 0, 1}};
  static constexpr int kFaces[20][3] = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                        {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                        {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                        {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  NodeWelder nodes(1.0);
  std::vector<Tri> tris;
  for (const auto& face : kFaces) {
    const Vec3 A = ico[face[0]], B = ico[face[1]], C = ico[face[2]];
    const auto at = [&](Index i, Index j) {
      return nodes.add(Vec3(A + (B - A) * (Real(i) / f) + (C - A) * (Real(j) / f)).normalized());
    };
    for (Index j = 0; j < f; ++j)
      for (Index i = 0; i + j < f; ++i) {
        tris.push_back({at(i, j), at(i + 1, j), at(i, j + 1)});
        if (i + j + 1 < f) tris.push_back({at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)});
      }
  }
  return SurfaceMesh{nodes.nodes(), tris};
}

/// Coarse balls: L concentric geodesic shells of frequency f around a centre node; the centre is
/// joined to the inner shell by a fan and consecutive shells by prisms split into 3 tets, each
/// prism side cut by the rule "from the larger bottom index to the smaller top index", which
/// neighbours agree on. 20 f² (3L − 2) tets.
Result<TetMesh> geodesic_ball(Real radius, Index f, Index L) {
  const SurfaceMesh shell = geodesic_sphere(f);
  const Index V = shell.num_vertices();
  Matrix3X nodes(3, 1 + L * V);
  nodes.col(0).setZero();
  const auto id = [&](Index layer, Index v) { return 1 + (layer - 1) * V + v; };  // layer 1..L
  for (Index k = 1; k <= L; ++k)
    for (Index v = 0; v < V; ++v) nodes.col(id(k, v)) = shell.vertices.col(v) * (radius * k / L);
  std::vector<Tet> tets;
  for (Tri t : shell.triangles) {
    std::sort(t.begin(), t.end());
    tets.push_back({0, id(1, t[0]), id(1, t[1]), id(1, t[2])});
    for (Index k = 1; k < L; ++k) {
      const Index b0 = id(k, t[0]), b1 = id(k, t[1]), b2 = id(k, t[2]);
      const Index u0 = id(k + 1, t[0]), u1 = id(k + 1, t[1]), u2 = id(k + 1, t[2]);
      tets.push_back({b0, b1, b2, u0});
      tets.push_back({b1, b2, u0, u1});
      tets.push_back({b2, u0, u1, u2});
    }
  }
  return make_tet_mesh(std::move(nodes), std::move(tets));
}

/// Finer balls: an "O-grid", an inner cube of m³ hexahedra and six caps of m×m×L hexahedra
/// between the cube and the sphere, each hexahedron split into 12 tets around its centre.
/// 12 (m³ + 6 m² L) tets.
Result<TetMesh> ogrid_ball(Real radius, Index m, Index L) {
  // Inner cube half-size a: inner cells (2a/m) as thick as cap cells at a face centre ((r − a)/L);
  // with L ≥ m/2 the cube's corners stay inside r/√3 ... r/2·√3 < r.
  const Real a = radius * m / (2.0 * L + m);
  NodeWelder nodes(radius);
  std::vector<Tet> tets;
  const auto cube_point = [&](Index i, Index j, Index k) {
    return Vec3(-a + 2 * a * i / m, -a + 2 * a * j / m, -a + 2 * a * k / m);
  };
  for (Index k = 0; k < m; ++k)
    for (Index j = 0; j < m; ++j)
      for (Index i = 0; i < m; ++i) {
        Hex h;
        for (int b = 0; b < 8; ++b) h[b] = nodes.add(cube_point(i + (b & 1), j + ((b >> 1) & 1), k + ((b >> 2) & 1)));
        split_hex_around_centre(h, nodes, tets);
      }
  // Six caps: face point f on the cube face, layer l blends the cube point to the sphere point.
  for (int axis = 0; axis < 3; ++axis)
    for (int sign = -1; sign <= 1; sign += 2) {
      const int u_axis = (axis + 1) % 3, v_axis = (axis + 2) % 3;
      const auto cap_point = [&](Index i, Index j, Index l) {
        Vec3 f;
        f[axis] = sign * a;
        f[u_axis] = -a + 2 * a * i / m;
        f[v_axis] = -a + 2 * a * j / m;
        const Real t = Real(l) / L;
        return Vec3((1 - t) * f + t * radius * f.normalized());
      };
      for (Index l = 0; l < L; ++l)
        for (Index j = 0; j < m; ++j)
          for (Index i = 0; i < m; ++i) {
            Hex h;
            for (int b = 0; b < 8; ++b)
              h[b] = nodes.add(cap_point(i + (b & 1), j + ((b >> 1) & 1), l + ((b >> 2) & 1)));
            split_hex_around_centre(h, nodes, tets);
          }
    }
  return make_tet_mesh(nodes.nodes(), std::move(tets));
}

}  // namespace

Result<TetMesh> make_sphere_mesh(Real radius, Index target_tets) {
  if (!(radius > 0) || !std::isfinite(radius)) return Error{"sphere radius must be positive", "", 0, "radius"};
  if (target_tets < 1) return Error{"tets must be positive", "", 0, "tets"};
  if (target_tets > kMaxPrimitiveTets)
    return Error{"at most " + std::to_string(kMaxPrimitiveTets) + " tets", "", 0, "tets"};
  // The candidate nearest the target in ratio: geodesic shells for coarse balls (2 ≤ f ≤ 4 keeps
  // the inner tets' height-to-base ratio, about f / 1.1, below 4; L ≤ 3), O-grids (m ≥ 3,
  // m/2 ≤ L ≤ m) for the rest. Geodesic shells resolve the surface better at low counts.
  struct Candidate { bool geodesic; Index a, b; Real count; };
  std::vector<Candidate> candidates;
  for (Index f = 2; f <= 4; ++f)
    for (Index L = 1; L <= 3; ++L) candidates.push_back({true, f, L, 20.0 * f * f * (3 * L - 2)});
  for (Index m = 3; m <= 40; ++m)
    for (Index L = (m + 1) / 2; L <= m; ++L) candidates.push_back({false, m, L, 12.0 * (Real(m) * m * m + 6.0 * m * m * L)});
  const Candidate* best = &candidates.front();
  for (const Candidate& c : candidates)
    if (std::abs(std::log(c.count / target_tets)) < std::abs(std::log(best->count / target_tets)) - 1e-12) best = &c;
  return best->geodesic ? geodesic_ball(radius, best->a, best->b) : ogrid_ball(radius, best->a, best->b);
}

}  // namespace toonfem
