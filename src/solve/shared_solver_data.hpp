// What the solvers derive from a rest model and every body of that rest model shares: the rest
// stiffness K0, the scalar "Laplacian" Σ V gₐ·g_b over nodes, and factorisations keyed by the
// coefficients and pinned set they were made for. Bodies ask for what they need in prepare(); the
// first asks builds, the others (also on other threads) wait for it and share the result.
#pragma once

#include <functional>
#include <future>
#include <map>
#include <memory>
#include <mutex>
#include <vector>

#include "solve/node_block_matrix.hpp"
#include "solve/node_cholesky.hpp"
#include "toonfem/math/result.hpp"
#include "toonfem/math/types.hpp"

namespace toonfem {
struct RestModel;
}

namespace toonfem::detail {

/// Which system a factorisation is of, with its coefficients: (mass_scale M + stiffness_scale X)
/// with pinned rows and columns replaced by the identity, X = K0 (block) or w Σ V gₐ·g_b (scalar).
struct FactorKey {
  enum class System { rest_stiffness, laplacian } system = System::rest_stiffness;
  Real mass_scale = 1, stiffness_scale = 0;
  std::vector<char> pinned;
  bool operator<(const FactorKey& o) const {
    return std::tie(system, mass_scale, stiffness_scale, pinned) < std::tie(o.system, o.mass_scale, o.stiffness_scale, o.pinned);
  }
};

using SharedFactor = std::shared_ptr<const NodeCholesky>;

class SharedSolverData {
 public:
  /// K0 = Σ Ke (3N × 3N, both triangles), built on first use.
  const SparseMatrix& rest_stiffness(const RestModel& rest);
  /// K0 by 3 × 3 node blocks (for its products with node-major vectors), built on first use.
  const NodeBlockMatrix& rest_stiffness_blocks(const RestModel& rest);
  /// Σ V gₐ·g_b (N × N), built on first use (times the split weight w = 2μ + 3λ by the caller).
  const SparseMatrix& laplacian(const RestModel& rest);
  /// The factorisation for key, built on first use (and shared while any body holds it).
  Result<SharedFactor> factor(const RestModel& rest, const FactorKey& key, const FactorOptions& options);
  /// Factorisations built by this object so far (for reports and tests).
  int factorizations() const;

 private:
  SparseMatrix system_matrix(const RestModel& rest, const FactorKey& key);

  mutable std::mutex mutex_;
  std::once_flag k0_once_, k0_blocks_once_, lap_once_;
  SparseMatrix k0_, lap_;
  NodeBlockMatrix k0_blocks_;
  std::map<FactorKey, std::shared_future<Result<SharedFactor>>> factors_;
  int built_ = 0;
};

/// Makes `held` the factorisation for the key (system, scales, fixed: its pinned set empty when nothing is pinned), shared
/// through the rest model, unless it already is: true if it changed (the caller then drops what it
/// derived from the old one), false if not.
Result<bool> hold_factor(const RestModel& rest, FactorKey::System system, Real mass_scale, Real stiffness_scale,
                         const std::vector<char>& fixed, const FactorOptions& options, SharedFactor& held, FactorKey& held_key);

}  // namespace toonfem::detail
