// The command line end to end: exit codes (0 ok, 2 bad input, 1 failure), messages that name the
// file and field, outputs on disk.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <thread>

namespace {

namespace fs = std::filesystem;

struct Output {
  int code;
  std::string text;  // stdout and stderr
};

/// Runs an executable with args, stdout and stderr together.
Output run_exe(const std::string& exe, const std::string& args) {
  const std::string cmd = exe + " " + args + " 2>&1";
  Output out{-1, ""};
  FILE* pipe = popen(cmd.c_str(), "r");
  if (!pipe) return out;
  std::array<char, 4096> buf;
  while (std::fgets(buf.data(), buf.size(), pipe)) out.text += buf.data();
  const int status = pclose(pipe);
  out.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return out;
}

Output run(const std::string& args) { return run_exe(TOONFEM_EXE, args); }

fs::path work() {
  const fs::path p = fs::path(TOONFEM_BINARY_DIR) / "test_cli";
  fs::create_directories(p);
  return p;
}

std::string write(const std::string& name, const std::string& text) {
  const fs::path p = work() / name;
  std::ofstream(p) << text;
  return p.string();
}

TEST(Cli, HelpOnEverySubcommand) {
  for (const char* sub : {"", "mesh", "info", "run", "bench", "view"}) {
    const Output o = run(std::string(sub) + " --help");
    EXPECT_EQ(o.code, 0) << sub;
    EXPECT_NE(o.text.find("Usage"), std::string::npos) << sub;
  }
  EXPECT_EQ(run("frobnicate").code, 2);
  EXPECT_EQ(run("run").code, 2);  // missing argument
}

TEST(Cli, RunsTheDefaultSceneAndWritesItsOutputs) {
  const fs::path out = work() / "drop";
  fs::remove_all(out);
  const Output o = run("run " + std::string(TOONFEM_SOURCE_DIR) + "/scenes/drop.json --duration 1 --out " + out.string());
  ASSERT_EQ(o.code, 0) << o.text;
  EXPECT_NE(o.text.find("outputs in"), std::string::npos);
  std::ifstream in(out / "stats.json");
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j["status"], "ok");
  EXPECT_EQ(j["steps"], 60);
  // Every step solves the ball at least once (more where its contacts change).
  EXPECT_GE(j["solver"]["mean_solves"].get<double>(), 1.0);
  EXPECT_TRUE(fs::exists(out / "trace" / "ball.csv"));
  EXPECT_TRUE(fs::exists(out / "final" / "ball.node"));
  // The final nodes read back as a .node file with the body's node count.
  std::ifstream node(out / "final" / "ball.node");
  long count = 0;
  node >> count;
  EXPECT_EQ(count, j["bodies"][0]["nodes"].get<long>());
}

TEST(Cli, RunTakesDashOAsItsOutputFolder) {
  // As `mesh -o` names its output: `run -o DIR` is `run --out DIR`.
  const fs::path out = work() / "drop_o";
  fs::remove_all(out);
  const Output o = run("run " + std::string(TOONFEM_SOURCE_DIR) + "/scenes/drop.json --duration 0.1 -q --no-render -o " + out.string());
  ASSERT_EQ(o.code, 0) << o.text;
  EXPECT_TRUE(fs::exists(out / "stats.json"));
  EXPECT_EQ(run("run " + std::string(TOONFEM_SOURCE_DIR) + "/scenes/drop.json -o \"\"").code, 2);
}

