#include <gtest/gtest.h>

#include <numbers>

#include "toonfem/mesh/primitives.hpp"
#include "toonfem/mesh/surface_mesh.hpp"

namespace toonfem {
namespace {

Matrix3X unit_tet_nodes() {
  Matrix3X n(3, 4);
  n << 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1;
  return n;
}

TEST(TetMesh, OrientsTetsPositivelyAndFindsOutwardBoundary) {
  auto mesh = make_tet_mesh(unit_tet_nodes(), {{0, 2, 1, 3}});  // given inverted
  ASSERT_TRUE(mesh.ok());
  const Tet& t = mesh->tets[0];
  EXPECT_GT(signed_volume(mesh->nodes.col(t[0]), mesh->nodes.col(t[1]), mesh->nodes.col(t[2]), mesh->nodes.col(t[3])), 0);
  ASSERT_EQ(mesh->boundary.size(), 4u);
  const Vec3 centroid = mesh->nodes.rowwise().mean();
  for (const Tri& f : mesh->boundary) {
    const Vec3 a = mesh->nodes.col(f[0]), b = mesh->nodes.col(f[1]), c = mesh->nodes.col(f[2]);
    EXPECT_GT((b - a).cross(c - a).dot((a + b + c) / 3 - centroid), 0) << "face not outward";
  }
}

TEST(TetMesh, RejectsBadInputWithReasons) {
  EXPECT_NE(make_tet_mesh(unit_tet_nodes(), {{0, 1, 2, 7}}).error().reason.find("refers to node 7"), std::string::npos);
  EXPECT_NE(make_tet_mesh(unit_tet_nodes(), {{0, 1, 1, 3}}).error().reason.find("twice"), std::string::npos);
  Matrix3X flat = unit_tet_nodes();
  flat(2, 3) = 0;  // fourth node in the plane of the others
  EXPECT_NE(make_tet_mesh(flat, {{0, 1, 2, 3}}).error().reason.find("degenerate"), std::string::npos);
  Matrix3X nan = unit_tet_nodes();
  nan(0, 1) = std::numeric_limits<Real>::quiet_NaN();
  EXPECT_NE(make_tet_mesh(nan, {{0, 1, 2, 3}}).error().reason.find("non-finite"), std::string::npos);
  EXPECT_FALSE(make_tet_mesh(unit_tet_nodes(), {}).ok());
}

TEST(TetMesh, QualityReportsUnreferencedNodesAndDihedrals) {
  Matrix3X n(3, 5);
  n << 0, 1, 0, 0, 5, 0, 0, 1, 0, 5, 0, 0, 0, 1, 5;
  auto mesh = make_tet_mesh(n, {{0, 1, 2, 3}});
  ASSERT_TRUE(mesh.ok());
  const MeshQuality q = mesh_quality(*mesh);
  EXPECT_EQ(q.unreferenced_nodes, 1);
  EXPECT_NEAR(q.volume, 1.0 / 6.0, 1e-14);
  EXPECT_NEAR(q.min_dihedral_deg, 54.7356, 1e-3);  // corner tet: acos(1/√3) at the slanted edges
  EXPECT_NEAR(q.max_dihedral_deg, 90.0, 1e-9);
  EXPECT_EQ(q.boundary_edges_not_manifold, 0);
  EXPECT_EQ(remove_unreferenced_nodes(*mesh).num_nodes(), 4);
}

TEST(Primitives, BoxIsWatertightWithExactVolume) {
  auto box = make_box_mesh(Vec3(2, 1, 0.5), 1000);
  ASSERT_TRUE(box.ok());
  const MeshQuality q = mesh_quality(*box);
  EXPECT_NEAR(q.volume, 1.0, 1e-12);
  EXPECT_EQ(q.inverted, 0);
  EXPECT_EQ(q.boundary_edges_not_manifold, 0);
  EXPECT_NEAR(q.tets, 1000, 300);
  SurfaceMesh s{box->nodes, box->boundary};
  EXPECT_EQ(open_edge_count(s), 0);
  EXPECT_NEAR(enclosed_volume(s), 1.0, 1e-12);
}

// A slab thinner than a cell is one cell thick and the other axes share the count: asked for 6
// tets, a 1e4 × 1e-6 × 1e4 m slab made 2154 × 1 × 2154 cells and failed for "too many tets".
TEST(Primitives, AThinBoxMakesAboutTheTetsAskedFor) {
  for (const auto& [size, target] : {std::pair{Vec3(1e4, 1e-6, 1e4), Index(6)}, {Vec3(1e4, 1e-6, 1e4), Index(600)},
                                     {Vec3(1, 1e-3, 1e-3), Index(60)}, {Vec3(2, 1, 0.5), Index(1000)}}) {
    auto box = make_box_mesh(size, target);
    ASSERT_TRUE(box.ok()) << size.transpose() << ": " << box.error().message();
    EXPECT_LE(box->num_tets(), 3 * target) << size.transpose();
    EXPECT_GE(box->num_tets(), target / 3) << size.transpose();
    EXPECT_NEAR(mesh_quality(*box).volume / size.prod(), 1.0, 1e-9);
  }
}

class SphereCounts : public ::testing::TestWithParam<Index> {};

TEST_P(SphereCounts, SphereIsConformingAndRound) {
  const Index target = GetParam();
  auto sphere = make_sphere_mesh(0.5, target);
  ASSERT_TRUE(sphere.ok());
  const MeshQuality q = mesh_quality(*sphere);
  EXPECT_EQ(q.inverted, 0);
  EXPECT_EQ(q.boundary_edges_not_manifold, 0) << "faces of neighbouring hexes do not conform";
  EXPECT_GT(q.min_dihedral_deg, 5.0);
  SurfaceMesh s{sphere->nodes, sphere->boundary};
  EXPECT_EQ(open_edge_count(s), 0);
  EXPECT_NEAR(q.volume, enclosed_volume(s), 1e-12);
  const Real exact = 4.0 / 3.0 * std::numbers::pi * 0.125;
  std::printf("sphere target %d: %d tets, dihedral %.1f..%.1f deg, volume %.3f of the ball\n", target, q.tets,
              q.min_dihedral_deg, q.max_dihedral_deg, q.volume / exact);
  EXPECT_GT(q.volume, 0.85 * exact);  // an inscribed polyhedron
  EXPECT_LT(q.volume, exact);
  for (const Tri& f : sphere->boundary)
    for (Index k : f) EXPECT_NEAR(sphere->nodes.col(k).norm(), 0.5, 1e-12);
  EXPECT_LT(std::abs(std::log(Real(q.tets) / target)), std::log(2.0));
}

INSTANTIATE_TEST_SUITE_P(Targets, SphereCounts, ::testing::Values(80, 107, 320, 400, 1100, 4300, 20000));

}  // namespace
}  // namespace toonfem
