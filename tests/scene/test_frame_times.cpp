// Exact frame times (issue 11): output frame k is the world at k / fps, interpolated between the
// two steps around it; the squash durations are scene keys; a rebuilt world carries on where the
// old one was (the viewer's "apply material").
#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>

#include "toonfem/scene/run.hpp"

namespace toonfem {
namespace {

namespace fs = std::filesystem;

// A thrown ball bouncing on the ground beside a keyframed paddle, h = 1/60, 24 frames a second.
const char* kScene = R"({
  "name": "frames24", "duration": 1.0, "time_step": 0.016666666666666666,
  "bodies": [{"name": "ball", "primitive": {"shape": "sphere", "radius": 0.3, "tets": 400},
              "position": [0, 1.0, 0], "velocity": [2, 1, 0], "solver": "hybrid",
              "squash_stretch": {"preset": "classic", "squash_with": ["ground"]}}],
  "obstacles": [{"name": "ground", "type": "plane", "normal": [0, 1, 0], "offset": 0, "friction": 0.5},
                {"name": "paddle", "type": "box", "center": [3, 0.5, 0], "size": [0.2, 1, 1], "friction": 0.5,
                 "motion": {"keyframes": [{"t": 0, "position": [3, 0.5, 0]}, {"t": 1, "position": [2, 0.5, 0]}]}}],
  "output": {"fps": 24, "video": false}
})";

TEST(FrameTimes, EachFrameOfA24FpsRunFromSixtyHertzStepsIsTheSimulationInterpolatedAtItsOwnTime) {
  auto scene = parse_scene(kScene, "frames24.json", ".");
  ASSERT_TRUE(scene.ok()) << scene.error().message();
  // The simulation itself, every step.
  auto reference = build_world(*scene);
  ASSERT_TRUE(reference.ok());
  std::vector<Real> times{0};
  std::vector<VecX> states{(*reference)->body(0).x};
  for (int n = 0; n < 60; ++n) {
    (*reference)->step();
    times.push_back((*reference)->time());
    states.push_back((*reference)->body(0).x);
  }
  // The run's frames.
  std::vector<Real> frame_t;
  std::vector<VecX> frame_x;
  std::vector<Vec3> paddle;
  RunOptions opt;
  opt.out_dir = (fs::path(TOONFEM_BINARY_DIR) / "test_frame_times").string();
  opt.on_frame = [&](const World& w, long) -> Status {
    frame_t.push_back(w.time());
    frame_x.push_back(w.body(0).x);
    paddle.push_back(w.obstacles()[1].pose_at(w.time()).position);
    return Ok{};
  };
  auto run = run_scene(*scene, opt);
  ASSERT_TRUE(run.ok()) << run.error().message();
  ASSERT_EQ(frame_t.size(), 25u);  // k = 0 … 24
  Real worst = 0, worst_step_gap = 0;
  for (std::size_t k = 0; k < frame_t.size(); ++k) {
    const Real t = static_cast<Real>(k) / 24;
    EXPECT_NEAR(frame_t[k], t, 1e-12) << "frame " << k;
    // The steps around t, and the simulation interpolated there.
    std::size_t n = 0;
    while (n + 1 < times.size() && times[n + 1] < t - 1e-12) ++n;
    const std::size_t m = std::min(n + 1, times.size() - 1);
    const Real a = m > n ? (t - times[n]) / (times[m] - times[n]) : 0;
    const VecX expected = states[n] + std::clamp<Real>(a, 0, 1) * (states[m] - states[n]);
    worst = std::max(worst, (frame_x[k] - expected).cwiseAbs().maxCoeff());
    if (k > 0) {  // the motion between frames follows the simulation, not the step grid
      const Real gap = (frame_x[k] - states[std::min<std::size_t>(times.size() - 1, std::lround(t * 60))]).cwiseAbs().maxCoeff();
      worst_step_gap = std::max(worst_step_gap, gap);
    }
    EXPECT_NEAR(paddle[k].x(), 3 - t, 1e-12) << "obstacles at the frame's time";
  }
  std::printf("24 fps from h = 1/60: frames within %.2e m of the interpolated simulation (the nearest step is up to %.3f m away)\n",
              worst, worst_step_gap);
  EXPECT_LT(worst, 1e-12);
}

