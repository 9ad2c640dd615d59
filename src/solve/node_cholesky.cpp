#include "solve/node_cholesky.hpp"

#include <Eigen/OrderingMethods>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <future>
#include <numeric>
#include <stdexcept>
#include <string>
#include <thread>

#ifdef TOONFEM_HAVE_CHOLMOD
#include <cholmod.h>
#endif

namespace toonfem::detail {
namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

/// Runs fn() (a numeric factorisation); when it is estimated to take more than about a second and
/// the caller wants progress, runs it on a helper thread and reports once a second from this one.
template <class F>
void with_progress(const FactorOptions& o, Index unknowns, double flops, bool long_one, F&& fn) {
  if (!o.progress || !*o.progress || !long_one) {
    fn();
    return;
  }
  const auto start = Clock::now();
  auto job = std::async(std::launch::async, std::forward<F>(fn));
  bool reported = false;
  while (job.wait_for(std::chrono::milliseconds(1000)) != std::future_status::ready) {
    (*o.progress)({std::string(o.what) + std::string(o.what_suffix), unknowns, flops, seconds_since(start), false});
    reported = true;
  }
  job.get();
  if (reported) (*o.progress)({std::string(o.what) + std::string(o.what_suffix), unknowns, flops, seconds_since(start), true});
}

/// The node graph of a 3n×3n matrix: (I, J) is an entry when any of their 3×3 block is stored.
SparseMatrix node_pattern(const SparseMatrix& A) {
  std::vector<Eigen::Triplet<Real, int>> t;
  t.reserve(A.nonZeros() / 9 + A.rows());
  for (int col = 0; col < A.outerSize(); ++col)
    for (SparseMatrix::InnerIterator it(A, col); it; ++it)
      if (it.row() % 3 == 0 || col % 3 == 0) t.emplace_back(static_cast<int>(it.row() / 3), col / 3, 1.0);
  SparseMatrix P(A.rows() / 3, A.cols() / 3);
  P.setFromTriplets(t.begin(), t.end(), [](Real a, Real) { return a; });
  return P;
}

struct CscFactor {  // lower-triangular L of the permuted matrix, column-compressed, diagonal first
  std::vector<int> col_ptr, row_idx;
  std::vector<Real> values;
  std::vector<Index> dof_perm;  // dof_perm[k] = original unknown at position k
  double flops = 0;
  std::string backend;
};

#ifdef TOONFEM_HAVE_CHOLMOD

struct Cholmod {
  cholmod_common c;
  Cholmod() {
    cholmod_start(&c);
    c.print = 0;
    c.error_handler = nullptr;
    c.supernodal = CHOLMOD_AUTO;
    c.final_asis = 0;  // convert to a simplicial, packed, monotonic LLᵀ when done
    c.final_super = 0;
    c.final_ll = 1;
    c.final_pack = 1;
    c.final_monotonic = 1;
  }
  ~Cholmod() { cholmod_finish(&c); }
  /// One fill-reducing method: METIS nested dissection for large graphs (much less fill on 3D
  /// meshes), AMD for small ones (fast to compute, and as good there).
  void choose_ordering(Index n) {
    c.nmethods = 1;
    c.method[0].ordering = n > 3000 ? CHOLMOD_METIS : CHOLMOD_AMD;
    c.postorder = 1;
  }
};

/// A view of the lower triangle of an Eigen matrix as a CHOLMOD matrix (no copy).
cholmod_sparse view(const SparseMatrix& A, bool pattern = false) {
  cholmod_sparse s{};
  s.nrow = A.rows();
  s.ncol = A.cols();
  s.nzmax = A.nonZeros();
  s.p = const_cast<int*>(A.outerIndexPtr());
  s.i = const_cast<int*>(A.innerIndexPtr());
  s.x = pattern ? nullptr : const_cast<Real*>(A.valuePtr());
  s.stype = -1;
  s.itype = CHOLMOD_INT;
  s.xtype = pattern ? CHOLMOD_PATTERN : CHOLMOD_REAL;
  s.dtype = CHOLMOD_DOUBLE;
  s.sorted = 1;
  s.packed = 1;
  return s;
}

Result<CscFactor> factor_with_cholmod(const SparseMatrix& A, NodeCholesky::Structure structure, const FactorOptions& o) {
  // One factorisation at a time in the process. CHOLMOD as Debian ships it (built with OpenMP, on
  // the serial OpenBLAS) is not safe to call from two threads at once, even with a cholmod_common
  // each: four threads factoring sphere systems crashed in 8 of 10 runs
  // (`NodeCholesky.FactorisationsFromSeveralThreadsAtOnceMatchALoneOne`), and three bodies of
  // different rest models, factored at their first step on two threads of the world's pool, got
  // wrong factors in 1 to 11 of 60 runs (`Dynamics.SameInputGivesBitIdenticalStatesWithAnyThreadCount`).
  // Which of the libraries races was not pinned down. Bodies of one rest model share one factor
  // anyway (SharedSolverData), so this serialises only distinct rest models' first steps.
  static std::mutex one_at_a_time;
  const std::lock_guard lock(one_at_a_time);
  Cholmod cm;
  std::vector<int> given;
  if (structure == NodeCholesky::Structure::block) {
    // Order the node graph, then keep each node's three unknowns together in that order.
    const SparseMatrix P = node_pattern(A);
    cholmod_sparse pv = view(P, true);
    cm.choose_ordering(static_cast<Index>(P.rows()));
    cholmod_factor* Ln = cholmod_analyze(&pv, &cm.c);
    if (!Ln) return Error{"ordering the node graph failed (CHOLMOD status " + std::to_string(cm.c.status) + ")"};
    const int* np = static_cast<const int*>(Ln->Perm);
    given.resize(A.rows());
    for (Index k = 0; k < P.rows(); ++k)
      for (int c = 0; c < 3; ++c) given[3 * k + c] = 3 * np[k] + c;
    cholmod_free_factor(&Ln, &cm.c);
    cm.c.nmethods = 1;
    cm.c.method[0].ordering = CHOLMOD_GIVEN;
    cm.c.postorder = 0;
  } else {
    cm.choose_ordering(static_cast<Index>(A.rows()));
  }
  cholmod_sparse av = view(A);
  cholmod_factor* L = given.empty() ? cholmod_analyze(&av, &cm.c) : cholmod_analyze_p(&av, given.data(), nullptr, 0, &cm.c);
  if (!L) return Error{"symbolic factorisation failed (CHOLMOD status " + std::to_string(cm.c.status) + ")"};
  CscFactor out;
  out.flops = cm.c.fl;
  out.backend = L->is_super ? "CHOLMOD supernodal" : "CHOLMOD simplicial";
  bool numeric_ok = false;
  constexpr double kFlopsPerSecond = 2e9;  // a conservative rate for one core: only decides whether to watch
  with_progress(o, static_cast<Index>(A.rows()), out.flops, out.flops > kFlopsPerSecond, [&] { numeric_ok = cholmod_factorize(&av, L, &cm.c) != 0; });
  if (!numeric_ok || cm.c.status == CHOLMOD_NOT_POSDEF || L->minor < L->n) {
    cholmod_free_factor(&L, &cm.c);
    return Error{"the matrix is not positive definite (CHOLMOD status " + std::to_string(cm.c.status) + ")"};
  }
  if (L->is_super || !L->is_ll) cholmod_change_factor(CHOLMOD_REAL, 1, 0, 1, 1, L, &cm.c);
  const Index n = static_cast<Index>(L->n);
  const int* p = static_cast<const int*>(L->p);
  const int* i = static_cast<const int*>(L->i);
  const Real* x = static_cast<const Real*>(L->x);
  out.col_ptr.assign(p, p + n + 1);
  out.row_idx.assign(i, i + p[n]);
  out.values.assign(x, x + p[n]);
  const int* perm = static_cast<const int*>(L->Perm);
  out.dof_perm.assign(perm, perm + n);
  cholmod_free_factor(&L, &cm.c);
  return out;
}

#endif  // TOONFEM_HAVE_CHOLMOD

/// Eigen's simplicial LLᵀ with AMD on the node graph (the fallback without SuiteSparse).
Result<CscFactor> factor_with_eigen(const SparseMatrix& A, NodeCholesky::Structure structure, const FactorOptions& o) {
  const bool block = structure == NodeCholesky::Structure::block;
  const SparseMatrix P = block ? node_pattern(A) : SparseMatrix();
  Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int> node_order;
  Eigen::AMDOrdering<int> amd;
  const SparseMatrix sym = block ? SparseMatrix(P.selfadjointView<Eigen::Lower>()) : SparseMatrix(A.selfadjointView<Eigen::Lower>());
  amd(sym, node_order);
  // Eigen's AMD gives P with (P A Pᵀ) ordered; its indices map old → new.
  const Index nn = static_cast<Index>(node_order.size());
  std::vector<Index> node_perm(nn);
  for (Index old = 0; old < nn; ++old) node_perm[node_order.indices()[old]] = old;
  CscFactor out;
  out.backend = "Eigen simplicial";
  const Index dofs = static_cast<Index>(A.rows());
  out.dof_perm.resize(dofs);
  if (block)
    for (Index k = 0; k < nn; ++k)
      for (int c = 0; c < 3; ++c) out.dof_perm[3 * k + c] = 3 * node_perm[k] + c;
  else
    out.dof_perm = node_perm;
  Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int> dof_order(dofs);
  for (Index k = 0; k < dofs; ++k) dof_order.indices()[out.dof_perm[k]] = k;
  SparseMatrix permuted;
  permuted = A.selfadjointView<Eigen::Lower>().twistedBy(dof_order);
  Eigen::SimplicialLLT<SparseMatrix, Eigen::Lower, Eigen::NaturalOrdering<int>> llt;
  llt.analyzePattern(permuted);
  bool ok = false;
  with_progress(o, dofs, 0, dofs > 20000, [&] {
    llt.factorize(permuted);
    ok = llt.info() == Eigen::Success;
  });
  if (!ok) return Error{"the matrix is not positive definite"};
  const SparseMatrix L = llt.matrixL();
  out.col_ptr.assign(L.outerIndexPtr(), L.outerIndexPtr() + dofs + 1);
  out.row_idx.assign(L.innerIndexPtr(), L.innerIndexPtr() + L.nonZeros());
  out.values.assign(L.valuePtr(), L.valuePtr() + L.nonZeros());
  for (Index j = 0; j < dofs; ++j) out.flops += std::pow(Real(out.col_ptr[j + 1] - out.col_ptr[j]), 2);  // Σ colcount²
  return out;
}

}  // namespace