TEST(Cli, ABodyAtRestSleepsUnlessTold) {
  const std::string scene = write("rest.json", R"({
    "name": "rest", "duration": 2.0,
    "bodies": [{"name": "ball", "primitive": {"shape": "sphere", "radius": 0.2, "tets": 200}, "position": [0, 0.21, 0],
                "material": {"young_modulus": 1e5, "stiffness_damping": 0.01}, "solver": "global"}],
    "obstacles": [{"name": "ground", "type": "plane", "normal": [0, 1, 0], "offset": 0, "friction": 0.5}]
  })");
  const auto stats = [&](const std::string& flags) {
    const fs::path out = work() / "rest";
    fs::remove_all(out);
    const Output o = run("run " + scene + " -q --no-render --out " + out.string() + flags);
    EXPECT_EQ(o.code, 0) << o.text;
    std::ifstream in(out / "stats.json");
    return nlohmann::json::parse(in);
  };
  const auto asleep = stats("");
  EXPECT_GT(asleep["sleep"]["all_asleep_steps"].get<long>(), 30);  // asleep well before 2 s
  EXPECT_GT(asleep["sleep"]["mean_bodies_asleep"].get<double>(), 0.25);
  const auto awake = stats(" --no-sleep");
  EXPECT_EQ(awake["sleep"]["all_asleep_steps"].get<long>(), 0);
  EXPECT_EQ(awake["sleep"]["mean_bodies_asleep"].get<double>(), 0);
  EXPECT_GT(awake["solver"]["mean_solves"].get<double>(), asleep["solver"]["mean_solves"].get<double>());
  // The scene key says the same.
  const std::string off = write("rest_awake.json", R"({
    "name": "rest_awake", "duration": 2.0, "sleep": {"enabled": false},
    "bodies": [{"name": "ball", "primitive": {"shape": "sphere", "radius": 0.2, "tets": 200}, "position": [0, 0.21, 0]}],
    "obstacles": [{"name": "ground", "type": "plane", "normal": [0, 1, 0], "offset": 0}]
  })");
  const fs::path out = work() / "rest_awake";
  ASSERT_EQ(run("run " + off + " -q --no-render --out " + out.string()).code, 0);
  std::ifstream in(out / "stats.json");
  EXPECT_EQ(nlohmann::json::parse(in)["sleep"]["all_asleep_steps"].get<long>(), 0);
  const Output bad = run("run " + write("rest_bad.json", R"({"name": "rest_bad", "sleep": {"speed": -1},
    "bodies": [{"name": "ball", "primitive": {"shape": "sphere", "radius": 0.2, "tets": 200}}]})") + " -q --no-render");
  EXPECT_EQ(bad.code, 2) << bad.text;
  EXPECT_NE(bad.text.find("sleep.speed"), std::string::npos) << bad.text;
}

TEST(Cli, SolverOverrideAndBench) {
  const std::string scene = std::string(TOONFEM_SOURCE_DIR) + "/scenes/drop.json";
  for (const char* solver : {"element", "global", "hybrid"}) {
    const Output o = run("run " + scene + " --duration 0.2 -q --solver " + solver + " --out " + (work() / solver).string());
    EXPECT_EQ(o.code, 0) << o.text;
  }
  const Output b = run("bench " + scene + " --steps 20");
  EXPECT_EQ(b.code, 0) << b.text;
  EXPECT_NE(b.text.find("rotations"), std::string::npos);
  EXPECT_EQ(run("run " + scene + " --solver magic").code, 2);
}

TEST(Cli, ExportFlagReplacesTheScenesExports) {
  const std::string scene = std::string(TOONFEM_SOURCE_DIR) + "/scenes/fig5.json";  // asks for gltf
  const fs::path out = work() / "export_flag";
  fs::remove_all(out);
  Output o = run("run " + scene + " --duration 0.1 -q --no-render --export pc2,vtk,pc2 --out " + out.string());
  ASSERT_EQ(o.code, 0) << o.text;
  EXPECT_TRUE(fs::exists(out / "exports" / "bunny.pc2"));
  EXPECT_TRUE(fs::exists(out / "exports" / "fig5.pvd"));
  EXPECT_FALSE(fs::exists(out / "exports" / "fig5.glb"));
  fs::remove_all(out);
  o = run("run " + scene + " --duration 0.1 -q --no-render --export none --out " + out.string());
  ASSERT_EQ(o.code, 0) << o.text;
  EXPECT_FALSE(fs::exists(out / "exports"));
  o = run("run " + scene + " --duration 0.1 -q --no-render --export gltf,fbx");
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.text.find("--export: unknown export 'fbx'"), std::string::npos) << o.text;
}

TEST(Cli, BadScenesExitTwoNamingTheProblem) {
  const std::string unknown = write("unknown.json", R"({"bodies": [{"name": "a", "primitive": {"shape": "sphere", "radius": 1, "tets": 84}, "colour": 1}]})");
  Output o = run("run " + unknown);
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.text.find("unknown.json"), std::string::npos) << o.text;
  EXPECT_NE(o.text.find("bodies[0].colour"), std::string::npos) << o.text;
  const std::string broken = write("broken.json", "{\n\"name\": \"x\",\n\n\"bodies\": [\n}\n");
  o = run("run " + broken);
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.text.find("broken.json:5"), std::string::npos) << o.text;
  o = run("run " + (work() / "missing.json").string());
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.text.find("cannot open"), std::string::npos);
}

