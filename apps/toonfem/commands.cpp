#include "commands.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>

#include "toonfem/collide/sphere_tree.hpp"
#include "toonfem/io/animation_export.hpp"
#include "toonfem/io/interrupt.hpp"
#include "toonfem/io/mesh_io.hpp"
#include "toonfem/io/output_folder.hpp"
#include "toonfem/mesh/embedding.hpp"
#include "toonfem/mesh/primitives.hpp"
#include "toonfem/scene/run.hpp"
#include "plugins.hpp"

namespace toonfem::app {
Tetrahedralizer gmsh_tetrahedralizer() {
  // The mesher plugin is loaded when a scene first names a surface, not before.
  return [](const SurfaceMesh& s, Index tets) -> Result<TetMesh> {
    auto mesher = mesher_plugin();
    if (!mesher) return mesher.take_error();
    mesher::TetrahedralizeOptions o;
    o.target_tets = tets;
    o.cancelled = [] { return io::interrupted() != 0; };
    return (*mesher)->tetrahedralize(s, o, nullptr);
  };
}

namespace {

int bad_input(const Error& e) {
  std::cerr << "toonfem: error: " << e.message() << "\n";
  return kExitBadInput;
}

/// "obj,pc2" → {"obj", "pc2"}; "none" → {}; repeated names once.
Result<std::vector<std::string>> parse_export_list(const std::string& list) {
  std::vector<std::string> out;
  if (list == "none") return out;
  std::size_t start = 0;
  while (start <= list.size()) {
    const std::size_t end = std::min(list.find(',', start), list.size());
    const std::string name = list.substr(start, end - start);
    if (!io::is_export_format(name))
      return Error{"unknown export '" + name + "' (expected obj, pc2, gltf, vtk or none)", "", 0, "--export"};
    if (std::find(out.begin(), out.end(), name) == out.end()) out.push_back(name);
    start = end + 1;
  }
  return out;
}

/// A plugin the command needs is missing or unloadable: the installation, not the input, is at fault.
int plugin_missing(const Error& e) {
  std::cerr << "toonfem: error: " << e.message() << "\n";
  return kExitFailure;
}

/// An error, or the stop a SIGINT/SIGTERM asked for (exit 128 + signal; docs/rendering.md).
int failed(const Error& e) {
  if (!io::interrupted()) return bad_input(e);
  std::cerr << "toonfem: " << io::interrupted_error().reason << ": stopped; this run's temporary files are removed and "
            << "nothing is claimed complete\n";
  return io::interrupted_exit_code();
}


}  // namespace

int mesh_command(const MeshArgs& a) {
  if (!io::is_tet_mesh_path(a.output)) return bad_input(Error{"output must end in .msh, .node or .vtk", a.output});
  TetMesh mesh;
  if (io::is_tet_mesh_path(a.input)) {
    if (a.tets > 0) return bad_input(Error{"--tets applies to surfaces; the input is already a tet mesh", a.input});
    auto m = io::read_tet_mesh(a.input);
    if (!m) return bad_input(m.error());
    mesh = std::move(*m);
  } else if (a.lattice) {
    // Open or multi-part surfaces: a lattice cage that encloses them (embed the surface to draw it).
    auto surface = io::read_surface(a.input);
    if (!surface) return bad_input(surface.error());
    auto m = make_lattice_cage(*surface, a.tets > 0 ? static_cast<Index>(a.tets) : 1000);
    if (!m) return bad_input(m.take_error().in_file(a.input));
    mesh = std::move(*m);
    auto emb = embed_surface(mesh, *surface);
    if (emb)
      std::cout << a.input << ": " << surface->num_vertices() << " surface vertices embedded, " << emb->outside
                << " outside the cage (at most " << emb->max_outside_distance << " m away)\n";
  } else {
    auto surface = io::read_surface(a.input);
    if (!surface) return bad_input(surface.error());
    auto mesher = mesher_plugin();
    if (!mesher) return plugin_missing(mesher.error());
    mesher::TetrahedralizeOptions o;
    o.target_tets = a.tets > 0 ? static_cast<Index>(a.tets) : 1000;
    o.timeout_s = a.timeout_s;
    o.cancelled = [] { return io::interrupted() != 0; };
    mesher::TetrahedralizeReport report;
    auto m = (*mesher)->tetrahedralize(*surface, o, &report);
    if (!m) return failed(m.take_error().in_file(a.input));
    const double ratio = double(m->num_tets()) / o.target_tets;
    if (ratio < 0.75 || ratio > 1.25) {
      std::cerr << "toonfem: error: " << a.input << ": gmsh gave " << m->num_tets() << " tets for a target of "
                << o.target_tets << " after " << report.attempts << " attempts (outside ±25%); nothing written\n";
      return kExitFailure;
    }
    mesh = std::move(*m);
  }
  const bool msh22 = a.msh_version == "2.2" && std::filesystem::path(a.output).extension() == ".msh";
  if (io::interrupted()) return failed(io::interrupted_error());
  auto s = msh22 ? io::write_msh(mesh, a.output, io::MshVersion::v22) : io::write_tet_mesh(mesh, a.output);
  if (!s) return bad_input(s.error());
  std::cout << "wrote " << a.output << ": " << mesh.num_nodes() << " nodes, " << mesh.num_tets() << " tets, "
            << mesh.boundary.size() << " boundary faces\n";
  return kExitOk;
}

namespace {

struct TreeFigures {
  SphereTreeSettings settings;
  SphereTreeStats stats;
  double build_ms = 0;
};

/// Both sphere-tree methods (default branching and leaf size) built over the mesh's boundary.
std::vector<TreeFigures> sphere_tree_figures(const TetMesh& mesh, Real volume) {
  std::vector<TreeFigures> out;
  for (SphereTreeSettings s : {SphereTreeSettings{SphereTreeMethod::octree, 8, 10, 4}, SphereTreeSettings{}}) {
    auto tree = SphereTree::build(flatten(mesh.nodes), mesh.boundary, s);
    if (tree) out.push_back({s, tree->stats(volume), tree->build_ms()});
  }
  return out;
}

}  // namespace

int info_command(const InfoArgs& a) {
  auto mesh = io::read_tet_mesh(a.mesh);
  if (!mesh) return bad_input(mesh.error());
  const MeshQuality q = mesh_quality(*mesh);
  const std::vector<TreeFigures> trees = sphere_tree_figures(*mesh, q.volume);
  if (a.json) {
    nlohmann::json j = {{"file", a.mesh},
                        {"nodes", q.nodes},
                        {"tets", q.tets},
                        {"boundary_faces", q.boundary_faces},
                        {"volume", q.volume},
                        {"bbox", {{q.bbox_min.x(), q.bbox_min.y(), q.bbox_min.z()}, {q.bbox_max.x(), q.bbox_max.y(), q.bbox_max.z()}}},
                        {"tet_volume", {q.min_tet_volume, q.max_tet_volume}},
                        {"dihedral_deg", {q.min_dihedral_deg, q.max_dihedral_deg}},
                        {"inverted", q.inverted},
                        {"degenerate", q.degenerate},
                        {"unreferenced_nodes", q.unreferenced_nodes},
                        {"non_manifold_boundary_edges", q.boundary_edges_not_manifold}};
    j["sphere_trees"] = nlohmann::json::array();
    for (const TreeFigures& t : trees)
      j["sphere_trees"].push_back({{"method", to_string(t.settings.method)},
                                   {"branching", t.settings.branching},
                                   {"leaf_size", t.settings.leaf_size},
                                   {"nodes", t.stats.nodes},
                                   {"leaves", t.stats.leaves},
                                   {"depth", t.stats.depth},
                                   {"leaf_volume_ratio", t.stats.leaf_volume_ratio},
                                   {"root_volume_ratio", t.stats.root_volume_ratio},
                                   {"mean_leaf_radius", t.stats.mean_leaf_radius},
                                   {"build_ms", t.build_ms}});
    std::cout << j.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) << "\n";  // a path need not be UTF-8
    return kExitOk;
  }
  std::printf("%s\n", a.mesh.c_str());
  std::printf("  nodes %d, tets %d, boundary faces %d\n", q.nodes, q.tets, q.boundary_faces);
  std::printf("  volume %.6g m^3, bounding box [%.4g %.4g %.4g] .. [%.4g %.4g %.4g]\n", q.volume, q.bbox_min.x(),
              q.bbox_min.y(), q.bbox_min.z(), q.bbox_max.x(), q.bbox_max.y(), q.bbox_max.z());
  std::printf("  tet volume %.4g .. %.4g m^3, dihedral angles %.2f .. %.2f deg\n", q.min_tet_volume, q.max_tet_volume,
              q.min_dihedral_deg, q.max_dihedral_deg);
  std::printf("  inverted %d, degenerate %d, unreferenced nodes %d, non-manifold boundary edges %d\n", q.inverted,
              q.degenerate, q.unreferenced_nodes, q.boundary_edges_not_manifold);
  for (const TreeFigures& t : trees)
    std::printf("  sphere tree %-7s (branching %d): %d leaves, depth %d, leaf spheres %.2fx the volume (root %.2fx), "
                "mean leaf radius %.3g m, built in %.2f ms\n",
                std::string(to_string(t.settings.method)).c_str(), t.settings.branching, t.stats.leaves, t.stats.depth,
                t.stats.leaf_volume_ratio, t.stats.root_volume_ratio, t.stats.mean_leaf_radius, t.build_ms);
  return kExitOk;
}

