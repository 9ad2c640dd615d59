// The subcommands of the toonfem command line (DESIGN §10). Each returns the process exit code:
// 0 success, 1 simulation failure, 2 bad input (with a message naming the file/field/line).
#pragma once

#include <optional>
#include <string>

#include "toonfem/scene/scene.hpp"

namespace toonfem::app {

constexpr int kExitOk = 0, kExitFailure = 1, kExitBadInput = 2;

struct MeshArgs { std::string input, output; long tets = 0; std::string msh_version = "4.1"; double timeout_s = 300; bool lattice = false; };
struct InfoArgs { std::string mesh; bool json = false; };
struct RunArgs {
  std::string scene, out, solver;
  std::optional<double> duration;
  int threads = 1;
  bool quiet = false;
  bool video = false, frames = false, no_render = false;
  bool no_sleep = false;  ///< --no-sleep: every body is stepped every step (the scene's sleep.enabled = false)
  std::optional<int> timelapse;
  std::optional<std::string> exports;  ///< --export: comma-separated formats (or "none"), replacing output.export
};
struct BenchArgs { std::string scene, solver; long steps = 300; int threads = 1; bool no_sleep = false; };

int mesh_command(const MeshArgs& args);
int info_command(const InfoArgs& args);
int run_command(const RunArgs& args);
int bench_command(const BenchArgs& args);

struct ViewArgs {
  std::string scene;
  int width = 1280, height = 720;
  std::string keys;        ///< scripted keys, one per frame: ' ' play/pause, s step, r reload, q quit, p nothing
  std::string screenshot;  ///< PNG of the last frame
  long max_frames = 0;     ///< stop after this many frames (0: run until closed)
};
int view_command(const ViewArgs& args);

/// The gmsh tetrahedraliser for scenes that name a surface: loads the mesher plugin on its first call.
Tetrahedralizer gmsh_tetrahedralizer();

}  // namespace toonfem::app
