// Cantilever under its own weight, clamped at x = 0: the static tip deflection converges toward
// Euler–Bernoulli's w L⁴ / (8 E I) as the mesh is refined. Linear tets are stiff in bending, so
// coarse meshes fall well short; the check is that the error shrinks mesh by mesh and that the
// finest mesh is within 10%. The static state is reached by implicit-Euler steps with a huge h,
// which makes each step a Newton step on the co-rotational equilibrium (M/h² ≈ 0).
#include <gtest/gtest.h>

#include "test_util.hpp"
#include "toonfem/world/world.hpp"

namespace toonfem {
namespace {

struct Beam {
  Real length = 1.0, width = 0.1;  // m, square cross-section
  Material material{1e8, 0.3, 1000, 0.0, 0.0};
  Real analytic_tip() const {
    const Real w = material.density * 9.81 * width * width;  // N/m
    const Real I = width * width * width * width / 12.0;    // m⁴
    return w * std::pow(length, 4) / (8 * material.young_modulus * I);
  }
};

/// Static tip deflection (mean over the free end's nodes) for n cells across the section.
Real tip_deflection(const Beam& beam, Index n, SolverKind kind, Index* tets = nullptr) {
  auto mesh = make_box_mesh_cells(Vec3(beam.length, beam.width, beam.width), {10 * n, n, n});
  TetMesh shifted = transformed(mesh.value(), Mat3::Identity(), Vec3(beam.length / 2, 0, 0));
  auto rest = test::rest_model(std::move(shifted), beam.material);
  if (tets) *tets = rest->num_tets();
  World world(WorldSettings{Vec3(0, -9.81, 0), 100.0});
  SolverSettings s{kind};
  s.pcg = {1e-10, 2000};
  Body& body = world.add_body("beam", rest, s);
  std::vector<Index> tip;
  for (Index i = 0; i < body.num_nodes(); ++i) {
    body.fixed[i] = rest->mesh.nodes(0, i) < 1e-9;
    if (rest->mesh.nodes(0, i) > beam.length - 1e-9) tip.push_back(i);
  }
  Real deflection = 0, previous = -1;
  for (int step = 0; step < 30 && std::abs(deflection - previous) > 1e-9 * beam.length; ++step) {
    EXPECT_TRUE(world.step().ok());
    previous = deflection;
    deflection = 0;
    for (Index i : tip) deflection += rest->mesh.nodes(1, i) - body.x[3 * i + 1];
    deflection /= tip.size();
  }
  return deflection;
}

TEST(Cantilever, TipDeflectionConvergesToEulerBernoulli) {
  const Beam beam;
  const Real exact = beam.analytic_tip();
  ASSERT_LT(exact, 0.02 * beam.length) << "the load must be small for the linear theory";
  Real previous_error = 1e9;
  for (Index n : {2, 3, 5, 8}) {
    Index tets = 0;
    const Real tip = tip_deflection(beam, n, SolverKind::hybrid, &tets);
    const Real error = std::abs(tip / exact - 1);
    std::printf("cantilever: %6d tets  tip %.6f m  beam theory %.6f m  ratio %.3f\n", tets, tip, exact, tip / exact);
    EXPECT_LT(error, previous_error) << tets << " tets";
    previous_error = error;
  }
  EXPECT_LT(previous_error, 0.10);
}

TEST(Cantilever, AllSolversAgreeAtSmallLoad) {
  const Beam beam;
  const Real ers = tip_deflection(beam, 2, SolverKind::element);
  const Real hyb = tip_deflection(beam, 2, SolverKind::hybrid);
  const Real grs = tip_deflection(beam, 2, SolverKind::global);
  EXPECT_NEAR(hyb / ers, 1.0, 1e-4);  // both to PCG tolerance 1e-10 on a system of condition ~1e9
  EXPECT_NEAR(grs / ers, 1.0, 0.01);  // one body rotation is exact only in the small-load limit
}

}  // namespace
}  // namespace toonfem
