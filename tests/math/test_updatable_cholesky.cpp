// The Delassus factor of the contact rows (src/math/updatable_cholesky.hpp): rows removed anywhere
// and appended at the end, against a factorisation of the matrix it stands for.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <random>
#include <vector>

#include "math/updatable_cholesky.hpp"

namespace toonfem {
namespace {

TEST(UpdatableCholesky, RemovedAndAppendedRowsSolveAsTheMatrixFactoredAfresh) {
  // A symmetric positive definite "universe" of 60 rows; the factor holds a changing subset of
  // them in its own order, as a body's contact rows come and go over a step's passes.
  std::mt19937 rng(3);
  const int universe = 60;
  const Eigen::MatrixXd A = Eigen::MatrixXd::Random(universe, universe + 10);
  const Eigen::MatrixXd S = A * A.transpose() / universe + 0.05 * Eigen::MatrixXd::Identity(universe, universe);
  std::vector<int> held(20);
  for (int i = 0; i < 20; ++i) held[i] = 3 * i;
  detail::UpdatableCholesky L;
  ASSERT_TRUE(L.factor(20, [&](int i, int j) { return S(held[i], held[j]); }));
  std::uniform_int_distribution<int> coin(0, 2);
  for (int change = 0; change < 200; ++change) {
    const int size = static_cast<int>(held.size());
    if ((coin(rng) == 0 && size > 1) || size > 40) {
      const int q = std::uniform_int_distribution<int>(0, size - 1)(rng);
      L.remove(q);
      held.erase(held.begin() + q);
    } else {
      int r = 0;
      do r = std::uniform_int_distribution<int>(0, universe - 1)(rng);
      while (std::find(held.begin(), held.end(), r) != held.end());
      std::vector<Real> d(held.size());
      for (std::size_t q = 0; q < held.size(); ++q) d[q] = S(r, held[q]);
      ASSERT_TRUE(L.append(d.data(), S(r, r)));
      held.push_back(r);
    }
    ASSERT_EQ(L.size(), static_cast<int>(held.size()));
    const int m = L.size();
    Eigen::MatrixXd D(m, m);
    for (int i = 0; i < m; ++i)
      for (int j = 0; j < m; ++j) D(i, j) = S(held[i], held[j]);
    const Eigen::VectorXd b = Eigen::VectorXd::Random(m);
    Eigen::VectorXd x = b;
    L.solve(x.data());
    const Eigen::VectorXd ref = D.llt().solve(b);
    ASSERT_LT((x - ref).norm(), 1e-10 * ref.norm()) << "change " << change << ", " << m << " rows";
  }
  // A row that would make it indefinite is refused and the factor kept.
  const int m = L.size();
  std::vector<Real> d(m);
  for (int q = 0; q < m; ++q) d[q] = S(held[0], held[q]);  // a copy of the first row: singular
  EXPECT_FALSE(L.append(d.data(), S(held[0], held[0])));
  EXPECT_EQ(L.size(), m);
}

}  // namespace
}  // namespace toonfem
