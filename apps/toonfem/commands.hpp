// The subcommands of the toonfem command line (DESIGN §10). Each returns the process exit code:
// 0 success, 1 simulation failure, 2 bad input (with a message naming the file/field/line).
#pragma once

#include <optional>
#include <string>

namespace toonfem::app {

constexpr int kExitOk = 0, kExitFailure = 1, kExitBadInput = 2;

struct MeshArgs { std::string input, output; long tets = 0; std::string msh_version = "4.1"; double timeout_s = 300; };
struct InfoArgs { std::string mesh; bool json = false; };
struct RunArgs {
  std::string scene, out, solver;
  std::optional<double> duration;
  int threads = 1;
  bool quiet = false;
  bool video = false, frames = false, no_render = false;
  std::optional<int> timelapse;
};
struct BenchArgs { std::string scene, solver; long steps = 300; int threads = 1; };

int mesh_command(const MeshArgs& args);
int info_command(const InfoArgs& args);
int run_command(const RunArgs& args);
int bench_command(const BenchArgs& args);

}  // namespace toonfem::app
