#include "toonfem/solve/pcg.hpp"

#include <cmath>

namespace toonfem {
namespace {
void filter(VecX& v, const std::vector<char>& fixed) {
  if (fixed.empty()) return;
  for (Eigen::Index i = 0; i < v.size(); ++i)
    if (fixed[i]) v[i] = 0;
}
}  // namespace

PcgReport pcg_solve(const LinearOperator& A, const LinearOperator& M_inv, const VecX& b_in, VecX& x,
                    const std::vector<char>& fixed, const PcgSettings& s) {
  PcgReport report;
  VecX b = b_in;
  filter(b, fixed);
  filter(x, fixed);
  const Real b_norm = b.norm();
  if (b_norm == 0) {
    x.setZero();
    report.converged = true;
    return report;
  }
  VecX r(b.size()), z(b.size()), p(b.size()), Ap(b.size());
  A(x, Ap);
  r = b - Ap;
  filter(r, fixed);
  Real r_norm = r.norm();
  if (r_norm <= s.tolerance * b_norm) {
    report.relative_residual = r_norm / b_norm;
    report.converged = true;
    return report;
  }
  M_inv(r, z);
  filter(z, fixed);
  p = z;
  Real rz = r.dot(z);
  for (int it = 1; it <= s.max_iterations; ++it) {
    A(p, Ap);
    filter(Ap, fixed);
    const Real pAp = p.dot(Ap);
    if (!(pAp > 0)) break;  // not SPD along p (or NaN): stop with what we have
    const Real alpha = rz / pAp;
    x.noalias() += alpha * p;
    r.noalias() -= alpha * Ap;
    r_norm = r.norm();
    report.iterations = it;
    if (r_norm <= s.tolerance * b_norm) {
      report.converged = true;
      break;
    }
    M_inv(r, z);
    filter(z, fixed);
    const Real rz_new = r.dot(z);
    p = z + (rz_new / rz) * p;
    rz = rz_new;
  }
  report.relative_residual = r_norm / b_norm;
  return report;
}

}  // namespace toonfem