Result<std::shared_ptr<const NodeCholesky>> NodeCholesky::factor(const SparseMatrix& A, Structure structure,
                                                                 const FactorOptions& options) {
  if (A.rows() != A.cols() || (structure == Structure::block && A.rows() % 3 != 0))
    return Error{"internal: a factored matrix must be square (3n × 3n for node blocks)"};
  const auto start = Clock::now();
#ifdef TOONFEM_HAVE_CHOLMOD
  Result<CscFactor> f = factor_with_cholmod(A, structure, options);
#else
  Result<CscFactor> f = factor_with_eigen(A, structure, options);
#endif
  if (!f) return f.take_error();
  auto out = std::shared_ptr<NodeCholesky>(new NodeCholesky());
  out->structure_ = structure;
  out->flops_ = f->flops;
  out->backend_ = f->backend;
  const Index dofs = static_cast<Index>(A.rows());
  out->n_ = structure == Structure::block ? dofs / 3 : dofs;
  out->perm_.resize(out->n_);
  for (Index k = 0; k < out->n_; ++k) out->perm_[k] = structure == Structure::block ? f->dof_perm[3 * k] / 3 : f->dof_perm[k];
  out->place_.resize(out->n_);
  for (Index k = 0; k < out->n_; ++k) out->place_[out->perm_[k]] = k;
  if (!out->adopt_factor(dofs, f->col_ptr.data(), f->row_idx.data(), f->values.data()))
    return Error{"internal: the factor's node blocks are not aligned"};
  out->seconds_ = seconds_since(start);
  const std::size_t column_values = structure == Structure::block ? 9 * std::size_t(out->n_) : std::size_t(out->n_);
  if (column_values * out->n_ * sizeof(Real) <= kSharedInverseBytes) {
    out->inverse_ = std::make_unique<InverseColumns>();
    out->inverse_->once = std::make_unique<std::once_flag[]>(out->n_);
    out->inverse_->column.resize(out->n_);
  }
  return std::shared_ptr<const NodeCholesky>(std::move(out));
}

