// Sphere trees: containment after refit on strongly deformed bodies, and queries that agree with
// brute force.
#include <gtest/gtest.h>

#include <functional>
#include <random>
#include <set>

#include "test_util.hpp"
#include "toonfem/collide/geometry.hpp"
#include "toonfem/collide/sphere_tree.hpp"

namespace toonfem {
namespace {

struct TreeCase {
  SphereTreeMethod method;
  int branching;
};

class SphereTrees : public ::testing::TestWithParam<TreeCase> {
 protected:
  SphereTreeSettings settings() const {
    SphereTreeSettings s;
    s.method = GetParam().method;
    s.branching = GetParam().branching;
    return s;
  }
};

/// x deformed: stretched by `stretch` along a random axis with volume kept (the others by 1/√s),
/// rotated, translated and roughened.
VecX deformed(const RestModel& rest, Real stretch, std::mt19937& rng, Vec3 offset = Vec3::Zero()) {
  const Mat3 R = test::random_rotation(rng);
  const Mat3 S = R * Vec3(stretch, 1 / std::sqrt(stretch), 1 / std::sqrt(stretch)).asDiagonal() * R.transpose();
  VecX x = rest.X;
  for (Index i = 0; i < rest.num_nodes(); ++i) node(x, i) = S * node(rest.X, i) + offset;
  return x + test::random_perturbation(x.size(), 0.01, rng);
}

TEST_P(SphereTrees, EveryLeafContainsItsSurfaceAfterRefitOnStretchedAndSquashedBodies) {
  const auto rest = test::sphere_model(0.5, 720);
  auto tree = SphereTree::build(rest->X, rest->mesh.boundary, settings());
  ASSERT_TRUE(tree) << tree.error().message();
  EXPECT_GT(tree->stats(0.5).leaves, 10);
  std::mt19937 rng(7);
  for (Real stretch : {2.0, 0.5, 1.0}) {
    const VecX x = deformed(*rest, stretch, rng);
    tree->refit(x);
    // Every node holds every point of each triangle beneath it (its vertices, edge midpoints and
    // centroid): what the queries and traversals rely on.
    const std::function<void(Index, const Sphere&)> holds = [&](Index i, const Sphere& s) {
      const SphereTree::Node& nd = tree->nodes()[i];
      if (!nd.leaf) {
        for (Index k = nd.first; k < nd.first + nd.count; ++k) holds(k, s);
        return;
      }
      for (Index k = 0; k < nd.count; ++k) {
        const Tri& t = tree->triangles()[tree->leaf_triangles(i)[k]];
        const Vec3 a = node(x, t[0]), b = node(x, t[1]), c = node(x, t[2]);
        for (const Vec3& p : {a, b, c, Vec3((a + b) / 2), Vec3((b + c) / 2), Vec3((a + b + c) / 3)})
          ASSERT_LE((p - s.center).norm(), s.radius * (1 + 1e-12)) << "node " << i << " stretch " << stretch;
      }
    };
    for (std::size_t i = 0; i < tree->nodes().size(); ++i) holds(static_cast<Index>(i), tree->sphere(static_cast<Index>(i)));
  }
  // And tightly: the root of the undeformed ball (radius 0.5) is about the ball (a sphere around
  // its children's spheres has twice that radius).
  tree->refit(rest->X);
  EXPECT_LT(tree->root().radius, 0.55);
  EXPECT_GT(tree->root().radius, 0.45);
}

TEST_P(SphereTrees, QueriesAgreeWithBruteForceOnRandomDeformedPairs) {
  const auto rest = test::sphere_model(0.5, 560);
  auto built = SphereTree::build(rest->X, rest->mesh.boundary, settings());
  ASSERT_TRUE(built);
  const auto& tris = built->triangles();
  std::mt19937 rng(11);
  std::uniform_real_distribution<Real> u(-1, 1);
  for (int trial = 0; trial < 6; ++trial) {
    SphereTree a = *built, b = *built;
    const VecX xa = deformed(*rest, trial % 2 ? 1.8 : 0.6, rng);
    const VecX xb = deformed(*rest, trial % 3 ? 1.4 : 0.7, rng, Vec3(u(rng), u(rng), u(rng)) * 0.8);
    a.refit(xa);
    b.refit(xb);
    const Real margin = 0.05;
    // Leaf pairs: every (vertex of a, triangle of b) closer than 2·margin must lie in a reported pair.
    std::set<std::pair<Index, Index>> pairs;
    SphereTree::for_each_leaf_pair(a, margin, b, margin, [&](Index la, Index lb) { pairs.insert({la, lb}); });
    std::vector<Index> leaf_of_tri(tris.size(), -1);
    std::vector<std::vector<Index>> leaves_of_vertex(rest->num_nodes());
    for (std::size_t i = 0; i < a.nodes().size(); ++i) {
      if (!a.nodes()[i].leaf) continue;
      for (Index k = 0; k < a.nodes()[i].count; ++k) leaf_of_tri[a.leaf_triangles(static_cast<Index>(i))[k]] = static_cast<Index>(i);
      for (Index v : a.leaf_vertices(static_cast<Index>(i))) leaves_of_vertex[v].push_back(static_cast<Index>(i));
    }
    int close = 0;
    for (Index v : a.vertices()) {
      const Vec3 p = node(xa, v);
      Real brute_nearest = std::numeric_limits<Real>::max();
      std::set<Index> near_brute, near_tree;
      for (std::size_t t = 0; t < tris.size(); ++t) {
        const Real d = (closest_point_on_triangle(p, node(xb, tris[t][0]), node(xb, tris[t][1]), node(xb, tris[t][2])).point - p).norm();
        brute_nearest = std::min(brute_nearest, d);
        if (d <= 2 * margin) {
          ++close;
          near_brute.insert(static_cast<Index>(t));
          bool reported = false;
          for (Index la : leaves_of_vertex[v]) reported = reported || pairs.count({la, leaf_of_tri[t]});
          ASSERT_TRUE(reported) << "vertex " << v << " and triangle " << t << " are " << d << " apart";
        }
      }
      // Nearest triangle: exactly the brute-force distance.
      const NearestTriangle nt = b.nearest(xb, p, std::numeric_limits<Real>::infinity());
      ASSERT_GE(nt.triangle, 0);
      EXPECT_NEAR(nt.distance, brute_nearest, 1e-12);
      // Overlap query: every triangle within the radius is in a reported leaf.
      b.for_each_leaf_overlapping(p, 2 * margin, [&](Index leaf) {
        for (Index k = 0; k < b.nodes()[leaf].count; ++k) near_tree.insert(b.leaf_triangles(leaf)[k]);
      });
      for (Index t : near_brute) ASSERT_TRUE(near_tree.count(t)) << "triangle " << t << " missed";
    }
    if (trial == 0) {
      EXPECT_GT(close, 0) << "the pair should touch somewhere";
    }
  }
}

TEST_P(SphereTrees, SignedDistanceTellsInsideFromOutside) {
  const auto rest = test::sphere_model(0.5, 720);
  auto tree = SphereTree::build(rest->X, rest->mesh.boundary, settings());
  ASSERT_TRUE(tree);
  ASSERT_TRUE(tree->closed());
  std::mt19937 rng(3);
  std::uniform_real_distribution<Real> u(-0.8, 0.8);
  for (int k = 0; k < 300; ++k) {
    const Vec3 p(u(rng), u(rng), u(rng));
    const Real sd = tree->signed_distance(rest->X, p, 10);
    // The polyhedral sphere lies between radius 0.5·cos(facet angle) and 0.5.
    if (p.norm() > 0.5 + 1e-9) {
      EXPECT_GT(sd, 0) << p.transpose();
    }
    if (p.norm() < 0.45) {
      EXPECT_LT(sd, 0) << p.transpose();
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Methods, SphereTrees,
                         ::testing::Values(TreeCase{SphereTreeMethod::octree, 8}, TreeCase{SphereTreeMethod::octree, 2},
                                           TreeCase{SphereTreeMethod::cluster, 4}, TreeCase{SphereTreeMethod::cluster, 8}),
                         [](const auto& info) {
                           return std::string(to_string(info.param.method)) + std::to_string(info.param.branching);
                         });

TEST(SphereTree, SettingsAreValidated) {
  SphereTreeSettings s;
  s.method = SphereTreeMethod::octree;
  s.branching = 3;
  EXPECT_FALSE(validate(s));
  s.method = SphereTreeMethod::cluster;
  EXPECT_TRUE(validate(s));
  s.leaf_size = 0;
  EXPECT_FALSE(validate(s));
  EXPECT_FALSE(SphereTree::build(VecX::Zero(9), {}, {}));
  EXPECT_FALSE(SphereTree::build(VecX::Zero(9), {Tri{0, 1, 7}}, {}));
}

TEST(SphereTree, TheClusterMethodFitsTighterThanTheOctree) {
  // Tightness on the Stanford-bunny-like shapes we ship would need the mesher; a sphere and a
  // long box show the same: k-means follows the surface, the octree follows space.
  for (const auto& rest : {test::sphere_model(0.5, 1280), test::rest_model(make_box_mesh(Vec3(2, 0.4, 0.4), 1500))}) {
    Real volume = 0;
    for (Real v : rest->volume) volume += v;
    SphereTreeSettings oct{SphereTreeMethod::octree, 8, 10, 4}, clu{SphereTreeMethod::cluster, 8, 10, 4};
    const SphereTreeStats so = SphereTree::build(rest->X, rest->mesh.boundary, oct)->stats(volume);
    const SphereTreeStats sc = SphereTree::build(rest->X, rest->mesh.boundary, clu)->stats(volume);
    EXPECT_LT(sc.leaf_volume_ratio, so.leaf_volume_ratio) << "cluster " << sc.leaf_volume_ratio << " octree " << so.leaf_volume_ratio;
  }
}

}  // namespace
}  // namespace toonfem
