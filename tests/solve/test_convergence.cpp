// The solver core's promises: a solve's accuracy does not depend on how fast the body moves; a
// solve PCG cannot finish is finished by a direct factorisation and says so; results are
// bit-identical for any thread count; at default settings the element, hybrid and split solvers
// reach the converged static deflection of a stiff cantilever; the split solver's constant matrix
// majorises the co-rotated stiffness (what makes its passes descend).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include <functional>
#include <random>

#include "test_util.hpp"
#include "toonfem/world/world.hpp"

namespace toonfem {
namespace {

using test::kAllSolvers;

class Convergence : public ::testing::TestWithParam<SolverKind> {};

/// Elastic energy of a 20%-stretched ball after 30 free steps, the ball moving at `speed` (m/s).
Real energy_after_30_steps(SolverKind kind, Real speed) {
  World world(WorldSettings{Vec3::Zero(), 1.0 / 60});
  Body& body = world.add_body("ball", test::sphere_model(0.5, 1100), SolverSettings{kind});
  for (Index i = 0; i < body.num_nodes(); ++i) node(body.x, i).y() *= 1.2;
  body.set_rigid_velocity(Vec3(speed, 0, 0), Vec3::Zero());
  for (int n = 0; n < 30; ++n) EXPECT_TRUE(world.step().ok());
  return body.elastic_energy();
}

TEST_P(Convergence, AStretchedBallRingsDownTheSameAtRestAndAt50MetresPerSecond) {
  const Real still = energy_after_30_steps(GetParam(), 0), moving = energy_after_30_steps(GetParam(), 50);
  std::printf("%s: elastic energy after 30 steps %.10e J at rest, %.10e J at 50 m/s\n", std::string(to_string(GetParam())).c_str(),
              still, moving);
  EXPECT_GT(still, 0);
  EXPECT_NEAR(moving / still, 1.0, 1e-6);
}

std::vector<VecX> run_large_body(SolverKind kind, int threads) {
  World world(WorldSettings{}, make_thread_pool_executor(threads));
  world.add_plane(GroundPlane{});
  // Large enough that every per-element, per-node and vector loop is split into several chunks.
  Body& body = world.add_body("ball", test::sphere_model(0.5, 45000), SolverSettings{kind});
  body.place(Mat3::Identity(), Vec3(0, 0.53, 0));
  body.set_rigid_velocity(Vec3(0.5, -2, 0), Vec3(0, 0, 3));
  body.squash_stretch = SquashStretchSettings{};  // control strains too
  std::vector<VecX> states;
  for (int n = 0; n < 6; ++n) {
    EXPECT_FALSE(world.step().failed());
    states.push_back(body.x);
  }
  return states;
}

TEST_P(Convergence, ALargeBodyIsBitIdenticalWithOneTwoAndEightThreads) {
  const auto one = run_large_body(GetParam(), 1), two = run_large_body(GetParam(), 2), eight = run_large_body(GetParam(), 8);
  for (std::size_t n = 0; n < one.size(); ++n) {
    EXPECT_EQ(one[n], two[n]) << "step " << n;
    EXPECT_EQ(one[n], eight[n]) << "step " << n;
  }
}

INSTANTIATE_TEST_SUITE_P(Solvers, Convergence, ::testing::ValuesIn(kAllSolvers),
                         [](const auto& info) { return std::string(to_string(info.param)); });

/// One step of a stiff cantilever (E = 1e8 Pa, h = 0.01 s) from rest: the system PCG cannot
/// solve in a handful of iterations.
struct CantileverStep {
  std::shared_ptr<const RestModel> rest = test::rest_model(
      [] {
        auto m = make_box_mesh_cells(Vec3(1, 0.1, 0.1), {30, 3, 3});
        return transformed(m.value(), Mat3::Identity(), Vec3(0.5, 0, 0));
      }(),
      Material{1e8, 0.3, 1000, 40, 0});
  StepStatus step(SolverSettings s, VecX* v_out = nullptr, SolveReport* report = nullptr) const {
    World world(WorldSettings{Vec3(0, -9.81, 0), 0.01});
    Body& body = world.add_body("beam", rest, s);
    for (Index i = 0; i < body.num_nodes(); ++i) body.fixed[i] = rest->mesh.nodes(0, i) < 1e-9;
    const StepStatus st = world.step();
    if (v_out) *v_out = body.v;
    if (report) *report = world.last_solves()[0];
    return st;
  }
};

TEST(Convergence, APcgThatCannotConvergeInItsCapIsSolvedDirectlyAndSaysSo) {
  const CantileverStep beam;
  SolverSettings tight{SolverKind::element};
  tight.pcg = {1e-12, 20000, 0};
  VecX reference;
  SolveReport r;
  ASSERT_TRUE(beam.step(tight, &reference, &r).ok());
  ASSERT_FALSE(r.direct);
  for (SolverKind kind : {SolverKind::element, SolverKind::hybrid}) {
    SolverSettings capped{kind};
    capped.pcg.max_iterations = 1;
    capped.preconditioner = Preconditioner::block_jacobi;
    VecX v;
    const StepStatus st = capped.kind == SolverKind::element ? beam.step(capped, &v, &r) : beam.step(capped, &v, &r);
    EXPECT_TRUE(st.ok()) << st.message;
    EXPECT_TRUE(r.direct) << to_string(kind);
    EXPECT_TRUE(r.converged);
    EXPECT_GE(r.factorizations, 1);
    EXPECT_LT((v - reference).norm(), 1e-8 * reference.norm()) << to_string(kind);
    // Without the fallback the step is kept and reported.
    capped.direct_fallback = false;
    const StepStatus kept = beam.step(capped, &v, &r);
    EXPECT_EQ(kept.code, StepCode::not_converged) << to_string(kind);
    EXPECT_FALSE(r.converged);
    EXPECT_FALSE(r.direct);
    EXPECT_NE(kept.message.find("beam"), std::string::npos) << kept.message;
    EXPECT_GT(r.relative_residual, capped.pcg.tolerance);
    EXPECT_EQ(kept.message.find("residual 0 "), std::string::npos) << kept.message;
  }
}

// The split solver's passes report where they stopped: its residual against the impulse the step
// distributes (the scale of split_tolerance), in the report and in the step's message.
TEST(Convergence, ASplitStepAtItsPassCapReportsItsResidual) {
  const CantileverStep beam;
  SolverSettings capped{SolverKind::split};
  capped.split_iterations = 2;
  capped.split_tolerance = 1e-6;
  SolveReport r;
  VecX v;
  const StepStatus st = beam.step(capped, &v, &r);
  EXPECT_EQ(st.code, StepCode::not_converged) << st.message;
  EXPECT_FALSE(r.converged);
  EXPECT_LE(r.iterations, 2);
  EXPECT_GT(r.relative_residual, capped.split_tolerance);
  EXPECT_TRUE(std::isfinite(r.relative_residual));
  char shown[32];
  std::snprintf(shown, sizeof shown, "%.3g", r.relative_residual);
  EXPECT_NE(st.message.find(std::string("relative residual ") + shown), std::string::npos) << st.message;
  EXPECT_NE(st.message.find("split"), std::string::npos) << st.message;
}

/// Static tip deflection of the 1 m × 0.1 m × 0.1 m steel-stiff cantilever of the issue
/// (E = 1e8 Pa, ν = 0.3, ρ = 1000 kg/m³, h = 0.01 s, mass damping 40 /s) after 4 s, at default
/// solver settings, against the converged static solution of the same mesh.
Real dynamic_tip(SolverKind kind, const std::shared_ptr<const RestModel>& rest, Real h, int steps, SolverSettings s) {
  World world(WorldSettings{Vec3(0, -9.81, 0), h});
  s.kind = kind;
  Body& body = world.add_body("beam", rest, s);
  std::vector<Index> tip;
  for (Index i = 0; i < body.num_nodes(); ++i) {
    body.fixed[i] = rest->mesh.nodes(0, i) < 1e-9;
    if (rest->mesh.nodes(0, i) > 1 - 1e-9) tip.push_back(i);
  }
  for (int n = 0; n < steps; ++n) EXPECT_FALSE(world.step().failed());
  Real d = 0;
  for (Index i : tip) d += rest->mesh.nodes(1, i) - body.x[3 * i + 1];
  return d / tip.size();
}

TEST(Convergence, AtDefaultSettingsElementHybridAndSplitReachTheConvergedCantileverDeflection) {
  auto mesh = make_box_mesh_cells(Vec3(1, 0.1, 0.1), {25, 4, 4});  // 2400 tets
  const auto rest = test::rest_model(transformed(mesh.value(), Mat3::Identity(), Vec3(0.5, 0, 0)), Material{1e8, 0.3, 1000, 40, 0});
  // Converged statics: Newton steps (h = 100 s makes M/h² negligible) solved to 1e-12.
  SolverSettings exact;
  exact.pcg = {1e-12, 20000, 0};
  const Real converged = dynamic_tip(SolverKind::element, rest, 100.0, 20, exact);
  for (SolverKind kind : {SolverKind::element, SolverKind::hybrid, SolverKind::split}) {
    const Real tip = dynamic_tip(kind, rest, 0.01, 400, SolverSettings{});
    std::printf("cantilever (%d tets) at default settings, %-7s: tip %.6f m, converged %.6f m, ratio %.5f\n", rest->num_tets(),
                std::string(to_string(kind)).c_str(), tip, converged, tip / converged);
    EXPECT_NEAR(tip / converged, 1.0, 0.02) << to_string(kind);
  }
}

TEST(Convergence, TheSplitMatrixMajorisesTheCorotatedStiffness) {
  // pᵀ (A − (1 + hα) M) p ≥ pᵀ (h² + hβ) K p for every p: the split solver's weight w = 2μ + 3λ
  // bounds 2μ‖ε‖² + λ tr(ε)² by w ‖∇u‖², element by element, whatever the rotations.
  auto rest = test::sphere_model(0.5, 720);
  std::mt19937 rng(7);
  const VecX x = rest->X + test::random_perturbation(rest->X.size(), 0.05, rng);
  auto split = make_solver(rest, {SolverKind::split}), element = make_solver(rest, {SolverKind::element});
  const Real h = 1.0 / 60;
  ASSERT_TRUE(split->prepare(h, {}));
  ASSERT_TRUE(element->prepare(h, {}));
  split->update_rotations(x);
  element->update_rotations(x);
  for (int trial = 0; trial < 20; ++trial) {
    const VecX p = test::random_perturbation(x.size(), 1.0, rng);
    VecX Ap, Gp;
    split->apply_system(p, Ap);
    element->apply_system(p, Gp);
    // Both have the same mass term: the difference is (h² + hβ)(w L − K).
    EXPECT_GE(p.dot(Ap) - p.dot(Gp), -1e-9 * p.dot(Gp)) << "trial " << trial;
  }
}

TEST(Convergence, ManySplitPassesConvergeToTheImplicitStep) {
  // With enough passes a step of the split solver is converged (nonlinear) implicit Euler: from a
  // mildly deformed state it lands where the element solver's (linearised) step does, up to the
  // linearisation's second-order term.
  auto rest = test::sphere_model(0.5, 720);
  std::mt19937 rng(8);
  const auto start = [&](World& w, SolverSettings s) -> Body& {
    Body& b = w.add_body("ball", rest, s);
    for (Index i = 0; i < b.num_nodes(); ++i) node(b.x, i) *= 1.0 + 0.002 * (i % 7);
    return b;
  };
  World a(WorldSettings{Vec3::Zero(), 1.0 / 60}), b(WorldSettings{Vec3::Zero(), 1.0 / 60});
  SolverSettings many{SolverKind::split};
  many.split_iterations = 200;
  SolverSettings exact{SolverKind::element};
  exact.pcg = {1e-12, 20000, 0};
  Body& s = start(a, many);
  Body& e = start(b, exact);
  ASSERT_TRUE(a.step().ok());
  ASSERT_TRUE(b.step().ok());
  EXPECT_LT((s.v - e.v).norm(), 0.02 * e.v.norm());
}

}  // namespace
}  // namespace toonfem

