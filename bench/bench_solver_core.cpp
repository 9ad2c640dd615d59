// The solver core against the state of the art and against converged references (issue 9's
// benchmarks; docs/benchmarks.md shows a run):
//   1. FastCorotatedFEM (Kugelstadt et al. 2018, reference code in ../shared/peers/fastcorot) on its
//      own demo, side by side in this run: the armadillo (1180 nodes, 3717 tets) pinned at one hand,
//      swinging under gravity; ms/step of each of our solvers at 1 and 2 threads and the ratios.
//   2. Static deflection of each solver at its default settings against the converged element
//      solver: the armadillo hanging at rest, and the 1 m cantilever (E = 1e8) at ~6000 and ~24600
//      tets, which also gives the ratio to beam theory and the steps that were not converged.
//   3. The first step of a 150k-tet body with every solver (factorisations included).
//
//   build/release/bench/toonfem_bench_solver_core [PEER_BINARY]   (bench/run.sh passes the peer)
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include "toonfem/io/mesh_io.hpp"
#include "toonfem/mesh/primitives.hpp"
#include "toonfem/parallel/executor.hpp"
#include "toonfem/world/world.hpp"

namespace {

using namespace toonfem;

constexpr SolverKind kSolvers[] = {SolverKind::element, SolverKind::global, SolverKind::hybrid, SolverKind::split};

std::unique_ptr<Executor> executor(int threads) {
  return threads > 1 ? make_thread_pool_executor(threads) : make_serial_executor();
}

struct Run {
  double ms_per_step = 0;    // mean of the steps after the first (which factors)
  long not_converged = 0;    // steps whose solve missed its tolerance and was kept
  long direct = 0;           // solves PCG missed, redone directly
  double iterations = 0;     // per step (split: passes)
  Real min_volume_ratio = 1; // smallest over the run
  VecX x;                    // final positions
};

/// A body from `rest` with the nodes `fixed` pinned, stepped `steps` times at h.
Run run(const std::shared_ptr<const RestModel>& rest, const std::vector<char>& fixed, const SolverSettings& s, Real h,
        int steps, int threads) {
  // Sleep off: the solvers' own steps (a hanging body that comes to rest would otherwise stop being stepped).
  WorldSettings settings{Vec3(0, -9.81, 0), h};
  settings.sleep.enabled = false;
  World world(settings, executor(threads));
  Body& body = world.add_body("body", rest, s);
  body.fixed = fixed;
  Run r;
  double total = 0;
  long iterations = 0;
  for (int n = 0; n < steps; ++n) {
    const StepStatus status = world.step();
    if (status.failed()) {
      std::fprintf(stderr, "bench: %s failed at step %d: %s\n", std::string(to_string(s.kind)).c_str(), n, status.message.c_str());
      std::exit(1);
    }
    const StepProfile& p = world.last_profile();
    if (n > 0) total += p.total_ms;
    iterations += p.iterations;
    r.not_converged += p.unconverged_solves;
    r.direct += p.direct_solves;
    if (n % 10 == 0) r.min_volume_ratio = std::min(r.min_volume_ratio, body.min_volume_ratio());
  }
  r.ms_per_step = total / std::max(1, steps - 1);
  r.iterations = double(iterations) / steps;
  r.x = body.x;
  return r;
}

// ---- 1. the peer's armadillo -------------------------------------------------------------------

struct Armadillo {
  std::shared_ptr<const RestModel> rest;
  std::vector<char> fixed;
};

Armadillo armadillo(const std::string& mesh_path, Real mass_damping) {
  auto mesh = io::read_tetgen(mesh_path);
  if (!mesh) {
    std::fprintf(stderr, "bench: %s\n", mesh.error().message().c_str());
    std::exit(1);
  }
  // The demo's set-up: scale 0.1, turned 180° about y, pinned within 0.02 m of vertex 811.
  const Mat3 turn = Eigen::AngleAxis<Real>(M_PI, Vec3::UnitY()).toRotationMatrix();
  auto rest = RestModel::create(transformed(*mesh, 0.1 * turn, Vec3::Zero()), Material{1e6, 0.33, 1000, mass_damping, 0});
  Armadillo a{rest.value(), {}};
  const Vec3 anchor = a.rest->mesh.nodes.col(811);
  a.fixed.resize(a.rest->num_nodes());
  for (Index i = 0; i < a.rest->num_nodes(); ++i) a.fixed[i] = (a.rest->mesh.nodes.col(i) - anchor).norm() < 0.02;
  return a;
}

/// The folder of the peer's binary (its meshes/ are there, and it runs there).
std::string peer_dir(const std::string& peer) {
  const std::size_t slash = peer.rfind('/');
  return slash == std::string::npos ? "." : peer.substr(0, slash);
}

/// The peer's ms/step from its harness's line "fastcorot: ... X ms/step ...", NaN if it cannot run.
double peer_ms(const std::string& peer, const std::string& mesh_base, int steps, int threads) {
  // Run from the peer's folder (its harness writes anchored.txt there), by the binary's own name.
  const std::string dir = peer_dir(peer), exe = peer.substr(peer.rfind('/') + 1);
  const std::string cmd = "cd \"" + dir + "\" && OMP_NUM_THREADS=" + std::to_string(threads) + " ./\"" + exe + "\" \"" +
                          mesh_base + "\" " + std::to_string(steps) + " 0.1 811 0.02 180 2>/dev/null";
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return std::nan("");
  char line[512];
  double ms = std::nan("");
  while (std::fgets(line, sizeof line, p)) {
    const std::string s(line);
    const auto at = s.find(" ms/step");
    if (s.rfind("fastcorot:", 0) != 0 || at == std::string::npos) continue;
    const auto from = s.rfind(' ', at - 1);
    ms = std::atof(s.substr(from + 1, at - from - 1).c_str());
  }
  pclose(p);
  return ms;
}

void peer_table(const std::string& peer) {
  const Armadillo a = armadillo(peer_dir(peer) + "/meshes/armadillo_4k.node", 0);
  const std::string base = "meshes/armadillo_4k";  // relative to the peer's folder, where it runs
  constexpr int kSteps = 300;
  std::printf("\n1. FastCorotatedFEM's armadillo (%d nodes, %d tets, pinned at one hand, swinging), E = 1e6, nu = 0.33, "
              "h = 10 ms, no damping, %d steps, ms/step\n", a.rest->num_nodes(), a.rest->num_tets(), kSteps);
  const double p1 = peer_ms(peer, base, kSteps, 1), p2 = peer_ms(peer, base, kSteps, 2);
  std::printf("   the peer (one local-global pass per step): %.3f ms at 1 thread, %.3f at 2\n", p1, p2);
  std::printf("   %-8s | %9s %9s | %8s %8s %8s | %9s %9s %s\n", "solver", "1 thread", "2 threads", "/peer(1)", "2t/peer1",
              "2t/peer2", "it/step", "unconv.", "min volume ratio");
  for (SolverKind kind : kSolvers) {
    const Run one = run(a.rest, a.fixed, SolverSettings{kind}, 0.01, kSteps, 1);
    const Run two = run(a.rest, a.fixed, SolverSettings{kind}, 0.01, kSteps, 2);
    std::printf("   %-8s | %9.3f %9.3f | %8.2f %8.2f %8.2f | %9.1f %9ld %.3f\n", std::string(to_string(kind)).c_str(), one.ms_per_step,
                two.ms_per_step, one.ms_per_step / p1, two.ms_per_step / p1, two.ms_per_step / p2, one.iterations,
                one.not_converged, one.min_volume_ratio);
  }
  SolverSettings one_pass{SolverKind::split};
  one_pass.split_tolerance = 0;
  one_pass.split_iterations = 1;
  const Run r = run(a.rest, a.fixed, one_pass, 0.01, kSteps, 1);
  std::printf("   %-8s | %9.3f %9s | %8.2f %8s %8s |   (split_iterations 1: the peer's scheme)\n", "split/1", r.ms_per_step, "",
              r.ms_per_step / p1, "", "");
  std::printf("   targets: split <= 1.0x the peer at 1 thread, <= 0.6x at 2; element <= 10x, hybrid <= 5x, converged on every step\n");
}

// ---- 2. static deflection ------------------------------------------------------------------------

/// Mean y displacement of the nodes in `which` between rest and x.
Real sag(const RestModel& rest, const VecX& x, const std::vector<Index>& which) {
  Real d = 0;
  for (Index i : which) d += rest.mesh.nodes(1, i) - x[3 * i + 1];
  return d / which.size();
}

SolverSettings converged_element() {
  SolverSettings s{SolverKind::element};
  s.pcg.tolerance = 1e-9;
  s.pcg.absolute_tolerance = 0;
  s.pcg.max_iterations = 5000;
  return s;
}

void statics_row(const char* what, const std::shared_ptr<const RestModel>& rest, const std::vector<char>& fixed,
                 const std::vector<Index>& probe, Real h, int steps, Real beam) {
  const Run ref = run(rest, fixed, converged_element(), h, steps, 1);
  const Real d_ref = sag(*rest, ref.x, probe);
  std::printf("   %-26s %6d tets: converged element %.6f m%s\n", what, rest->num_tets(), d_ref,
              beam > 0 ? (" = " + std::to_string(d_ref / beam).substr(0, 5) + " of beam theory").c_str() : "");
  SolverSettings one_pass{SolverKind::split};  // the peer's scheme on our splitting
  one_pass.split_tolerance = 0;
  one_pass.split_iterations = 1;
  std::vector<std::pair<std::string, SolverSettings>> rows;
  for (SolverKind kind : kSolvers) rows.emplace_back(std::string(to_string(kind)), SolverSettings{kind});
  rows.emplace_back("split/1", one_pass);
  for (const auto& [name, settings] : rows) {
    const Run r = run(rest, fixed, settings, h, steps, 1);
    const Real d = sag(*rest, r.x, probe);
    std::printf("     %-8s %.6f m = %.4f of converged%s, %7.3f ms/step, %6.1f it/step, %ld of %d steps unconverged, %ld direct\n",
                name.c_str(), d, d / d_ref,
                beam > 0 ? (", " + std::to_string(d / beam).substr(0, 5) + " of beam").c_str() : "", r.ms_per_step, r.iterations,
                r.not_converged, steps, r.direct);
  }
}

void statics_table(const std::string& peer) {
  std::printf("\n2. static deflection at default settings against the converged element solver (PCG to 1e-9)\n");
  if (!peer.empty()) {
    const Armadillo a = armadillo(peer_dir(peer) + "/meshes/armadillo_4k.node", 10);  // damped to rest
    std::vector<Index> all(a.rest->num_nodes());
    for (Index i = 0; i < a.rest->num_nodes(); ++i) all[i] = i;
    statics_row("armadillo hanging (a=10)", a.rest, a.fixed, all, 0.01, 300, 0);
  }
  // 1 m x 0.1 m x 0.1 m, E = 1e8, nu = 0.3, rho = 1000, h = 0.01 s, mass damping 40, x = 0 pinned;
  // Euler-Bernoulli: w L^4 / (8 E I) with w = rho g A, I = b t^3 / 12.
  const Real beam = 1000 * 9.81 * 0.01 / (8 * 1e8 * (0.1 * 0.001 / 12));
  for (const std::array<Index, 3> cells : {std::array<Index, 3>{40, 5, 5}, std::array<Index, 3>{64, 8, 8}}) {
    auto mesh = make_box_mesh_cells(Vec3(1, 0.1, 0.1), cells);
    auto rest = RestModel::create(transformed(mesh.value(), Mat3::Identity(), Vec3(0.5, 0, 0)), Material{1e8, 0.3, 1000, 40, 0}).value();
    std::vector<char> fixed(rest->num_nodes(), 0);
    std::vector<Index> tip;
    for (Index i = 0; i < rest->num_nodes(); ++i) {
      fixed[i] = rest->mesh.nodes(0, i) < 1e-9;
      if (rest->mesh.nodes(0, i) > 1 - 1e-9) tip.push_back(i);
    }
    statics_row("cantilever tip (E=1e8)", rest, fixed, tip, 0.01, 300, beam);
  }
  std::printf("   targets: split within 5%% of converged; element, hybrid, split within 2%% on the cantilever; every step converged\n");
}

// ---- 3. the first step of a large body -----------------------------------------------------------

void first_step_table() {
  const TetMesh mesh = make_box_mesh(Vec3(2, 0.5, 0.5), 150000).value();
  std::printf("\n3. the first step of a %d-tet box (%d nodes) falling freely, factorisations included, 1 thread:\n",
              mesh.num_tets(), mesh.num_nodes());
  for (SolverKind kind : kSolvers) {
    // A rest model of its own for each solver: factorisations are shared per rest model, and a
    // later solver would otherwise reuse what an earlier one factored.
    auto rest = RestModel::create(mesh, Material{1e6, 0.3, 1000, 0, 0.01}).value();
    World world(WorldSettings{Vec3(0, -9.81, 0), 1.0 / 60}, make_serial_executor());
    world.add_body("box", rest, SolverSettings{kind});
    const auto t0 = std::chrono::steady_clock::now();
    world.step();
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("   %-8s %6.2f s (%ld factorisations)\n", std::string(to_string(kind)).c_str(), s, world.last_profile().factorizations);
  }
  std::printf("   target: under 10 s with every solver\n");
}

}  // namespace

int main(int argc, char** argv) {
  const std::string peer = argc > 1 ? argv[1] : "";
  // TOONFEM_BENCH_SECTIONS=13 runs sections 1 and 3 only (default: all).
  const char* env = std::getenv("TOONFEM_BENCH_SECTIONS");
  const std::string sections = env && *env ? env : "123";
  if (sections.find('1') != std::string::npos) {
    if (peer.empty())
      std::printf("1. skipped: no FastCorotatedFEM build (bench/run.sh builds one from ../shared/peers/fastcorot or "
                  "TOONFEM_FASTCOROT_DIR)\n");
    else
      peer_table(peer);
  }
  if (sections.find('2') != std::string::npos) statics_table(peer);
  if (sections.find('3') != std::string::npos) first_step_table();
  return 0;
}
