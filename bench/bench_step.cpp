// ms per step and per phase for each solver on the paper's mesh sizes (a ~107-tet sphere, the
// Stanford bunny at ~1100 and ~4300 tets), single-threaded, h = 1/60 s, E = 1e5 Pa, ν = 0.3,
// ρ = 1000 kg/m³, β = 0.01 s: a body dropped on the ground, timed over the same steps for us and
// for the peer, Bullet 3.24 (float64 and float32), which runs in this process. Google Benchmark
// times the steps; a table at the end puts ours beside Bullet's, the paper's Table 1 and the
// issue's targets.
//
//   bench/run.sh            (or build/release/bench/toonfem_bench)
#include <benchmark/benchmark.h>
#include <dlfcn.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <sstream>

#include "bullet_peer.hpp"
#include "toonfem/io/mesh_io.hpp"
#include "toonfem/mesh/primitives.hpp"
#include "toonfem/mesher/tetrahedralize.hpp"
#include "toonfem/world/world.hpp"

namespace {

using namespace toonfem;

constexpr Real kTimeStep = 1.0 / 60.0;
constexpr SolverKind kSolvers[] = {SolverKind::element, SolverKind::global, SolverKind::hybrid, SolverKind::split};
constexpr int kWarmup = 30, kMeasured = 240;
const Material kMaterial{1e5, 0.3, 1000, 0.0, 0.01};

struct BenchMesh {
  std::string name;
  std::shared_ptr<const RestModel> rest;
  Real drop_height;  // lowest node starts this high above the ground
};

TetMesh centred(const TetMesh& m, Real target_size) {
  const Vec3 lo = m.nodes.rowwise().minCoeff(), hi = m.nodes.rowwise().maxCoeff();
  const Real s = target_size / (hi - lo).maxCoeff();
  return transformed(m, s * Mat3::Identity(), -s * 0.5 * (lo + hi));
}

TetMesh gmsh_mesh(const SurfaceMesh& surface, Index tets) {
  mesher::TetrahedralizeOptions o;
  o.target_tets = tets;
  auto mesh = mesher::tetrahedralize_surface(surface, o);
  if (!mesh) {
    std::fprintf(stderr, "bench: meshing failed: %s\n", mesh.error().message().c_str());
    std::exit(1);
  }
  return *mesh;
}

const std::vector<BenchMesh>& meshes() {
  static const std::vector<BenchMesh> all = [] {
    std::vector<BenchMesh> out;
    auto fine = make_sphere_mesh(0.5, 20000);
    const SurfaceMesh sphere_surface{fine->nodes, fine->boundary};
    const std::string bunny_path = std::string(TOONFEM_SOURCE_DIR) + "/third_party/bunny/bunny.obj";
    auto bunny = io::read_surface(bunny_path);
    if (!bunny) {
      std::fprintf(stderr, "bench: %s (run scripts/setup.sh)\n", bunny.error().message().c_str());
      std::exit(1);
    }
    const auto add = [&](std::string name, TetMesh mesh) {
      mesh = centred(remove_unreferenced_nodes(mesh), 1.0);
      auto rest = RestModel::create(mesh, kMaterial);
      out.push_back({name + "_" + std::to_string(rest.value()->num_tets()), rest.value(), 0.5});
    };
    add("sphere", gmsh_mesh(sphere_surface, 107));
    add("sphere", gmsh_mesh(sphere_surface, 703));  // the size issue 9 measures Bullet on
    add("bunny", gmsh_mesh(*bunny, 1100));
    add("bunny", gmsh_mesh(*bunny, 4300));
    return out;
  }();
  return all;
}

enum class Scenario { drop, free, stretch };

/// drop: the body falls onto the ground and comes to rest there (contacts every step once down);
/// free: no gravity, no ground, the body spins while it rings from a 20% stretch (no contacts).
std::unique_ptr<World> make_world(const BenchMesh& m, SolverKind kind, Scenario scenario = Scenario::drop) {
  const bool drop = scenario == Scenario::drop;
  const bool stretch = scenario == Scenario::stretch;
  // Sleep off: a dropped body comes to rest within the measured steps, and would then stop being
  // stepped (the peer's soft bodies are stepped throughout).
  WorldSettings settings{drop ? Vec3(0, -9.81, 0) : Vec3::Zero(), kTimeStep};
  settings.sleep.enabled = false;
  auto world = std::make_unique<World>(settings);
  if (drop) world->add_plane(GroundPlane{"ground", Vec3::UnitY(), 0.0, 0.5, 0.0});
  Body& body = world->add_body(m.name, m.rest, SolverSettings{kind});
  const Real lowest = m.rest->mesh.nodes.row(1).minCoeff();
  body.place(Mat3::Identity(), Vec3(0, m.drop_height - lowest, 0));
  if (stretch) {
    body.set_rigid_velocity(Vec3(4.0, 1.0, 0.0), Vec3(0.5, 2.0, 0.0));  // flying and spinning, stretched
    body.squash_stretch = SquashStretchSettings{};
  } else if (!drop) {
    for (Index i = 0; i < body.num_nodes(); ++i) body.x[3 * i + 1] *= 1.2;
    body.set_rigid_velocity(Vec3::Zero(), Vec3(0.5, 2.0, 0.0));
  }
  return world;
}

std::unique_ptr<World> drop_world(const BenchMesh& m, SolverKind kind) { return make_world(m, kind, Scenario::drop); }

/// The same drop for every solver and the peer: warm-up steps, then the measured ones.
StepProfile mean_profile(const BenchMesh& m, SolverKind kind, int steps, Scenario scenario = Scenario::drop) {
  auto world = make_world(m, kind, scenario);
  for (int i = 0; i < kWarmup; ++i) world->step();
  StepProfile sum;
  for (int i = 0; i < steps; ++i) {
    world->step();
    sum += world->last_profile();
  }
  return sum.scaled(1.0 / steps);
}

void BM_Step(benchmark::State& state, std::size_t mesh_index, SolverKind kind) {
  const BenchMesh& m = meshes()[mesh_index];
  auto world = drop_world(m, kind);
  for (int i = 0; i < kWarmup; ++i) world->step();
  StepProfile sum;
  long steps = 0;
  for (auto _ : state) {
    world->step();
    sum += world->last_profile();
    ++steps;
    if (steps % kMeasured == 0) {
      state.PauseTiming();
      world = drop_world(m, kind);
      for (int i = 0; i < kWarmup; ++i) world->step();
      state.ResumeTiming();
    }
  }
  const StepProfile p = sum.scaled(1.0 / std::max<long>(1, steps));
  state.counters["rotations_ms"] = p.rotations_ms;
  state.counters["forces_ms"] = p.forces_ms;
  state.counters["solve_ms"] = p.solve_ms;
  state.counters["collision_ms"] = p.collision_ms;
  state.counters["iterations"] = double(sum.iterations) / std::max<long>(1, steps);
  state.counters["tets"] = m.rest->num_tets();
}

struct Peer {
  std::string name;
  BulletPeerRun run = nullptr;
};

std::vector<Peer> load_peers() {
  std::vector<Peer> peers;
  for (const char* precision : {"f64", "f32"}) {
    const std::string path = std::string(TOONFEM_BENCH_DIR) + "/libtoonfem_bullet_" + precision + ".so";
    void* lib = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL | RTLD_DEEPBIND);
    if (!lib) {
      std::fprintf(stderr, "bench: cannot load %s: %s\n", path.c_str(), dlerror());
      continue;
    }
    auto run = reinterpret_cast<BulletPeerRun>(dlsym(lib, "toonfem_bullet_peer_run"));
    if (run) peers.push_back({std::string("bullet_") + precision, run});
  }
  return peers;
}

