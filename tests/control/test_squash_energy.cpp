// The squash never adds energy (issue 11): the style presets dropped from rest bounce lower every
// time, each squashed bounce leaves with at most e² of the kinetic energy it came with (plus
// gravity's work), and two walls pressing a ball squash it along their shared axis. Every solver,
// at the presets' own scene settings (scenes/preset_<name>.json, dropped from rest at 2.2 m).
#include <gtest/gtest.h>

#include <cstdio>
#include <deque>

#include "test_util.hpp"
#include "toonfem/control/squash.hpp"
#include "toonfem/scene/scene.hpp"

namespace toonfem {
namespace {

struct Bounces {
  std::vector<Real> apexes;           // COM heights at the apexes of flights, m
  struct Squash {
    Real ke_in = 0, ke_out = 0, gravity_work = 0, total_ke_in = 0, total_ke_out = 0;
  };
  std::vector<Squash> squashes;       // each squashed bounce, from before the contact to leaving it
  Real restitution = 0;
  Real final_speed = 0;               // of the centre of mass when the run stopped, m/s
};

Bounces drop_preset(const std::string& preset, SolverKind kind, int bounces = 10, Real max_time = 14) {
  auto scene = load_scene(std::string(TOONFEM_SOURCE_DIR) + "/scenes/preset_" + preset + ".json");
  EXPECT_TRUE(scene.ok());
  BodySpec& spec = scene->bodies[0];
  spec.position = Vec3(0, 2.2, 0);
  spec.velocity = Vec3::Zero();
  spec.angular_velocity = Vec3::Zero();
  spec.solver.kind = kind;
  auto built = build_world(*scene);
  EXPECT_TRUE(built.ok());
  World& world = **built;
  Body& ball = world.body(0);
  const Real M = ball.rest().total_mass, g = 9.81;
  Bounces out;
  out.restitution = ball.squash_stretch->restitution;
  const auto com_ke = [&] { return 0.5 * M * ball.com_velocity().squaredNorm(); };
  std::deque<std::pair<Real, Real>> history;  // (COM kinetic energy, COM height) at recent step ends
  std::optional<Bounces::Squash> open;
  Real y_in = 0;
  Real last_vy = 0, last_y = 0;
  bool last_air = false;
  SquashPhase last_phase = SquashPhase::free;
  const long steps = std::lround(max_time / world.settings().time_step);
  for (long n = 0; n < steps && static_cast<int>(out.apexes.size()) < bounces; ++n) {
    history.push_back({com_ke(), ball.center_of_mass().y()});
    if (history.size() > 4) history.pop_front();
    const Real total_before = ball.kinetic_energy();
    EXPECT_FALSE(world.step().failed());
    const bool air = ball.bounds().min().y() > 1e-3;  // off the ground (contact events outlive a touch by 3 steps)
    const Real vy = ball.com_velocity().y(), y = ball.center_of_mass().y();
    if (n > 0 && last_air && air && last_vy > 0 && vy <= 0) out.apexes.push_back(std::max(y, last_y));
    // A squash begins: what the ball came with is its energy just before the contact (the largest
    // of the last steps: it was falling).
    const SquashPhase phase = ball.squash_state.phase;
    if (phase == SquashPhase::compress && last_phase != SquashPhase::compress) {
      Bounces::Squash s;
      for (const auto& [ke, height] : history)
        if (ke >= s.ke_in) s.ke_in = ke, y_in = height;
      s.total_ke_in = std::max(total_before, s.ke_in);
      open = s;
    }
    if (open && phase == SquashPhase::free && air) {  // left the ground
      open->ke_out = com_ke();
      open->total_ke_out = ball.kinetic_energy();
      open->gravity_work = -M * g * (y - y_in);
      out.squashes.push_back(*open);
      open.reset();
    }
    last_phase = phase;
    last_air = air;
    last_vy = vy;
    last_y = y;
  }
  out.final_speed = ball.com_velocity().norm();
  return out;
}

struct PresetCase {
  const char* preset;
  SolverKind kind;
};

class SquashEnergy : public ::testing::TestWithParam<PresetCase> {};

TEST_P(SquashEnergy, DroppedFromRestNoApexIsHigherThanTheOneBeforeAndNoBounceGainsEnergy) {
  const auto [preset, kind] = GetParam();
  const Bounces b = drop_preset(preset, kind);
  std::printf("%s, %s: apexes", preset, std::string(to_string(kind)).c_str());
  for (Real a : b.apexes) std::printf(" %.3f", a);
  std::printf(" m; at the end the centre moves at %.3f m/s\n", b.final_speed);
  // Ten bounces, or fewer and then at rest (classic, e = 0.8, settles after eight or nine).
  ASSERT_GE(b.apexes.size(), 5u);
  if (b.apexes.size() < 10u) {
    EXPECT_LT(b.final_speed, 0.05) << "fewer than ten bounces, and not at rest";
  }
  EXPECT_LT(b.apexes[0], 2.2) << "the first bounce rose above the drop height";
  for (std::size_t k = 1; k < b.apexes.size(); ++k) EXPECT_LE(b.apexes[k], b.apexes[k - 1]) << "apex " << k;
  ASSERT_GE(b.squashes.size(), 3u);
  const Real e2 = b.restitution * b.restitution;
  for (std::size_t k = 0; k < b.squashes.size(); ++k) {
    const auto& s = b.squashes[k];
    std::printf("  squash %zu: kinetic energy in %.2f J, out %.2f J = %.3f of in (e² = %.3f, gravity's work %.2f J); whole body %.2f -> %.2f J\n",
                k, s.ke_in, s.ke_out, s.ke_out / s.ke_in, e2, s.gravity_work, s.total_ke_in, s.total_ke_out);
    EXPECT_LE(s.ke_out, e2 * s.ke_in + s.gravity_work + 5e-3 * s.ke_in) << "squash " << k;
  }
}

std::vector<PresetCase> preset_cases() {
  std::vector<PresetCase> c;
  for (const char* p : {"rubbery", "classic"})
    for (SolverKind k : test::kAllSolvers) c.push_back({p, k});
  return c;
}

INSTANTIATE_TEST_SUITE_P(Presets, SquashEnergy, ::testing::ValuesIn(preset_cases()), [](const auto& info) {
  return std::string(info.param.preset) + "_" + std::string(to_string(info.param.kind));
});

// Two keyframed walls close on a ball at 4 m/s each and stop pressing it (gap 0.88 of its width):
// the impacts' normals are opposite, so signed they cancel; their shared axis is x. The squash
// must make the ball narrower along x than the walls do, then it recovers.
class SquashWalls : public ::testing::TestWithParam<SolverKind> {};

TEST_P(SquashWalls, TwoWallsPressingABallSquashItBetweenThemThenItRecovers) {
  World world(WorldSettings{.gravity = Vec3::Zero(), .time_step = 1.0 / 60});
  const Real r = 0.5, stop = 0.44, start = 0.8, half = 0.1, speed = 4;
  for (int side : {-1, 1}) {
    Obstacle wall;
    wall.name = side < 0 ? "left" : "right";
    wall.shape = BoxShape{Vec3(half, 2, 2)};
    wall.friction = 0.2;
    const auto at = [&](Real t, Real face) { return Keyframe{t, Vec3(side * (face + half), 0, 0), Mat3::Identity()}; };
    wall.motion.keyframes = {at(0, start), at((start - stop) / speed, stop), at(0.7, stop), at(0.9, start)};
    world.add_obstacle(wall);
  }
  auto rest = test::sphere_model(r, 720);
  Body& ball = world.add_body("ball", rest, SolverSettings{GetParam()});
  ball.place(Mat3::Identity(), Vec3::Zero());
  SquashStretchSettings p;
  p.max_stretch = 1;  // the squash alone
  p.squash_with = {"left", "right"};
  ball.squash_stretch = p;
  const Real width0 = ball.bounds().sizes().x();
  Real min_width = 1e9, target = 1, axis_x = 0;
  bool squashed = false;
  for (int n = 0; n < 90; ++n) {  // 1.5 s
    EXPECT_FALSE(world.step().failed());
    if (ball.squash_state.phase != SquashPhase::free) {
      squashed = true;
      target = ball.squash_state.target;
      axis_x = std::abs(ball.squash_state.normal.x());
      min_width = std::min(min_width, ball.bounds().sizes().x() / width0);
    }
  }
  const Vec3 final_size = ball.bounds().sizes() / width0;
  std::printf("%s: q %.3f along (|x| %.3f), narrowest %.3f of its width (walls' gap %.3f), at the end %.3f x %.3f x %.3f\n",
              std::string(to_string(GetParam())).c_str(), target, axis_x, min_width, stop / r, final_size.x(), final_size.y(),
              final_size.z());
  ASSERT_TRUE(squashed);
  EXPECT_GT(axis_x, 0.99) << "the squash axis is the walls' shared normal";
  EXPECT_LT(target, 0.85) << "the walls arrive at 4 m/s";
  EXPECT_LT(min_width, stop / r - 0.03) << "narrower than the walls make it";
  EXPECT_LT(min_width, target * 1.06);
  EXPECT_EQ(ball.squash_state.phase, SquashPhase::free);
  EXPECT_GT(final_size.x(), 0.97) << "recovered";
  EXPECT_LT((ball.bounds().sizes() / width0 - Vec3::Ones()).cwiseAbs().maxCoeff(), 0.03);
}

INSTANTIATE_TEST_SUITE_P(Solvers, SquashWalls, ::testing::ValuesIn(test::kAllSolvers),
                         [](const auto& info) { return std::string(to_string(info.param)); });

}  // namespace
}  // namespace toonfem
