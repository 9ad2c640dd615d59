// The command line end to end: exit codes (0 ok, 2 bad input, 1 failure), messages that name the
// file and field, outputs on disk.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

namespace {

namespace fs = std::filesystem;

struct Output {
  int code;
  std::string text;  // stdout and stderr
};

Output run(const std::string& args) {
  const std::string cmd = std::string(TOONFEM_EXE) + " " + args + " 2>&1";
  Output out{-1, ""};
  FILE* pipe = popen(cmd.c_str(), "r");
  if (!pipe) return out;
  std::array<char, 4096> buf;
  while (std::fgets(buf.data(), buf.size(), pipe)) out.text += buf.data();
  const int status = pclose(pipe);
  out.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return out;
}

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
  EXPECT_TRUE(fs::exists(out / "trace" / "ball.csv"));
  EXPECT_TRUE(fs::exists(out / "final" / "ball.node"));
  // The final nodes read back as a .node file with the body's node count.
  std::ifstream node(out / "final" / "ball.node");
  long count = 0;
  node >> count;
  EXPECT_EQ(count, j["bodies"][0]["nodes"].get<long>());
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
