// gmsh tetrahedralisation of real closed surfaces to a target count.
#include <gtest/gtest.h>

#include <filesystem>

#include "toonfem/io/mesh_io.hpp"
#include "toonfem/mesh/primitives.hpp"
#include "toonfem/mesher/tetrahedralize.hpp"

namespace toonfem {
namespace {

const std::string kBunny = std::string(TOONFEM_SOURCE_DIR) + "/third_party/bunny/bunny.obj";

TEST(Tetrahedralize, StanfordBunnyToTargetCounts) {
  ASSERT_TRUE(std::filesystem::exists(kBunny)) << "run scripts/setup.sh: it fetches the npm 'bunny' mesh";
  auto surface = io::read_surface(kBunny);
  ASSERT_TRUE(surface.ok()) << surface.error().message();
  EXPECT_EQ(surface->num_vertices(), 1839);
  ASSERT_EQ(open_edge_count(*surface), 0);
  // Coarse remeshing cuts convex detail (ears): the volume lost shrinks with the element size.
  for (auto [target, volume_tolerance] : {std::pair<Index, Real>{1100, 0.07}, {4300, 0.04}}) {
    mesher::TetrahedralizeReport report;
    mesher::TetrahedralizeOptions opt;
    opt.target_tets = target;
    auto mesh = mesher::tetrahedralize_surface(*surface, opt, &report);
    ASSERT_TRUE(mesh.ok()) << mesh.error().message();
    EXPECT_NEAR(Real(mesh->num_tets()) / target, 1.0, 0.25) << mesh->num_tets() << " tets";
    const MeshQuality q = mesh_quality(*mesh);
    EXPECT_EQ(q.inverted, 0);
    EXPECT_EQ(q.unreferenced_nodes, 0);
    EXPECT_EQ(q.boundary_edges_not_manifold, 0);
    EXPECT_NEAR(q.volume / std::abs(enclosed_volume(*surface)), 1.0, volume_tolerance);
    std::printf("bunny: target %d -> %d tets in %d attempts, dihedral %.1f..%.1f deg\n", target, mesh->num_tets(),
                report.attempts, q.min_dihedral_deg, q.max_dihedral_deg);
  }
}

TEST(Tetrahedralize, SphereSurfaceToThePapersCount) {
  auto ball = make_sphere_mesh(0.5, 4000);
  const SurfaceMesh s{ball->nodes, ball->boundary};
  mesher::TetrahedralizeOptions opt;
  opt.target_tets = 107;
  auto mesh = mesher::tetrahedralize_surface(s, opt);
  ASSERT_TRUE(mesh.ok()) << mesh.error().message();
  EXPECT_NEAR(Real(mesh->num_tets()) / 107, 1.0, 0.25);
}

// gmsh's tolerances are absolute: the surface is meshed one unit across and scaled back, so a
// box's tets are the same at any size (unscaled, a box 1e-12 m across came out with 193 tets
// where the others had about 300).
TEST(Tetrahedralize, TheSameMeshAtAnySize) {
  auto box = make_box_mesh_cells(Vec3::Ones(), {1, 1, 1});
  mesher::TetrahedralizeOptions opt;
  opt.target_tets = 300;
  opt.timeout_s = 60;
  Index tets = -1;
  for (const Real size : {1e-12, 1e-7, 1.0, 1e4}) {
    const SurfaceMesh s{(size * box->nodes).colwise() + Vec3(3 * size, 0, 0), box->boundary};
    auto mesh = mesher::tetrahedralize_surface(s, opt);
    ASSERT_TRUE(mesh.ok()) << size << ": " << mesh.error().message();
    if (tets < 0) tets = mesh->num_tets();
    EXPECT_EQ(mesh->num_tets(), tets) << size;
    const MeshQuality q = mesh_quality(*mesh);
    EXPECT_EQ(q.inverted, 0) << size;
    EXPECT_NEAR(q.volume / (size * size * size), 1.0, 1e-6) << size;
    EXPECT_NEAR(mesh->nodes.row(0).minCoeff() / size, s.vertices.row(0).minCoeff() / size, 1e-6) << size << ": where the surface is";
  }
}

TEST(Tetrahedralize, OpenSurfaceIsRejectedWithAReason) {
  auto box = make_box_mesh_cells(Vec3::Ones(), {1, 1, 1});
  SurfaceMesh open{box->nodes, box->boundary};
  open.triangles.pop_back();
  auto r = mesher::tetrahedralize_surface(open);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().reason.find("not closed"), std::string::npos);
}

}  // namespace
}  // namespace toonfem

namespace toonfem {
namespace {

TEST(Tetrahedralize, ARunawayGmshIsStoppedWithAnError) {
  auto surface = io::read_surface(kBunny);
  ASSERT_TRUE(surface.ok()) << surface.error().message();
  mesher::TetrahedralizeOptions opt;
  opt.target_tets = 200000;  // takes gmsh far longer than the time it is given
  opt.timeout_s = 0.5;
  auto mesh = mesher::tetrahedralize_surface(*surface, opt);
  ASSERT_FALSE(mesh.ok());
  EXPECT_NE(mesh.error().reason.find("did not finish"), std::string::npos) << mesh.error().message();
}

}  // namespace
}  // namespace toonfem
