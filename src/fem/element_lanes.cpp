#include "fem/element_lanes.hpp"

namespace toonfem::detail {

ElementLanes ElementLanes::build(const std::vector<Tet>& tets, const std::vector<Mat3>& Dm_inv, const std::vector<Real>& volume,
                                 Index num_nodes) {
  ElementLanes L;
  L.num_tets = static_cast<Index>(tets.size());
  L.num_blocks = (L.num_tets + kLanes - 1) / kLanes;
  L.nodes.resize(static_cast<std::size_t>(4 * L.num_blocks) * kLanes);
  L.Dm_inv.assign(9 * static_cast<std::size_t>(L.num_blocks), Lane::Zero());
  L.volume.assign(L.num_blocks, Lane::Zero());
  for (Index b = 0; b < L.num_blocks; ++b)
    for (int l = 0; l < kLanes; ++l) {
      const Index e = std::min(L.tet(b, l), L.num_tets - 1);  // padding repeats the last tet, weight 0
      for (int a = 0; a < 4; ++a) L.nodes[(4 * b + a) * kLanes + l] = tets[e][a];
      for (int k = 0; k < 9; ++k) L.Dm_inv[9 * b + k][l] = Dm_inv[e](k / 3, k % 3);
      L.volume[b][l] = L.valid(b, l) ? volume[e] : 0.0;
    }
  // Node incidence: slots of real (not padding) lanes, in increasing slot order.
  L.incidence_ptr.assign(num_nodes + 1, 0);
  for (Index b = 0; b < L.num_blocks; ++b)
    for (int a = 0; a < 4; ++a)
      for (int l = 0; l < kLanes; ++l)
        if (L.valid(b, l)) ++L.incidence_ptr[L.nodes[(4 * b + a) * kLanes + l] + 1];
  for (Index i = 0; i < num_nodes; ++i) L.incidence_ptr[i + 1] += L.incidence_ptr[i];
  L.incidence.resize(L.incidence_ptr[num_nodes]);
  std::vector<Index> fill(L.incidence_ptr.begin(), L.incidence_ptr.end() - 1);
  for (Index b = 0; b < L.num_blocks; ++b)
    for (int a = 0; a < 4; ++a)
      for (int l = 0; l < kLanes; ++l)
        if (L.valid(b, l)) L.incidence[fill[L.nodes[(4 * b + a) * kLanes + l]]++] = (4 * b + a) * kLanes + l;
  return L;
}

}  // namespace toonfem::detail
