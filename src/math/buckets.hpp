// Grouping items by a small integer key in linear time (a stable counting sort), for the
// per-step lists the contact code groups by body, by root or by slab.
#pragma once

#include <vector>

#include "toonfem/math/types.hpp"

namespace toonfem::detail {

/// The items 0 … n−1 grouped by key(i) ∈ [0, keys), each group in item order: key k's items are
/// order[starts[k]] … order[starts[k + 1] − 1] (starts has keys + 1 entries). Both vectors'
/// storage is reused.
template <class Key>
void group_by_key(Index n, Index keys, const Key& key, std::vector<Index>& starts, std::vector<Index>& order) {
  starts.assign(static_cast<std::size_t>(keys) + 1, 0);
  for (Index i = 0; i < n; ++i) ++starts[key(i) + 1];
  for (Index k = 0; k < keys; ++k) starts[k + 1] += starts[k];
  order.resize(static_cast<std::size_t>(n));
  for (Index i = 0; i < n; ++i) order[starts[key(i)]++] = i;  // starts[k] ends at key k + 1's start
  for (Index k = keys; k > 0; --k) starts[k] = starts[k - 1];
  starts[0] = 0;
}

}  // namespace toonfem::detail
