// The sparse factorisations behind the prefactored solvers: solves agree with a reference
// factorisation on the matrices of real meshes, for both structures; indefinite input is refused.
#include <gtest/gtest.h>

#include <Eigen/SparseCholesky>
#include <unsupported/Eigen/KroneckerProduct>
#include <random>
#include <thread>

#include "solve/capacitance.hpp"
#include "solve/node_block_matrix.hpp"
#include "solve/node_cholesky.hpp"
#include "solve/shared_solver_data.hpp"
#include "test_util.hpp"
#include "toonfem/fem/tet_kernels.hpp"

namespace toonfem {
namespace {

using detail::NodeCholesky;

/// M + c·Σ V gₐ·g_b over a mesh's nodes (the split solver's scalar matrix).
SparseMatrix scalar_system(const RestModel& rest, Real c) {
  std::vector<Eigen::Triplet<Real, int>> t;
  for (Index e = 0; e < rest.num_tets(); ++e) {
    const auto G = tet_shape_gradients(rest.Dm_inv[e]);
    for (int a = 0; a < 4; ++a)
      for (int b = 0; b < 4; ++b) t.emplace_back(rest.mesh.tets[e][a], rest.mesh.tets[e][b], c * rest.volume[e] * G.col(a).dot(G.col(b)));
  }
  for (Index i = 0; i < rest.num_nodes(); ++i) t.emplace_back(i, i, rest.mass[i]);
  SparseMatrix A(rest.num_nodes(), rest.num_nodes());
  A.setFromTriplets(t.begin(), t.end());
  return A;
}

/// M + c·Σ Ke over a mesh (the GRS rest system).
SparseMatrix block_system(const RestModel& rest, Real c) {
  std::vector<Eigen::Triplet<Real, int>> t;
  for (Index e = 0; e < rest.num_tets(); ++e) {
    const Mat12 K = rest.stiffness(e);
    const Tet& tet = rest.mesh.tets[e];
    for (int i = 0; i < 12; ++i)
      for (int j = 0; j < 12; ++j) t.emplace_back(3 * tet[i / 3] + i % 3, 3 * tet[j / 3] + j % 3, c * K(i, j));
  }
  for (Index i = 0; i < 3 * rest.num_nodes(); ++i) t.emplace_back(i, i, rest.mass[i / 3]);
  SparseMatrix A(3 * rest.num_nodes(), 3 * rest.num_nodes());
  A.setFromTriplets(t.begin(), t.end());
  return A;
}

/// The dense 3n × 3n matrix Q F Qᵀ of a factored system A (block, or scalar S with F = S ⊗ I₃),
/// Q the same rotation at every node.
Eigen::MatrixXd rotated_dense(const SparseMatrix& A, bool block, const Mat3& Q) {
  Eigen::MatrixXd F = Eigen::MatrixXd(A);
  if (!block) F = Eigen::kroneckerProduct(F, Mat3::Identity()).eval();
  const Index dofs = F.rows();
  Eigen::MatrixXd Qb = Eigen::MatrixXd::Zero(dofs, dofs);
  for (Index i = 0; i < dofs / 3; ++i) Qb.block<3, 3>(3 * i, 3 * i) = Q;
  return Qb * F * Qb.transpose();
}

/// (v, λ) of G v = b + Cᵀλ, C v = c, from the dense saddle-point system (LU): the reference for
/// the capacitance solves.
VecX saddle_point_solution(const Eigen::MatrixXd& G, const VecX& b, const VelocityConstraints& c) {
  const Index dofs = G.rows(), m = static_cast<Index>(c.normals.size());
  Eigen::MatrixXd K = Eigen::MatrixXd::Zero(dofs + m, dofs + m);
  VecX r = VecX::Zero(dofs + m);
  K.topLeftCorner(dofs, dofs) = G;
  r.head(dofs) = b;
  for (Index a = 0; a < m; ++a) {
    K.block<3, 1>(3 * c.normals[a].node, dofs + a) = -c.normals[a].normal;
    K.block<1, 3>(dofs + a, 3 * c.normals[a].node) = c.normals[a].normal.transpose();
    r[dofs + a] = c.normals[a].velocity;
  }
  return K.partialPivLu().solve(r);
}

// Factorisations run from several threads at once (bodies of different rest models factor at
// their first step on the world's thread pool) give exactly the factor of a lone call: calls into
// CHOLMOD from two threads at once gave wrong factors before they were serialised.
TEST(NodeCholesky, FactorisationsFromSeveralThreadsAtOnceMatchALoneOne) {
  std::vector<SparseMatrix> systems;
  for (Index tets : {156, 384}) {
    const auto rest = test::sphere_model(0.3, tets);
    systems.push_back(block_system(*rest, 1e3));
    systems.push_back(scalar_system(*rest, 1e3));
  }
  const auto structure = [](std::size_t k) { return k % 2 == 0 ? NodeCholesky::Structure::block : NodeCholesky::Structure::scalar; };
  const auto solve_with = [&](std::size_t k) {
    auto f = NodeCholesky::factor(systems[k], structure(k));
    VecX x;
    if (!f) return x;
    const Index n = systems[k].rows() / (structure(k) == NodeCholesky::Structure::block ? 3 : 1);
    const VecX b = VecX::LinSpaced(3 * n, -1.0, 1.0);
    NodeCholesky::Workspace w;
    (*f)->solve(b, x, w);
    return x;
  };
  std::vector<VecX> alone;
  for (std::size_t k = 0; k < systems.size(); ++k) alone.push_back(solve_with(k));
  constexpr int kThreads = 4, kRounds = 10;
  std::vector<std::vector<VecX>> got(kThreads);
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t)
    threads.emplace_back([&, t] {
      for (int r = 0; r < kRounds; ++r)
        for (std::size_t k = 0; k < systems.size(); ++k) got[t].push_back(solve_with((k + t) % systems.size()));
    });
  for (std::thread& t : threads) t.join();
  for (int t = 0; t < kThreads; ++t)
    for (std::size_t m = 0; m < got[t].size(); ++m) {
      const std::size_t k = (m % systems.size() + t) % systems.size();
      ASSERT_GT(alone[k].size(), 0);
      EXPECT_EQ(got[t][m], alone[k]) << "thread " << t << ", call " << m << ", system " << k;
    }
}

TEST(NodeCholesky, ScalarSolveMatchesReferenceOnAllThreeCoordinates) {
  for (Index tets : {80, 1620, 8000}) {
    auto rest = test::sphere_model(0.5, tets);
    const SparseMatrix S = scalar_system(*rest, 1e3);
    auto f = NodeCholesky::factor(S, NodeCholesky::Structure::scalar);
    ASSERT_TRUE(f) << f.error().message();
    std::mt19937 rng(3);
    const VecX b = test::random_perturbation(3 * S.rows(), 1.0, rng);
    VecX x;
    NodeCholesky::Workspace w;
    (*f)->solve(b, x, w);
    Eigen::SimplicialLDLT<SparseMatrix> ref(S);
    for (int c = 0; c < 3; ++c) {
      VecX bc(S.rows());
      for (Index i = 0; i < S.rows(); ++i) bc[i] = b[3 * i + c];
      const VecX xc = ref.solve(bc);
      for (Index i = 0; i < S.rows(); ++i) ASSERT_NEAR(x[3 * i + c], xc[i], 1e-10 * xc.cwiseAbs().maxCoeff()) << tets;
    }
    std::vector<Real> col;
    (*f)->solve_unit(5, col, w);
    VecX e5 = VecX::Zero(S.rows());
    e5[5] = 1;
    const VecX ref_col = ref.solve(e5);
    for (Index i = 0; i < S.rows(); ++i) ASSERT_NEAR(col[i], ref_col[i], 1e-10 * ref_col.cwiseAbs().maxCoeff());
    std::printf("scalar %5d nodes: %ld factor entries, %.3g flops, %.2f ms (%s)\n", (int)S.rows(), (*f)->factor_entries(),
                (*f)->flops(), 1e3 * (*f)->seconds(), (*f)->backend().c_str());
  }
}

TEST(NodeCholesky, BlockSolveMatchesReference) {
  for (Index tets : {80, 1620, 8000}) {
    auto rest = test::sphere_model(0.5, tets);
    const SparseMatrix G = block_system(*rest, 1e-3);
    auto f = NodeCholesky::factor(G, NodeCholesky::Structure::block);
    ASSERT_TRUE(f) << f.error().message();
    std::mt19937 rng(4);
    const VecX b = test::random_perturbation(G.rows(), 1.0, rng);
    VecX x = b;
    NodeCholesky::Workspace w;
    (*f)->solve(x, x, w);  // in place
    const VecX ref = Eigen::SimplicialLDLT<SparseMatrix>(G).solve(b);
    EXPECT_LT((x - ref).norm(), 1e-10 * ref.norm()) << tets;
    EXPECT_LT((G * x - b).norm(), 1e-9 * b.norm());
    std::printf("block  %5d nodes: %ld factor blocks, %.3g flops, %.2f ms (%s)\n", (int)(G.rows() / 3),
                (*f)->factor_entries(), (*f)->flops(), 1e3 * (*f)->seconds(), (*f)->backend().c_str());
  }
}

TEST(NodeCholesky, TheSinglePrecisionSolveIsASymmetricPreconditionerNearTheExactOne) {
  // A stiff system (h²K ≫ M, as a preconditioner meets it): the rounded factor's solve is within
  // single precision's reach of the exact one, and symmetric to double round-off (PCG needs a
  // symmetric preconditioner; a rounded L L̃ᵀ is one exactly).
  auto rest = test::sphere_model(0.5, 1620);
  const SparseMatrix G = block_system(*rest, 1e-1);
  auto f = NodeCholesky::factor(G, NodeCholesky::Structure::block);
  ASSERT_TRUE(f) << f.error().message();
  std::mt19937 rng(5);
  const VecX a = test::random_perturbation(G.rows(), 1.0, rng), b = test::random_perturbation(G.rows(), 1.0, rng);
  NodeCholesky::Workspace w;
  VecX exact, single_a, single_b;
  (*f)->solve(a, exact, w);
  (*f)->solve_single(a, single_a, w);
  (*f)->solve_single(b, single_b, w);
  const Real off = (single_a - exact).norm() / exact.norm();
  std::printf("single-precision factor: relative change of the solve %.3g\n", off);
  EXPECT_GT(off, 0);      // it is the rounded factor
  EXPECT_LT(off, 1e-4);   // and near the exact solve
  EXPECT_NEAR(b.dot(single_a), a.dot(single_b), 1e-12 * std::abs(b.dot(single_a)) + 1e-14);
  // The scalar structure has no rounded copy: the same solve.
  const SparseMatrix S = scalar_system(*rest, 1e-1);
  auto fs = NodeCholesky::factor(S, NodeCholesky::Structure::scalar);
  ASSERT_TRUE(fs);
  VecX xs, ys;
  (*fs)->solve(a, xs, w);
  (*fs)->solve_single(a, ys, w);
  EXPECT_EQ(xs, ys);
}

TEST(NodeBlockMatrix, ProductsAreTheSparseMatrixProductsAndEveryStoredEntryIsKept) {
  // The rest stiffness by node blocks (the global solver's internal forces) against Eigen's
  // compressed product, on real meshes; and a matrix with a lone stored entry in a block.
  for (Index tets : {80, 1620}) {
    auto rest = test::sphere_model(0.5, tets);
    const SparseMatrix& K0 = rest->shared->rest_stiffness(*rest);
    const detail::NodeBlockMatrix& B = rest->shared->rest_stiffness_blocks(*rest);
    EXPECT_EQ(B.num_nodes(), rest->num_nodes());
    EXPECT_EQ(9 * B.num_blocks(), K0.nonZeros());  // K0 keeps its node blocks whole
    std::mt19937 rng(7);
    const VecX x = test::random_perturbation(K0.cols(), 1.0, rng);
    VecX y;
    B.multiply(x, y);
    const VecX ref = K0 * x;
    EXPECT_LT((y - ref).cwiseAbs().maxCoeff(), 1e-12 * ref.cwiseAbs().maxCoeff()) << tets;
  }
  SparseMatrix A(6, 6);
  A.insert(4, 1) = 2.5;  // node 1's row y, node 0's column y
  A.insert(0, 0) = -1;
  A.makeCompressed();
  const detail::NodeBlockMatrix B(A);
  EXPECT_EQ(B.num_blocks(), 2);
  VecX x(6), y;
  x << 1, 2, 3, 4, 5, 6;
  B.multiply(x, y);
  EXPECT_EQ((y - A * x).cwiseAbs().maxCoeff(), 0.0);
}

TEST(NodeCholesky, SharedInverseColumnsAreTheSolvesOfUnitVectorsComputedOnceForAllThreads) {
  // A pile's ball: small enough that every body sharing the factor reads one set of columns.
  auto rest = test::sphere_model(0.5, 80);
  const Index n = rest->num_nodes();
  for (auto structure : {NodeCholesky::Structure::block, NodeCholesky::Structure::scalar}) {
    const bool block = structure == NodeCholesky::Structure::block;
    auto f = NodeCholesky::factor(block ? block_system(*rest, 1e3) : scalar_system(*rest, 1e3), structure);
    ASSERT_TRUE(f) << f.error().message();
    ASSERT_TRUE((*f)->shares_inverse_columns());
    // Four threads ask for every column at once: each gets the same column, computed once.
    std::vector<std::vector<const Real*>> seen(4, std::vector<const Real*>(n));
    std::vector<std::thread> threads;
    for (int t = 0; t < 4; ++t)
      threads.emplace_back([&, t] {
        NodeCholesky::Workspace w;
        for (Index k = 0; k < n; ++k) seen[t][(k + 7 * t) % n] = (*f)->inverse_column((k + 7 * t) % n, w);
      });
    for (std::thread& t : threads) t.join();
    NodeCholesky::Workspace w;
    for (Index k = 0; k < n; ++k) {
      for (int t = 1; t < 4; ++t) EXPECT_EQ(seen[t][k], seen[0][k]) << k;
      const Real* X = seen[0][k];
      ASSERT_NE(X, nullptr);
      if (block) {  // found for the three unit vectors at once (solve_node_block): round-off apart
        for (int c = 0; c < 3; ++c) {
          VecX e = VecX::Zero(3 * n), x;
          e[3 * k + c] = 1;
          (*f)->solve(e, x, w);
          for (Index i = 0; i < 3 * n; ++i) ASSERT_NEAR(X[c * 3 * n + i], x[i], 1e-13 * x.cwiseAbs().maxCoeff()) << k << " " << c << " " << i;
        }
      } else {
        std::vector<Real> z;
        (*f)->solve_unit(k, z, w);
        for (Index i = 0; i < n; ++i) ASSERT_EQ(X[i], z[i]) << k << " " << i;
      }
    }
  }
  // A large factor keeps no columns (its bodies cache the few they need, by solve_node_block:
  // the three unit vectors' solves at once).
  auto big = test::sphere_model(0.5, 8000);
  auto f = NodeCholesky::factor(block_system(*big, 1e3), NodeCholesky::Structure::block);
  ASSERT_TRUE(f);
  EXPECT_FALSE((*f)->shares_inverse_columns());
  NodeCholesky::Workspace w;
  EXPECT_EQ((*f)->inverse_column(0, w), nullptr);
  const Index nb = big->num_nodes();
  std::vector<Real> X(9 * static_cast<std::size_t>(nb));
  for (Index k : {Index(0), nb / 3, nb - 1}) {
    (*f)->solve_node_block(k, X.data(), w);
    for (int c = 0; c < 3; ++c) {
      VecX e = VecX::Zero(3 * nb), x;
      e[3 * k + c] = 1;
      (*f)->solve(e, x, w);
      for (Index i = 0; i < 3 * nb; ++i) ASSERT_NEAR(X[c * 3 * nb + i], x[i], 1e-13 * x.cwiseAbs().maxCoeff()) << k << " " << c << " " << i;
    }
  }
}

TEST(CapacitanceSolver, ContactSolvesMatchTheDenseSystemAsTheRightHandSideChangesAtAFewNodesOrAll) {
  // G v = b + Cᵀλ, C v = c with G = Q F Qᵀ, solved as the contact rounds of a step do: a first
  // solve, then right-hand sides changed at a few nodes (other bodies' impulses) under another
  // contact set, then one changed everywhere (the next step). Each against the dense saddle-point
  // system, for a small factor that keeps its inverse columns (the updates read them) and a larger
  // one that does not (solves), block and scalar.
  std::mt19937 rng(11);
  const Mat3 Q = test::random_rotation(rng);
  int paths[2] = {0, 0};  // factors without and with kept columns
  for (Index tets : {80, 1620})
    for (auto structure : {NodeCholesky::Structure::block, NodeCholesky::Structure::scalar}) {
      const bool block = structure == NodeCholesky::Structure::block;
      auto rest = test::sphere_model(0.5, tets);
      const Index n = rest->num_nodes();
      const SparseMatrix A = block ? block_system(*rest, 1e-3) : scalar_system(*rest, 1e-3);
      auto f = NodeCholesky::factor(A, structure);
      ASSERT_TRUE(f) << f.error().message();
      ++paths[(*f)->shares_inverse_columns()];
      const Eigen::MatrixXd G = rotated_dense(A, block, Q);
      detail::CapacitanceSolver solver;
      NodeCholesky::Workspace w;
      VecX b = test::random_perturbation(3 * n, 1.0, rng), v;
      std::uniform_int_distribution<Index> pick(0, n - 1);
      for (int call = 0; call < 6; ++call) {
        if (call == 5) {
          b = test::random_perturbation(3 * n, 1.0, rng);  // all of it
        } else if (call > 0) {
          for (int k = 0; k < 3; ++k) node(b, pick(rng)) += Vec3::Random();  // a few nodes
        }
        VelocityConstraints c;
        for (int k = 0; k < 2 + call; ++k) {
          const Index i = pick(rng);
          bool taken = false;
          for (const NormalConstraint& r : c.normals) taken = taken || r.node == i;
          if (taken) continue;
          const Mat3 frame = test::random_rotation(rng);
          for (int row = 0; row < (k % 3 == 0 ? 3 : 1); ++row) c.normals.push_back({i, frame.col(row), 0.1 * row - 0.2});
        }
        std::vector<Real> impulses;
        solver.solve(**f, Q, b, c, v, &impulses, w);
        const Index m = static_cast<Index>(c.normals.size());
        const VecX ref = saddle_point_solution(G, b, c);
        EXPECT_LT((v - ref.head(3 * n)).norm(), 1e-9 * ref.head(3 * n).norm()) << tets << " " << block << " call " << call;
        ASSERT_EQ(impulses.size(), static_cast<std::size_t>(m));
        for (Index a = 0; a < m; ++a) EXPECT_NEAR(impulses[a], ref[3 * n + a], 1e-8 * ref.tail(m).cwiseAbs().maxCoeff()) << a;
      }
    }
  EXPECT_GT(paths[0], 0);
  EXPECT_GT(paths[1], 0);
}

TEST(CapacitanceSolver, ActiveSetPassesFindTheContactNodesVelocitiesWithoutSolvingTheFactor) {
  // The contact phase's passes on one body: a first solve, then friction pushes at contact nodes
  // (the right-hand side changed there) and contacts flipping between sticking (three rows) and
  // sliding (one) or released, each asking for the constrained nodes' velocities only; then the
  // whole body. The rows-only calls must match the dense saddle-point system at every constrained
  // node, leave the other entries as they were and make no solve with the factor; the last call
  // must match everywhere. For a factor with kept inverse columns and one without, block and scalar.
  std::mt19937 rng(5);
  const Mat3 Q = test::random_rotation(rng);
  int paths[2] = {0, 0};
  for (Index tets : {80, 1620})
    for (auto structure : {NodeCholesky::Structure::block, NodeCholesky::Structure::scalar}) {
      const bool block = structure == NodeCholesky::Structure::block;
      auto rest = test::sphere_model(0.5, tets);
      const Index n = rest->num_nodes();
      const SparseMatrix A = block ? block_system(*rest, 1e-3) : scalar_system(*rest, 1e-3);
      auto f = NodeCholesky::factor(A, structure);
      ASSERT_TRUE(f) << f.error().message();
      ++paths[(*f)->shares_inverse_columns()];
      const Eigen::MatrixXd G = rotated_dense(A, block, Q);
      const auto reference = [&](const VecX& b, const VelocityConstraints& c) -> VecX { return saddle_point_solution(G, b, c).head(3 * n); };
      // Six contact nodes on the body's lowest side, each with its frame and its state.
      std::vector<Index> nodes;
      for (Index i = 0; i < n && nodes.size() < 6; ++i)
        if (rest->X(i, 1) < -0.2) nodes.push_back(i);
      ASSERT_EQ(nodes.size(), 6u);
      std::vector<Mat3> frames;
      for (std::size_t k = 0; k < nodes.size(); ++k) frames.push_back(test::random_rotation(rng));
      std::vector<int> rows = {3, 1, 3, 1, 1, 3};  // 0: released
      const auto constraints = [&] {
        VelocityConstraints c;
        for (std::size_t k = 0; k < nodes.size(); ++k)
          for (int row = 0; row < rows[k]; ++row) c.normals.push_back({nodes[k], frames[k].col(row), 0.1 * row - 0.2});
        return c;
      };
      detail::CapacitanceSolver solver;
      NodeCholesky::Workspace w;
      VecX b = test::random_perturbation(3 * n, 1.0, rng), v;
      std::vector<Real> impulses;
      solver.solve(**f, Q, b, constraints(), v, &impulses, w);
      const long solves = solver.factor_solves();
      for (int pass = 0; pass < 4; ++pass) {
        node(b, nodes[pass % 6]) += 0.3 * Vec3::Random();  // a friction push changes
        node(b, nodes[(pass + 3) % 6]) += 0.3 * Vec3::Random();
        rows[pass] = rows[pass] == 3 ? 1 : (pass == 3 ? 0 : 3);  // stick ↔ slide; the last pass releases one
        const VelocityConstraints c = constraints();
        const VecX before = v;
        solver.solve(**f, Q, b, c, v, &impulses, w, true);
        const VecX ref = reference(b, c);
        std::vector<char> constrained(n, 0);
        for (const NormalConstraint& r : c.normals) constrained[r.node] = 1;
        for (Index i = 0; i < n; ++i) {
          if (constrained[i])
            EXPECT_LT((Vec3(node(v, i)) - Vec3(node(ref, i))).norm(), 1e-9 * ref.norm()) << tets << " " << block << " pass " << pass << " node " << i;
          else
            ASSERT_EQ(Vec3(node(v, i)), Vec3(node(before, i))) << tets << " " << block << " pass " << pass << " node " << i;
        }
      }
      EXPECT_EQ(solver.factor_solves(), solves) << tets << " " << block << ": the passes solved with the factor";
      const VelocityConstraints c = constraints();
      solver.solve(**f, Q, b, c, v, &impulses, w);
      EXPECT_LT((v - reference(b, c)).norm(), 1e-9 * v.norm()) << tets << " " << block;
      EXPECT_LE(solver.factor_solves(), solves + 1) << tets << " " << block;
    }
  EXPECT_GT(paths[0], 0);
  EXPECT_GT(paths[1], 0);
}

TEST(NodeCholesky, IndefiniteMatrixIsAnErrorNotAFactor) {
  auto rest = test::sphere_model(0.5, 80);
  SparseMatrix S = scalar_system(*rest, 1e3);
  S.coeffRef(7, 7) = -1e6;
  auto f = NodeCholesky::factor(S, NodeCholesky::Structure::scalar);
  ASSERT_FALSE(f);
  EXPECT_NE(f.error().reason.find("positive definite"), std::string::npos) << f.error().reason;
}

}  // namespace
}  // namespace toonfem