int run_command(const RunArgs& a) {
  auto scene = load_scene(a.scene);
  if (!scene) return bad_input(scene.error());
  if (a.duration) {
    // The override obeys the scene key's rules: positive, finite, at most kMaxSteps steps.
    if (auto s = validate_duration(*a.duration, scene->world.time_step, "--duration"); !s) return bad_input(s.error());
    scene->duration = *a.duration;
  }
  RunOptions opt;
  if (!a.solver.empty()) opt.solver = *parse_solver_kind(a.solver);
  opt.threads = a.threads;
  const bool bar = !a.quiet && ::isatty(STDERR_FILENO);
  if (!a.quiet)
    opt.factor_progress = [](const FactorProgress& p) {
      std::fprintf(stderr, "%s  factorising %s: %d unknowns, %.2g flops, %.0f s%s", ::isatty(STDERR_FILENO) ? "\r" : "",
                   p.what.c_str(), p.unknowns, p.flops, p.elapsed_s, p.done ? " done\n" : (::isatty(STDERR_FILENO) ? "" : "\n"));
    };
  if (bar)
    opt.progress = [](long done, long total) {
      const int width = 40, filled = static_cast<int>(width * done / total);
      std::fprintf(stderr, "\r  [%.*s%*s] %ld/%ld steps", filled, "########################################", width - filled,
                   "", done, total);
      if (done == total) std::fprintf(stderr, "\n");
    };
  // Rendering: what the scene's output asks for, or the command line.
  if (a.video) scene->output.video = true;
  if (a.frames) scene->output.frames = true;
  if (a.timelapse) scene->output.timelapse = *a.timelapse;
  if (a.no_render) scene->output.video = scene->output.frames = false, scene->output.timelapse = 0;
  if (a.no_sleep) scene->world.sleep.enabled = false;
  if (a.exports) {
    auto formats = parse_export_list(*a.exports);
    if (!formats) return bad_input(formats.error());
    scene->output.exports = std::move(*formats);
  }
  const std::string out_dir = a.out.empty() ? (std::filesystem::path("out") / scene->name).string() : a.out;
  // The folder first (locked, swept, an earlier run's outputs removed), then the video in it.
  auto folder = io::OutputFolder::open(out_dir, scene->name);
  if (!folder) return bad_input(folder.error());
  opt.folder = folder->get();
  std::unique_ptr<RunRenderer> output;
  if (scene->output.video || scene->output.frames || scene->output.timelapse >= 2) {
    const long steps = std::max<long>(1, std::lround(scene->duration / scene->world.time_step));
    const long frames = 1 + static_cast<long>(std::floor(steps * scene->world.time_step * scene->output.fps + 1e-9));
    auto renderer = render_plugin();
    if (!renderer) {
      std::cerr << "toonfem: cannot render: " << renderer.error().message() << "\n";
      return kExitFailure;
    }
    auto o = (*renderer)->create_run_renderer(*scene, out_dir, frames);
    if (!o) {
      std::cerr << "toonfem: cannot render: " << o.error().message() << "\n";
      return kExitFailure;
    }
    output = std::move(*o);
    opt.on_frame = [&](const World& world, long k) { return output->on_frame(world, k); };
    // The video is closed and the still drawn before stats.json, from the run's final world.
    opt.on_finish = [&](const World& world) { return output->finish(world); };
  }
  opt.out_dir = out_dir;
  auto summary = run_scene(*scene, opt, gmsh_tetrahedralizer());
  if (!summary) return failed(summary.error());
  const RunSummary& s = *summary;
  if (!a.quiet) {
    std::printf("%s: %s, %ld steps of %.4g s in %.2f s wall (%.3f ms/step: rotations %.3f, forces %.3f, solve %.3f, "
                "collision %.3f, factor %.3f; the run's checks %.3f)\n",
                scene->name.c_str(), s.status.c_str(), s.steps, s.time_step, s.wall_time_s, s.mean_profile.total_ms,
                s.mean_profile.rotations_ms, s.mean_profile.forces_ms, s.mean_profile.solve_ms, s.mean_profile.collision_ms,
                s.mean_profile.factor_ms, s.diagnostics_ms);
    for (const std::string& w : s.warnings) std::printf("  warning: %s\n", w.c_str());
    for (const BodyRunStats& b : s.bodies)
      std::printf("  %-12s %5d nodes %6d tets  final box [%.3f %.3f %.3f]..[%.3f %.3f %.3f]  min volume ratio %.3f\n",
                  b.name.c_str(), b.nodes, b.tets, b.aabb_min.x(), b.aabb_min.y(), b.aabb_min.z(), b.aabb_max.x(),
                  b.aabb_max.y(), b.aabb_max.z(), b.min_volume_ratio);
    std::string extra;
    if (scene->output.video) extra += ", " + scene->name + ".mp4 (" + output->video_codec() + ")";
    if (scene->output.frames) extra += ", frames/";
    if (scene->output.timelapse >= 2) extra += ", timelapse.png";
    if (!scene->output.exports.empty()) extra += ", exports/";
    std::printf("outputs in %s/ (stats.json, trace/, final/%s)\n", s.out_dir.c_str(), extra.c_str());
  }
  if (s.failed()) {
    std::cerr << "toonfem: simulation failed: " << s.message << "\n";
    return kExitFailure;
  }
  return kExitOk;
}

