// A pile's step allocates (almost) nothing once the world has warmed up (issue 10: no allocation per step in the
// hot path; a game that steps the world every frame gets no allocator jitter or lock contention
// from it). This executable counts every heap allocation of the process by interposing malloc and
// its relatives over glibc's (operator new and Eigen's allocations go through them), so it is
// its own binary, and not built with the sanitizers (which interpose the same functions).
#include <atomic>
#include <cstddef>
#include <cstdlib>
#include <gtest/gtest.h>

#include "test_util.hpp"
#include "toonfem/parallel/executor.hpp"

extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
void __libc_free(void*);
}

namespace {
std::atomic<long> g_allocations{0};
}

extern "C" {
void* malloc(std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_malloc(n);
}
void* calloc(std::size_t n, std::size_t size) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_calloc(n, size);
}
void* realloc(void* p, std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_realloc(p, n);
}
void* memalign(std::size_t alignment, std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_memalign(alignment, n);
}
void* aligned_alloc(std::size_t alignment, std::size_t n) { return memalign(alignment, n); }
int posix_memalign(void** out, std::size_t alignment, std::size_t n) {
  void* p = memalign(alignment, n);
  if (!p) return 12;  // ENOMEM
  *out = p;
  return 0;
}
void free(void* p) { __libc_free(p); }
}

namespace toonfem {
namespace {

struct PileCase {
  SolverKind solver;
  int threads;
};

std::string name_of(const testing::TestParamInfo<PileCase>& info) {
  return std::string(to_string(info.param.solver)) + "_" + std::to_string(info.param.threads) + "_threads";
}

class AllocationFree : public testing::TestWithParam<PileCase> {};

// Twelve soft balls dropped into a box onto the ground, with friction: obstacle contacts (resting,
// sliding, sticking), body–body contacts with their rounds, the narrow phase, events. After 1.5 s
// they are piled and still jostling; the next second of steps must barely touch the heap.
TEST_P(AllocationFree, APileStepsWithoutAllocating) {
  const PileCase p = GetParam();
  WorldSettings settings;
  settings.sleep.enabled = false;  // the jostling pile's steps (a sleeping one is tested in test_sleep.cpp)
  World world(settings, make_thread_pool_executor(p.threads));
  world.add_plane(GroundPlane{});  // μ = 0.5
  const Real half = 0.36;
  test::add_box_walls(world, half);
  const Real r = 0.15;
  Material m;
  m.young_modulus = 1e5;
  const auto ball = test::sphere_model(r, 107, m);
  for (int k = 0; k < 12; ++k) {
    const int layer = k / 4, i = (k / 2) % 2, j = k % 2;
    Body& b = world.add_body("ball" + std::to_string(k), ball, SolverSettings{p.solver});
    b.place(Mat3::Identity(), Vec3(-0.17 + 0.34 * i + 0.03 * layer, 0.2 + 0.4 * layer, -0.17 + 0.34 * j));
    b.set_rigid_velocity(Vec3(0.5 * (i - 0.5), -1, 0), Vec3::Zero());
  }
  for (int n = 0; n < 90; ++n) ASSERT_FALSE(world.step().failed());
  long most = 0, allocating_steps = 0, body_contacts = 0, ground_contacts = 0;
  for (int n = 0; n < 60; ++n) {
    const long before = g_allocations.load();
    const StepStatus s = world.step();
    const long made = g_allocations.load() - before;
    most = std::max(most, made);
    allocating_steps += made > 0;
    ASSERT_FALSE(s.failed()) << s.message;
    for (const ContactEvent& ev : world.contacts())
      if (ev.stage != ContactStage::end) ++(ev.other_body >= 0 ? body_contacts : ground_contacts);
  }
  // The case is a pile, not balls in flight: contacts between balls and with the ground and walls.
  EXPECT_GT(body_contacts, 60 * 12);
  EXPECT_GT(ground_contacts, 60 * 4);
  // Storage only grows, by doubling, when a step meets more contacts than any before it: a few
  // steps of the jostling pile still do (element: 1–3 allocations each in 5 of 60 steps; global:
  // 1 in 2 steps; hybrid: none; split: 1–7 in 6 steps), none allocates per body or per contact
  // (before: about 2000 allocations per step in a 40-ball pile with global; here 500 per step with
  // hybrid, 100 with split, and element 1–6 in 22 steps while its contacts' stages took map nodes).
  EXPECT_LE(most, 8) << "heap allocations in one step";
  EXPECT_LE(allocating_steps, 15) << "of 60 steps allocated";
}

INSTANTIATE_TEST_SUITE_P(Pile, AllocationFree,
                         testing::Values(PileCase{SolverKind::element, 1}, PileCase{SolverKind::element, 2},
                                         PileCase{SolverKind::global, 1}, PileCase{SolverKind::global, 2},
                                         PileCase{SolverKind::hybrid, 1}, PileCase{SolverKind::hybrid, 2},
                                         PileCase{SolverKind::split, 1}, PileCase{SolverKind::split, 2}),
                         name_of);

// A sleeping pile's steps allocate nothing (the sleepers' checks compare in place), and waking it
// and letting it fall asleep again reuses the storage of the first time.
TEST(AllocationFreeSleep, ASleepingPileAndItsWakingAllocateNothing) {
  World world(WorldSettings{}, make_thread_pool_executor(2));
  world.add_plane(GroundPlane{});
  Obstacle wall;  // an obstacle besides the ground: its key is compared every step
  wall.shape = BoxShape{Vec3(0.05, 0.5, 0.5)};
  wall.pose.position = Vec3(-0.5, 0.5, 0);
  world.add_obstacle(wall);
  Material m;
  m.young_modulus = 1e5;
  const auto ball = test::sphere_model(0.15, 107, m);
  for (int k = 0; k < 4; ++k) world.add_body("ball" + std::to_string(k), ball).place(Mat3::Identity(), Vec3(0.31 * k - 0.3, 0.16, 0));
  const auto until_asleep = [&] {
    for (int n = 0; n < 600 && world.num_asleep() < world.num_bodies(); ++n) ASSERT_FALSE(world.step().failed());
    ASSERT_EQ(world.num_asleep(), world.num_bodies());
  };
  until_asleep();
  world.body(0).set_rigid_velocity(Vec3(0, 0.5, 0), Vec3::Zero());  // wakes the row: once, to warm its storage
  ASSERT_FALSE(world.step().failed());
  ASSERT_LT(world.num_asleep(), world.num_bodies());
  until_asleep();
  long before = g_allocations.load();
  for (int n = 0; n < 60; ++n) ASSERT_FALSE(world.step().failed());
  EXPECT_EQ(g_allocations.load() - before, 0) << "allocations in 60 steps of a sleeping pile";
  world.body(0).set_rigid_velocity(Vec3(0, 0.5, 0), Vec3::Zero());
  for (int n = 0; n < 3; ++n) ASSERT_FALSE(world.step().failed());
  ASSERT_LT(world.num_asleep(), world.num_bodies());
  before = g_allocations.load();
  until_asleep();
  EXPECT_LE(g_allocations.load() - before, 8) << "allocations while the woken pile settled and fell asleep again";
}

// The counter sees allocations at all (a test that cannot fail proves nothing).
TEST(AllocationCounter, CountsAVectorsAllocation) {
  const long before = g_allocations.load();
  auto* v = new std::vector<double>(100);
  EXPECT_GT(g_allocations.load(), before);
  delete v;
}

}  // namespace
}  // namespace toonfem
