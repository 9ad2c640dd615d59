#include "solve/shared_solver_data.hpp"

#include <algorithm>

#include "toonfem/fem/rest_model.hpp"
#include "toonfem/fem/tet_kernels.hpp"

namespace toonfem::detail {

namespace {

/// Sorted neighbours (self included) of every node of a tet mesh, compressed.
void node_adjacency(const RestModel& rest, std::vector<int>& ptr, std::vector<int>& adj) {
  const Index n = rest.num_nodes();
  std::vector<std::vector<int>> nb(n);
  for (const Tet& t : rest.mesh.tets)
    for (int a = 0; a < 4; ++a)
      for (int b = 0; b < 4; ++b) nb[t[a]].push_back(t[b]);
  ptr.assign(n + 1, 0);
  for (Index i = 0; i < n; ++i) {
    std::sort(nb[i].begin(), nb[i].end());
    nb[i].erase(std::unique(nb[i].begin(), nb[i].end()), nb[i].end());
    ptr[i + 1] = ptr[i] + static_cast<int>(nb[i].size());
  }
  adj.resize(ptr[n]);
  for (Index i = 0; i < n; ++i) std::copy(nb[i].begin(), nb[i].end(), adj.begin() + ptr[i]);
}

}  // namespace

const SparseMatrix& SharedSolverData::rest_stiffness(const RestModel& rest) {
  std::call_once(k0_once_, [&] {
    // Assembled straight into its compressed pattern: node J's three columns list the three rows
    // of every neighbour I; element blocks Kab = V [λ gₐ g_bᵀ + μ g_b gₐᵀ + μ (gₐ·g_b) I] add in.
    std::vector<int> ptr, adj;
    node_adjacency(rest, ptr, adj);
    const Index n = rest.num_nodes();
    k0_.resize(3 * n, 3 * n);
    k0_.reserve(Eigen::VectorXi::Constant(3 * n, 0));
    std::vector<int> outer(3 * n + 1, 0);
    for (Index J = 0; J < n; ++J)
      for (int c = 0; c < 3; ++c) outer[3 * J + c + 1] = outer[3 * J + c] + 3 * (ptr[J + 1] - ptr[J]);
    std::vector<int> inner(outer.back());
    std::vector<Real> values(outer.back(), 0.0);
    for (Index J = 0; J < n; ++J)
      for (int c = 0; c < 3; ++c) {
        int at = outer[3 * J + c];
        for (int k = ptr[J]; k < ptr[J + 1]; ++k)
          for (int r = 0; r < 3; ++r) inner[at++] = 3 * adj[k] + r;
      }
    const Real mu = rest.mu, lambda = rest.lambda;
    for (Index e = 0; e < rest.num_tets(); ++e) {
      const Tet& t = rest.mesh.tets[e];
      Eigen::Matrix<Real, 3, 4> g;
      g.leftCols<3>() = rest.Dm_inv[e].transpose();
      g.col(3) = -g.leftCols<3>().rowwise().sum();
      const Real V = rest.volume[e];
      for (int b = 0; b < 4; ++b) {
        const int J = t[b];
        for (int a = 0; a < 4; ++a) {
          const int I = t[a];
          const int pos = static_cast<int>(std::lower_bound(adj.begin() + ptr[J], adj.begin() + ptr[J + 1], I) - adj.begin() - ptr[J]);
          const Mat3 K = V * (lambda * g.col(a) * g.col(b).transpose() + mu * g.col(b) * g.col(a).transpose() +
                              mu * g.col(a).dot(g.col(b)) * Mat3::Identity());
          for (int c = 0; c < 3; ++c)
            for (int r = 0; r < 3; ++r) values[outer[3 * J + c] + 3 * pos + r] += K(r, c);
        }
      }
    }
    k0_ = Eigen::Map<const SparseMatrix>(3 * n, 3 * n, outer.back(), outer.data(), inner.data(), values.data());
    k0_.makeCompressed();
  });
  return k0_;
}

const NodeBlockMatrix& SharedSolverData::rest_stiffness_blocks(const RestModel& rest) {
  const SparseMatrix& k0 = rest_stiffness(rest);
  std::call_once(k0_blocks_once_, [&] { k0_blocks_ = NodeBlockMatrix(k0); });
  return k0_blocks_;
}

const SparseMatrix& SharedSolverData::laplacian(const RestModel& rest) {
  std::call_once(lap_once_, [&] {
    std::vector<Eigen::Triplet<Real, int>> t;
    t.reserve(static_cast<std::size_t>(rest.num_tets()) * 16);
    for (Index e = 0; e < rest.num_tets(); ++e) {
      const auto G = tet_shape_gradients(rest.Dm_inv[e]);
      const Tet& tet = rest.mesh.tets[e];
      for (int a = 0; a < 4; ++a)
        for (int b = 0; b < 4; ++b) t.emplace_back(tet[a], tet[b], rest.volume[e] * G.col(a).dot(G.col(b)));
    }
    lap_.resize(rest.num_nodes(), rest.num_nodes());
    lap_.setFromTriplets(t.begin(), t.end());
    lap_.makeCompressed();
  });
  return lap_;
}

SparseMatrix SharedSolverData::system_matrix(const RestModel& rest, const FactorKey& key) {
  const bool block = key.system == FactorKey::System::rest_stiffness;
  const SparseMatrix& X = block ? rest_stiffness(rest) : laplacian(rest);
  SparseMatrix A = key.stiffness_scale * X;
  const int per_node = block ? 3 : 1;
  for (Index i = 0; i < A.rows(); ++i) A.coeffRef(i, i) += key.mass_scale * rest.mass[i / per_node];
  if (!key.pinned.empty()) {
    // Pinned unknowns: identity rows and columns (the solvers zero their right-hand sides).
    const auto pinned = [&](Eigen::Index row) { return key.pinned[row / per_node] != 0; };
    for (int col = 0; col < A.outerSize(); ++col)
      for (SparseMatrix::InnerIterator it(A, col); it; ++it)
        if (pinned(it.row()) || pinned(it.col())) it.valueRef() = (it.row() == it.col()) ? 1.0 : 0.0;
  }
  return A;  // structural zeros kept: every 3×3 node block stays whole (the factor is node-blocked)
}

Result<SharedFactor> SharedSolverData::factor(const RestModel& rest, const FactorKey& key, const FactorOptions& options) {
  std::promise<Result<SharedFactor>> promise;
  std::shared_future<Result<SharedFactor>> future;
  bool build = false;
  {
    std::lock_guard lock(mutex_);
    // Drop factorisations no body holds any more (a body that changed its time step, say).
    for (auto it = factors_.begin(); it != factors_.end();) {
      const bool same = !(it->first < key) && !(key < it->first);
      const bool ready = it->second.wait_for(std::chrono::seconds(0)) == std::future_status::ready;
      const bool unused = ready && (!it->second.get() || it->second.get().value().use_count() == 1);
      if (!same && unused) it = factors_.erase(it);
      else ++it;
    }
    auto it = factors_.find(key);
    if (it == factors_.end()) {
      future = promise.get_future().share();
      factors_.emplace(key, future);
      build = true;
      ++built_;
    } else {
      future = it->second;
    }
  }
  if (build) {
    const SparseMatrix A = system_matrix(rest, key);
    promise.set_value(NodeCholesky::factor(
        A, key.system == FactorKey::System::rest_stiffness ? NodeCholesky::Structure::block : NodeCholesky::Structure::scalar,
        options));
  }
  return future.get();
}

int SharedSolverData::factorizations() const {
  std::lock_guard lock(mutex_);
  return built_;
}

Result<bool> hold_factor(const RestModel& rest, FactorKey::System system, Real mass_scale, Real stiffness_scale,
                         const std::vector<char>& fixed, const FactorOptions& options, SharedFactor& held, FactorKey& held_key) {
  // Solvers prepare every step: the common case (nothing changed) compares without building a key.
  const bool pinned_any = std::find(fixed.begin(), fixed.end(), 1) != fixed.end();
  if (held && held_key.system == system && held_key.mass_scale == mass_scale && held_key.stiffness_scale == stiffness_scale &&
      (pinned_any ? held_key.pinned == fixed : held_key.pinned.empty()))
    return false;
  FactorKey key{system, mass_scale, stiffness_scale, pinned_any ? fixed : std::vector<char>{}};
  auto f = rest.shared->factor(rest, key, options);
  if (!f) return f.take_error();
  held = *f;
  held_key = std::move(key);
  return true;
}

}  // namespace toonfem::detail
