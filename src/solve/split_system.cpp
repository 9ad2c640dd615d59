#include "solve/split_system.hpp"

#include "toonfem/parallel/executor.hpp"

namespace toonfem::detail {
namespace {

constexpr Index kBlockGrain = 32;
constexpr Index kNodeGrain = 1024;

/// T = I + ε (Voigt, engineering shears) of the lanes of block b.
Mat3L control_target(const std::vector<Vec6>& control, const ElementLanes& L, Index b, Lane& trace) {
  Mat3L T;
  const bool uniform = control.size() == 1;
  for (int l = 0; l < kLanes; ++l) {
    const Vec6& e = control[uniform ? 0 : std::min(L.tet(b, l), L.num_tets - 1)];
    T(0, 0)[l] = 1 + e[0];
    T(1, 1)[l] = 1 + e[1];
    T(2, 2)[l] = 1 + e[2];
    T(0, 1)[l] = T(1, 0)[l] = 0.5 * e[3];
    T(1, 2)[l] = T(2, 1)[l] = 0.5 * e[4];
    T(2, 0)[l] = T(0, 2)[l] = 0.5 * e[5];
    trace[l] = e[0] + e[1] + e[2];
  }
  return T;
}

}  // namespace

SplitSystem::SplitSystem(const RestModel& rest)
    : rest_(rest), lanes_(*rest.lanes), q_(lanes_.num_blocks), R_(lanes_.num_blocks), Fn_(lanes_.num_blocks) {
  reset_lane_rotations(q_, R_, Mat3::Identity());
}

Result<bool> SplitSystem::prepare(Real h, const std::vector<char>& fixed_nodes, const FactorOptions& options) {
  const Material& mat = rest_.material;
  w_ = 2 * rest_.mu + 3 * rest_.lambda;  // the least weight that majorises the co-rotated stiffness (less explodes)
  h_ = h;
  beta_ = mat.stiffness_damping;
  auto changed = hold_factor(rest_, FactorKey::System::laplacian, 1 + h * mat.mass_damping, (h * h + h * mat.stiffness_damping) * w_,
                             fixed_nodes, options, factor_, key_);
  if (!changed || !*changed) return changed;
  fixed_ = fixed_nodes;
  free_ = key_.pinned.empty();
  contacts_.reset();
  return true;
}

void SplitSystem::begin_step(const VecX& x, const VecX& v, const std::vector<Vec6>* control) {
  (void)v;
  xn_ = x;
  control_ = (control && !control->empty()) ? control : nullptr;
  for_chunks(ex_, lanes_.num_blocks, kBlockGrain, [&](Index begin, Index end, Index) {
    Vec3L P[4];
    for (Index b = begin; b < end; ++b) {
      gather_corners(lanes_, b, x.data(), P);
      Fn_[b] = deformation_gradient(lanes_, b, P);
    }
  });
}

void SplitSystem::local_step(const VecX& v, VecX& f, const RotationExtraction& s) {
  xk_.resize(xn_.size());
  for_chunks(ex_, rest_.num_nodes(), kNodeGrain, [&](Index begin, Index end, Index) {
    xk_.segment(3 * begin, 3 * (end - begin)) = xn_.segment(3 * begin, 3 * (end - begin)) + h_ * v.segment(3 * begin, 3 * (end - begin));
  });
  corners_.resize(static_cast<std::size_t>(12 * kLanes) * lanes_.num_blocks);
  inverted_.resize(lanes_.num_blocks);
  const Real mu = rest_.mu, lambda = rest_.lambda, w = w_, beta = beta_;
  for_chunks(ex_, lanes_.num_blocks, kBlockGrain, [&](Index begin, Index end, Index) {
    Vec3L P[4];
    for (Index b = begin; b < end; ++b) {
      gather_corners(lanes_, b, xk_.data(), P);
      const Mat3L F = deformation_gradient(lanes_, b, P);
      inverted_[b] = static_cast<Index>(((determinant(F) < 0) && (lanes_.volume[b] > 0)).count());
      Lane trace_c = Lane::Zero();
      Mat3L T;
      if (control_) T = control_target(*control_, lanes_, b, trace_c);
      // Local step: R = polar(F T), warm-started from the last pass.
      extract_rotation(control_ ? times(F, T) : F, q_[b], s.max_iterations, s.tolerance);
      const Mat3L R = rotation_matrix(q_[b]);
      R_[b] = R;
      const Mat3L RT = control_ ? times(R, T) : R;
      const Mat3L H = transpose_times(R, F);
      const Lane C = H(0, 0) + H(1, 1) + H(2, 2) - 3.0 - trace_c;  // volume constraint tr(RᵀF) − 3 − tr ε_c
      Mat3L Z;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) {
          // Ŷ = 2μ R T + 3λ (F − R C/3): the two projections' targets, less the constant part w Fₙ
          // that A's w L applies to xₙ.
          const Lane Y = 2 * mu * RT(r, c) + 3 * lambda * (F(r, c) - R(r, c) * C * (1.0 / 3.0));
          Z(r, c) = Y - w * Fn_[b](r, c);
        }
      if (beta != 0) {  // Ŷ′: the same for the velocity gradient, spin removed (no stiffness damping: none)
        gather_corners(lanes_, b, v.data(), P);
        const Mat3L Fd = deformation_gradient(lanes_, b, P);
        const Mat3L Hd = transpose_times(R, Fd);
        const Lane Cd = Hd(0, 0) + Hd(1, 1) + Hd(2, 2);
        for (int r = 0; r < 3; ++r)
          for (int c = 0; c < 3; ++c) {
            Lane RW = Lane::Zero();  // R skew(Rᵀ Ḟ)
            for (int k = 0; k < 3; ++k) RW += R(r, k) * (0.5 * (Hd(k, c) - Hd(c, k)));
            const Lane Yd = 2 * mu * RW + 3 * lambda * (Fd(r, c) - R(r, c) * Cd * (1.0 / 3.0));
            Z(r, c) += beta * Yd;
          }
      }
      write_corner_forces(lanes_, b, Z, 1.0, corners_.data());
    }
  });
  f.resize(xn_.size());
  for_chunks(ex_, rest_.num_nodes(), kNodeGrain,
             [&](Index begin, Index end, Index) { gather_corner_values(lanes_, corners_.data(), begin, end, f.data(), false); });
}

