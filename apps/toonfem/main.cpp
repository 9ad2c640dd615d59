// toonfem: run, mesh, inspect and benchmark cartoon-deformation scenes.
//
// Every error reaches the user as one line naming the file, line or key, with the exit status of
// DESIGN §10: the commands return Result errors, and the one handler below turns anything thrown
// past them (an allocation that failed, a library's exception) into the same kind of line.
#include <CLI/CLI.hpp>
#include <csignal>
#include <cstdlib>
#include <iostream>
#include <new>

#include "commands.hpp"
#include "toonfem/io/interrupt.hpp"
#include "toonfem/mesh/primitives.hpp"

namespace {

/// CLI11's Range lets NaN through (every comparison with NaN is false); this one does not.
CLI::Validator finite_in(double lo, double hi) {
  return CLI::Validator(
      [lo, hi](std::string& text) -> std::string {
        char* end = nullptr;
        const double v = std::strtod(text.c_str(), &end);
        if (end == text.c_str() || *end != '\0') return "'" + text + "' is not a number";
        if (!(v >= lo && v <= hi)) return "must be a number from " + CLI::detail::to_string(lo) + " to " + CLI::detail::to_string(hi);
        return {};
      },
      "NUMBER in [" + CLI::detail::to_string(lo) + ", " + CLI::detail::to_string(hi) + "]");
}

/// A path option given as "" is a mistake, not "use the default" (it was, silently).
CLI::Validator non_empty_path() {
  return CLI::Validator([](std::string& text) -> std::string { return text.empty() ? "an empty path" : std::string(); }, "PATH");
}

}  // namespace

