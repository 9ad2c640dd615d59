// Disjoint sets over 0 … n−1 (union–find with path halving): the islands of bodies that contacts,
// or pairs that can meet, join. Kept between uses for its storage (reset() allocates only to grow).
#pragma once

#include <numeric>
#include <vector>

#include "toonfem/math/types.hpp"

namespace toonfem {

class DisjointSets {
 public:
  /// n singletons.
  void reset(Index n) {
    parent_.resize(static_cast<std::size_t>(n));
    std::iota(parent_.begin(), parent_.end(), Index{0});
  }
  /// The root of i's set.
  Index find(Index i) {
    while (parent_[i] != i) i = parent_[i] = parent_[parent_[i]];
    return i;
  }
  /// Joins the sets of a and b under b's root, which it returns.
  Index join(Index a, Index b) {
    const Index ra = find(a), rb = find(b);
    parent_[ra] = rb;
    return rb;
  }

 private:
  std::vector<Index> parent_;
};

}  // namespace toonfem