TEST(Cli, ABadOutputStyleExitsTwoNamingItsKeyAndTheSmearSceneRenders) {
  const std::string bad = write("bad_style.json", R"({"bodies": [{"name": "a", "primitive": {"shape": "sphere", "tets": 84}}],
    "output": {"frames": true, "style": {"speed_lines": {"count": 0}}}})");
  const fs::path out = work() / "bad_style";
  fs::remove_all(out);
  Output o = run("run " + bad + " --out " + out.string());
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.text.find("bad_style.json"), std::string::npos) << o.text;
  EXPECT_NE(o.text.find("output.style.speed_lines.count: must be in [1, 64]"), std::string::npos) << o.text;
  EXPECT_FALSE(fs::exists(out / "frames")) << "nothing rendered";
  const fs::path smear = work() / "smear";
  fs::remove_all(smear);
  o = run("run " + std::string(TOONFEM_SOURCE_DIR) + "/scenes/smear.json --frames --duration 0.2 -q --out " + smear.string());
  EXPECT_EQ(o.code, 0) << o.text;
  EXPECT_TRUE(fs::exists(smear / "frames" / "frame_00004.png"));  // 24 fps
  EXPECT_TRUE(fs::exists(smear / "timelapse.png"));
}

TEST(Cli, MeshConvertsAndInfoReports) {
  const std::string a = (work() / "box.vtk").string(), b = (work() / "box.msh").string(), c = (work() / "box.node").string();
  // A tet mesh to start from: the box primitive of a scene's final nodes would do, but mesh writes one directly.
  const std::string surface = write("tet.off", "OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n");
  Output o = run("mesh " + surface + " -o " + b + " --tets 200");
  ASSERT_EQ(o.code, 0) << o.text;
  o = run("mesh " + b + " -o " + a);
  ASSERT_EQ(o.code, 0) << o.text;
  o = run("mesh " + a + " -o " + c);
  ASSERT_EQ(o.code, 0) << o.text;
  o = run("info " + c + " --json");
  ASSERT_EQ(o.code, 0) << o.text;
  const auto j = nlohmann::json::parse(o.text);
  EXPECT_NEAR(j["volume"].get<double>(), 1.0 / 6, 1e-3);
  EXPECT_NEAR(j["tets"].get<double>(), 200, 50);
  EXPECT_EQ(j["inverted"], 0);
  o = run("info " + b);
  EXPECT_EQ(o.code, 0);
  EXPECT_NE(o.text.find("dihedral"), std::string::npos);
  const std::string bad = write("bad.msh", "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n1\n1 0 0 q\n$EndNodes\n");
  o = run("info " + bad);
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.text.find("bad.msh:6"), std::string::npos) << o.text;
  const std::string open = write("open.off", "OFF\n4 3 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n");
  o = run("mesh " + open + " -o " + (work() / "open.msh").string());
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.text.find("not closed"), std::string::npos) << o.text;
  EXPECT_FALSE(fs::exists(work() / "open.msh"));
}

}  // namespace

namespace {

TEST(Cli, TheViewerStartsUnderXvfbStepsAndQuitsOnAScriptedKey) {
  // Space pauses, three single steps, q quits; the last frame is saved.
  const fs::path shot = work() / "viewer.png";
  fs::remove(shot);
  const std::string cmd = "xvfb-run -a -s '-screen 0 640x480x24' " + std::string(TOONFEM_EXE) + " view " +
                          std::string(TOONFEM_SOURCE_DIR) + "/scenes/drop.json --width 640 --height 480 --keys ' sssq' --screenshot " +
                          shot.string() + " --max-frames 600 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  ASSERT_TRUE(pipe);
  std::string text;
  std::array<char, 4096> buf;
  while (std::fgets(buf.data(), buf.size(), pipe)) text += buf.data();
  const int status = pclose(pipe);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << text;
  EXPECT_NE(text.find("5 frames, 3 steps"), std::string::npos) << text;
  EXPECT_TRUE(fs::exists(shot));
  EXPECT_GT(fs::file_size(shot), 1000u);
}

TEST(Cli, RunRendersVideoFramesAndATimelapse) {
  const fs::path out = work() / "render";
  fs::remove_all(out);
  const Output o = run("run " + std::string(TOONFEM_SOURCE_DIR) + "/scenes/drop.json --duration 0.5 --video --frames --timelapse 4 --out " +
                       out.string());
  ASSERT_EQ(o.code, 0) << o.text;
  EXPECT_TRUE(fs::exists(out / "drop.mp4"));
  EXPECT_GT(fs::file_size(out / "drop.mp4"), 1000u);
  EXPECT_TRUE(fs::exists(out / "timelapse.png"));
  EXPECT_TRUE(fs::exists(out / "frames" / "frame_00015.png"));  // 30 fps: frames 0 … 15
  EXPECT_FALSE(fs::exists(out / "frames" / "frame_00016.png"));
  EXPECT_FALSE(fs::exists(out / "drop.mp4.tmp"));
}

}  // namespace

