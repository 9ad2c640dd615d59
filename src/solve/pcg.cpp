#include "toonfem/solve/pcg.hpp"

#include <cmath>
#include <vector>

#include "toonfem/parallel/executor.hpp"

namespace toonfem {
namespace {

/// Dot products and updates in fixed chunks of nodes: partial sums per chunk, added in chunk order.
/// The loops run over a chunk's unknowns as one contiguous range (3 per node), so they vectorise.
class ChunkedVectors {
 public:
  static constexpr Index kGrain = 2048;  // nodes per chunk
  ChunkedVectors(Index nodes, Executor* ex, std::vector<Real>& partial) : n_(nodes), ex_(nodes >= 4 * kGrain ? ex : nullptr), partial_(partial) {
    partial_.resize(chunk_count(nodes, kGrain));
  }

  template <class F>  // F(first unknown, count) -> Real contribution of the range
  Real sum(F&& term) {
    for_chunks(ex_, n_, kGrain, [&](Index begin, Index end, Index c) { partial_[c] = term(3 * begin, 3 * (end - begin)); });
    Real s = 0;
    for (Real p : partial_) s += p;
    return s;
  }
  template <class F>  // F(first unknown, count)
  void each(F&& f) {
    for_chunks(ex_, n_, kGrain, [&](Index begin, Index end, Index) { f(3 * begin, 3 * (end - begin)); });
  }

 private:
  Index n_;
  Executor* ex_;
  std::vector<Real>& partial_;
};

}  // namespace

PcgReport pcg_solve(const LinearOperator& A, const LinearOperator& M_inv, const VecX& b_in, VecX& x,
                    const VelocityConstraints& c, const VecX& inverse_mass, const PcgSettings& s, Executor* ex, const VecX* impulse_start) {
  PcgReport report;
  const Index n = static_cast<Index>(inverse_mass.size());
  // The work vectors stay with the calling thread (solves of different bodies run on different
  // threads; none nests): a solve allocates nothing once they have grown. They are named by
  // references, which the chunk loops' lambdas capture: a thread_local named inside a lambda that
  // a worker runs would be the worker's own.
  struct Work {
    std::vector<Real> partial;
    VecX r, z, p, Ap, w;  // w: the inverse mass per unknown
  };
  thread_local Work work;
  VecX &r = work.r, &z = work.z, &p = work.p, &Ap = work.Ap, &w = work.w;
  ChunkedVectors vec(n, ex, work.partial);
  const bool filtered = !c.empty();
  const auto filter = [&](VecX& v) { if (filtered) c.project(v); };
  if (filtered) c.impose(x);
  r.resize(b_in.size()), z.resize(b_in.size()), p.resize(b_in.size()), Ap.resize(b_in.size()), w.resize(b_in.size());
  vec.each([&](Index i, Index m) {
    for (Index k = i; k < i + m; ++k) w[k] = inverse_mass[k / 3];
  });
  const auto dot = [&](const VecX& a, const VecX& b) { return vec.sum([&](Index i, Index m) { return a.segment(i, m).dot(b.segment(i, m)); }); };
  // Σ vₖ²/mₖ over the unknowns [i, i + m).
  const auto weighted_squares = [&](const VecX& v, Index i, Index m) { return (v.segment(i, m).array().square() * w.segment(i, m).array()).sum(); };
  const auto mass_norm_inv = [&](const VecX& v) {  // ‖v‖_M⁻¹ = √(Σ vᵢ²/mᵢ)
    return std::sqrt(vec.sum([&](Index i, Index m) { return weighted_squares(v, i, m); }));
  };
  // The impulse the solve distributes: b − M x₀ (the step's forces times h, without the inertia
  // M v(n) a warm start carries), in the free directions, measured from the caller's warm start.
  const VecX& x_ref = impulse_start ? *impulse_start : x;
  vec.each([&](Index i, Index m) { r.segment(i, m) = b_in.segment(i, m).array() - x_ref.segment(i, m).array() / w.segment(i, m).array(); });
  filter(r);
  const Real impulse = mass_norm_inv(r);
  if (x.isZero(0)) Ap.setZero();  // a cold start (correction passes): A 0 = 0 without a product
  else A(x, Ap);
  vec.each([&](Index i, Index m) { r.segment(i, m) = b_in.segment(i, m) - Ap.segment(i, m); });
  filter(r);
  const Real total_mass = vec.sum([&](Index i, Index m) { return w.segment(i, m).cwiseInverse().sum() / 3; });
  const Real target = std::max(s.tolerance * impulse, s.absolute_tolerance * std::sqrt(total_mass));
  const Real r0 = mass_norm_inv(r);
  const auto finish = [&](Real r_norm, bool converged) {
    report.relative_residual = impulse > 0 ? r_norm / impulse : 0;
    report.velocity_residual = r_norm / std::sqrt(total_mass);
    report.converged = converged;
    return report;
  };
  if (!std::isfinite(r0)) return finish(r0, false);
  if (r0 <= target) return finish(r0, true);
  M_inv(r, z);
  filter(z);
  Real rz = dot(r, z);
  p = z;
  Real r_norm = r0;
  for (int it = 1; it <= s.max_iterations; ++it) {
    A(p, Ap);
    filter(Ap);
    const Real pAp = dot(p, Ap);
    if (!(pAp > 0)) break;  // not SPD along p (or NaN): stop with what we have
    const Real alpha = rz / pAp;
    r_norm = std::sqrt(vec.sum([&](Index i, Index m) {  // the update and ‖r‖_M⁻¹ in one pass
      x.segment(i, m) += alpha * p.segment(i, m);
      r.segment(i, m) -= alpha * Ap.segment(i, m);
      return weighted_squares(r, i, m);
    }));
    report.iterations = it;
    if (r_norm <= target) return finish(r_norm, true);
    if (it == s.max_iterations) break;  // the next direction would not be used
    M_inv(r, z);
    filter(z);
    const Real rz_new = dot(r, z);
    const Real beta = rz_new / rz;
    vec.each([&](Index i, Index m) { p.segment(i, m) = z.segment(i, m) + beta * p.segment(i, m); });
    rz = rz_new;
  }
  return finish(r_norm, false);
}

}  // namespace toonfem
