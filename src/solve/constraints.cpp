#include "toonfem/solve/constraints.hpp"

#include <algorithm>

namespace toonfem {

bool VelocityConstraints::any_fixed() const {
  return std::find(fixed_nodes.begin(), fixed_nodes.end(), 1) != fixed_nodes.end();
}

void VelocityConstraints::project(VecX& v) const {
  for (std::size_t i = 0; i < fixed_nodes.size(); ++i)
    if (fixed_nodes[i]) node(v, static_cast<Index>(i)).setZero();
  for (const NormalConstraint& c : normals) {
    auto vi = node(v, c.node);
    vi -= c.normal * c.normal.dot(vi);
  }
}

void VelocityConstraints::impose(VecX& v) const {
  project(v);
  for (const NormalConstraint& c : normals)
    if (fixed_nodes.empty() || !fixed_nodes[c.node]) node(v, c.node) += c.velocity * c.normal;
}

}  // namespace toonfem
