// The README's library example, built and run by the test suite so it stays true.
#include <cstdio>

#include "toonfem/mesh/primitives.hpp"
#include "toonfem/world/world.hpp"

int main() {
  using namespace toonfem;
  auto rest = RestModel::create(make_sphere_mesh(0.5, 1000).value(),
                                Material{.young_modulus = 1e5, .poisson_ratio = 0.3, .density = 1000});
  World world(WorldSettings{.gravity = {0, -9.81, 0}, .time_step = 1.0 / 60});
  world.add_plane(GroundPlane{.name = "ground", .normal = {0, 1, 0}, .offset = 0, .friction = 0.5});
  Body& ball = world.add_body("ball", rest.value(), SolverSettings{.kind = SolverKind::hybrid});
  ball.place(Mat3::Identity(), Vec3(0, 2, 0));
  ball.set_rigid_velocity(Vec3(1, 0, 0), Vec3::Zero());
  for (int i = 0; i < 120; ++i) {
    StepStatus s = world.step();                  // never throws; s.failed() on a non-finite state
    const StepProfile& p = world.last_profile();  // ms per phase of this step
    if (s.failed()) return 1;
    if (i % 30 == 0) std::printf("t %.2f s  height %.3f m  %.3f ms/step\n", world.time(), ball.center_of_mass().y(), p.total_ms);
  }
  return ball.center_of_mass().y() > 0.3 && ball.center_of_mass().y() < 0.6 ? 0 : 1;  // resting on the ground
}
