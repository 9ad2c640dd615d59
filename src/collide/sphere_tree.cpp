#include "toonfem/collide/sphere_tree.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <numbers>

#include "toonfem/collide/geometry.hpp"

namespace toonfem {

std::string_view to_string(SphereTreeMethod m) { return m == SphereTreeMethod::octree ? "octree" : "cluster"; }

Result<SphereTreeMethod> parse_sphere_tree_method(std::string_view name) {
  if (name == "octree") return SphereTreeMethod::octree;
  if (name == "cluster") return SphereTreeMethod::cluster;
  return Error{"unknown sphere-tree method '" + std::string(name) + "' (expected octree or cluster)"};
}

Status validate(const SphereTreeSettings& s) {
  if (s.method == SphereTreeMethod::octree && s.branching != 2 && s.branching != 4 && s.branching != 8)
    return Error{"an octree splits 1, 2 or 3 axes: branching must be 2, 4 or 8", "", 0, "branching"};
  if (s.branching < 2 || s.branching > 16) return Error{"branching must be between 2 and 16", "", 0, "branching"};
  if (s.max_depth < 0 || s.max_depth > 32) return Error{"max_depth must be between 0 and 32", "", 0, "max_depth"};
  if (s.leaf_size < 1) return Error{"leaf_size must be at least 1 triangle", "", 0, "leaf_size"};
  return Ok{};
}

namespace {

using Items = std::vector<Index>;

/// Splits items (by centroid) into at most `branching` non-empty groups.
std::vector<Items> split(const Items& items, const std::vector<Vec3>& centroid, const SphereTreeSettings& s) {
  Eigen::AlignedBox<Real, 3> box;
  for (Index t : items) box.extend(centroid[t]);
  const Vec3 mid = box.center(), ext = box.sizes();
  std::vector<Items> groups;
  if (ext.maxCoeff() <= 0) {  // all centroids coincide: halve the list
    groups.emplace_back(items.begin(), items.begin() + items.size() / 2);
    groups.emplace_back(items.begin() + items.size() / 2, items.end());
    return groups;
  }
  if (s.method == SphereTreeMethod::octree) {
    int axes[3] = {0, 1, 2};
    std::sort(axes, axes + 3, [&](int a, int b) { return ext[a] > ext[b]; });
    const int split_axes = s.branching == 8 ? 3 : s.branching == 4 ? 2 : 1;
    groups.assign(s.branching, {});
    for (Index t : items) {
      int cell = 0;
      for (int k = 0; k < split_axes; ++k)
        if (centroid[t][axes[k]] > mid[axes[k]]) cell |= 1 << k;
      groups[cell].push_back(t);
    }
  } else {
    // k-means on the centroids, seeded by farthest points (deterministic), a few Lloyd rounds.
    const int k = std::min<int>(s.branching, static_cast<int>(items.size()));
    std::vector<Vec3> centre{centroid[items[0]]};
    std::vector<Real> d2(items.size(), std::numeric_limits<Real>::max());
    while (static_cast<int>(centre.size()) < k) {
      std::size_t far = 0;
      for (std::size_t i = 0; i < items.size(); ++i) {
        d2[i] = std::min(d2[i], (centroid[items[i]] - centre.back()).squaredNorm());
        if (d2[i] > d2[far]) far = i;
      }
      centre.push_back(centroid[items[far]]);
    }
    std::vector<int> label(items.size(), 0);
    for (int round = 0; round < 8; ++round) {
      for (std::size_t i = 0; i < items.size(); ++i) {
        Real best = std::numeric_limits<Real>::max();
        for (int c = 0; c < k; ++c) {
          const Real d = (centroid[items[i]] - centre[c]).squaredNorm();
          if (d < best) best = d, label[i] = c;
        }
      }
      std::vector<Vec3> sum(k, Vec3::Zero());
      std::vector<int> count(k, 0);
      for (std::size_t i = 0; i < items.size(); ++i) sum[label[i]] += centroid[items[i]], ++count[label[i]];
      for (int c = 0; c < k; ++c)
        if (count[c] > 0) centre[c] = sum[c] / count[c];
    }
    groups.assign(k, {});
    for (std::size_t i = 0; i < items.size(); ++i) groups[label[i]].push_back(items[i]);
  }
  std::erase_if(groups, [](const Items& g) { return g.empty(); });
  if (groups.size() < 2) {  // no progress: median split along the longest axis
    Items sorted = items;
    int axis = 0;
    ext.maxCoeff(&axis);
    std::sort(sorted.begin(), sorted.end(), [&](Index a, Index b) { return centroid[a][axis] < centroid[b][axis]; });
    groups.clear();
    groups.emplace_back(sorted.begin(), sorted.begin() + sorted.size() / 2);
    groups.emplace_back(sorted.begin() + sorted.size() / 2, sorted.end());
  }
  return groups;
}

}  // namespace

Result<SphereTree> SphereTree::build(const VecX& x, std::vector<Tri> triangles, const SphereTreeSettings& settings) {
  if (auto s = validate(settings); !s) return s.take_error();
  if (triangles.empty()) return Error{"a sphere tree needs at least one triangle"};
  const auto t0 = std::chrono::steady_clock::now();
  const Index n_vertices = static_cast<Index>(x.size() / 3);
  auto st = std::make_shared<Structure>();
  st->settings = settings;
  std::vector<Vec3> centroid(triangles.size());
  for (std::size_t t = 0; t < triangles.size(); ++t) {
    for (Index v : triangles[t])
      if (v < 0 || v >= n_vertices) return Error{"triangle " + std::to_string(t) + " uses a vertex out of range"};
    centroid[t] = (node(x, triangles[t][0]) + node(x, triangles[t][1]) + node(x, triangles[t][2])) / 3;
  }
  st->triangles = std::move(triangles);

  // Top-down, children stored contiguously: a work list of (node index, its items).
  struct Work {
    Index node;
    Items items;
  };
  Items all(st->triangles.size());
  for (std::size_t t = 0; t < all.size(); ++t) all[t] = static_cast<Index>(t);
  st->nodes.push_back({});
  std::vector<Work> work{{0, std::move(all)}};
  while (!work.empty()) {
    Work w = std::move(work.back());
    work.pop_back();
    Node& nd = st->nodes[w.node];
    if (static_cast<int>(w.items.size()) <= settings.leaf_size || nd.depth >= settings.max_depth) {
      nd.leaf = true;
      nd.first = static_cast<Index>(st->items.size());
      nd.count = static_cast<Index>(w.items.size());
      st->items.insert(st->items.end(), w.items.begin(), w.items.end());
      continue;
    }
    std::vector<Items> groups = split(w.items, centroid, settings);
    const int depth = nd.depth;
    nd.first = static_cast<Index>(st->nodes.size());
    nd.count = static_cast<Index>(groups.size());
    for (std::size_t g = 0; g < groups.size(); ++g) {
      Node child;
      child.depth = depth + 1;
      st->nodes.push_back(child);
      work.push_back({st->nodes[w.node].first + static_cast<Index>(g), std::move(groups[g])});
    }
  }
  // Leaf vertex lists, all vertices, and vertex weights bottom-up (children follow parents).
  st->leaf_slot.assign(st->nodes.size(), -1);
  st->vertex_weight.assign(st->nodes.size(), 0);
  std::vector<char> used(n_vertices, 0);
  for (std::size_t i = 0; i < st->nodes.size(); ++i) {
    const Node& nd = st->nodes[i];
    if (!nd.leaf) continue;
    std::vector<Index> verts;
    for (Index k = 0; k < nd.count; ++k)
      for (Index v : st->triangles[st->items[nd.first + k]]) verts.push_back(v);
    std::sort(verts.begin(), verts.end());
    verts.erase(std::unique(verts.begin(), verts.end()), verts.end());
    for (Index v : verts) used[v] = 1;
    st->vertex_weight[i] = static_cast<Real>(verts.size());
    st->leaf_slot[i] = static_cast<Index>(st->leaf_vertices.size());
    st->leaf_vertices.push_back(std::move(verts));
  }
  for (Index v = 0; v < n_vertices; ++v)
    if (used[v]) st->vertices.push_back(v);
  // Inner nodes: the distinct vertices beneath (bottom-up), for tight refits.
  st->inner_vertices.assign(st->nodes.size(), {});
  for (std::size_t i = st->nodes.size(); i-- > 0;) {
    const Node& nd = st->nodes[i];
    if (nd.leaf) continue;
    std::vector<Index>& verts = st->inner_vertices[i];
    for (Index c = nd.first; c < nd.first + nd.count; ++c) {
      const auto& below = st->nodes[c].leaf ? st->leaf_vertices[st->leaf_slot[c]] : st->inner_vertices[c];
      verts.insert(verts.end(), below.begin(), below.end());
      st->vertex_weight[i] += st->vertex_weight[c];
    }
    std::sort(verts.begin(), verts.end());
    verts.erase(std::unique(verts.begin(), verts.end()), verts.end());
  }
  // Topology for pseudo-normals.
  st->incident.assign(n_vertices, {});
  st->neighbour.assign(st->triangles.size(), {-1, -1, -1});
  std::map<std::pair<Index, Index>, std::vector<std::pair<Index, int>>> edges;
  for (std::size_t t = 0; t < st->triangles.size(); ++t)
    for (int k = 0; k < 3; ++k) {
      const Index a = st->triangles[t][k], b = st->triangles[t][(k + 1) % 3];
      st->incident[a].push_back(static_cast<Index>(t));
      edges[{std::min(a, b), std::max(a, b)}].push_back({static_cast<Index>(t), k});
    }
  st->closed = true;
  for (const auto& [edge, uses] : edges) {
    if (uses.size() != 2) {
      st->closed = false;
      continue;
    }
    st->neighbour[uses[0].first][uses[0].second] = uses[1].first;
    st->neighbour[uses[1].first][uses[1].second] = uses[0].first;
  }
  st->build_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  SphereTree tree;
  tree.structure_ = std::move(st);
  tree.refit(x);
  return tree;
}

void SphereTree::refit(const VecX& x) {
  const Structure& st = *structure_;
  // The spheres depend on the surface vertices only: unchanged since the last refit (a step's
  // contact phase refits what the end of the last step already fitted), nothing to do.
  bool same = fitted_.size() == st.vertices.size() && spheres_.size() == st.nodes.size();
  if (fitted_.size() != st.vertices.size()) fitted_.resize(st.vertices.size());
  for (std::size_t k = 0; k < st.vertices.size(); ++k) {
    const Vec3 p = node(x, st.vertices[k]);
    if (same && p == fitted_[k]) continue;
    same = false;
    fitted_[k] = p;
  }
  if (same) return;
  spheres_.resize(st.nodes.size());
  for (std::size_t i = st.nodes.size(); i-- > 0;) {  // children have larger indices than parents
    const Node& nd = st.nodes[i];
    Sphere& s = spheres_[i];
    if (nd.leaf) {
      const std::vector<Index>& verts = st.leaf_vertices[st.leaf_slot[i]];
      Vec3 c = Vec3::Zero();
      for (Index v : verts) c += node(x, v);
      c /= static_cast<Real>(verts.size());
      Real r2 = 0;
      for (Index v : verts) r2 = std::max(r2, (node(x, v) - c).squaredNorm());
      s = {c, std::sqrt(r2)};
    } else {
      // About the mean of the vertices beneath (through the children's centres), the largest
      // distance to them: it holds every triangle beneath, and is much tighter than the sphere
      // around the children's spheres (about half its radius at the root of a ball).
      Vec3 c = Vec3::Zero();
      for (Index k = nd.first; k < nd.first + nd.count; ++k) c += st.vertex_weight[k] * spheres_[k].center;
      c /= st.vertex_weight[i];
      Real r2 = 0;
      for (Index v : st.inner_vertices[i]) r2 = std::max(r2, (node(x, v) - c).squaredNorm());
      s = {c, std::sqrt(r2)};
    }
  }
}

void SphereTree::for_each_leaf_overlapping(const Vec3& c, Real r, const std::function<void(Index)>& f) const {
  for_each_leaf_near(c, r, f);
}

NearestTriangle SphereTree::nearest(const VecX& x, const Vec3& p, Real max_distance) const {
  NearestTriangle best;
  if (empty()) return best;
  Real best_d = max_distance;
  thread_local std::vector<std::pair<Real, Index>> stack;  // storage kept: queries allocate nothing once it has grown
  stack.assign(1, {0, 0});
  while (!stack.empty()) {
    const auto [bound, i] = stack.back();
    stack.pop_back();
    if (bound > best_d) continue;
    const Node& nd = nodes()[i];
    if (nd.leaf) {
      for (Index k = 0; k < nd.count; ++k) {
        const Index t = structure_->items[nd.first + k];
        const Tri& tri = structure_->triangles[t];
        const TrianglePoint cp = closest_point_on_triangle(p, node(x, tri[0]), node(x, tri[1]), node(x, tri[2]));
        const Real d = (cp.point - p).norm();
        if (d < best_d || (best.triangle < 0 && d <= best_d)) {
          best_d = d;
          best = {t, d, cp.point, cp.weights, static_cast<int>(cp.feature)};
        }
      }
      continue;
    }
    // Push children farthest first so the nearest is explored first.
    const std::size_t base = stack.size();
    for (Index k = nd.first; k < nd.first + nd.count; ++k) {
      const Real lb = std::max<Real>(0, (spheres_[k].center - p).norm() - spheres_[k].radius);
      if (lb <= best_d) stack.push_back({lb, k});
    }
    std::sort(stack.begin() + base, stack.end(), [](const auto& u, const auto& v) { return u.first > v.first; });
  }
  return best;
}

Vec3 SphereTree::pseudo_normal(const VecX& x, Index t, int feature) const {
  const Structure& st = *structure_;
  const auto face = [&](Index f) {
    const Tri& tri = st.triangles[f];
    return triangle_normal(node(x, tri[0]), node(x, tri[1]), node(x, tri[2]));
  };
  const Tri& tri = st.triangles[t];
  const auto edge = [&](int k) {
    const Index other = st.neighbour[t][k];
    Vec3 n = face(t) + (other >= 0 ? face(other) : Vec3::Zero());
    return n.norm() > 0 ? Vec3(n.normalized()) : face(t);
  };
  const auto vertex = [&](Index v) {
    Vec3 n = Vec3::Zero();
    for (Index f : st.incident[v]) {
      const Tri& ft = st.triangles[f];
      const int k = ft[0] == v ? 0 : ft[1] == v ? 1 : 2;
      const Vec3 e1 = (node(x, ft[(k + 1) % 3]) - node(x, v)).normalized();
      const Vec3 e2 = (node(x, ft[(k + 2) % 3]) - node(x, v)).normalized();
      n += std::acos(std::clamp(e1.dot(e2), Real(-1), Real(1))) * face(f);
    }
    return n.norm() > 0 ? Vec3(n.normalized()) : face(t);
  };
  switch (static_cast<TriangleFeature>(feature)) {
    case TriangleFeature::face: return face(t);
    case TriangleFeature::edge01: return edge(0);
    case TriangleFeature::edge12: return edge(1);
    case TriangleFeature::edge20: return edge(2);
    case TriangleFeature::vertex0: return vertex(tri[0]);
    case TriangleFeature::vertex1: return vertex(tri[1]);
    case TriangleFeature::vertex2: return vertex(tri[2]);
  }
  return face(t);
}

Real SphereTree::signed_distance(const VecX& x, const Vec3& p, Real max_distance, NearestTriangle* out) const {
  const NearestTriangle nt = nearest(x, p, max_distance);
  if (out) *out = nt;
  if (nt.triangle < 0) return max_distance;
  const Vec3 pn = pseudo_normal(x, nt.triangle, nt.feature);
  return (p - nt.point).dot(pn) < 0 ? -nt.distance : nt.distance;
}

SphereTreeStats SphereTree::stats(Real enclosed_volume) const {
  SphereTreeStats s;
  if (empty()) return s;
  s.nodes = static_cast<Index>(nodes().size());
  Real volume = 0;
  for (std::size_t i = 0; i < nodes().size(); ++i) {
    const Node& nd = nodes()[i];
    s.depth = std::max(s.depth, nd.depth);
    if (!nd.leaf) continue;
    ++s.leaves;
    const Real r = spheres_[i].radius;
    volume += 4.0 / 3.0 * std::numbers::pi * r * r * r;
    s.mean_leaf_radius += r;
  }
  s.mean_leaf_radius /= s.leaves;
  s.leaf_volume_ratio = enclosed_volume > 0 ? volume / enclosed_volume : 0;
  const Real R = spheres_[0].radius;
  s.root_volume_ratio = enclosed_volume > 0 ? 4.0 / 3.0 * std::numbers::pi * R * R * R / enclosed_volume : 0;
  return s;
}

}  // namespace toonfem
