// Per-step buffers (src/math/storage.hpp): geometric room, and the per-thread call scratch that
// replaced per-body scratch members.
#include <gtest/gtest.h>

#include <thread>

#include "math/storage.hpp"
#include "toonfem/math/types.hpp"

namespace toonfem {
namespace {

struct Buffers {
  VecX v;
};

TEST(Storage, ThreadScratchIsOneObjectPerThreadAndSizeThatKeepsItsStorage) {
  VecX& a = detail::thread_scratch<Buffers>(12).v;
  a.setConstant(12, 1.0);
  const Real* storage = a.data();
  // Another size is another object: a body of another size stepped on this thread leaves a's
  // storage alone (no reallocation back and forth).
  VecX& b = detail::thread_scratch<Buffers>(30).v;
  EXPECT_NE(&a, &b);
  b.setZero(30);
  VecX& again = detail::thread_scratch<Buffers>(12).v;
  EXPECT_EQ(&again, &a);
  EXPECT_EQ(again.data(), storage);
  EXPECT_EQ(again.size(), 12);
  // Another thread has its own.
  VecX* other = nullptr;
  std::thread([&] { other = &detail::thread_scratch<Buffers>(12).v; }).join();
  EXPECT_NE(other, &a);
}

TEST(Storage, RoomGrowsGeometricallyAndAtLeastAFewCacheLines) {
  std::vector<double> v;
  detail::resize_with_room(v, 1);
  EXPECT_GE(v.capacity(), 32u);
  const std::size_t first = v.capacity();
  detail::resize_with_room(v, first + 1);
  EXPECT_GE(v.capacity(), 2 * first);
  EXPECT_EQ(v.size(), first + 1);
}

}  // namespace
}  // namespace toonfem
