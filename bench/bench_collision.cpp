// Collision cost per step, the paper's Table 1 multibody rows (10, 20, 40 spheres of ~107 tets,
// GRS) and piles of 200 and 1000 spheres, at 1 and 2 threads: mean ms per step of the whole step,
// the ratio to the paper's Table 1, the shares of the collision phase and its parts (refit, broad,
// narrow, response), h = 1/60 s, E = 1e5 Pa. The spheres are poured into a box and timed once they
// pile up, to 5 s: beside the times, the deepest penetration of any node into another ball or an
// obstacle (per cent of the radius) over the pour and over the timed steps, and the fastest node
// at 5 s (at rest: a few mm/s). Each pile runs twice: with every body stepped every step ("awake",
// sleep off: the contact solver's own cost) and as a user gets it by default ("sleep": islands at
// rest stop being stepped; docs/collision.md, Sleeping), with the mean share of bodies asleep over
// the timed steps. Then sphere-tree build time and
// tightness for each construction method on the sphere and the bunny.
//
//   bench/run.sh   (runs this after the step benchmark), or build/release/bench/toonfem_bench_collision
#include <chrono>
#include <cmath>
#include <cstdio>

#include "toonfem/collide/obstacle.hpp"
#include "toonfem/io/mesh_io.hpp"
#include "toonfem/mesh/primitives.hpp"
#include "toonfem/mesher/tetrahedralize.hpp"
#include "toonfem/parallel/executor.hpp"
#include "toonfem/world/world.hpp"

namespace {

using namespace toonfem;

const Material kMaterial{1e5, 0.3, 1000, 0.0, 0.01};

TetMesh gmsh_sphere(Real radius, Index tets) {
  auto fine = make_sphere_mesh(radius, 20000);
  mesher::TetrahedralizeOptions o;
  o.target_tets = tets;
  auto mesh = mesher::tetrahedralize_surface(SurfaceMesh{fine->nodes, fine->boundary}, o);
  if (!mesh) {
    std::fprintf(stderr, "bench: meshing failed: %s\n", mesh.error().message().c_str());
    std::exit(1);
  }
  return remove_unreferenced_nodes(*mesh);
}

/// n balls of radius r poured in layers into a square box just wide enough for the pile.
std::unique_ptr<World> pile(int n, const std::shared_ptr<const RestModel>& ball, Real r, int threads, bool sleep) {
  WorldSettings settings;
  settings.sleep.enabled = sleep;
  auto world = std::make_unique<World>(settings, threads > 1 ? make_thread_pool_executor(threads) : make_serial_executor());
  world->add_plane(GroundPlane{});
  const int per_row = std::max(2, static_cast<int>(std::ceil(std::sqrt(n / 4.0))));
  const Real spacing = 2.4 * r, half = 0.5 * per_row * spacing;
  for (int side = 0; side < 4; ++side) {
    Obstacle wall;
    wall.name = "wall" + std::to_string(side);
    const bool along_x = side < 2;
    const Real sign = side % 2 ? 1 : -1;
    wall.shape = BoxShape{along_x ? Vec3(0.05, 20, half + 0.1) : Vec3(half + 0.1, 20, 0.05)};
    wall.pose.position = along_x ? Vec3(sign * (half + 0.05), 20, 0) : Vec3(0, 20, sign * (half + 0.05));
    world->add_obstacle(wall);
  }
  for (int k = 0; k < n; ++k) {
    const int layer = k / (per_row * per_row), i = (k / per_row) % per_row, j = k % per_row;
    Body& b = world->add_body("ball" + std::to_string(k), ball, SolverSettings{SolverKind::global});
    b.place(Mat3::Identity(), Vec3(-half + spacing * (i + 0.5) + 0.02 * (layer % 3), r + 0.05 + spacing * layer,
                                   -half + spacing * (j + 0.5)));
  }
  return world;
}

}  // namespace