BulletPeerOutput run_peer(const Peer& peer, const BenchMesh& m, int steps) {
  std::ostringstream node, ele;
  node.precision(17);
  const TetMesh& mesh = m.rest->mesh;
  const Real lowest = mesh.nodes.row(1).minCoeff();
  node << mesh.num_nodes() << " 3 0 0\n";
  for (Index i = 0; i < mesh.num_nodes(); ++i)
    node << i << ' ' << mesh.nodes(0, i) << ' ' << mesh.nodes(1, i) << ' ' << mesh.nodes(2, i) << '\n';
  ele << mesh.num_tets() << " 4 0\n";
  for (Index e = 0; e < mesh.num_tets(); ++e) {
    const Tet& t = mesh.tets[e];
    ele << e << ' ' << t[0] << ' ' << t[1] << ' ' << t[2] << ' ' << t[3] << '\n';
  }
  const std::string node_text = node.str(), ele_text = ele.str();
  BulletPeerInput in{node_text.c_str(), ele_text.c_str(), m.rest->mass.data(), mesh.num_nodes(),
                     kMaterial.young_modulus, kMaterial.poisson_ratio, kMaterial.mass_damping, kMaterial.stiffness_damping,
                     kTimeStep, m.drop_height - lowest, kWarmup, steps};
  BulletPeerOutput out;
  if (peer.run(&in, &out) != 0) out.finite = false;
  return out;
}