bool NodeCholesky::adopt_factor(Index dofs, const int* col_ptr, const int* row_idx, const Real* values) {
  (void)dofs;
  // L comes column-compressed, rows sorted, each column's diagonal first; a node's unknowns are
  // ordered together, so node column J is the union of dof columns 3J..3J+2 (missing entries of a
  // block are zeros). Rows of our layout are filled in increasing J, so each row ends with its
  // diagonal block.
  const bool block = structure_ == Structure::block;
  const int b = block ? 3 : 1;
  const int width = block ? 12 : 1;  // block: three rows padded to 4 (one register each in the solves)
  // Node rows of node column J: the union of its b dof columns' rows / b (each sorted).
  std::vector<int> rows;
  const auto node_rows = [&](Index J) {
    rows.clear();
    for (int c = 0; c < b; ++c) {
      const std::size_t mid = rows.size();
      int last = -1;
      for (int k = col_ptr[b * J + c]; k < col_ptr[b * J + c + 1]; ++k) {
        const int I = row_idx[k] / b;
        if (I != last) rows.push_back(I), last = I;
      }
      if (c > 0) {
        std::inplace_merge(rows.begin(), rows.begin() + static_cast<std::ptrdiff_t>(mid), rows.end());
        rows.erase(std::unique(rows.begin(), rows.end()), rows.end());
      }
    }
  };
  row_ptr_.assign(n_ + 1, 0);
  for (Index J = 0; J < n_; ++J) {
    node_rows(J);
    for (int I : rows) ++row_ptr_[I + 1];
  }
  for (Index I = 0; I < n_; ++I) row_ptr_[I + 1] += row_ptr_[I];
  col_.resize(row_ptr_[n_]);
  val_.assign(static_cast<std::size_t>(width) * col_.size(), 0.0);
  std::vector<int> fill(row_ptr_.begin(), row_ptr_.end() - 1), slots;
  for (Index J = 0; J < n_; ++J) {
    node_rows(J);
    slots.resize(rows.size());
    for (std::size_t q = 0; q < rows.size(); ++q) {
      slots[q] = fill[rows[q]]++;
      col_[slots[q]] = static_cast<int>(J);
    }
    for (int c = 0; c < b; ++c) {  // each column's rows are a sorted subset of the union
      std::size_t at = 0;
      for (int k = col_ptr[b * J + c]; k < col_ptr[b * J + c + 1]; ++k) {
        const int i = row_idx[k], I = i / b;
        while (at < rows.size() && rows[at] != I) ++at;
        if (at == rows.size()) return false;
        val_[static_cast<std::size_t>(width) * slots[at] + (block ? 4 * (i % 3) + c : 0)] = values[k];
      }
    }
  }
  if (!block) {
    // L's columns below the diagonal as well (Lᵀ by rows): the backward solve then gathers each
    // unknown's sum as the forward one does, instead of scattering into rows a later step reads.
    below_ptr_.assign(n_ + 1, 0);
    below_row_.clear();
    below_val_.clear();
    below_row_.reserve(col_.size() - n_);
    below_val_.reserve(col_.size() - n_);
    for (Index J = 0; J < n_; ++J) {
      for (int k = col_ptr[J]; k < col_ptr[J + 1]; ++k)
        if (row_idx[k] != J) below_row_.push_back(row_idx[k]), below_val_.push_back(values[k]);
      below_ptr_[J + 1] = static_cast<int>(below_row_.size());
    }
  }
  diag_inv_.assign(static_cast<std::size_t>(block ? 9 : 1) * n_, 0.0);
  for (Index r = 0; r < n_; ++r) {
    const Real* d = &val_[static_cast<std::size_t>(width) * (row_ptr_[r + 1] - 1)];
    if (!block) {
      diag_inv_[r] = 1.0 / d[0];
      continue;
    }
    const Eigen::Map<const Eigen::Matrix<Real, 3, 3, Eigen::RowMajor>, 0, Eigen::OuterStride<4>> D(d);
    Eigen::Map<Eigen::Matrix<Real, 3, 3, Eigen::RowMajor>> Di(&diag_inv_[9 * r]);
    Di = D.triangularView<Eigen::Lower>().solve(Mat3::Identity());
  }
  return true;
}