int view_command(const ViewArgs& a) {
  auto viewer = viewer_plugin();
  if (!viewer) return plugin_missing(viewer.error());
  return (*viewer)->view(a, gmsh_tetrahedralizer());
}

int bench_command(const BenchArgs& a) {
  auto scene = load_scene(a.scene);
  if (!scene) return bad_input(scene.error());
  if (!a.solver.empty())
    for (BodySpec& b : scene->bodies) b.solver.kind = *parse_solver_kind(a.solver);
  if (a.no_sleep) scene->world.sleep.enabled = false;
  auto world = build_world(*scene, gmsh_tetrahedralizer(), make_thread_pool_executor(a.threads));
  if (!world) return bad_input(world.take_error().in_file(scene->source));
  StepProfile sum;
  for (long i = 0; i < a.steps; ++i) {
    if ((*world)->step().failed()) {
      std::cerr << "toonfem: simulation failed at step " << i << "\n";
      return kExitFailure;
    }
    sum += (*world)->last_profile();
  }
  const StepProfile p = sum.scaled(1.0 / a.steps);
  long tets = 0;
  for (Index b = 0; b < (*world)->num_bodies(); ++b) tets += (*world)->body(b).rest().num_tets();
  std::printf("%s: %d bodies, %ld tets, %ld steps, ms per step:\n", scene->name.c_str(), (*world)->num_bodies(), tets, a.steps);
  std::printf("  external %.4f  control %.4f  factor %.4f  rotations %.4f  forces %.4f  solve %.4f  collision %.4f  "
              "integrate %.4f  total %.4f  (PCG iterations %.1f, direct solves %ld)\n",
              p.external_ms, p.control_ms, p.factor_ms, p.rotations_ms, p.forces_ms, p.solve_ms, p.collision_ms,
              p.integrate_ms, p.total_ms, double(sum.iterations) / a.steps, sum.direct_solves);
  std::printf("  collision: refit %.4f  broad %.4f  narrow %.4f  response %.4f  (body contact rounds %.2f, in contact space %.2f)\n",
              p.refit_ms, p.broad_ms, p.narrow_ms, p.response_ms, p.contact_rounds, p.contact_space_rounds);
  std::printf("  bodies asleep %.1f of %d per step (--no-sleep steps every body)\n", double(sum.sleeping_bodies) / a.steps,
              (*world)->num_bodies());
  return kExitOk;
}

}  // namespace toonfem::app
