// output.style rendered headless: the smear stretches a fast ball back along its velocity by the
// distance it covers in a frame, speed lines trail fast bodies only, and at rest (or unstyled)
// nothing changes by a single pixel; bad style values are errors naming the key.
#include <gtest/gtest.h>

#include <filesystem>

#include "render/headless_test.hpp"
#include "test_util.hpp"
#include "toonfem/render/gl_context.hpp"
#include "toonfem/render/renderer.hpp"
#include "toonfem/render/run_output.hpp"
#include "toonfem/render/scene_geometry.hpp"
#include "toonfem/scene/run.hpp"
#include "toonfem/scene/scene.hpp"

namespace toonfem {
namespace {

class Styled : public test::HeadlessTest {
 protected:
  static constexpr int kWidth = 480, kHeight = 360;
  static constexpr Real kFov = 40, kDistance = 5, kFrameInterval = 1.0 / 30;
  static constexpr render::Color kBackground{0.9f, 0.92f, 0.95f};

  /// A 0.5 m ball launched at `velocity` without gravity and simulated for a few steps, so the
  /// velocities drawn are the simulation's own.
  static std::unique_ptr<World> thrown_ball(const Vec3& velocity, int steps = 3) {
    auto world = std::make_unique<World>(WorldSettings{Vec3::Zero(), 1.0 / 60});
    world->add_body("ball", test::sphere_model(0.5, 720), SolverSettings{});
    world->body(0).place(Mat3::Identity(), Vec3::Zero());
    world->body(0).set_rigid_velocity(velocity, Vec3::Zero());
    for (int k = 0; k < steps; ++k) EXPECT_FALSE(world->step().failed());
    return world;
  }
  /// The ball seen head-on from kDistance along +z, centred, on a flat background.
  static render::Image draw(const World& world, const RenderStyle& style) {
    auto renderer = render::Renderer::create(kWidth, kHeight);
    EXPECT_TRUE(renderer) << renderer.error().message();
    const Vec3 c = world.body(0).center_of_mass();
    const render::Camera camera{c + Vec3(0, 0, kDistance), c, kFov};
    render::Frame frame = render::world_frame(world, camera, style, kFrameInterval);
    frame.light_direction = Vec3(0, 0, -1);
    frame.background_top = frame.background_bottom = kBackground;
    (*renderer)->render(frame);
    return (*renderer)->read_pixels();
  }
  static bool background(const render::Image& img, int x, int y) {
    for (int k = 0; k < 3; ++k)
      if (std::abs(int(img.pixel(x, y)[k]) - int(std::lround(255 * kBackground[k]))) > 3) return false;
    return true;
  }
  /// The columns of the leftmost and rightmost pixels that are not background.
  static std::pair<int, int> horizontal_extent(const render::Image& img) {
    int left = img.width, right = -1;
    for (int y = 0; y < img.height; ++y)
      for (int x = 0; x < img.width; ++x)
        if (!background(img, x, y)) left = std::min(left, x), right = std::max(right, x);
    return {left, right};
  }
  /// Pixels per metre in the plane through the ball's centre.
  static Real pixels_per_metre() { return 0.5 * kHeight / std::tan(kFov * M_PI / 360) / kDistance; }
};

TEST_F(Styled, TheSmearStretchesAFastBallBackByTheDistanceItCoversInAFrame) {
  const auto world = thrown_ball(Vec3(7.5, 0, 0));
  const Real speed = world->body(0).com_velocity().norm();
  ASSERT_NEAR(speed, 7.5, 0.05);
  const auto [left, right] = horizontal_extent(draw(*world, RenderStyle{}));
  ASSERT_GT(left, 0);
  for (const Real amount : {1.0, 2.0}) {
    RenderStyle style;
    style.smear.enabled = true;
    style.smear.amount = amount;
    const auto [smeared_left, smeared_right] = horizontal_extent(draw(*world, style));
    // Longer along the velocity (+x) by amount × the frame's travel, all of it at the back.
    const Real expected = amount * speed * kFrameInterval * pixels_per_metre();  // 25 px for amount 1
    EXPECT_NEAR(left - smeared_left, expected, 0.2 * expected) << "amount " << amount;
    EXPECT_NEAR(smeared_right, right, 1) << "the leading side stays where it is";
  }
}

TEST_F(Styled, AtRestOrUnstyledNotAPixelChanges) {
  RenderStyle all;
  all.smear.enabled = true;
  all.smear.amount = 3;
  all.speed_lines.enabled = true;
  all.speed_lines.min_speed = 0;
  const auto resting = thrown_ball(Vec3::Zero(), 0);
  EXPECT_EQ(draw(*resting, all).rgba, draw(*resting, RenderStyle{}).rgba);
  // A fast ball unstyled is the plain world_frame, pixel for pixel (what renders did before styles).
  const auto fast = thrown_ball(Vec3(7.5, 0, 0));
  auto renderer = render::Renderer::create(kWidth, kHeight);
  ASSERT_TRUE(renderer);
  const Vec3 c = fast->body(0).center_of_mass();
  const render::Camera camera{c + Vec3(0, 0, kDistance), c, kFov};
  (*renderer)->render(render::world_frame(*fast, camera));
  const render::Image plain = (*renderer)->read_pixels();
  (*renderer)->render(render::world_frame(*fast, camera, RenderStyle{}, kFrameInterval));
  EXPECT_EQ((*renderer)->read_pixels().rgba, plain.rgba);
}

TEST_F(Styled, SpeedLinesTrailAFastBallAndNoSlowOne) {
  RenderStyle style;
  style.speed_lines.enabled = true;
  style.speed_lines.min_speed = 3;
  // Pixels not of the background left of (behind), right of (ahead of) the unstyled ball.
  const auto count_beside = [&](const World& world) {
    const render::Image plain = draw(world, RenderStyle{}), lined = draw(world, style);
    const auto [left, right] = horizontal_extent(plain);
    long behind = 0, ahead = 0;
    for (int y = 0; y < lined.height; ++y)
      for (int x = 0; x < lined.width; ++x)
        if (!background(lined, x, y)) behind += x < left - 2, ahead += x > right + 2;
    return std::pair{behind, ahead};
  };
  const auto fast = thrown_ball(Vec3(7.5, 0, 0));
  const auto [behind, ahead] = count_beside(*fast);
  // Five strokes 3 px wide and up to 0.15 s × 7.5 m/s ≈ 74 px long.
  EXPECT_GT(behind, 5 * 3 * 20);
  EXPECT_EQ(ahead, 0);
  const std::vector<render::SpeedLine> lines =
      render::body_speed_lines(fast->body(0), render::styled_body_mesh(*fast, 0, style, kFrameInterval),
                               {Vec3(0, 0, 5), Vec3::Zero(), 40}, style.speed_lines);
  ASSERT_EQ(lines.size(), 5u);
  for (const render::SpeedLine& l : lines) {
    EXPECT_LT(l.head.x(), fast->body(0).center_of_mass().x() - 0.4);  // behind the ball
    EXPECT_GT((l.head - l.tail).x(), 0.5 * 0.15 * 7.5);                // pointing back along the motion
  }
  // Below the threshold, and at rest: none, and the picture is the unstyled one.
  for (const Vec3& v : {Vec3(2, 0, 0), Vec3(0, 0, 0)}) {
    const auto slow = thrown_ball(v);
    EXPECT_EQ(count_beside(*slow), std::pair(0L, 0L)) << v.transpose();
    EXPECT_EQ(draw(*slow, style).rgba, draw(*slow, RenderStyle{}).rgba);
  }
}

TEST_F(Styled, ARunDrawsItsFramesAndTimeLapseWithTheScenesStyle) {
  // What `toonfem run` renders: the frames and the time-lapse of a scene with and without style.
  const auto render_run = [](const std::string& velocity, const std::string& style) {
    const std::string text = R"({"name": "st", "duration": 0.2, "gravity": [0, 0, 0],
      "bodies": [{"name": "ball", "primitive": {"shape": "sphere", "radius": 0.3, "tets": 320}, "position": [-0.8, 1, 0],
                  "velocity": )" + velocity + R"(}],
      "camera": {"position": [0, 1, 5], "target": [0, 1, 0]},
      "output": {"fps": 20, "width": 320, "height": 180, "frames": true, "timelapse": 3, "style": )" + style + "}}";
    auto scene = parse_scene(text, "st.json", ".");
    EXPECT_TRUE(scene) << scene.error().message();
    const std::filesystem::path dir = std::filesystem::temp_directory_path() / "toonfem_style_run";
    std::filesystem::remove_all(dir);
    const render::RunOutputSpec spec = render::run_output_spec(*scene);
    EXPECT_EQ(spec.style.smear.enabled, scene->output.style.smear.enabled);
    auto output = render::RunOutput::create(spec, dir.string(), "st", 5);
    EXPECT_TRUE(output) << output.error().message();
    RunOptions opt;
    opt.on_frame = [&](const World& world, long k) { return (*output)->on_frame(world, k); };
    opt.on_finish = [&](const World& world) { return (*output)->finish(world); };
    EXPECT_TRUE(run_scene(*scene, opt));
    std::vector<std::vector<std::uint8_t>> pictures;
    for (const char* f : {"frames/frame_00002.png", "timelapse.png"}) {
      auto png = render::read_png((dir / f).string());
      EXPECT_TRUE(png) << f;
      pictures.push_back(png ? png->rgba : std::vector<std::uint8_t>{});
    }
    return pictures;
  };
  const std::string on = R"({"smear": 1, "speed_lines": true})";
  const auto plain = render_run("[8, 0, 0]", "{}"), styled = render_run("[8, 0, 0]", on);
  EXPECT_NE(styled[0], plain[0]);
  EXPECT_NE(styled[1], plain[1]);
  EXPECT_EQ(render_run("[0, 0, 0]", on), render_run("[0, 0, 0]", "{}"));  // at rest: the same pictures
}