namespace toonfem {
namespace {

/// A soft beam pinned at one end, let go horizontal: it swings and bends (a smooth motion).
struct SwingRun {
  long iterations = 0;
  VecX x;
};
SwingRun swing(SolverSettings s, int steps, const std::function<void(Body&, int)>& before_step = {}) {
  static const auto rest = test::rest_model(
      [] {
        auto m = make_box_mesh_cells(Vec3(0.6, 0.1, 0.1), {12, 2, 2});
        return transformed(m.value(), Mat3::Identity(), Vec3(0.3, 0, 0));
      }(),
      Material{2e5, 0.33, 1000, 0, 0});
  World world(WorldSettings{Vec3(0, -9.81, 0), 0.01});
  Body& body = world.add_body("beam", rest, s);
  for (Index i = 0; i < body.num_nodes(); ++i) body.fixed[i] = rest->mesh.nodes(0, i) < 1e-9;
  SwingRun run;
  for (int n = 0; n < steps; ++n) {
    if (before_step) before_step(body, n);
    const StepStatus st = world.step();  // a kick is energy the monitor did not see coming: not a failure
    EXPECT_FALSE(st.failed()) << st.message;
    run.iterations += world.last_profile().iterations;
  }
  run.x = body.x;
  return run;
}

TEST(Convergence, APredictedWarmStartCutsTheIterationsOfASwingingBodyNotItsAccuracy) {
  for (SolverKind kind : {SolverKind::element, SolverKind::hybrid}) {
    SolverSettings exact{kind}, plain{kind}, predicted{kind};
    exact.pcg.tolerance = 1e-10;
    exact.pcg.absolute_tolerance = 0;
    plain.predict_warm_start = false;
    const int steps = 150;
    const SwingRun reference = swing(exact, steps), a = swing(plain, steps), b = swing(predicted, steps);
    const Real error_plain = (a.x - reference.x).cwiseAbs().maxCoeff(), error_predicted = (b.x - reference.x).cwiseAbs().maxCoeff();
    std::printf("%-7s swinging beam, %d steps: %.2f iterations per step from the warm start, %.2f predicted; "
                "position error %.3g m and %.3g m\n",
                std::string(to_string(kind)).c_str(), steps, double(a.iterations) / steps, double(b.iterations) / steps,
                error_plain, error_predicted);
    EXPECT_LT(b.iterations, 0.75 * a.iterations) << to_string(kind);
    // The same tolerance from the same yardstick: as accurate as the plain start. Both errors scale
    // with the tolerance (at 1e-3 and 1e-5 the predicted one was 0.4–2.6 times the plain one) and
    // are micrometres here, against a swing of 0.3 m.
    EXPECT_LT(error_predicted, 5 * error_plain) << to_string(kind);
    EXPECT_LT(error_predicted, 1e-5) << to_string(kind);
  }
}

TEST(Convergence, APredictedWarmStartFollowsAVelocityTheUserSets) {
  // Every 25 steps the beam is kicked sideways (a velocity set between steps, as a game would):
  // the prediction extrapolates the solve's correction to the world's warm start, which holds
  // the kick, so the kicked steps cost no more than from the plain warm start.
  const auto kick = [](Body& body, int n) {
    if (n % 25 != 24) return;
    for (Index i = 0; i < body.num_nodes(); ++i)
      if (!body.fixed[i]) node(body.v, i).z() += (n % 50 == 24 ? 2.0 : -2.0) * body.rest().mesh.nodes(0, i);
  };
  for (SolverKind kind : {SolverKind::element, SolverKind::hybrid}) {
    SolverSettings plain{kind}, predicted{kind};
    plain.predict_warm_start = false;
    const SwingRun a = swing(plain, 150, kick), b = swing(predicted, 150, kick);
    std::printf("%-7s kicked beam: %ld iterations from the warm start, %ld predicted\n", std::string(to_string(kind)).c_str(),
                a.iterations, b.iterations);
    EXPECT_LT(b.iterations, a.iterations) << to_string(kind);
  }
}

}  // namespace
}  // namespace toonfem