namespace {
using V4 = Eigen::Array<Real, 4, 1>;  // a node's x, y, z (and padding): one 256-bit register
inline Eigen::Map<V4, Eigen::Aligned32> at(std::vector<Real>& y, Index i) { return Eigen::Map<V4, Eigen::Aligned32>(&y[4 * i]); }
}  // namespace

void NodeCholesky::solve(const VecX& b, VecX& x, Workspace& w) const { solve_impl(b, x, w, val_.data()); }

void NodeCholesky::solve_single(const VecX& b, VecX& x, Workspace& w) const {
  if (structure_ != Structure::block) return solve(b, x, w);
  std::call_once(single_once_, [&] { single_.assign(val_.begin(), val_.end()); });
  solve_impl(b, x, w, single_.data());
}

template <class T>
void NodeCholesky::solve_impl(const VecX& b, VecX& x, Workspace& w, const T* v) const {
  w.y.resize(4 * static_cast<std::size_t>(n_) + 4);
  // Align the padded vector to 32 bytes inside the buffer.
  Real* base = w.y.data();
  const std::size_t shift = (32 - reinterpret_cast<std::uintptr_t>(base) % 32) % 32 / sizeof(Real);
  Real* y = base + shift;
  const auto Y = [&](Index i) { return Eigen::Map<V4, Eigen::Aligned32>(y + 4 * i); };
  for (Index k = 0; k < n_; ++k) {
    const Index i = perm_[k];
    Y(k) << b[3 * i], b[3 * i + 1], b[3 * i + 2], 0.0;
  }
  const int* rp = row_ptr_.data();
  const int* cl = col_.data();
  if (structure_ == Structure::scalar) {
    // L y = b row by row, then Lᵀ x = y row by row of Lᵀ (L's columns) in reverse, each sum in
    // a fixed order.
    // Four accumulators per row, added in a fixed order: one would chain every multiply-add of a
    // row on the last (the forward solve was bound by that latency, not by its loads).
    // Y(r) − Σ values[k] Y(index[k]) over [begin, end), in four accumulators added in a fixed order.
    const auto reduce = [&](Index r, const auto* values, const int* index, int begin, int end) {
      V4 a0 = Y(r), a1 = V4::Zero(), a2 = V4::Zero(), a3 = V4::Zero();
      int k = begin;
      for (; k + 4 <= end; k += 4) {
        a0 -= Real(values[k]) * Y(index[k]);
        a1 -= Real(values[k + 1]) * Y(index[k + 1]);
        a2 -= Real(values[k + 2]) * Y(index[k + 2]);
        a3 -= Real(values[k + 3]) * Y(index[k + 3]);
      }
      for (; k < end; ++k) a0 -= Real(values[k]) * Y(index[k]);
      return V4((a0 + a1) + (a2 + a3));
    };
    for (Index r = 0; r < n_; ++r) Y(r) = reduce(r, v, cl, rp[r], rp[r + 1] - 1) * diag_inv_[r];
    const int* bp = below_ptr_.data();
    for (Index r = n_ - 1; r >= 0; --r) Y(r) = reduce(r, below_val_.data(), below_row_.data(), bp[r], bp[r + 1]) * diag_inv_[r];
  } else {
    // Blocks as three rows padded to 4 (the padding and y's fourth entry are zero): forward,
    // one accumulator per block row, summed across at the row's end; backward, Bᵀ x as the
    // rows of B weighted by x's entries. Three vector multiply-adds per block either way.
    using M3 = Eigen::Matrix<Real, 3, 3, Eigen::RowMajor>;
    using Map3 = Eigen::Map<const M3>;
    const auto row = [&](int k, int i) {
      return Eigen::Map<const Eigen::Array<T, 4, 1>>(v + 12 * static_cast<std::size_t>(k) + 4 * i).template cast<Real>();
    };
    for (Index r = 0; r < n_; ++r) {
      V4 a0 = V4::Zero(), a1 = V4::Zero(), a2 = V4::Zero();
      for (int k = rp[r]; k < rp[r + 1] - 1; ++k) {
        const V4 y = Y(cl[k]);
        a0 += row(k, 0) * y;
        a1 += row(k, 1) * y;
        a2 += row(k, 2) * y;
      }
      const Vec3 rest = Y(r).template head<3>().matrix() - Vec3(a0.sum(), a1.sum(), a2.sum());
      Y(r).template head<3>() = (Map3(&diag_inv_[9 * r]) * rest).array();
    }
    for (Index r = n_ - 1; r >= 0; --r) {
      const Vec3 xr = Map3(&diag_inv_[9 * r]).transpose() * Y(r).template head<3>().matrix();
      Y(r).template head<3>() = xr.array();
      for (int k = rp[r]; k < rp[r + 1] - 1; ++k) Y(cl[k]) -= xr[0] * row(k, 0) + xr[1] * row(k, 1) + xr[2] * row(k, 2);
    }
  }
  x.resize(3 * static_cast<Eigen::Index>(n_));
  for (Index k = 0; k < n_; ++k) {
    const Index i = perm_[k];
    x.template segment<3>(3 * i) = Y(k).template head<3>().matrix();
  }
}