/// The scene's output.style, or its error message.
std::string style_error(const std::string& style) {
  const std::string text = R"({"bodies": [{"name": "b", "primitive": {"shape": "sphere"}}], "output": {"style": )" + style + "}}";
  auto scene = parse_scene(text, "s.json", ".");
  return scene ? std::string() : scene.error().message();
}

TEST(StyleKeys, GoodValuesParseAndBadOnesNameTheirKey) {
  const auto parsed = [](const std::string& style) {
    const std::string text = R"({"bodies": [{"name": "b", "primitive": {"shape": "sphere"}}], "output": {"style": )" + style + "}}";
    auto scene = parse_scene(text, "s.json", ".");
    EXPECT_TRUE(scene) << style << ": " << scene.error().message();
    return scene ? scene->output.style : RenderStyle{};
  };
  EXPECT_FALSE(parsed("{}").smear.enabled);
  EXPECT_FALSE(parsed("{}").speed_lines.enabled);
  EXPECT_TRUE(parsed(R"({"smear": 1.5})").smear.enabled);
  EXPECT_EQ(parsed(R"({"smear": 1.5})").smear.amount, 1.5);
  EXPECT_FALSE(parsed(R"({"smear": 0})").smear.enabled);
  EXPECT_TRUE(parsed(R"({"smear": {"amount": 0.5}})").smear.enabled);
  EXPECT_FALSE(parsed(R"({"smear": {"enabled": false, "amount": 2}})").smear.enabled);
  const RenderStyle lines = parsed(R"({"speed_lines": {"min_speed": 5, "count": 7, "length": 0.2, "width": 2, "color": [1, 1, 1], "opacity": 0.5}})");
  EXPECT_TRUE(lines.speed_lines.enabled);
  EXPECT_EQ(lines.speed_lines.count, 7);
  EXPECT_EQ(lines.speed_lines.color[0], 1.0f);
  EXPECT_TRUE(parsed(R"({"speed_lines": true})").speed_lines.enabled);

  const std::vector<std::pair<std::string, std::string>> bad = {
      {"3", "output.style: must be an object"},
      {R"({"smear": "yes"})", "output.style.smear: must be true, false, an amount"},
      {R"({"smear": -1})", "output.style.smear: must be between 0 and 10"},
      {R"({"smear": {"amount": 11}})", "output.style.smear.amount: must be in [0, 10]"},
      {R"({"smear": {"amount": "1"}})", "output.style.smear.amount: must be a number"},
      {R"({"smear": {"colour": 1}})", "output.style.smear.colour: unknown key"},
      {R"({"blur": true})", "output.style.blur: unknown key"},
      {R"({"speed_lines": 1})", "output.style.speed_lines: must be true, false or an object"},
      {R"({"speed_lines": {"count": 0}})", "output.style.speed_lines.count: must be in [1, 64] lines (got 0)"},
      {R"({"speed_lines": {"count": -3}})", "output.style.speed_lines.count: must be in [1, 64] lines (got -3)"},
      {R"({"speed_lines": {"count": 2.5}})", "output.style.speed_lines.count: must be a whole number"},
      {R"({"speed_lines": {"length": 0}})", "output.style.speed_lines.length: must be in (0, 10]"},
      {R"({"speed_lines": {"width": -2}})", "output.style.speed_lines.width: must be in (0, 100]"},
      {R"({"speed_lines": {"min_speed": -1}})", "output.style.speed_lines.min_speed: must be in [0, 10000]"},
      {R"({"speed_lines": {"color": [1, 2, 0]}})", "output.style.speed_lines.color: each component must be in [0, 1]"},
      {R"({"speed_lines": {"color": [1, 0]}})", "output.style.speed_lines.color: must be an array of three numbers"},
      {R"({"speed_lines": {"opacity": 0}})", "output.style.speed_lines.opacity: must be in (0, 1]"},
      {R"({"speed_lines": {"enabled": 1}})", "output.style.speed_lines.enabled: must be true or false"},
  };
  for (const auto& [style, message] : bad) {
    const std::string e = style_error(style);
    EXPECT_NE(e.find(message), std::string::npos) << style << " gave: " << (e.empty() ? "no error" : e);
  }
}

}  // namespace
}  // namespace toonfem
