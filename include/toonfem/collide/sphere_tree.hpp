// A sphere tree over a triangle surface (layer 2 of DESIGN §6), built once from the rest shape and
// refit every step from the deformed nodes.
//
// Construction partitions the triangles top-down by their centroids, by one of two methods:
//   octree  — split the cell at its centre along the 1, 2 or 3 longest axes (branching 2, 4, 8);
//             cheap, follows space, not the shape;
//   cluster — k-means (k = branching) of the centroids, seeded by farthest points; follows the
//             shape, so its spheres are tighter (Bradshaw & O'Sullivan's greedy/medial family
//             trades more build time for the same effect).
// Refit is exact, not estimated: a node's centre is the mean of the surface vertices beneath it and
// its radius the largest distance to them, so it contains its triangles (convex hulls of those
// vertices) however the body deforms. A parent holds every triangle of its children, not their
// spheres (the sphere around the children's spheres has twice the radius at the root of a ball):
// queries and traversals rely on the triangles only. Refit costs one pass over the vertices per level.
#pragma once

#include <functional>
#include <memory>
#include <string_view>
#include <vector>

#include "toonfem/math/result.hpp"
#include "toonfem/math/types.hpp"

namespace toonfem {

enum class SphereTreeMethod { octree, cluster };
std::string_view to_string(SphereTreeMethod method);
Result<SphereTreeMethod> parse_sphere_tree_method(std::string_view name);

struct SphereTreeSettings {
  SphereTreeMethod method = SphereTreeMethod::cluster;
  int branching = 4;   ///< children per inner node: 2..16 (octree: 2, 4 or 8)
  int max_depth = 10;  ///< root is depth 0
  int leaf_size = 4;   ///< a node with at most this many triangles is a leaf
};

Status validate(const SphereTreeSettings& settings);

struct Sphere {
  Vec3 center = Vec3::Zero();
  Real radius = 0;
};

/// How well a tree fits its surface (at the positions it was last refit to).
struct SphereTreeStats {
  Index nodes = 0, leaves = 0;
  int depth = 0;                  ///< deepest leaf
  Real leaf_volume_ratio = 0;     ///< Σ leaf sphere volumes / enclosed volume (≥ ~1; smaller is tighter)
  Real mean_leaf_radius = 0;      ///< m
  Real root_volume_ratio = 0;     ///< root sphere volume / enclosed volume
};

struct NearestTriangle {
  Index triangle = -1;    ///< −1 if none within the search radius
  Real distance = 0;      ///< unsigned, m
  Vec3 point = Vec3::Zero();
  Vec3 weights = Vec3::Zero();
  int feature = 0;        ///< TriangleFeature of the closest point
};

class SphereTree {
 public:
  struct Node {
    Index first = 0;   ///< first child (inner) or first item (leaf)
    Index count = 0;   ///< children or items
    bool leaf = false;
    int depth = 0;
  };

  SphereTree() = default;
  /// Builds the tree over triangles of the 3N positions x (x is also the first refit).
  static Result<SphereTree> build(const VecX& x, std::vector<Tri> triangles, const SphereTreeSettings& settings = {});

  bool empty() const { return !structure_ || structure_->nodes.empty(); }
  /// Refits every sphere to the 3N positions x (same node numbering as at build).
  void refit(const VecX& x);

  const std::vector<Node>& nodes() const { return structure_->nodes; }
  const Sphere& sphere(Index node) const { return spheres_[node]; }
  const Sphere& root() const { return spheres_[0]; }
  const std::vector<Tri>& triangles() const { return structure_->triangles; }
  /// Triangles of a leaf (indices into triangles()).
  const Index* leaf_triangles(Index leaf) const { return &structure_->items[nodes()[leaf].first]; }
  /// Distinct vertices of a leaf's triangles.
  const std::vector<Index>& leaf_vertices(Index leaf) const { return structure_->leaf_vertices[structure_->leaf_slot[leaf]]; }
  /// Every vertex any triangle uses, once.
  const std::vector<Index>& vertices() const { return structure_->vertices; }
  const SphereTreeSettings& settings() const { return structure_->settings; }
  double build_ms() const { return structure_->build_ms; }