// ---- Issue 12: crash-proof inputs, safe output folders, a gmsh child that dies with its parent.
namespace {

/// A toonfem started in the background, its stdout and stderr in a log file.
struct Started {
  pid_t pid = -1;
  fs::path log;
};

Started start(const std::vector<std::string>& args, const std::string& log_name, const std::string& shell_prefix = "") {
  Started s;
  s.log = work() / log_name;
  std::string command = shell_prefix + "exec " + TOONFEM_EXE;
  for (const std::string& a : args) command += " '" + a + "'";
  s.pid = ::fork();
  if (s.pid == 0) {
    const int fd = ::open(s.log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(fd, 1);
    ::dup2(fd, 2);
    ::execl("/bin/sh", "sh", "-c", command.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  return s;
}

struct Ended {
  bool exited = false;
  int code = -1;    ///< exit status, when exited
  int signal = 0;   ///< the signal that killed it, otherwise
};

Ended wait_for(const Started& s) {
  int status = 0;
  ::waitpid(s.pid, &status, 0);
  return Ended{WIFEXITED(status), WIFEXITED(status) ? WEXITSTATUS(status) : -1, WIFSIGNALED(status) ? WTERMSIG(status) : 0};
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

/// Polls a condition (a liveness wait, not a timing assertion): false if it never held within the limit.
bool eventually(const std::function<bool()>& condition, double limit_s = 60) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(limit_s);
  while (std::chrono::steady_clock::now() < end) {
    if (condition()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return condition();
}

/// Temporary files anywhere under dir (toonfem's, of any version: "<name>.tmp…").
std::vector<fs::path> temporaries(const fs::path& dir) {
  std::vector<fs::path> out;
  std::error_code ec;
  for (fs::recursive_directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec))
    if (it->path().filename().string().find(".tmp") != std::string::npos) out.push_back(it->path());
  return out;
}

long frame_files(const fs::path& dir) {
  long n = 0;
  std::error_code ec;
  for (fs::directory_iterator it(dir / "frames", ec), end; !ec && it != end; it.increment(ec)) n += it->path().extension() == ".png";
  return n;
}

const std::string kDrop = std::string(TOONFEM_SOURCE_DIR) + "/scenes/drop.json";

/// A finished run's folder holds one run: stats.json "ok", its video, exactly its frames, no temp.
void expect_one_complete_run(const fs::path& out, long frames) {
  ASSERT_TRUE(fs::exists(out / "stats.json"));
  const auto stats = nlohmann::json::parse(slurp(out / "stats.json"));
  EXPECT_EQ(stats["status"], "ok");
  EXPECT_EQ(stats["frames"].get<long>(), frames);
  EXPECT_EQ(frame_files(out), frames) << "frames of another run are mixed in";
  EXPECT_TRUE(fs::exists(out / "drop.mp4"));
  EXPECT_GE(fs::last_write_time(out / "stats.json"), fs::last_write_time(out / "drop.mp4")) << "stats.json is not last";
  EXPECT_TRUE(temporaries(out).empty()) << temporaries(out).front();
}

TEST(Cli, ARenderKilledAtARandomMomentLeavesNoTempAndTheRerunIsOneWholeRun) {
  std::mt19937 rng(std::random_device{}());
  for (int sig : {SIGKILL, SIGINT, SIGTERM}) {
    const fs::path out = work() / ("killed_" + std::to_string(sig));
    fs::remove_all(out);
    const Started run = start({"run", kDrop, "--duration", "20", "--video", "--frames", "-q", "--out", out.string()}, "killed.log");
    std::this_thread::sleep_for(std::chrono::milliseconds(std::uniform_int_distribution<int>(100, 1500)(rng)));
    ::kill(run.pid, sig);
    const Ended e = wait_for(run);
    if (sig != SIGKILL && e.exited) {
      EXPECT_EQ(e.code, 128 + sig) << slurp(run.log);  // stopped by the handler: 130 / 143
      EXPECT_TRUE(temporaries(out).empty()) << "left behind: " << temporaries(out).front();
    } else {
      EXPECT_EQ(e.signal, sig) << slurp(run.log);  // SIGKILL, or a signal before the handlers were in place
    }
    EXPECT_FALSE(fs::exists(out / "stats.json")) << "a stopped run claims to be complete";
    // Run again into the same folder, shorter: 0.5 s at 30 fps is frames 0 … 15.
    const Output again = ::run("run " + kDrop + " --duration 0.5 --video --frames -q --out " + out.string());
    ASSERT_EQ(again.code, 0) << again.text;
    expect_one_complete_run(out, 16);
  }
}

TEST(Cli, SigintOrSigtermMidRunStopsWithTheirExitCodeAndNoTemp) {
  for (int sig : {SIGINT, SIGTERM}) {
    const fs::path out = work() / ("stopped_" + std::to_string(sig));
    fs::remove_all(out);
    const Started run = start({"run", kDrop, "--duration", "20", "--video", "--frames", "-q", "--out", out.string()}, "stopped.log");
    // Once a frame is on disk the run is in its loop (the handlers are long installed).
    ASSERT_TRUE(eventually([&] { return fs::exists(out / "frames" / "frame_00002.png"); })) << slurp(run.log);
    ::kill(run.pid, sig);
    const Ended e = wait_for(run);
    ASSERT_TRUE(e.exited) << "killed by signal " << e.signal;
    EXPECT_EQ(e.code, 128 + sig) << slurp(run.log);
    EXPECT_NE(slurp(run.log).find(sig == SIGINT ? "interrupted by SIGINT" : "interrupted by SIGTERM"), std::string::npos);
    EXPECT_TRUE(temporaries(out).empty()) << temporaries(out).front();
    EXPECT_FALSE(fs::exists(out / "drop.mp4"));
    EXPECT_FALSE(fs::exists(out / "stats.json"));
  }
}

TEST(Cli, TwoRunsOnOneFolderTheSecondIsRefusedWhileTheFirstFinishesWithItsVideo) {
  const fs::path out = work() / "shared";
  fs::remove_all(out);
  const Started first = start({"run", kDrop, "--duration", "2", "--video", "-q", "--out", out.string()}, "first.log");
  ASSERT_TRUE(eventually([&] { return slurp(out / ".toonfem.lock") == std::to_string(first.pid) + "\n"; })) << slurp(first.log);
  const Output second = run("run " + std::string(TOONFEM_SOURCE_DIR) + "/scenes/stretch.json --duration 0.5 -q --out " + out.string());
  EXPECT_EQ(second.code, 2) << second.text;
  EXPECT_NE(second.text.find("in use by another toonfem run (PID " + std::to_string(first.pid) + ")"), std::string::npos)
      << second.text;
  const Ended e = wait_for(first);
  ASSERT_TRUE(e.exited);
  EXPECT_EQ(e.code, 0) << slurp(first.log);
  EXPECT_TRUE(fs::exists(out / "drop.mp4"));
  EXPECT_EQ(nlohmann::json::parse(slurp(out / "stats.json"))["status"], "ok");
  EXPECT_FALSE(fs::exists(out / "trace" / "ball_stretch.csv"));  // nothing of the refused run
  EXPECT_TRUE(temporaries(out).empty());
}

/// The pid of a child of pid, once it has one.
pid_t child_of(pid_t pid) {
  std::istringstream children(slurp("/proc/" + std::to_string(pid) + "/task/" + std::to_string(pid) + "/children"));
  pid_t child = -1;
  children >> child;
  return child;
}

/// Gone, or a zombie nobody reaps yet: either way it runs no more.
bool dead(pid_t pid) {
  const std::string stat = slurp("/proc/" + std::to_string(pid) + "/stat");
  const auto close = stat.rfind(')');
  return stat.empty() || close == std::string::npos || stat.substr(close + 2, 1) == "Z";
}

TEST(Cli, AKilledMeshLeavesNoGmshChildRunning) {
  const std::string bunny = std::string(TOONFEM_SOURCE_DIR) + "/third_party/bunny/bunny.obj";
  ASSERT_TRUE(fs::exists(bunny)) << "scripts/setup.sh fetches it";
  for (int sig : {SIGKILL, SIGTERM}) {
    const fs::path target = work() / "huge_bunny.msh";
    const Started mesh = start({"mesh", bunny, "-o", target.string(), "--tets", "2000000"}, "mesh.log");
    pid_t gmsh = -1;
    ASSERT_TRUE(eventually([&] { return (gmsh = child_of(mesh.pid)) > 0; })) << slurp(mesh.log);
    ::kill(mesh.pid, sig);
    const Ended e = wait_for(mesh);
    if (sig == SIGTERM) {
      ASSERT_TRUE(e.exited) << e.signal;
      EXPECT_EQ(e.code, 143) << slurp(mesh.log);
    }
    EXPECT_TRUE(eventually([&] { return dead(gmsh); })) << "gmsh child " << gmsh << " outlived toonfem (signal " << sig << ")";
    EXPECT_FALSE(fs::exists(target));
  }
}

TEST(Cli, CommandLineValuesObeyTheScenesRules) {
  for (const char* d : {"inf", "nan", "-1", "0", "1e9", "1e400"}) {
    const Output o = run("run " + kDrop + " -q --no-render --out " + (work() / "cli_rules").string() + " --duration " + d);
    EXPECT_EQ(o.code, 2) << d << ": " << o.text;
    EXPECT_NE(o.text.find("--duration"), std::string::npos) << o.text;
  }
  const std::string surface = write("rule.off", "OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n");
  for (const std::string args : {"--timeout nan", "--timeout inf", "--timeout 0", "--tets 0", "--tets 1e10", "--tets nan"}) {
    const Output o = run("mesh " + surface + " -o " + (work() / "rule.msh").string() + " " + args);
    EXPECT_EQ(o.code, 2) << args << ": " << o.text;
    EXPECT_EQ(o.text.find("-2147483648"), std::string::npos) << o.text;
  }
  EXPECT_EQ(run("run " + kDrop + " --threads 0").code, 2);
  EXPECT_EQ(run("run " + kDrop + " --threads nan").code, 2);
}

TEST(Cli, BadInputsAreErrorsNamingThemNeverCrashes) {
  const auto expect_error = [](const std::string& args, const std::string& says) {
    const Output o = run(args);
    EXPECT_EQ(o.code, 2) << args << ": " << o.text;
    EXPECT_NE(o.text.find(says), std::string::npos) << args << ": " << o.text;
    EXPECT_LT(o.text.size(), 1000u) << "a short message";
  };
  const std::string sphere = R"("primitive": {"shape": "sphere", "radius": 0.3, "tets": 84})";
  expect_error("run " + write("overflow.json", "{\"bodies\": [{\"name\": \"a\", " + sphere + ", \"velocity\": [0, 1e400, 0]}]}"),
               "bodies[0].velocity[1]");
  expect_error("run " + write("far.json", "{\"bodies\": [{\"name\": \"a\", " + sphere + ", \"position\": [0, 1e300, 0]}]}"),
               "bodies[0].position");
  expect_error("run " + write("fast.json", "{\"bodies\": [{\"name\": \"a\", " + sphere + ", \"velocity\": [0, 1e300, 0]}]}"),
               "bodies[0].velocity");
  const std::string huge = "1000000000000";
  write("huge.node", huge + " 3 0 0\n0 0 0 0\n");
  write("huge.ele", "1 4 0\n0 0 1 2 3\n");
  write("huge.vtk", "# vtk DataFile Version 3.0\nt\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS " + huge + " double\n0 0 0\n");
  for (const char* m : {"huge.node", "huge.vtk"}) {
    expect_error("info " + (work() / m).string(), m);
    expect_error("mesh " + (work() / m).string() + " -o " + (work() / "huge_out.msh").string(), m);
    expect_error("run " + write("huge_scene.json", std::string("{\"bodies\": [{\"name\": \"a\", \"mesh\": \"") + m + "\"}]}"), m);
  }
  const std::string nan_obj = write("nan.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv nan 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n");
  expect_error("mesh " + nan_obj + " -o " + (work() / "nan.msh").string(), "nan.obj");
  expect_error("run " + write("nan_scene.json", R"({"bodies": [{"name": "a", "mesh": "nan.obj"}]})"), "nan.obj");
  fs::create_directories(work() / "folder.json");
  fs::create_directories(work() / "folder.msh");
  expect_error("run " + (work() / "folder.json").string(), "is a directory");
  expect_error("info " + (work() / "folder.msh").string(), "is a directory");
  expect_error("mesh " + (work() / "folder.msh").string() + " -o " + (work() / "f.vtk").string(), "is a directory");
  // An empty output path is a mistake, not the default folder.
  const std::string ball = write("ball.json", "{\"bodies\": [{\"name\": \"a\", " + sphere + "}]}");
  expect_error("run " + ball + " --out \"\"", "--out: an empty path");
  expect_error("mesh " + nan_obj + " -o \"\"", "an empty path");
  // A mesh body below the smallest size (1e-6 m across): an error naming the mesh, not a body that
  // falls on the ground and leaves at the speed bound.
  write("tiny.node", "4 3 0 0\n0 0 0 0\n1 1e-7 0 0\n2 0 1e-7 0\n3 0 0 1e-7\n");
  write("tiny.ele", "1 4 0\n0 0 1 2 3\n");
  expect_error("run " + write("tiny_scene.json", R"({"bodies": [{"name": "a", "mesh": "tiny.node"}]})"), "below the smallest size");
}

TEST(Cli, BadNamesAreRefusedBeforeAnythingIsWritten) {
  const fs::path cwd = work() / "names_cwd";
  fs::remove_all(cwd);
  fs::create_directories(cwd);
  const std::string sphere = R"("primitive": {"shape": "sphere", "radius": 0.3, "tets": 84})";
  const std::string long_name(300, 'n'), huge_name(20'000'000, 'n');
  for (const std::string& name : {std::string(".."), std::string("a/b"), long_name, huge_name}) {
    const std::string scene = write("named.json", "{\"name\": \"" + name + "\", \"bodies\": [{\"name\": \"a\", " + sphere + "}]}");
    const Output o = run("run " + scene + " -q");  // default folder: out/<name>, relative to the test's folder
    EXPECT_EQ(o.code, 2) << o.text.substr(0, 200);
    EXPECT_NE(o.text.find("name:"), std::string::npos) << o.text.substr(0, 200);
    EXPECT_LT(o.text.size(), 400u) << "the name is echoed whole";
  }
  const std::string body = write("body.json", "{\"bodies\": [{\"name\": \"" + long_name + "\", " + sphere + "}]}");
  const Output o = run("run " + body + " -q --out " + (cwd / "out").string());
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.text.find("bodies[0].name"), std::string::npos) << o.text.substr(0, 200);
  EXPECT_FALSE(fs::exists(cwd / "out")) << "the error came after the output folder was made";
  EXPECT_FALSE(fs::exists(work() / "stats.json"));
  EXPECT_FALSE(fs::exists(work() / "trace"));
}

TEST(Cli, AnUnwritableOutIsExitTwoWhetherOrNotTheSceneRenders) {
  write("a_file", "x");
  for (const char* render : {"--no-render", "--video"}) {
    const Output o = run("run " + kDrop + " --duration 0.2 -q " + render + " --out " + (work() / "a_file" / "out").string());
    EXPECT_EQ(o.code, 2) << render << ": " << o.text;
    EXPECT_NE(o.text.find("Not a directory"), std::string::npos) << o.text;
  }
}

TEST(Cli, AFullDiskFailsWithTheReasonAndClaimsNothingComplete) {
  const fs::path out = work() / "full";
  fs::remove_all(out);
  // A file-size limit of 8 KB: the first PNG frame is larger (EFBIG, as ENOSPC on a full disk).
  const Started run = start({"run", kDrop, "--duration", "0.5", "--frames", "-q", "--out", out.string()}, "full.log", "ulimit -f 16; ");
  const Ended e = wait_for(run);
  ASSERT_TRUE(e.exited) << "killed by signal " << e.signal;
  EXPECT_EQ(e.code, 2) << slurp(run.log);
  EXPECT_NE(slurp(run.log).find("File too large"), std::string::npos) << slurp(run.log);
  EXPECT_FALSE(fs::exists(out / "stats.json"));
  EXPECT_TRUE(temporaries(out).empty());
}

TEST(Cli, MeshWritesNodeEleFaceAsASet) {
  const std::string cube = write("set.off", "OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n");
  const fs::path dir = work() / "set";
  fs::remove_all(dir);
  fs::create_directories(dir / "x.ele");  // x.ele cannot be written
  const Output o = run("mesh " + cube + " --lattice --tets 12 -o " + (dir / "x.node").string());
  EXPECT_EQ(o.code, 2) << o.text;
  EXPECT_NE(o.text.find("x.ele: is a directory"), std::string::npos) << o.text;
  EXPECT_EQ(o.text.find("Success"), std::string::npos) << o.text;
  EXPECT_FALSE(fs::exists(dir / "x.node"));
  EXPECT_FALSE(fs::exists(dir / "x.face"));
  EXPECT_TRUE(temporaries(dir).empty());
}

}  // namespace

namespace {

/// The text (stdout and stderr) of a shell command, with `ok` set to whether it exited 0.
std::string shell(const std::string& cmd, bool& ok) {
  FILE* pipe = popen(cmd.c_str(), "r");
  ok = false;
  if (!pipe) return {};
  std::string text;
  std::array<char, 4096> buf;
  while (std::fgets(buf.data(), buf.size(), pipe)) text += buf.data();
  ok = pclose(pipe) == 0;
  return text;
}

TEST(Cli, RunNoRenderLoadsNeitherTheRendererNorTheMesherAndAFramesRunLoadsTheRenderer) {
  const std::string scene = std::string(TOONFEM_SOURCE_DIR) + "/scenes/drop.json";
  const fs::path out = work() / "plugins_no_render";
  const std::string cmd = "bash -c 'LD_DEBUG=files " + std::string(TOONFEM_EXE) + " run " + scene +
                          " --duration 0.1 --no-render -q --out " + out.string() + " 2>&1'";
  bool ok = false;
  std::string text = shell(cmd, ok);
  ASSERT_TRUE(ok) << text;
  EXPECT_TRUE(fs::exists(out / "stats.json"));
  EXPECT_NE(text.find("file=libstdc++"), std::string::npos) << "LD_DEBUG listed no libraries:\n" << text.substr(0, 2000);
  for (const char* heavy : {"libtoonfem_render_plugin", "libtoonfem_mesher_plugin", "libtoonfem_viewer_plugin", "libgmsh",
                            "libfltk", "libavcodec", "libavformat", "libEGL", "libGL", "libOpenGL", "libglfw", "libimgui"})
    EXPECT_EQ(text.find(std::string("file=") + heavy), std::string::npos) << heavy << " was loaded by run --no-render";

  // The same scene with frames: the render plugin and its libraries come in.
  const fs::path frames = work() / "plugins_frames";
  const std::string cmd2 = "bash -c 'LD_DEBUG=files " + std::string(TOONFEM_EXE) + " run " + scene +
                           " --duration 0.05 --frames -q --out " + frames.string() + " 2>&1'";
  text = shell(cmd2, ok);
  ASSERT_TRUE(ok) << text.substr(text.size() > 3000 ? text.size() - 3000 : 0);
  EXPECT_NE(text.find("libtoonfem_render_plugin.so"), std::string::npos);
  EXPECT_NE(text.find("file=libEGL"), std::string::npos);
  EXPECT_TRUE(fs::exists(frames / "frames" / "frame_00000.png"));
}

TEST(Cli, AMissingPluginIsAnErrorNamingItAndRunNoRenderNeedsNone) {
  // The executable alone in a folder: no plugin beside it, none in ../lib/toonfem.
  const fs::path alone = work() / "alone" / "bin";
  fs::remove_all(alone.parent_path());
  fs::create_directories(alone);
  const fs::path exe = alone / "toonfem";
  fs::copy_file(TOONFEM_EXE, exe);
  auto run_alone = [&](const std::string& args) { return run_exe(exe.string(), args); };
  const std::string scene = std::string(TOONFEM_SOURCE_DIR) + "/scenes/drop.json";
  const fs::path out = alone.parent_path() / "out";
  Output o = run_alone("run " + scene + " --duration 0.1 --no-render -q --out " + out.string());
  EXPECT_EQ(o.code, 0) << o.text;
  EXPECT_TRUE(fs::exists(out / "stats.json"));

  o = run_alone("run " + scene + " --duration 0.1 --frames -q --out " + (alone.parent_path() / "out2").string());
  EXPECT_EQ(o.code, 1) << o.text;
  EXPECT_NE(o.text.find("libtoonfem_render_plugin.so"), std::string::npos) << o.text;
  EXPECT_NE(o.text.find("not installed"), std::string::npos) << o.text;
  EXPECT_NE(o.text.find(alone.string()), std::string::npos) << "the folders searched are named: " << o.text;

  const std::string surface = write("alone_tet.off", "OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n");
  o = run_alone("mesh " + surface + " -o " + (alone.parent_path() / "tet.msh").string() + " --tets 100");
  EXPECT_EQ(o.code, 1) << o.text;
  EXPECT_NE(o.text.find("libtoonfem_mesher_plugin.so"), std::string::npos) << o.text;
  EXPECT_NE(o.text.find("gmsh"), std::string::npos) << o.text;
  EXPECT_FALSE(fs::exists(alone.parent_path() / "tet.msh"));

  o = run_alone("view " + scene);
  EXPECT_EQ(o.code, 1) << o.text;
  EXPECT_NE(o.text.find("libtoonfem_viewer_plugin.so"), std::string::npos) << o.text;

  // A plugin that is there but cannot be loaded: the reason is the dynamic linker's.
  fs::create_directories(alone.parent_path() / "lib" / "toonfem");
  std::ofstream(alone.parent_path() / "lib" / "toonfem" / "libtoonfem_render_plugin.so") << "not a shared object\n";
  o = run_alone("run " + scene + " --duration 0.1 --frames -q --out " + (alone.parent_path() / "out3").string());
  EXPECT_EQ(o.code, 1) << o.text;
  EXPECT_NE(o.text.find("cannot be loaded"), std::string::npos) << o.text;
}

}  // namespace