bool SplitSystem::global_step(const VecX& rhs, const VelocityConstraints& c, VecX& v, std::vector<Real>* impulses, SolveScope scope) {
  if (!c.normals.empty()) {
    const bool rows_only = scope == SolveScope::constrained_nodes && v.size() == rhs.size();
    contacts_.solve(*factor_, Mat3::Identity(), rhs, c, v, impulses, work_, rows_only);
    return rows_only;
  }
  if (impulses) impulses->clear();
  if (c.any_fixed()) {
    VecX b = rhs;
    for (std::size_t i = 0; i < c.fixed_nodes.size(); ++i)
      if (c.fixed_nodes[i]) node(b, static_cast<Index>(i)).setZero();
    factor_->solve(b, v, work_);
  } else {
    factor_->solve(rhs, v, work_);
  }
  return false;
}

void SplitSystem::apply(const VecX& in, VecX& out) const {
  const SparseMatrix& L = rest_.shared->laplacian(rest_);
  const Eigen::Map<const Eigen::Matrix<Real, 3, Eigen::Dynamic>> X(in.data(), 3, rest_.num_nodes());
  out.resize(in.size());
  Eigen::Map<Eigen::Matrix<Real, 3, Eigen::Dynamic>> Y(out.data(), 3, rest_.num_nodes());
  LX_.resize(rest_.num_nodes(), 3);
  LX_.noalias() = L * X.transpose();  // into kept storage: the product's temporary allocated per call
  Y = key_.stiffness_scale * LX_.transpose();
  for (Index i = 0; i < rest_.num_nodes(); ++i) Y.col(i) += key_.mass_scale * rest_.mass[i] * X.col(i);
}

Mat3 SplitSystem::rotation(Index e) const { return lane_matrix(R_, e); }

void SplitSystem::reset_rotations(const Mat3& R) { reset_lane_rotations(q_, R_, R); }

}  // namespace toonfem::detail