  /// Calls f(leaf) for every leaf whose sphere overlaps the sphere (c, r).
  void for_each_leaf_overlapping(const Vec3& c, Real r, const std::function<void(Index)>& f) const;
  /// The same without a std::function (the narrow phase's per-node query).
  template <class F>
  void for_each_leaf_near(const Vec3& c, Real r, F&& f) const;
  /// Calls f(leaf_a, leaf_b) for every pair of leaves of a and b whose spheres, each grown by
  /// margin_a resp. margin_b, overlap.
  template <class F>
  static void for_each_leaf_pair(const SphereTree& a, Real margin_a, const SphereTree& b, Real margin_b, F&& f);
  /// The triangle closest to p among those within max_distance (branch and bound), at positions x.
  NearestTriangle nearest(const VecX& x, const Vec3& p, Real max_distance) const;

  /// True if every edge of the triangles is shared by exactly two of them (the surface has an inside).
  bool closed() const { return structure_->closed; }
  /// Angle-weighted pseudo-normal (Bærentzen & Aanæs 2005) of the feature of a triangle at positions
  /// x: the face normal, the mean of the two faces at an edge, the angle-weighted mean at a vertex.
  /// Its sign against p − closest point tells inside from outside on a closed surface.
  Vec3 pseudo_normal(const VecX& x, Index triangle, int feature) const;
  /// Signed distance of p to the surface at positions x (< 0 inside; closed surfaces), searched
  /// within max_distance; nullopt-like: triangle −1 in *nearest if nothing is that close.
  Real signed_distance(const VecX& x, const Vec3& p, Real max_distance, NearestTriangle* nearest = nullptr) const;

  /// Tightness figures; enclosed_volume is the body's volume (m³).
  SphereTreeStats stats(Real enclosed_volume) const;

 private:
  struct Structure {
    SphereTreeSettings settings;
    std::vector<Tri> triangles;
    std::vector<Node> nodes;
    std::vector<Index> items;                      // triangle indices, leaves' ranges
    std::vector<Index> leaf_slot;                  // node → index into leaf_vertices (leaves only)
    std::vector<std::vector<Index>> leaf_vertices;
    std::vector<std::vector<Index>> inner_vertices;  // inner nodes: distinct vertices beneath (leaves: empty)
    std::vector<Index> vertices;
    std::vector<Real> vertex_weight;               // per node: vertices beneath (for parent centres)
    std::vector<std::array<Index, 3>> neighbour;   // per triangle: across edges 01, 12, 20 (−1: none)
    std::vector<std::vector<Index>> incident;      // per vertex: triangles using it
    bool closed = false;
    double build_ms = 0;
  };
  std::shared_ptr<const Structure> structure_;     // shared by every body with the same rest surface
  std::vector<Sphere> spheres_;                    // this instance's refit spheres
  std::vector<Vec3> fitted_;                       // the surface vertices' positions they fit
};

template <class F>
void SphereTree::for_each_leaf_near(const Vec3& c, Real r, F&& f) const {
  if (empty()) return;
  Index stack[64 * 16];  // depth ≤ 64 levels of ≤ 16 children
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Index i = stack[--top];
    const Sphere& s = spheres_[i];
    const Real reach = s.radius + r;
    if ((s.center - c).squaredNorm() > reach * reach) continue;
    const Node& nd = structure_->nodes[i];
    if (nd.leaf) {
      f(i);
      continue;
    }
    for (Index k = nd.first; k < nd.first + nd.count; ++k) stack[top++] = k;
  }
}

template <class F>
void SphereTree::for_each_leaf_pair(const SphereTree& a, Real ma, const SphereTree& b, Real mb, F&& f) {
  if (a.empty() || b.empty()) return;
  thread_local std::vector<std::pair<Index, Index>> stack;
  stack.clear();
  stack.push_back({0, 0});
  while (!stack.empty()) {
    const auto [i, j] = stack.back();
    stack.pop_back();
    const Sphere& sa = a.spheres_[i];
    const Sphere& sb = b.spheres_[j];
    const Real r = sa.radius + ma + sb.radius + mb;
    if ((sa.center - sb.center).squaredNorm() > r * r) continue;
    const Node& na = a.nodes()[i];
    const Node& nb = b.nodes()[j];
    if (na.leaf && nb.leaf) {
      f(i, j);
      continue;
    }
    // Descend the larger sphere (or the only inner one).
    if (!na.leaf && (nb.leaf || sa.radius >= sb.radius))
      for (Index k = na.first; k < na.first + na.count; ++k) stack.push_back({k, j});
    else
      for (Index k = nb.first; k < nb.first + nb.count; ++k) stack.push_back({i, k});
  }
}

}  // namespace toonfem
