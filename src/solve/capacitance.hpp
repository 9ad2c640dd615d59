// Contact constraints on a prefactored system, exactly, without giving up the factorisation
// (the capacitance-matrix, or Schur-complement, method). Solve
//
//     G v = b + Cᵀλ,   C v = c        (C: one row nᵢᵀ at node i per normal-velocity constraint)
//
// as v₀ = G⁻¹ b, then the small dense system D λ = c − C v₀ with the Delassus matrix D = C G⁻¹ Cᵀ,
// then v = G⁻¹ (b + Cᵀλ): two solves with the factor and one m×m Cholesky for m constraints.
// G⁻¹ = Q F⁻¹ Qᵀ with F the factored matrix and Q a rotation (Rg for GRS; the identity for the
// split solver, whose F = S ⊗ I₃ commutes with any rotation). D needs the blocks of F⁻¹ between
// constrained nodes; each node's column block F⁻¹ Eᵢ (three solves for a block factor, one for a
// scalar one) is computed when the node first enters the contact set and kept while it stays, so
// a resting contact costs two solves per step and only arriving nodes cost more. A small factor
// keeps these column blocks itself (NodeCholesky::inverse_column), computed once for every body
// that shares it: a pile of 1000 balls of one rest model then holds one set, not 1000 caches
// (6.7 KB per ball in a 200-ball pile after a second, growing in steps of 2x to 74 KB at 32 nodes).
#pragma once

#include <Eigen/Cholesky>
#include <span>
#include <unordered_map>
#include <vector>

#include "math/updatable_cholesky.hpp"
#include "solve/node_cholesky.hpp"
#include "toonfem/solve/constraints.hpp"

namespace toonfem::detail {

class CapacitanceSolver {
 public:
  /// v = Q F⁻¹ Qᵀ (b + Cᵀλ) with n·v = target at each constraint; λ (N·s, > 0 pushes) per
  /// constraint in `impulses`. Pinned nodes (fixed) are zeroed in the right-hand side. rows_only:
  /// v is found at the constrained nodes only, from the inverse's blocks between them (no solve
  /// with the factor), its other entries left as they were (a v of b's size with m > 0 rows;
  /// otherwise the whole v).
  void solve(const NodeCholesky& F, const Mat3& Q, const VecX& b, const VelocityConstraints& c, VecX& v,
             std::vector<Real>* impulses, NodeCholesky::Workspace& w, bool rows_only = false);
  /// The same with one rotation per node: G⁻¹ = Q F⁻¹ Qᵀ, Q block-diagonal (Q[i] at node i).
  void solve(const NodeCholesky& F, const std::vector<Mat3>& Q, const VecX& b, const VelocityConstraints& c, VecX& v,
             std::vector<Real>* impulses, NodeCholesky::Workspace& w);
  /// The compliance at contact points (three rows each, see ContactPoint) under the constraints c
  /// of the last solve: W (3P × 3P, symmetric, packed as PackedCompliance says; found in double,
  /// stored rounded) with W_kl the change of row k's velocity per unit impulse along row l,
  /// v = Q F⁻¹ Qᵀ (b + Cᵀλ) with C v = c held. Needs a factor that keeps its inverse columns, the
  /// last solve's factor and rotation, and the Delassus factor of c's rows at hand (the last solve
  /// with rows left it); false otherwise, W untouched.
  bool compliance(const NodeCholesky& F, const Mat3& Q, const VelocityConstraints& c, std::span<const ContactPoint> points, float* W,
                  NodeCholesky::Workspace& w);
  /// Forgets the cached blocks (the factor changed).
  void reset();
  int columns_computed() const { return computed_; }  ///< F⁻¹ columns computed so far (for tests)
  long factor_solves() const { return factor_solves_; }  ///< solves with the factor so far, columns' included (for tests)

 private:
  /// The slot of node k in the cached Delassus blocks, computing F⁻¹'s column block at k if new.
  int slot(const NodeCholesky& F, Index k, NodeCholesky::Workspace& w);
  void add_pending(Index i, const Vec3& db);
  /// The body of both solves: rotate(i, u, transposed) applies node i's rotation. reuse: b, F and
  /// the rotation are the last call's (v₀ stands); partial: F and the rotation are.
  template <class Rotate>
  void solve_rotated(const NodeCholesky& F, const Rotate& rotate, bool reuse, bool partial, bool rows_only, const VecX& b, const VelocityConstraints& c,
                     VecX& v, std::vector<Real>* impulses, NodeCholesky::Workspace& w);
  void grow(int capacity);
  Real* block(int s, int t) { return &Z_[(static_cast<std::size_t>(s) * capacity_ + t) * width_]; }

  int width_ = 0;                      ///< 9 (block factor) or 1 (scalar)
  int capacity_ = 0;
  std::vector<Index> node_of_slot_;    ///< −1: free
  std::vector<long> last_used_;
  std::unordered_map<Index, int> slot_of_;
  std::vector<Real> Z_;                ///< F⁻¹ blocks between cached nodes, capacity² × width
  long calls_ = 0;
  int computed_ = 0;
  long factor_solves_ = 0;
  VecX b_body_, v0_, b_last_;
  /// Changes of the (rotated) right-hand side at cached nodes that v₀ does not hold yet: v₀ is
  /// F⁻¹ (b_body_ − Σ Δb) at every node, and reads Σ (F⁻¹)ᵢₚ Δbₚ more at a cached node i.
  std::vector<std::pair<Index, Vec3>> pending_;
  /// A row of the Delassus factor: its node, its normal in the factor's frame, and where its
  /// inverse blocks are (the node's slot, or the shared factor's column block).
  struct Row {
    Index node;
    Vec3 normal;
    int slot;
    const Real* column;
  };
  std::vector<Row> rows_;       // the Delassus factor's rows, in its order
  std::vector<int> order_;      // per row of the last call: its row in rows_
  UpdatableCholesky delassus_;  // of D between rows_
  bool factored_ = false;       // delassus_ holds the factor of rows_' D
  int updates_ = 0;             // rows removed or appended since it was factored afresh
  Mat3 Q_last_ = Mat3::Zero();
  const NodeCholesky* factor_last_ = nullptr;
};

}  // namespace toonfem::detail