void print_table() {
  // The paper's Table 1 (ms per step, 3.73 GHz 2006 PC) for the rows of the same size.
  const std::map<std::string, std::pair<double, double>> paper = {{"sphere_9", {0.20, 1.50}}, {"sphere_1", {0.20, 1.50}}, {"bunny_1", {2.10, 24.97}}};  // the paper's 107-tet sphere and 1100-tet head
  const std::vector<Peer> peers = load_peers();
  std::printf("\nms per step, single-threaded, h = 1/60 s, E = 1e5 Pa, nu = 0.3, rho = 1000, beta = 0.01; a drop on the ground, "
              "%d warm-up and %d measured steps\n", kWarmup, kMeasured);
  std::printf("%-12s %6s | %8s %8s %8s %8s | %8s %8s | %8s %8s %8s %8s | %s\n", "mesh", "tets", "element", "global", "hybrid",
              "split", "bullet64", "bullet32", "b64/ERS", "b64/hyb", "b64/GRS", "b64/spl", "paper GRS / ERS");
  for (const BenchMesh& m : meshes()) {
    double ms[4];
    int k = 0;
    for (SolverKind kind : kSolvers) ms[k++] = mean_profile(m, kind, kMeasured).total_ms;
    double peer_ms[2] = {std::nan(""), std::nan("")};
    for (std::size_t p = 0; p < peers.size() && p < 2; ++p) {
      const BulletPeerOutput out = run_peer(peers[p], m, kMeasured);
      // The peer must have simulated the same drop: a body that never left its start is no peer.
      const Real start = m.rest->mesh.nodes.row(1).mean() + m.drop_height - m.rest->mesh.nodes.row(1).minCoeff();
      const bool moved = std::abs(out.mean_height - start) > 0.05, above = out.mean_height > 0;
      peer_ms[p] = (out.finite && moved && above) ? out.ms_per_step : std::nan("");
      std::fprintf(stderr, "  %s on %s: mean node height %.3f m at the start, %.3f m at the end%s\n", peers[p].name.c_str(),
                   m.name.c_str(), start, out.mean_height,
                   !out.finite ? " (non-finite)"
                   : !moved    ? " (it did not fall: no valid comparison)"
                   : !above    ? " (it fell through the ground: no valid comparison)"
                               : "");
    }
    std::string paper_text = "-";
    for (const auto& [key, value] : paper)
      if (m.name.rfind(key, 0) == 0) paper_text = std::to_string(value.first).substr(0, 5) + " / " + std::to_string(value.second).substr(0, 5);
    std::printf("%-12s %6d | %8.3f %8.3f %8.3f %8.3f | %8.3f %8.3f | %8.1f %8.1f %8.1f %8.1f | %s\n", m.name.c_str(),
                m.rest->num_tets(), ms[0], ms[1], ms[2], ms[3], peer_ms[0], peer_ms[1], peer_ms[0] / ms[0], peer_ms[0] / ms[2],
                peer_ms[0] / ms[1], peer_ms[0] / ms[3], paper_text.c_str());
  }
  std::printf("\nthe same without contacts (no gravity, no ground; the body spins and rings from a 20%% stretch):\n");
  std::printf("%-12s %6s | %8s %8s %8s %8s\n", "mesh", "tets", "element", "global", "hybrid", "split");
  for (const BenchMesh& m : meshes()) {
    double ms[4];
    int k = 0;
    for (SolverKind kind : kSolvers)
      ms[k++] = mean_profile(m, kind, kMeasured, Scenario::free).total_ms;
    std::printf("%-12s %6d | %8.3f %8.3f %8.3f %8.3f\n", m.name.c_str(), m.rest->num_tets(), ms[0], ms[1], ms[2], ms[3]);
  }
  // The paper's "stretch force computation" column: the control phase of a stretched body in flight.
  const std::map<std::string, std::pair<double, double>> paper_stretch = {{"sphere_9", {0.06, 0.08}}, {"sphere_1", {0.06, 0.08}}, {"bunny_1", {1.06, 1.24}}};
  std::printf("\nstretch force computation (the control phase, ms per step; a body flying stretched, no gravity):\n");
  std::printf("%-12s %6s | %8s %8s %8s %8s | %s\n", "mesh", "tets", "element", "global", "hybrid", "split", "paper GRS / ERS stretch");
  for (const BenchMesh& m : meshes()) {
    double ms[4];
    int k = 0;
    for (SolverKind kind : kSolvers)
      ms[k++] = mean_profile(m, kind, kMeasured, Scenario::stretch).control_ms;
    std::string paper_text = "-";
    for (const auto& [key, value] : paper_stretch)
      if (m.name.rfind(key, 0) == 0) paper_text = std::to_string(value.first).substr(0, 4) + " / " + std::to_string(value.second).substr(0, 4);
    std::printf("%-12s %6d | %8.4f %8.4f %8.4f %8.4f | %s\n", m.name.c_str(), m.rest->num_tets(), ms[0], ms[1], ms[2], ms[3],
                paper_text.c_str());
  }
  std::printf("targets for ~1100 tets on this machine: element <= 1.5 ms, hybrid <= 1.0 ms, global <= 0.15 ms\n"
              "targets against Bullet float64 (b64/ours, the ~700-tet sphere): element >= 8x, hybrid >= 10x, global and split >= 30x\n");
}

}  // namespace

int main(int argc, char** argv) {
  for (std::size_t i = 0; i < meshes().size(); ++i)
    for (SolverKind kind : kSolvers)
      benchmark::RegisterBenchmark(("step/" + meshes()[i].name + "/" + std::string(to_string(kind))).c_str(), BM_Step, i, kind)
          ->Unit(benchmark::kMillisecond);
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  print_table();
  return 0;
}
