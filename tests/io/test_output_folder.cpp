// The output folder as a transaction (issue 12): one run at a time, what a killed run left is
// swept, an earlier run's outputs are removed (stats.json first) and other files are kept.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <vector>

#include "toonfem/io/atomic_file.hpp"
#include "toonfem/io/output_folder.hpp"

namespace toonfem {
namespace {

namespace fs = std::filesystem;

fs::path fresh(const std::string& name) {
  const fs::path p = fs::path(TOONFEM_BINARY_DIR) / "test_output_folder" / name;
  fs::remove_all(p);
  return p;
}

void touch(const fs::path& p) {
  fs::create_directories(p.parent_path());
  std::ofstream(p) << "x";
}

TEST(OutputFolder, ASecondRunOnTheFolderIsRefusedNamingTheHolder) {
  const fs::path dir = fresh("locked");
  auto first = io::OutputFolder::open(dir.string(), "scene");
  ASSERT_TRUE(first.ok()) << first.error().message();
  auto second = io::OutputFolder::open(dir.string(), "scene");
  ASSERT_FALSE(second.ok());
  EXPECT_NE(second.error().reason.find("in use by another toonfem run (PID " + std::to_string(::getpid()) + ")"),
            std::string::npos)
      << second.error().message();
  first->reset();  // the run ends: the folder is free again
  EXPECT_TRUE(io::OutputFolder::open(dir.string(), "scene").ok());
}

TEST(OutputFolder, StaleTemporariesAndAnEarlierRunsOutputsAreRemovedOtherFilesKept) {
  const fs::path dir = fresh("earlier");
  const std::vector<fs::path> earlier = {dir / "stats.json",          dir / "scene.mp4",           dir / "timelapse.png",
                                         dir / "trace" / "a.csv",     dir / "final" / "a.node",    dir / "frames" / "frame_00007.png",
                                         dir / "exports" / "a.pc2",   dir / "exports" / "obj" / "a_00001.obj",
                                         dir / "scene.mp4.tmp",       dir / "final" / "a.node.tmp4242",
                                         dir / "frames" / "frame_00008.png.tmp-77-3", dir / "stats.json.tmp-77-9"};
  const std::vector<fs::path> kept = {dir / "notes.txt", dir / "other.mp4", dir / "frames" / "sketch.png"};
  for (const auto& p : earlier) touch(p);
  for (const auto& p : kept) touch(p);
  auto folder = io::OutputFolder::open(dir.string(), "scene");
  ASSERT_TRUE(folder.ok()) << folder.error().message();
  for (const auto& p : earlier) EXPECT_FALSE(fs::exists(p)) << p;
  for (const auto& p : kept) EXPECT_TRUE(fs::exists(p)) << p;
}

/// Every file in dir and below whose name is a temporary's.
std::vector<fs::path> temporaries_in(const fs::path& dir) {
  std::vector<fs::path> out;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (io::is_temp_path(e.path().string())) out.push_back(e.path());
  return out;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

TEST(FileSetWriter, FilesGrowInTemporariesAndAppearTogetherOnCommit) {
  const fs::path dir = fresh("file_set");
  io::FileSetWriter set;
  auto a = set.add((dir / "trace" / "a.csv").string());
  auto b = set.add((dir / "final" / "b.node").string());
  ASSERT_TRUE(a.ok() && b.ok());
  for (int row = 0; row < 3; ++row) ASSERT_TRUE(set.append(*a, "row " + std::to_string(row) + "\n").ok());
  ASSERT_TRUE(set.append(*b, "nodes\n").ok());
  EXPECT_FALSE(fs::exists(dir / "trace" / "a.csv"));  // nothing is claimed before the commit
  EXPECT_EQ(temporaries_in(dir).size(), 2u);
  ASSERT_TRUE(set.commit().ok());
  EXPECT_EQ(slurp(dir / "trace" / "a.csv"), "row 0\nrow 1\nrow 2\n");
  EXPECT_EQ(slurp(dir / "final" / "b.node"), "nodes\n");
  EXPECT_TRUE(temporaries_in(dir).empty());
}

TEST(FileSetWriter, ASetNotCommittedLeavesNoTemporaryAndATargetThatIsAFolderIsRefused) {
  const fs::path dir = fresh("file_set_abandoned");
  {
    io::FileSetWriter set;
    auto a = set.add((dir / "a.csv").string());
    ASSERT_TRUE(a.ok());
    ASSERT_TRUE(set.append(*a, "row\n").ok());
    fs::create_directories(dir / "b.csv");
    auto b = set.add((dir / "b.csv").string());
    ASSERT_FALSE(b.ok());
    EXPECT_NE(b.error().message().find("is a directory"), std::string::npos) << b.error().message();
  }  // the run failed: the set is dropped
  EXPECT_FALSE(fs::exists(dir / "a.csv"));
  EXPECT_TRUE(temporaries_in(dir).empty());
}

TEST(OutputFolder, AFolderThatCannotBeMadeSaysWhy) {
  const fs::path dir = fresh("blocked");
  touch(dir / "file");
  auto folder = io::OutputFolder::open((dir / "file" / "out").string(), "scene");
  ASSERT_FALSE(folder.ok());
  EXPECT_NE(folder.error().reason.find("Not a directory"), std::string::npos) << folder.error().message();
}

}  // namespace
}  // namespace toonfem