TEST(SquashTimingKeys, ScenesSetTheSquashDurationsAndBadValuesNameTheKey) {
  auto j = nlohmann::json::parse(kScene);
  j["bodies"][0]["squash_stretch"]["compress_time"] = 0.08;
  j["bodies"][0]["squash_stretch"]["hold_time"] = 0;
  j["bodies"][0]["squash_stretch"]["release_time"] = 0.2;
  auto scene = parse_scene(j.dump(), "t.json", ".");
  ASSERT_TRUE(scene.ok()) << scene.error().message();
  EXPECT_DOUBLE_EQ(scene->bodies[0].squash_timing.compress, 0.08);
  EXPECT_DOUBLE_EQ(scene->bodies[0].squash_timing.hold, 0.0);
  EXPECT_DOUBLE_EQ(scene->bodies[0].squash_timing.release, 0.2);
  auto world = build_world(*scene);
  ASSERT_TRUE(world.ok());
  EXPECT_DOUBLE_EQ((*world)->body(0).squash_timing.release, 0.2);
  for (const char* key : {"compress_time", "release_time", "hold_time"}) {
    auto bad = nlohmann::json::parse(kScene);
    bad["bodies"][0]["squash_stretch"][key] = -0.1;
    auto r = parse_scene(bad.dump(), "bad.json", ".");
    ASSERT_FALSE(r.ok()) << key;
    EXPECT_EQ(r.error().field, std::string("bodies[0].squash_stretch.") + key) << r.error().message();
    bad["bodies"][0]["squash_stretch"][key] = "slow";
    r = parse_scene(bad.dump(), "bad.json", ".");
    ASSERT_FALSE(r.ok()) << key;
    EXPECT_EQ(r.error().field, std::string("bodies[0].squash_stretch.") + key) << r.error().message();
  }
  auto zero = nlohmann::json::parse(kScene);
  zero["bodies"][0]["squash_stretch"]["compress_time"] = 0;
  EXPECT_FALSE(parse_scene(zero.dump(), "bad.json", ".").ok());
}

TEST(TransferState, ARebuiltWorldKeepsTheClockTheStateAndTheControllers) {
  auto scene = parse_scene(kScene, "t.json", ".");
  ASSERT_TRUE(scene.ok());
  auto old_world = build_world(*scene);
  ASSERT_TRUE(old_world.ok());
  for (int n = 0; n < 40; ++n) (*old_world)->step();
  Scene changed = *scene;
  changed.bodies[0].material.young_modulus *= 3;
  auto rebuilt = build_world(changed);
  ASSERT_TRUE(rebuilt.ok());
  transfer_state(**old_world, **rebuilt);
  const World& a = **old_world;
  const World& b = **rebuilt;
  EXPECT_DOUBLE_EQ(b.time(), a.time());
  EXPECT_EQ(b.body(0).x, a.body(0).x);
  EXPECT_EQ(b.body(0).v, a.body(0).v);
  EXPECT_EQ(b.body(0).squash_state.phase, a.body(0).squash_state.phase);
  EXPECT_EQ(b.body(0).stretch_state.stretch, a.body(0).stretch_state.stretch);
  EXPECT_DOUBLE_EQ(b.body(0).rest().material.young_modulus, 3 * a.body(0).rest().material.young_modulus);
  // The paddle continues from where it was, not from t = 0.
  EXPECT_NEAR(b.obstacles()[1].pose_at(b.time()).position.x(), 3 - a.time(), 1e-12);
  EXPECT_FALSE((*rebuilt)->step().failed());
  EXPECT_NEAR((*rebuilt)->time(), a.time() + scene->world.time_step, 1e-12);
}

}  // namespace
}  // namespace toonfem