void NodeCholesky::solve_unit(Index i, std::vector<Real>& out, Workspace& w) const {
  // One column of S⁻¹: the scalar solve of eᵢ, through the padded solve with the value in x only.
  w.unit.setZero(3 * static_cast<Eigen::Index>(n_));
  w.unit[3 * i] = 1.0;
  solve(w.unit, w.column, w);
  out.resize(n_);
  for (Index k = 0; k < n_; ++k) out[k] = w.column[3 * k];
}

void NodeCholesky::solve_node_block(Index k, Real* X, Workspace& w) const {
  // Per place in the elimination order, the node's x, y, z (padded to 4) for each of the three
  // right-hand sides e₃ₖ, e₃ₖ₊₁, e₃ₖ₊₂: zero before k's place. The loops are solve_impl's block
  // loops with every block's rows read once for the three.
  w.y.assign(12 * static_cast<std::size_t>(n_) + 4, 0.0);
  Real* base = w.y.data();
  Real* y = base + (32 - reinterpret_cast<std::uintptr_t>(base) % 32) % 32 / sizeof(Real);
  const auto Y = [&](Index r, int j) { return Eigen::Map<V4, Eigen::Aligned32>(y + 12 * r + 4 * j); };
  using Map3 = Eigen::Map<const Eigen::Matrix<Real, 3, 3, Eigen::RowMajor>>;
  const auto row = [&](int e, int i) { return Eigen::Map<const V4>(&val_[12 * static_cast<std::size_t>(e) + 4 * i]); };
  if (k < 0 || k >= n_) throw std::out_of_range("NodeCholesky::solve_node_block: node " + std::to_string(k) + " of " + std::to_string(n_));
  const Index start = place_[k];
  const int* rp = row_ptr_.data();
  const int* cl = col_.data();
  for (int j = 0; j < 3; ++j) Y(start, j)[j] = 1.0;
  for (Index r = start; r < n_; ++r) {
    V4 a[3][3];
    for (auto& aj : a)
      for (V4& ai : aj) ai.setZero();
    for (int e = rp[r]; e < rp[r + 1] - 1; ++e) {
      if (cl[e] < start) continue;
      const V4 r0 = row(e, 0), r1 = row(e, 1), r2 = row(e, 2);
      for (int j = 0; j < 3; ++j) {
        const V4 yj = Y(cl[e], j);
        a[j][0] += r0 * yj;
        a[j][1] += r1 * yj;
        a[j][2] += r2 * yj;
      }
    }
    for (int j = 0; j < 3; ++j) {
      const Vec3 rest = Y(r, j).head<3>().matrix() - Vec3(a[j][0].sum(), a[j][1].sum(), a[j][2].sum());
      Y(r, j).head<3>() = (Map3(&diag_inv_[9 * r]) * rest).array();
    }
  }
  for (Index r = n_ - 1; r >= 0; --r) {
    Vec3 xr[3];
    for (int j = 0; j < 3; ++j) {
      xr[j] = Map3(&diag_inv_[9 * r]).transpose() * Y(r, j).head<3>().matrix();
      Y(r, j).head<3>() = xr[j].array();
    }
    for (int e = rp[r]; e < rp[r + 1] - 1; ++e) {
      const V4 r0 = row(e, 0), r1 = row(e, 1), r2 = row(e, 2);
      for (int j = 0; j < 3; ++j) Y(cl[e], j) -= xr[j][0] * r0 + xr[j][1] * r1 + xr[j][2] * r2;
    }
  }
  const std::size_t dofs = 3 * static_cast<std::size_t>(n_);
  for (Index r = 0; r < n_; ++r)
    for (int j = 0; j < 3; ++j)
      for (int d = 0; d < 3; ++d) X[j * dofs + 3 * static_cast<std::size_t>(perm_[r]) + d] = Y(r, j)[d];
}

const Real* NodeCholesky::inverse_column(Index k, Workspace& w) const {
  if (!inverse_) return nullptr;
  std::call_once(inverse_->once[k], [&] {
    // The kept column is the only allocation (the solves run on the caller's workspace).
    const Index dofs = 3 * n_;
    const bool scalar = structure_ == Structure::scalar;
    auto column = std::make_unique<Real[]>(scalar ? static_cast<std::size_t>(n_) : 3 * static_cast<std::size_t>(dofs));
    if (!scalar) {
      solve_node_block(k, column.get(), w);
      inverse_->column[k] = std::move(column);
      return;
    }
    w.unit.setZero(dofs);
    for (int c = 0; c < (scalar ? 1 : 3); ++c) {
      w.unit[3 * k + c] = 1.0;
      solve(w.unit, w.column, w);
      if (scalar)
        for (Index j = 0; j < n_; ++j) column[j] = w.column[3 * j];
      else
        std::copy(w.column.data(), w.column.data() + dofs, column.get() + static_cast<std::size_t>(c) * dofs);
      w.unit[3 * k + c] = 0.0;
    }
    inverse_->column[k] = std::move(column);
  });
  return inverse_->column[k].get();
}

}  // namespace toonfem::detail