int main(int argc, char** argv) {
  using namespace toonfem::app;
  CLI::App app{"toonfem — physically based cartoon deformation (co-rotational FEM, squash and stretch)"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "toonfem 0.1.0");

  MeshArgs mesh;
  auto* mesh_cmd = app.add_subcommand("mesh", "Tetrahedralise a surface (OBJ/PLY/STL/OFF/glTF) or convert a tet mesh");
  mesh_cmd->add_option("input", mesh.input, "surface or tet mesh (.node/.ele/.msh/.vtk)")->required();
  mesh_cmd->add_option("-o,--output", mesh.output, "output tet mesh; its extension picks the format (.msh, .node, .vtk)")
      ->required()
      ->check(non_empty_path());
  mesh_cmd->add_option("--tets", mesh.tets, "target number of tetrahedra (surfaces; result within ±25%)")
      ->check(CLI::Range(4L, static_cast<long>(toonfem::kMaxPrimitiveTets)));  // as the scene's "tets"
  mesh_cmd->add_option("--timeout", mesh.timeout_s, "seconds gmsh may take before it is stopped")->check(finite_in(1.0, 86400.0));
  mesh_cmd->add_flag("--lattice", mesh.lattice,
                     "a lattice cage that encloses any surface (open, multi-part) instead of gmsh's fill");
  mesh_cmd->add_option("--msh-version", mesh.msh_version, "version of a written .msh file: 4.1 or 2.2")->check(CLI::IsMember({"4.1", "2.2"}));

  InfoArgs info;
  auto* info_cmd = app.add_subcommand("info", "Mesh statistics and quality: counts, volume, bounds, dihedral angles, bad elements");
  info_cmd->add_option("mesh", info.mesh, "tet mesh (.node/.ele/.msh/.vtk)")->required();
  info_cmd->add_flag("--json", info.json, "print JSON instead of text");

  RunArgs run;
  auto* run_cmd = app.add_subcommand("run", "Simulate a scene headless and write stats.json, traces and final nodes");
  run_cmd->add_option("scene", run.scene, "scene file (JSON)")->required();
  run_cmd->add_option("-o,--out", run.out, "output folder (default out/<scene name>)")->check(non_empty_path());
  run_cmd->add_option("--duration", run.duration, "simulated time in seconds (overrides the scene; the scene key's rules apply)")
      ->check(finite_in(1e-9, 1e12));
  run_cmd->add_option("--solver", run.solver, "override every body's solver")->check(CLI::IsMember({"element", "global", "hybrid", "split"}));
  run_cmd->add_option("--threads", run.threads, "worker threads over bodies (results do not depend on it)")->check(CLI::Range(1, 256));
  run_cmd->add_flag("-q,--quiet", run.quiet, "no progress or summary");
  run_cmd->add_flag("--video", run.video, "render <scene>.mp4 (as output.video)");
  run_cmd->add_flag("--frames", run.frames, "render frames/frame_<k>.png (as output.frames)");
  run_cmd->add_option("--timelapse", run.timelapse, "render timelapse.png with N moments overlaid (as output.timelapse)")
      ->check(CLI::Range(2, 200));
  run_cmd->add_flag("--no-render", run.no_render, "render nothing, whatever the scene asks");
  run_cmd->add_flag("--no-sleep", run.no_sleep, "step every body every step: bodies at rest do not sleep (as sleep.enabled false)");
  run_cmd->add_option("--export", run.exports,
                      "exports to write, comma-separated: obj, pc2, gltf, vtk (or none); replaces output.export");

  ViewArgs view;
  auto* view_cmd = app.add_subcommand("view", "Watch and tune a scene interactively (a window; under Xvfb without a display)");
  view_cmd->add_option("scene", view.scene, "scene file (JSON)")->required();
  view_cmd->add_option("--width", view.width, "window width")->check(CLI::Range(64, 8192));
  view_cmd->add_option("--height", view.height, "window height")->check(CLI::Range(64, 8192));
  view_cmd->add_option("--keys", view.keys, "scripted keys, one per frame: ' ' play/pause, s step, r reload, q quit, p none");
  view_cmd->add_option("--screenshot", view.screenshot, "save the last frame as PNG");
  view_cmd->add_option("--max-frames", view.max_frames, "stop after N frames")->check(CLI::Range(0L, 100000000L));

  BenchArgs bench;
  auto* bench_cmd = app.add_subcommand("bench", "Time a scene's steps and print milliseconds per phase");
  bench_cmd->add_option("scene", bench.scene, "scene file (JSON)")->required();
  bench_cmd->add_option("--steps", bench.steps, "steps to time")->check(CLI::Range(1, 1000000));
  bench_cmd->add_option("--solver", bench.solver, "override every body's solver")->check(CLI::IsMember({"element", "global", "hybrid", "split"}));
  bench_cmd->add_option("--threads", bench.threads, "worker threads over bodies")->check(CLI::Range(1, 256));
  bench_cmd->add_flag("--no-sleep", bench.no_sleep, "step every body every step (bodies at rest do not sleep)");

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return kExitBadInput;
  }
  // A file-size limit (ulimit -f) then fails a write with EFBIG, reported like a full disk,
  // instead of killing the process between a temporary file and its rename.
  std::signal(SIGXFSZ, SIG_IGN);
  const std::string& input = *mesh_cmd ? mesh.input : *info_cmd ? info.mesh : *run_cmd ? run.scene : *bench_cmd ? bench.scene : view.scene;
  try {
    if (*mesh_cmd || *run_cmd) toonfem::io::install_interrupt_handlers();  // the commands that write files
    if (*mesh_cmd) return mesh_command(mesh);
    if (*info_cmd) return info_command(info);
    if (*run_cmd) return run_command(run);
    if (*bench_cmd) return bench_command(bench);
    if (*view_cmd) return view_command(view);
  } catch (const std::bad_alloc&) {
    std::cerr << "toonfem: error: " << input << ": out of memory (the input asks for more than this machine has)\n";
    return kExitBadInput;
  } catch (const std::exception& e) {
    std::cerr << "toonfem: error: " << input << ": " << e.what() << "\n";
    return kExitBadInput;
  } catch (...) {
    std::cerr << "toonfem: error: " << input << ": unexpected error\n";
    return kExitBadInput;
  }
  return kExitBadInput;
}
