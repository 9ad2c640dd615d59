#include "solve/shared_solver_data.hpp"

#include "toonfem/fem/rest_model.hpp"
#include "toonfem/fem/tet_kernels.hpp"

namespace toonfem::detail {

const SparseMatrix& SharedSolverData::rest_stiffness(const RestModel& rest) {
  std::call_once(k0_once_, [&] {
    std::vector<Eigen::Triplet<Real, int>> t;
    t.reserve(static_cast<std::size_t>(rest.num_tets()) * 144);
    for (Index e = 0; e < rest.num_tets(); ++e) {
      const Mat12 K = rest.stiffness(e);
      const Tet& tet = rest.mesh.tets[e];
      for (int i = 0; i < 12; ++i)
        for (int j = 0; j < 12; ++j) t.emplace_back(3 * tet[i / 3] + i % 3, 3 * tet[j / 3] + j % 3, K(i, j));
    }
    k0_.resize(3 * rest.num_nodes(), 3 * rest.num_nodes());
    k0_.setFromTriplets(t.begin(), t.end());
    k0_.makeCompressed();
  });
  return k0_;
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
  A.prune(0.0);
  return A;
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

}  // namespace toonfem::detail
