#include "toonfem/solve/pcg.hpp"

#include <cmath>

namespace toonfem {

PcgReport pcg_solve(const LinearOperator& A, const LinearOperator& M_inv, const VecX& b_in, VecX& x,
                    const VelocityConstraints& c, const PcgSettings& s) {
  PcgReport report;
  const bool filtered = !c.empty();
  const auto filter = [&](VecX& v) { if (filtered) c.project(v); };
  if (filtered) c.impose(x);
  VecX r(b_in.size()), z(b_in.size()), p(b_in.size()), Ap(b_in.size());
  VecX b = b_in;
  filter(b);
  const Real b_norm = b.norm();
  A(x, Ap);
  r = b_in - Ap;
  filter(r);
  Real r_norm = r.norm();
  const Real scale = b_norm > 0 ? b_norm : 1.0;
  if (r_norm <= s.tolerance * scale) {
    report.relative_residual = r_norm / scale;
    report.converged = true;
    return report;
  }
  M_inv(r, z);
  filter(z);
  p = z;
  Real rz = r.dot(z);
  for (int it = 1; it <= s.max_iterations; ++it) {
    A(p, Ap);
    filter(Ap);
    const Real pAp = p.dot(Ap);
    if (!(pAp > 0)) break;  // not SPD along p (or NaN): stop with what we have
    const Real alpha = rz / pAp;
    x.noalias() += alpha * p;
    r.noalias() -= alpha * Ap;
    r_norm = r.norm();
    report.iterations = it;
    if (r_norm <= s.tolerance * scale) {
      report.converged = true;
      break;
    }
    M_inv(r, z);
    filter(z);
    const Real rz_new = r.dot(z);
    p = z + (rz_new / rz) * p;
    rz = rz_new;
  }
  report.relative_residual = r_norm / scale;
  return report;
}

}  // namespace toonfem
