#include "solve/capacitance.hpp"

#include <algorithm>

#include <utility>

#include "math/storage.hpp"

namespace toonfem::detail {
namespace {
constexpr long kKeepUnused = 30;  // calls a node's blocks are kept after it left the contact set
// Right-hand side changes a factor without kept columns carries into v₀ through the cached blocks
// (each costs one block product per constrained row) before it solves v₀ again.
constexpr std::size_t kMostPending = 64;
// Row changes the Delassus factor takes (removed or appended rows) before it is factored afresh.
constexpr int kMostUpdates = 64;
}

namespace {

// Scratch of one call (nothing in it outlives the call), per thread and body size
// (thread_scratch): as members of each body's solver the right-hand sides held 7 MB in a
// 1000-ball pile, and the per-row buffers another 1.6 MB.
struct ConstrainedNode {
  std::size_t first;  // its first row (a node's rows are together)
  Vec3 v0;            // v₀ there, pending changes included
  Vec3 push;          // Cᵀλ there
};

struct CallScratch {
  VecX vb, rhs;
  std::vector<std::array<const Real*, 3>> point_columns;  // compliance(): per point, its nodes' inverse columns
  std::vector<Mat3> point_basis;                          // per point, its basis in the factor's frame
  std::vector<Real> coupling;                             // the constraint rows' coupling to the contact rows, m × rows
  // solve_rotated():
  std::vector<Index> changed;          // nodes whose right-hand side changed since the last call
  std::vector<int> pending_slots;      // the pending changes' slots
  std::vector<int> slots;              // per row: its node's slot
  std::vector<Vec3> normals;           // per row: its normal in the factor's frame
  std::vector<Real> residual, lambda;  // the rows' residual (then λ), and λ in the Delassus factor's order
  std::vector<ConstrainedNode> nodes;  // the constrained nodes, in row order
  std::vector<int> first_row, next;    // matching the rows to the kept factor's: per node (−1 between calls), per row
  std::vector<char> kept;              // per row of the kept factor: matched
  std::vector<Real> entries;           // a new row's entries of D
  Eigen::Matrix<Real, Eigen::Dynamic, 3> column;  // slot(): a new node's column block
  std::vector<Real> unit_column;                  // the same for a scalar factor
};

CallScratch& call_scratch(const NodeCholesky& F) { return thread_scratch<CallScratch>(F.num_nodes()); }

}  // namespace

void CapacitanceSolver::reset() {
  capacity_ = 0;
  pending_.clear();
  node_of_slot_.clear();
  last_used_.clear();
  slot_of_.clear();
  Z_.clear();
  factor_last_ = nullptr;
}

void CapacitanceSolver::grow(int capacity) {
  std::vector<Real> Z(static_cast<std::size_t>(capacity) * capacity * width_, 0.0);
  for (int s = 0; s < capacity_; ++s)
    for (int t = 0; t < capacity_; ++t)
      std::copy_n(block(s, t), width_, &Z[(static_cast<std::size_t>(s) * capacity + t) * width_]);
  Z_.swap(Z);
  node_of_slot_.resize(capacity, -1);
  last_used_.resize(capacity, 0);
  capacity_ = capacity;
}

void CapacitanceSolver::add_pending(Index i, const Vec3& db) {
  for (auto& [k, d] : pending_)
    if (k == i) return d += db, void();
  pending_.emplace_back(i, db);
}

int CapacitanceSolver::slot(const NodeCholesky& F, Index k, NodeCholesky::Workspace& w) {
  if (auto it = slot_of_.find(k); it != slot_of_.end()) {
    last_used_[it->second] = calls_;
    return it->second;
  }
  // A free slot: an unused one, else one not used for a while, else grow.
  int s = -1;
  for (int t = 0; t < capacity_ && s < 0; ++t)
    if (node_of_slot_[t] < 0) s = t;
  for (int t = 0; t < capacity_ && s < 0; ++t)
    if (calls_ - last_used_[t] > kKeepUnused) {
      slot_of_.erase(node_of_slot_[t]);
      node_of_slot_[t] = -1;
      s = t;
    }
  if (s < 0) {
    s = capacity_;
    grow(std::max(16, 2 * capacity_));
  }
  node_of_slot_[s] = k;
  last_used_[s] = calls_;
  slot_of_[k] = s;
  // F⁻¹'s column block at node k, read at every cached node (and k itself); by symmetry it also
  // gives the rows at k of the cached nodes' columns.
  const Index n = F.num_nodes();
  ++computed_;
  if (width_ == 1) {
    std::vector<Real>& z = call_scratch(F).unit_column;
    F.solve_unit(k, z, w);
    ++factor_solves_;
    for (int t = 0; t < capacity_; ++t)
      if (node_of_slot_[t] >= 0) *block(t, s) = *block(s, t) = z[node_of_slot_[t]];
    return s;
  }
  Eigen::Matrix<Real, Eigen::Dynamic, 3>& X = call_scratch(F).column;
  X.resize(3 * n, 3);
  F.solve_node_block(k, X.data(), w);
  ++factor_solves_;
  for (int t = 0; t < capacity_; ++t) {
    const Index j = node_of_slot_[t];
    if (j < 0) continue;
    const Mat3 B = X.middleRows<3>(3 * j);  // (F⁻¹)_{j k}
    Eigen::Map<Eigen::Matrix<Real, 3, 3, Eigen::RowMajor>>(block(t, s)) = B;
    Eigen::Map<Eigen::Matrix<Real, 3, 3, Eigen::RowMajor>>(block(s, t)) = B.transpose();
  }
  return s;
}

void CapacitanceSolver::solve(const NodeCholesky& F, const Mat3& Q, const VecX& b, const VelocityConstraints& c, VecX& v,
                              std::vector<Real>* impulses, NodeCholesky::Workspace& w, bool rows_only) {
  // v₀ = F⁻¹ Qᵀ b is kept while b and Q stay the same (the active-set passes of one step re-solve
  // with the same right-hand side and another contact set).
  // Close to it when only a few nodes of b changed (solve_rotated updates v₀ by their columns).
  const bool partial = b.size() == b_last_.size() && Q == Q_last_ && v0_.size() == b.size() && &F == factor_last_;
  const bool reuse = partial && b == b_last_;
  solve_rotated(F, [&](Index, const Vec3& u, bool transposed) { return transposed ? Vec3(Q.transpose() * u) : Vec3(Q * u); }, reuse,
                partial, rows_only, b, c, v, impulses, w);
  b_last_ = b;
  Q_last_ = Q;
}

void CapacitanceSolver::solve(const NodeCholesky& F, const std::vector<Mat3>& Q, const VecX& b, const VelocityConstraints& c,
                              VecX& v, std::vector<Real>* impulses, NodeCholesky::Workspace& w) {
  b_last_.resize(0);  // per-node rotations: nothing to reuse
  solve_rotated(F, [&](Index i, const Vec3& u, bool transposed) { return transposed ? Vec3(Q[i].transpose() * u) : Vec3(Q[i] * u); },
                false, false, false, b, c, v, impulses, w);
}

template <class Rotate>
void CapacitanceSolver::solve_rotated(const NodeCholesky& F, const Rotate& rotate, bool reuse, bool partial, bool rows_only, const VecX& b,
                                      const VelocityConstraints& c, VecX& v, std::vector<Real>* impulses,
                                      NodeCholesky::Workspace& w) {
  const int width = F.structure() == NodeCholesky::Structure::block ? 9 : 1;
  if (&F != factor_last_ || width != width_) {
    reset();
    factored_ = false;
    width_ = width;
    factor_last_ = &F;
    reuse = false;
  }
  ++calls_;
  const Index n = F.num_nodes();
  CallScratch& scratch = call_scratch(F);
  const bool any_fixed = c.any_fixed();
  const bool shared = F.shares_inverse_columns();
  // F⁻¹ (eₖ ⊗ u), node k's column block applied to u, added to y (a shared small factor's kept
  // columns: a few hundred multiply-adds against a solve's pass over the whole factor).
  const Index dofs = 3 * n;
  const auto add_column = [&](Index k, const Vec3& u, VecX& y) {
    const Real* X = F.inverse_column(k, w);
    Real* out = y.data();
    if (width == 1) {
      for (Index j = 0; j < n; ++j)
        for (int d = 0; d < 3; ++d) out[3 * j + d] += X[j] * u[d];
    } else {
      const Real *x0 = X, *x1 = X + dofs, *x2 = X + 2 * dofs;
      for (Index r = 0; r < dofs; ++r) out[r] += x0[r] * u[0] + x1[r] * u[1] + x2[r] * u[2];
    }
  };
  if (!reuse && partial) {
    // The same system as the last call with a right-hand side changed at a few nodes: v₀ is not
    // solved again.
    // - A factor that keeps its inverse columns (the impulses of other bodies' contacts between
    //   the rounds of a step): v₀ moves by their columns. Worth it while the columns cost less
    //   than a solve: 9n multiply-adds per node against 18 per entry of the block factor (3n and 6
    //   for a scalar one).
    // - One without (the friction pushes of the sliding contacts between the active-set passes),
    //   at nodes with blocks cached: the changes wait in pending_, and the constrained rows read
    //   v₀ through the cached blocks, v₀ᵢ + Σₚ (F⁻¹)ᵢₚ Δbₚ; the call's one solve is then its last.
    const std::size_t most = shared ? static_cast<std::size_t>(2 * F.factor_entries() / std::max<Index>(n, 1)) : kMostPending - pending_.size();
    scratch.changed.clear();
    scratch.changed.reserve(shared ? 0 : kMostPending + 1);  // once
    bool cached = true;
    for (Index i = 0; i < n && cached && scratch.changed.size() <= most; ++i)
      if (!(any_fixed && c.fixed_nodes[i]) && b.segment<3>(3 * i) != b_last_.segment<3>(3 * i)) {
        cached = shared || slot_of_.contains(i);
        scratch.changed.push_back(i);
      }
    if (cached && scratch.changed.size() <= most) {
      if (!shared) pending_.reserve(kMostPending), scratch.pending_slots.reserve(kMostPending);  // once
      for (Index i : scratch.changed) {
        const Vec3 u = rotate(i, Vec3(b.segment<3>(3 * i)), true);
        const Vec3 db = u - b_body_.segment<3>(3 * i);
        if (shared)
          add_column(i, db, v0_);
        else
          add_pending(i, db);
        b_body_.segment<3>(3 * i) = u;
      }
      reuse = true;
    }
  }
  const std::size_t m = c.normals.size();
  const auto solve_free = [&] {
    F.solve(b_body_, v0_, w);
    ++factor_solves_;
    pending_.clear();
  };
  if (!reuse) {
    b_body_.resize(b.size());
    for (Index i = 0; i < n; ++i)
      b_body_.segment<3>(3 * i) = (any_fixed && c.fixed_nodes[i]) ? Vec3::Zero() : rotate(i, Vec3(b.segment<3>(3 * i)), true);
    solve_free();
  }
  if (impulses) assign_with_room(*impulses, m, Real(0));
  rows_only = rows_only && m > 0 && v.size() == b.size();  // v's other entries must be there to keep
  v.resize(b.size());
  if (m == 0) {
    if (!pending_.empty()) solve_free();
    for (Index i = 0; i < n; ++i) v.segment<3>(3 * i) = rotate(i, Vec3(v0_.segment<3>(3 * i)), false);
    return;
  }
  std::vector<int>& slots = scratch.slots;
  std::vector<Vec3>& normals = scratch.normals;  // in the factor's frame
  // Room for half as many rows again (at least 24) in every per-row buffer at once: a body whose
  // contact count grows a little (a ball settling onto one more node) then allocates nothing. The
  // call's scratch is the thread's (per body size), and holds the kept factor's rows too, which
  // another thread may have left longer.
  const auto room = [](std::size_t rows) { return std::max<std::size_t>(rows + rows / 2, 24); };
  if (const std::size_t need = std::max(m, rows_.size()); scratch.residual.capacity() < need) {
    const std::size_t r = room(need);
    scratch.residual.reserve(r), scratch.lambda.reserve(r), normals.reserve(r), slots.reserve(r), scratch.kept.reserve(r),
        scratch.next.reserve(r), scratch.entries.reserve(r), scratch.nodes.reserve(r);
    if (scratch.first_row.size() < static_cast<std::size_t>(n)) scratch.first_row.assign(n, -1);
  }
  if (rows_.capacity() < m) rows_.reserve(room(m)), order_.reserve(room(m));
  scratch.residual.resize(m);
  Eigen::Map<Eigen::VectorXd> residual(scratch.residual.data(), static_cast<Index>(m));
  slots.resize(shared ? 0 : m);
  normals.resize(m);
  for (std::size_t a = 0; a < m; ++a) {
    const NormalConstraint& k = c.normals[a];
    if (!shared) slots[a] = slot(F, k.node, w);
    normals[a] = rotate(k.node, k.normal, true);
  }
  // The pending changes' blocks: a new constrained node's slot may have taken a pending node's.
  scratch.pending_slots.clear();
  for (const auto& [i, db] : pending_) {
    const auto it = slot_of_.find(i);
    if (it == slot_of_.end()) break;
    scratch.pending_slots.push_back(it->second);
  }
  if (scratch.pending_slots.size() < pending_.size()) solve_free();
  using Block = Eigen::Map<const Mat3, 0, Eigen::OuterStride<>>;  // rows 3i … 3i + 2 of a node's columns
  using RowBlock = Eigen::Map<const Eigen::Matrix<Real, 3, 3, Eigen::RowMajor>>;  // a cached block
  // The constrained nodes (a node's rows are together): v₀ at each, with the pending changes
  // (F⁻¹ between the node and the changed one), then the rows' residuals.
  scratch.nodes.clear();
  for (std::size_t a = 0; a < m;) {
    const Index k = c.normals[a].node;
    Vec3 v0 = v0_.segment<3>(3 * k);
    for (std::size_t p = 0; p < pending_.size(); ++p) {
      const Real* Z = block(slots[a], scratch.pending_slots[p]);
      v0 += width_ == 1 ? Vec3(Z[0] * pending_[p].second) : Vec3(RowBlock(Z) * pending_[p].second);
    }
    scratch.nodes.push_back({a, v0, Vec3::Zero()});
    for (; a < m && c.normals[a].node == k; ++a) residual[a] = c.normals[a].velocity - normals[a].dot(v0);
  }
  // D = C F⁻¹ Cᵀ between two rows: from the column blocks a small factor keeps for every body that
  // shares it (the computed inverse is symmetric up to round-off only, so both of its estimates of
  // a block enter: node j's column at row i and node i's column at row j), else from the cached blocks.
  const auto entry = [&](const Row& r, const Row& t) -> Real {
    if (!shared) {
      const Real* Z = block(r.slot, t.slot);
      return width_ == 1 ? r.normal.dot(t.normal) * Z[0] : r.normal.dot(RowBlock(Z) * t.normal);
    }
    return width_ == 1 ? r.normal.dot(t.normal) * 0.5 * (t.column[r.node] + r.column[t.node])
                       : 0.5 * (r.normal.dot(Block(t.column + 3 * r.node, Eigen::OuterStride<>(dofs)) * t.normal) +
                                t.normal.dot(Block(r.column + 3 * t.node, Eigen::OuterStride<>(dofs)) * r.normal));
  };
  const auto row_of = [&](std::size_t a) {
    const Index k = c.normals[a].node;
    return Row{k, normals[a], shared ? -1 : slots[a], shared ? F.inverse_column(k, w) : nullptr};
  };
  // D's Cholesky factor is kept, in an order of its own (rows_), while the factor and rotation
  // stay: the rows this call shares with it are found (by node and normal), the ones it lacks
  // removed and the new ones appended, O(m²) each. It is factored afresh when more than a quarter
  // of the rows changed or after kMostUpdates such changes (round-off).
  order_.assign(m, -1);
  bool fresh = !(partial && factored_) || updates_ >= kMostUpdates;
  if (!fresh) {
    if (scratch.first_row.size() < static_cast<std::size_t>(n)) scratch.first_row.assign(n, -1);  // (the room above sizes it)
    scratch.next.resize(rows_.size());
    for (int q = static_cast<int>(rows_.size()) - 1; q >= 0; --q) scratch.next[q] = std::exchange(scratch.first_row[rows_[q].node], q);
    scratch.kept.assign(rows_.size(), 0);
    for (std::size_t a = 0; a < m; ++a)
      for (int q = scratch.first_row[c.normals[a].node]; q >= 0; q = scratch.next[q])
        if (!scratch.kept[q] && rows_[q].normal == normals[a]) {
          order_[a] = q, scratch.kept[q] = 1;
          if (!shared) rows_[q].slot = slots[a];
          break;
        }
    for (const Row& r : rows_) scratch.first_row[r.node] = -1;
    const std::size_t removed = static_cast<std::size_t>(std::count(scratch.kept.begin(), scratch.kept.end(), 0));
    const std::size_t added = static_cast<std::size_t>(std::count(order_.begin(), order_.end(), -1));
    fresh = removed + added > std::max<std::size_t>(4, m / 4);
    if (!fresh) {
      // next now maps an old row to its place once the removed ones are gone.
      for (std::size_t q = 0, to = 0; q < rows_.size(); ++q) scratch.next[q] = scratch.kept[q] ? static_cast<int>(to++) : -1;
      for (int q = static_cast<int>(rows_.size()) - 1; q >= 0; --q)
        if (!scratch.kept[q]) delassus_.remove(q);
      std::size_t to = 0;
      for (std::size_t q = 0; q < rows_.size(); ++q)
        if (scratch.kept[q]) rows_[to++] = rows_[q];
      rows_.resize(to);
      for (int& q : order_)
        if (q >= 0) q = scratch.next[q];
      for (std::size_t a = 0; a < m && !fresh; ++a) {
        if (order_[a] >= 0) continue;
        const Row r = row_of(a);
        scratch.entries.resize(rows_.size());
        for (std::size_t q = 0; q < rows_.size(); ++q) scratch.entries[q] = entry(r, rows_[q]);
        if (!delassus_.append(scratch.entries.data(), entry(r, r))) fresh = true;  // round-off: factored afresh below
        order_[a] = static_cast<int>(rows_.size());
        rows_.push_back(r);
      }
      updates_ += static_cast<int>(removed + added);
    }
  }
  if (fresh) {
    rows_.clear();
    for (std::size_t a = 0; a < m; ++a) rows_.push_back(row_of(a)), order_[a] = static_cast<int>(a);
    // D is symmetric positive definite (C has full row rank: orthonormal rows per node, distinct nodes).
    factored_ = delassus_.factor(static_cast<int>(m), [&](int i, int j) { return entry(rows_[i], rows_[j]); });
    updates_ = 0;
  }
  scratch.lambda.resize(m);
  Eigen::Map<Eigen::VectorXd> lambda(scratch.lambda.data(), static_cast<Index>(m));
  if (factored_) {
    for (std::size_t a = 0; a < m; ++a) lambda[order_[a]] = residual[a];
    delassus_.solve(lambda.data());
    for (std::size_t a = 0; a < m; ++a) residual[a] = lambda[order_[a]];
  } else {  // should round-off make Cholesky fail: Eigen's pivoting LDLT
    Eigen::MatrixXd D(m, m);
    for (std::size_t a = 0; a < m; ++a)
      for (std::size_t b2 = 0; b2 <= a; ++b2) D(a, b2) = D(b2, a) = entry(rows_[a], rows_[b2]);
    residual = D.ldlt().solve(Eigen::VectorXd(residual));
  }
  lambda = residual;  // in the constraints' order
  // What the rows push each constrained node with, Cᵀλ there.
  for (std::size_t g = 0; g < scratch.nodes.size(); ++g) {
    const std::size_t end = g + 1 < scratch.nodes.size() ? scratch.nodes[g + 1].first : m;
    for (std::size_t a = scratch.nodes[g].first; a < end; ++a) scratch.nodes[g].push += lambda[a] * normals[a];
  }
  VecX& vb = scratch.vb;
  if (rows_only) {
    // The constrained nodes' velocities only, v₀ + F⁻¹ Cᵀλ there from the blocks at hand: no
    // solve, and v's other entries stay as they were.
    const auto apply_block = [&](std::size_t a, std::size_t b2, const Vec3& u) -> Vec3 {  // (F⁻¹) between rows a's and b2's nodes, times u
      if (!shared) return width_ == 1 ? Vec3(*block(slots[a], slots[b2]) * u) : Vec3(RowBlock(block(slots[a], slots[b2])) * u);
      const Index i = c.normals[a].node;
      const Real* X = F.inverse_column(c.normals[b2].node, w);
      return width_ == 1 ? Vec3(X[i] * u) : Vec3(Block(X + 3 * i, Eigen::OuterStride<>(dofs)) * u);
    };
    for (const ConstrainedNode& g : scratch.nodes) {
      Vec3 vi = g.v0;
      for (const ConstrainedNode& h : scratch.nodes) vi += apply_block(g.first, h.first, h.push);
      v.segment<3>(3 * c.normals[g.first].node) = rotate(c.normals[g.first].node, vi, false);
    }
  } else if (shared) {
    vb = v0_;  // v = v₀ + F⁻¹ Cᵀλ, from the constrained nodes' columns
    for (const ConstrainedNode& g : scratch.nodes) add_column(c.normals[g.first].node, g.push, vb);
  } else {
    VecX& rhs = scratch.rhs;
    rhs = b_body_;
    for (const ConstrainedNode& g : scratch.nodes) rhs.segment<3>(3 * c.normals[g.first].node) += g.push;
    F.solve(rhs, vb, w);
    ++factor_solves_;
  }
  if (!rows_only)
    for (Index i = 0; i < n; ++i) v.segment<3>(3 * i) = rotate(i, Vec3(vb.segment<3>(3 * i)), false);
  // Exactly on the constraint (round-off of the dense solve aside).
  for (std::size_t a = 0; a < m; ++a) {
    const NormalConstraint& k = c.normals[a];
    v.segment<3>(3 * k.node) += (k.velocity - k.normal.dot(v.segment<3>(3 * k.node))) * k.normal;
  }
  if (impulses)
    for (std::size_t a = 0; a < m; ++a) (*impulses)[a] = lambda[a];
}

bool CapacitanceSolver::compliance(const NodeCholesky& F, const Mat3& Q, const VelocityConstraints& c, std::span<const ContactPoint> points,
                                   float* W, NodeCholesky::Workspace& w) {
  if (!F.shares_inverse_columns() || &F != factor_last_ || Q != Q_last_ || c.any_fixed()) return false;
  const std::size_t m = c.normals.size();
  if (m > 0 && (!factored_ || rows_.size() != m || order_.size() != m)) return false;
  for (std::size_t a = 0; a < m; ++a) {
    const Row& r = rows_[order_[a]];
    if (r.node != c.normals[a].node || !r.normal.isApprox(Q.transpose() * c.normals[a].normal, 1e-12)) return false;
  }
  const Index dofs = 3 * F.num_nodes();
  const bool scalar = width_ == 1;
  // (F⁻¹)_{ij}: rows 3i … 3i + 2 of node j's column block X (a multiple of I₃ for a scalar factor).
  using Block = Eigen::Map<const Mat3, 0, Eigen::OuterStride<>>;
  const auto inverse_block = [&](const Real* Xj, Index i) -> Mat3 {
    return scalar ? Mat3(Xj[i] * Mat3::Identity()) : Mat3(Block(Xj + 3 * i, Eigen::OuterStride<>(dofs)));
  };
  const std::size_t np = points.size();
  const Index rows = 3 * static_cast<Index>(np);
  CallScratch& scratch = call_scratch(F);
  std::vector<std::array<const Real*, 3>>& point_columns = scratch.point_columns;
  std::vector<Mat3>& point_basis = scratch.point_basis;
  point_columns.resize(np);
  point_basis.resize(np);
  for (std::size_t p = 0; p < np; ++p) {
    for (int t = 0; t < 3; ++t) point_columns[p][t] = points[p].weights[t] != 0 ? F.inverse_column(points[p].nodes[t], w) : nullptr;
    point_basis[p] = points[p].basis * Q;  // rows: the basis in the factor's frame
  }
  // The constraints take back what they hold: W −= Bᵀ D⁻¹ B with B = C F⁻¹ J (J: the points'
  // rows), by the Cholesky factor L of D that the last solve left (rows in its order, rows_):
  // W −= (L⁻¹B)ᵀ (L⁻¹B).
  scratch.coupling.resize(m * static_cast<std::size_t>(rows));
  Eigen::Map<Eigen::MatrixXd> B(scratch.coupling.data(), static_cast<Index>(m), rows);
  if (m > 0) {
    for (std::size_t a = 0; a < m; ++a) {
      const Index i = rows_[a].node;
      const Vec3& n = rows_[a].normal;
      for (std::size_t p = 0; p < np; ++p) {
        Vec3 r = Vec3::Zero();  // nᵀ Σ wₜ (F⁻¹)_{i, nodeₜ}, as a column
        for (int t = 0; t < 3; ++t)
          if (point_columns[p][t]) r += points[p].weights[t] * (inverse_block(point_columns[p][t], i).transpose() * n);
        B.block<1, 3>(static_cast<Index>(a), 3 * static_cast<Index>(p)) = (point_basis[p] * r).transpose();
      }
    }
    delassus_.lower().solveInPlace(B);
  }
  // Each block of the lower triangle: the weighted sum of F⁻¹'s blocks between the two points'
  // nodes, in their bases, less what the constraints hold.
  for (std::size_t p = 0; p < np; ++p)
    for (std::size_t q = 0; q <= p; ++q) {
      Mat3 M = Mat3::Zero();
      for (int t = 0; t < 3; ++t) {
        if (!point_columns[q][t]) continue;
        for (int r = 0; r < 3; ++r)
          if (point_columns[p][r]) M += (points[p].weights[r] * points[q].weights[t]) * inverse_block(point_columns[q][t], points[p].nodes[r]);
      }
      Mat3 Wpq = point_basis[p] * M * point_basis[q].transpose();
      if (p == q) Wpq = 0.5 * (Wpq + Wpq.transpose()).eval();  // the computed inverse is symmetric up to round-off only
      if (m > 0) Wpq.noalias() -= B.middleCols<3>(3 * static_cast<Index>(p)).transpose() * B.middleCols<3>(3 * static_cast<Index>(q));
      Eigen::Map<Eigen::Matrix3f>(W + PackedCompliance::block(p, q)) = Wpq.cast<float>();
    }
  return true;
}

}  // namespace toonfem::detail