int main() {
  const Real r = 0.15;
  auto ball = RestModel::create(gmsh_sphere(r, 107), kMaterial).value();
  std::printf("Piles per step (GRS, h = 1/60 s, spheres of %d tets, r = %.2f m, poured into a box; mean over the measured steps;\n"
              "shares of the step's time; penetration: deepest of any step while pouring (to 1.5 s) and piled (timed steps), %% of r;\n"
              " rest: fastest node at 5 s)\n",
              ball->num_tets(), r);
  std::printf("%7s %3s %6s %6s %9s %8s %8s %7s %6s %6s %7s %8s %8s %8s %8s %8s\n", "spheres", "thr", "sleep", "steps", "total_ms",
              "paper_ms", "ratio", "collide", "refit", "broad", "narrow", "response", "contacts", "pour_%r", "piled_%r", "rest_m/s");
  struct Row {
    int n;
    double paper;  // Table 1, GRS total ms per step (2006 PC), where it has the row
  };
  constexpr int kSteps = 300;  // 5 s
  for (const Row row : {Row{10, 1.79}, Row{20, 3.44}, Row{40, 6.59}, Row{200, 0}, Row{1000, 0}})
    for (const int threads : {1, 2})
      for (const bool sleep : {false, true}) {
      auto world = pile(row.n, ball, r, threads, sleep);
      const int warmup = 90;  // the pour: timed from when they pile up
      StepProfile sum;
      double contacts = 0;
      Real pour = 0, piled = 0;
      int first = -1;  // the first step after which every ball slept
      for (int i = 0; i < kSteps; ++i) {
        world->step();
        if (first < 0 && world->num_asleep() == world->num_bodies()) first = i;
        Real& penetration = i < warmup ? pour : piled;
        for (const Real d : world->penetrations()) penetration = std::max(penetration, d);
        if (i < warmup) continue;
        sum += world->last_profile();
        contacts += static_cast<double>(world->body_contacts().size());
      }
      Real rest = 0;
      for (Index b = 0; b < world->num_bodies(); ++b)
        for (Index i = 0; i < world->body(b).num_nodes(); ++i) rest = std::max(rest, Vec3(node(world->body(b).v, i)).norm());
      const int measured = kSteps - warmup;
      const StepProfile p = sum.scaled(1.0 / measured);
      const auto share = [&](double ms) { return 100 * ms / p.total_ms; };
      char asleep[16];
      std::snprintf(asleep, sizeof asleep, "%.0f%%", 100.0 * double(sum.sleeping_bodies) / (double(measured) * row.n));
      std::printf("%7d %3d %6s %6d %9.3f", row.n, threads, sleep ? asleep : "off", measured, p.total_ms);
      if (row.paper > 0)
        std::printf(" %8.2f %8.3f", row.paper, p.total_ms / row.paper);
      else
        std::printf(" %8s %8s", "-", "-");
      std::printf(" %6.0f%% %5.0f%% %5.0f%% %6.0f%% %7.0f%% %8.0f %8.2f %8.2f %8.3f\n", share(p.collision_ms), share(p.refit_ms),
                  share(p.broad_ms), share(p.narrow_ms), share(p.response_ms), contacts / measured, 100 * pour / r, 100 * piled / r,
                  rest);
      if (sleep) {
        // On to 10 s: when the whole pile sleeps, and what a step costs then.
        double asleep_ms = 0;
        int asleep_steps = 0;
        for (int i = kSteps; i < 2 * kSteps && asleep_steps < 60; ++i) {
          world->step();
          if (world->num_asleep() < world->num_bodies()) continue;
          if (first < 0) first = i;
          asleep_ms += world->last_profile().total_ms;
          ++asleep_steps;
        }
        if (asleep_steps > 0)
          std::printf("%22s the whole pile asleep from %.2f s: %.4f ms/step (%.0fx under awake)\n", "", (first + 1) / 60.0,
                      asleep_ms / asleep_steps, p.total_ms / (asleep_ms / asleep_steps));
        else
          std::printf("%22s not all asleep by 10 s\n", "");
      }
      std::fflush(stdout);
      }
  std::printf("targets (issue 10, 2 threads): 40 balls <= 0.66 ms, 200 <= 4, 1000 <= 16.7; penetration < 1%% of r; at rest after 5 s\n");

  std::printf("\nSphere-tree build and tightness (leaf spheres' volume / body volume; smaller is tighter)\n");
  std::printf("%-14s %-8s %9s %7s %6s %10s %10s\n", "mesh", "method", "branching", "leaves", "depth", "build_ms", "leaf_vol");
  std::vector<std::pair<std::string, TetMesh>> meshes{{"sphere", gmsh_sphere(0.5, 107)}};
  if (auto bunny = io::read_surface(std::string(TOONFEM_SOURCE_DIR) + "/third_party/bunny/bunny.obj")) {
    for (Index tets : {1100, 4300}) {
      mesher::TetrahedralizeOptions o;
      o.target_tets = tets;
      if (auto m = mesher::tetrahedralize_surface(*bunny, o)) meshes.push_back({"bunny", remove_unreferenced_nodes(*m)});
    }
  }
  for (const auto& [name, mesh] : meshes) {
    const std::string label = name + "_" + std::to_string(mesh.num_tets());
    const Real volume = mesh_quality(mesh).volume;
    for (const SphereTreeSettings s : {SphereTreeSettings{SphereTreeMethod::octree, 2, 10, 4}, SphereTreeSettings{SphereTreeMethod::octree, 8, 10, 4},
                                       SphereTreeSettings{SphereTreeMethod::cluster, 2, 10, 4}, SphereTreeSettings{SphereTreeMethod::cluster, 4, 10, 4},
                                       SphereTreeSettings{SphereTreeMethod::cluster, 8, 10, 4}}) {
      // Best of five builds (the first pays for allocation).
      double best = 1e9;
      SphereTreeStats stats;
      for (int k = 0; k < 5; ++k) {
        auto tree = SphereTree::build(flatten(mesh.nodes), mesh.boundary, s).value();
        best = std::min(best, tree.build_ms());
        stats = tree.stats(volume);
      }
      std::printf("%-14s %-8s %9d %7d %6d %10.3f %10.2f\n", label.c_str(), std::string(to_string(s.method)).c_str(), s.branching,
                  stats.leaves, stats.depth, best, stats.leaf_volume_ratio);
    }
  }
  return 0;
}
