// The element lanes' gathers and corner stores (vectorised with AVX-512 where the build has it)
// against plain loops over the tets.
#include <gtest/gtest.h>

#include <random>

#include "fem/element_lanes.hpp"
#include "toonfem/fem/rest_model.hpp"
#include "toonfem/mesh/primitives.hpp"

namespace toonfem {
namespace {

using detail::ElementLanes;
using detail::kLanes;
using detail::Lane;

/// A box whose tets are shuffled (the lanes then gather from scattered nodes) and whose count is
/// not a multiple of kLanes (the last block is padded).
std::shared_ptr<const RestModel> shuffled_box() {
  TetMesh mesh = make_box_mesh_cells(Vec3(1, 0.5, 0.3), {5, 3, 2}).value();
  std::mt19937 rng(7);
  std::shuffle(mesh.tets.begin(), mesh.tets.end(), rng);
  mesh.tets.pop_back();
  return RestModel::create(std::move(mesh), Material{1e5, 0.3, 1000, 0, 0}).value();
}

TEST(ElementLanes, CornerGatherReadsEachLanesNodes) {
  const auto rest = shuffled_box();
  const ElementLanes& L = *rest->lanes;
  ASSERT_NE(rest->num_tets() % kLanes, 0);
  std::mt19937 rng(3);
  std::uniform_real_distribution<Real> u(-1, 1);
  VecX x(3 * rest->num_nodes());
  for (Index i = 0; i < x.size(); ++i) x[i] = u(rng);
  for (Index b = 0; b < L.num_blocks; ++b) {
    detail::Vec3L P[4];
    detail::gather_corners(L, b, x.data(), P);
    for (int l = 0; l < kLanes; ++l) {
      const Tet& t = rest->mesh.tets[std::min(L.tet(b, l), L.num_tets - 1)];
      for (int a = 0; a < 4; ++a)
        for (int c = 0; c < 3; ++c) ASSERT_EQ(P[a][c][l], x[3 * t[a] + c]) << "block " << b << " lane " << l;
    }
  }
}

template <int width>
void expect_node_sums_of_corner_values(const RestModel& rest) {
  const ElementLanes& L = *rest.lanes;
  // Corner a of tet e holds the values (e + 1)(a + 1) + k / 8 (exact in floating point).
  std::vector<Real> corners(static_cast<std::size_t>(4 * width * kLanes) * L.num_blocks, -1.0);
  for (Index b = 0; b < L.num_blocks; ++b)
    for (int a = 0; a < 4; ++a) {
      Lane v[width];
      for (int k = 0; k < width; ++k)
        for (int l = 0; l < kLanes; ++l) v[k][l] = (L.tet(b, l) + 1.0) * (a + 1) + k / 8.0;
      detail::store_corner(b, a, v, width, corners.data());
    }
  std::vector<Real> sums(static_cast<std::size_t>(width) * rest.num_nodes());
  detail::gather_corner_values<width>(L, corners.data(), 0, rest.num_nodes(), sums.data(), false);
  std::vector<Real> expected(sums.size(), 0.0);
  for (Index e = 0; e < rest.num_tets(); ++e)
    for (int a = 0; a < 4; ++a)
      for (int k = 0; k < width; ++k) expected[width * rest.mesh.tets[e][a] + k] += (e + 1.0) * (a + 1) + k / 8.0;
  for (std::size_t i = 0; i < sums.size(); ++i) ASSERT_EQ(sums[i], expected[i]) << "value " << i << " of width " << width;
}

TEST(ElementLanes, NodeGathersSumTheirElementsCornerValuesWithoutPadding) {
  const auto rest = shuffled_box();
  expect_node_sums_of_corner_values<3>(*rest);
  expect_node_sums_of_corner_values<6>(*rest);
  expect_node_sums_of_corner_values<9>(*rest);
}

}  // namespace
}  // namespace toonfem
