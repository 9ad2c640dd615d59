// Mesh readers and writers: round trips for every format, and every malformed-file case names
// the file, the line and the reason.
#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <filesystem>
#include <fstream>
#include <iterator>

#include "toonfem/io/mesh_io.hpp"
#include "toonfem/mesh/primitives.hpp"

namespace toonfem {
namespace {

namespace fs = std::filesystem;

class MeshIo : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(TOONFEM_BINARY_DIR) / "test_io" / ::testing::UnitTest::GetInstance()->current_test_info()->name();
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  std::string file(const std::string& name, const std::string& contents) const {
    const std::string p = (dir_ / name).string();
    std::ofstream(p) << contents;
    return p;
  }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  fs::path dir_;
};

void expect_same(const TetMesh& a, const TetMesh& b) {
  ASSERT_EQ(a.num_nodes(), b.num_nodes());
  ASSERT_EQ(a.num_tets(), b.num_tets());
  EXPECT_EQ((a.nodes - b.nodes).cwiseAbs().maxCoeff(), 0.0);  // 17 digits: exact
  EXPECT_EQ(a.tets, b.tets);
  EXPECT_EQ(a.boundary, b.boundary);
}

TEST_F(MeshIo, EveryFormatRoundTripsExactly) {
  auto mesh = make_sphere_mesh(0.37, 400);
  ASSERT_TRUE(mesh.ok());
  for (const char* name : {"m.node", "m41.msh", "m.vtk"}) {
    ASSERT_TRUE(io::write_tet_mesh(*mesh, path(name)).ok()) << name;
    auto back = io::read_tet_mesh(path(name));
    ASSERT_TRUE(back.ok()) << back.error().message();
    expect_same(*mesh, *back);
  }
  ASSERT_TRUE(io::write_msh(*mesh, path("m22.msh"), io::MshVersion::v22).ok());
  auto back = io::read_msh(path("m22.msh"));
  ASSERT_TRUE(back.ok()) << back.error().message();
  expect_same(*mesh, *back);
  EXPECT_TRUE(fs::exists(path("m.face")));
  EXPECT_TRUE(fs::exists(path("m.ele")));
  for (const auto& entry : fs::directory_iterator(dir_))
    EXPECT_EQ(entry.path().string().find(".tmp"), std::string::npos) << "temporary file left behind";
}

TEST_F(MeshIo, TetgenOneBasedWithCommentsAndAttributes) {
  file("a.node", "# comment\n4 3 1 1\n1 0 0 0 7 1\n2 1 0 0 7 1\n3 0 1 0 7 1\n4 0 0 1 7 1 # end\n");
  const std::string ele = file("a.ele", "1 4 0\n1 1 3 2 4\n");  // inverted on purpose: gets flipped
  auto mesh = io::read_tetgen(ele);
  ASSERT_TRUE(mesh.ok()) << mesh.error().message();
  EXPECT_EQ(mesh->num_nodes(), 4);
  EXPECT_EQ(mesh->boundary.size(), 4u);
  EXPECT_NEAR(mesh_quality(*mesh).volume, 1.0 / 6, 1e-15);
}

struct Malformed {
  const char* name;
  const char* contents;
  int line;               // expected line (0: not checked)
  const char* reason;     // substring of the reason
};

TEST_F(MeshIo, MalformedTetgenFilesAreReportedWithLineAndReason) {
  const std::string good_ele = "1 4 0\n0 0 1 2 3\n";
  const Malformed cases[] = {
      {"n1", "", 0, "empty .node"},
      {"n2", "4 3 0 0\n0 0 0 0\n1 1 0 0\n", 3, "file ends after 2 of 4 points"},
      {"n3", "4 3 0 0\n0 0 0 0\n1 1 x 0\n2 0 1 0\n3 0 0 1\n", 3, "expected a coordinate, found 'x'"},
      {"n4", "4 2 0 0\n", 1, "3-dimensional"},
      {"n5", "4 3 0 0\n0 0 0 0\n2 1 0 0\n2 0 1 0\n3 0 0 1\n", 3, "out of sequence"},
      {"n6", "4 3 0 0\n0 0 0 0\n1 1 0 0\n2 0 1 0\n3 0 0 nan\n", 5, "not finite"},
  };
  for (const Malformed& c : cases) {
    file(std::string(c.name) + ".node", c.contents);
    file(std::string(c.name) + ".ele", good_ele);
    auto r = io::read_tetgen(path(std::string(c.name) + ".node"));
    ASSERT_FALSE(r.ok()) << c.name;
    EXPECT_NE(r.error().reason.find(c.reason), std::string::npos) << c.name << ": " << r.error().message();
    EXPECT_EQ(r.error().line, c.line) << c.name << ": " << r.error().message();
    EXPECT_NE(r.error().file.find(c.name), std::string::npos);
  }
  const std::string good_node = "4 3 0 0\n0 0 0 0\n1 1 0 0\n2 0 1 0\n3 0 0 1\n";
  const Malformed ele_cases[] = {
      {"e1", "1 4 0\n0 0 1 2 9\n", 2, "node index 9 is not in the .node file"},
      {"e2", "2 4 0\n0 0 1 2 3\n", 2, "file ends after 1 of 2 tetrahedra"},
      {"e3", "1 5 0\n", 1, "must be 4 or 10"},
      {"e4", "1 4 0\n0 0 1 2\n", 2, "needs an index and 4 nodes"},
      {"e5", "1 4 0\n0 0 1 1 3\n", 0, "uses node 1 twice"},
  };
  for (const Malformed& c : ele_cases) {
    file(std::string(c.name) + ".node", good_node);
    file(std::string(c.name) + ".ele", c.contents);
    auto r = io::read_tetgen(path(std::string(c.name) + ".ele"));
    ASSERT_FALSE(r.ok()) << c.name;
    EXPECT_NE(r.error().reason.find(c.reason), std::string::npos) << c.name << ": " << r.error().message();
    if (c.line) { EXPECT_EQ(r.error().line, c.line) << c.name << ": " << r.error().message(); }
    EXPECT_NE(r.error().file.find(c.name), std::string::npos) << r.error().message();
  }
  file("deg.node", "4 3 0 0\n0 0 0 0\n1 1 0 0\n2 0 1 0\n3 1 1 0\n");
  file("deg.ele", good_ele);
  auto r = io::read_tetgen(path("deg.node"));
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().reason.find("degenerate"), std::string::npos);
  EXPECT_FALSE(io::read_tetgen(path("missing.node")).ok());
}

TEST_F(MeshIo, MalformedMshFilesAreReportedWithLineAndReason) {
  const Malformed cases[] = {
      {"a.msh", "hello\n", 1, "expected $MeshFormat"},
      {"b.msh", "$MeshFormat\n3.0 0 8\n$EndMeshFormat\n", 2, "unsupported .msh version 3.0"},
      {"c.msh", "$MeshFormat\n4.1 1 8\n$EndMeshFormat\n", 2, "binary"},
      {"d.msh", "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n2\n1 0 0 0\n", 6, "file ends; expected a node"},
      {"e.msh", "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n1\n1 0 0 zz\n$EndNodes\n", 6, "found 'zz'"},
      {"f.msh",
       "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n4\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n$EndNodes\n"
       "$Elements\n1\n1 4 2 0 1 1 2 3 5\n$EndElements\n",
       0, "refers to node tag 5"},
      {"g.msh",
       "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n3\n1 0 0 0\n2 1 0 0\n3 0 1 0\n$EndNodes\n"
       "$Elements\n1\n1 2 2 0 1 1 2 3\n$EndElements\n",
       0, "no tetrahedra"},
      {"h.msh", "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Nodes\n1 2 1 2\n3 1 0 2\n1\n2\n0 0 0\n", 9, "file ends; expected node coordinates"},
      {"i.msh", "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n1\n1 0 0 0\n", 0, "expected $EndNodes"},
      {"j.msh", "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n", 0, "no $Nodes"},
  };
  for (const Malformed& c : cases) {
    auto r = io::read_msh(file(c.name, c.contents));
    ASSERT_FALSE(r.ok()) << c.name;
    EXPECT_NE(r.error().reason.find(c.reason), std::string::npos) << c.name << ": " << r.error().message();
    if (c.line) { EXPECT_EQ(r.error().line, c.line) << c.name << ": " << r.error().message(); }
    EXPECT_NE(r.error().file.find(c.name), std::string::npos) << r.error().message();
  }
}

TEST_F(MeshIo, MshWithSparseTagsAndSurfaceElementsReadsOnlyTets) {
  const std::string text =
      "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$PhysicalNames\n1\n3 1 \"body\"\n$EndPhysicalNames\n"
      "$Nodes\n2 4 10 40\n0 1 0 1\n10\n0 0 0\n3 1 0 3\n20\n30\n40\n1 0 0\n0 1 0\n0 0 1\n$EndNodes\n"
      "$Elements\n2 2 1 2\n2 1 2 1\n1 10 20 30\n3 1 4 1\n2 10 20 30 40\n$EndElements\n";
  auto r = io::read_msh(file("sparse.msh", text));
  ASSERT_TRUE(r.ok()) << r.error().message();
  EXPECT_EQ(r->num_nodes(), 4);
  EXPECT_EQ(r->num_tets(), 1);
}

TEST_F(MeshIo, MalformedVtkFilesAreReportedWithLineAndReason) {
  const std::string head = "# vtk DataFile Version 3.0\nt\nASCII\nDATASET UNSTRUCTURED_GRID\n";
  const std::string pts = "POINTS 4 double\n0 0 0 1 0 0\n0 1 0 0 0 1\n";
  const Malformed cases[] = {
      {"a.vtk", "hello\n", 1, "not a legacy VTK"},
      {"b.vtk", "# vtk DataFile Version 3.0\nt\nBINARY\n", 3, "binary"},
      {"c.vtk", "# vtk DataFile Version 3.0\nt\nASCII\nDATASET POLYDATA\n", 4, "UNSTRUCTURED_GRID"},
      {"d.vtk", nullptr, 0, "refers to point 7"},
      {"e.vtk", nullptr, 0, "CELL_TYPES count differs"},
      {"f.vtk", nullptr, 6, "found 'q'"},
  };
  const std::string d = head + pts + "CELLS 1 5\n4 0 1 2 7\nCELL_TYPES 1\n10\n";
  const std::string e = head + pts + "CELLS 1 5\n4 0 1 2 3\nCELL_TYPES 2\n10\n10\n";
  const std::string f = head + "POINTS 4 double\nq 0 0 1 0 0\n";
  for (const Malformed& c : cases) {
    const std::string contents = c.contents ? c.contents : (c.name[0] == 'd' ? d : c.name[0] == 'e' ? e : f);
    auto r = io::read_vtk(file(c.name, contents));
    ASSERT_FALSE(r.ok()) << c.name;
    EXPECT_NE(r.error().reason.find(c.reason), std::string::npos) << c.name << ": " << r.error().message();
    if (c.line) { EXPECT_EQ(r.error().line, c.line) << c.name << ": " << r.error().message(); }
  }
}

TEST_F(MeshIo, SurfacesReadThroughAssimp) {
  auto box = make_box_mesh_cells(Vec3(1, 2, 3), {1, 1, 1});
  ASSERT_TRUE(box.ok());
  const SurfaceMesh s{box->nodes, box->boundary};
  ASSERT_TRUE(io::write_obj(s, path("box.obj")).ok());
  auto obj = io::read_surface(path("box.obj"));
  ASSERT_TRUE(obj.ok()) << obj.error().message();
  EXPECT_EQ(obj->triangles.size(), s.triangles.size());
  EXPECT_NEAR(enclosed_volume(*obj), 6.0, 1e-6);
  EXPECT_EQ(open_edge_count(*obj), 0);

  const std::string off = "OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n";
  auto t = io::read_surface(file("tet.off", off));
  ASSERT_TRUE(t.ok()) << t.error().message();
  EXPECT_NEAR(enclosed_volume(*t), 1.0 / 6, 1e-6);

  const std::string stl =
      "solid t\nfacet normal 0 0 -1\nouter loop\nvertex 0 0 0\nvertex 0 1 0\nvertex 1 0 0\nendloop\nendfacet\n"
      "facet normal 0 -1 0\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 0 1\nendloop\nendfacet\n"
      "facet normal -1 0 0\nouter loop\nvertex 0 0 0\nvertex 0 0 1\nvertex 0 1 0\nendloop\nendfacet\n"
      "facet normal 1 1 1\nouter loop\nvertex 1 0 0\nvertex 0 1 0\nvertex 0 0 1\nendloop\nendfacet\nendsolid t\n";
  auto st = io::read_surface(file("tet.stl", stl));
  ASSERT_TRUE(st.ok()) << st.error().message();
  EXPECT_EQ(st->num_vertices(), 4);  // joined
  EXPECT_NEAR(enclosed_volume(*st), 1.0 / 6, 1e-6);

  // Any size: assimp's joining of vertices, whose tolerance is absolute, joined two corners of a
  // box 1e-7 m across (it is not used; the reader welds by exact position).
  for (const Real size : {1e-7, 1e-3, 1e5}) {
    const SurfaceMesh tiny{size * box->nodes, box->boundary};
    ASSERT_TRUE(io::write_obj(tiny, path("sized.obj")).ok());
    auto read = io::read_surface(path("sized.obj"));
    ASSERT_TRUE(read.ok()) << read.error().message();
    EXPECT_EQ(read->num_vertices(), 8) << size;
    EXPECT_EQ(read->triangles.size(), 12u) << size;
    EXPECT_NEAR(enclosed_volume(*read) / (6 * size * size * size), 1.0, 1e-6) << size;
  }

  EXPECT_FALSE(io::read_surface(path("nope.obj")).ok());
  auto garbage = io::read_surface(file("garbage.ply", "this is not a ply file\n"));
  ASSERT_FALSE(garbage.ok());
  EXPECT_NE(garbage.error().file.find("garbage.ply"), std::string::npos);
}

TEST_F(MeshIo, WriteFailsCleanlyWhereItCannotWrite) {
  auto mesh = make_box_mesh_cells(Vec3::Ones(), {1, 1, 1});
  file("blocker", "x");
  auto s = io::write_tet_mesh(*mesh, path("blocker") + "/m.msh");  // parent is a file
  ASSERT_FALSE(s.ok());
  EXPECT_FALSE(s.error().reason.empty());
}

}  // namespace
}  // namespace toonfem

namespace toonfem {
namespace {

// Issue 12: a header count is never trusted before the data backs it (it used to size arrays:
// std::bad_alloc, exit 134, in run, info and mesh alike).
TEST_F(MeshIo, HeaderCountsBeyondTheFileAreErrorsNotAllocations) {
  const std::string huge = "1000000000000";
  file("n.node", huge + " 3 0 0\n0 0 0 0\n");
  file("n.ele", "1 4 0\n0 0 1 2 3\n");
  file("e.node", "4 3 0 0\n0 0 0 0\n1 1 0 0\n2 0 1 0\n3 0 0 1\n");
  file("e.ele", huge + " 4 0\n0 0 1 2 3\n");
  const std::string head = "# vtk DataFile Version 3.0\nt\nASCII\nDATASET UNSTRUCTURED_GRID\n";
  file("p.vtk", head + "POINTS " + huge + " double\n0 0 0\n");
  file("c.vtk", head + "POINTS 4 double\n0 0 0 1 0 0 0 1 0 0 0 1\nCELLS " + huge + " 5\n4 0 1 2 3\n");
  file("n22.msh", "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n" + huge + "\n1 0 0 0\n");
  file("b41.msh", "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Nodes\n" + huge + " 4 1 4\n3 1 0 " + huge + "\n1\n");
  for (const char* name : {"n.node", "e.ele", "p.vtk", "c.vtk", "n22.msh", "b41.msh"}) {
    auto r = io::read_tet_mesh(path(name));
    ASSERT_FALSE(r.ok()) << name;
    EXPECT_NE(r.error().reason.find("file ends"), std::string::npos) << r.error().message();
    EXPECT_NE(r.error().file.find(name), std::string::npos) << r.error().message();
  }
}

// Issue 12: `v nan 0 0` was welded onto a finite vertex (NaN compares equal to every map key).
TEST_F(MeshIo, ANonFiniteSurfaceVertexIsAnErrorNamingTheFile) {
  for (const char* bad : {"nan", "inf", "-nan"}) {
    const std::string obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv " + std::string(bad) + " 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
    auto r = io::read_surface(file("nan.obj", obj));
    ASSERT_FALSE(r.ok()) << bad;
    EXPECT_NE(r.error().reason.find("non-finite"), std::string::npos) << r.error().message();
    EXPECT_NE(r.error().file.find("nan.obj"), std::string::npos);
  }
}

// Issue 12: a folder given as a mesh was "invalid" or "no triangles"; a device would be read forever.
TEST_F(MeshIo, FoldersAndDevicesAreNotReadAsFiles) {
  for (const char* name : {"d.msh", "d.vtk", "d.node", "d.obj"}) {
    fs::create_directories(path(name));
    const Error e = io::is_tet_mesh_path(name) ? io::read_tet_mesh(path(name)).error() : io::read_surface(path(name)).error();
    EXPECT_NE(e.reason.find("is a directory"), std::string::npos) << name << ": " << e.message();
  }
  auto dev = io::read_vtk("/dev/zero");
  ASSERT_FALSE(dev.ok());
  EXPECT_NE(dev.error().reason.find("not a regular file"), std::string::npos) << dev.error().message();
}

// Issue 12: `mesh a.node -o x.node` with x.ele unwritable replaced x.node alone and said "Success".
TEST_F(MeshIo, ATetgenSetIsWrittenAllOrNone) {
  auto mesh = make_box_mesh_cells(Vec3::Ones(), {1, 1, 1});
  ASSERT_TRUE(mesh.ok());
  file("x.node", "old");
  fs::create_directories(path("x.ele"));  // cannot be replaced by a file
  auto s = io::write_tetgen(*mesh, path("x.node"));
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.error().message().find("x.ele"), std::string::npos) << s.error().message();
  EXPECT_NE(s.error().reason.find("is a directory"), std::string::npos) << s.error().message();
  std::ifstream in(path("x.node"));
  std::string old;
  in >> old;
  EXPECT_EQ(old, "old");  // untouched
  EXPECT_FALSE(fs::exists(path("x.face")));
  for (const auto& entry : fs::directory_iterator(dir_)) EXPECT_FALSE(io::is_temp_path(entry.path().string())) << entry.path();
}

// Found by the surface fuzzer (tests/fuzz/regressions/surface/crash-5a42…): a NUL in an OFF face
// line failed an assertion inside Debian's assimp, which aborted the program (exit 134).
TEST_F(MeshIo, AnAssertionInsideAssimpIsAnErrorNotAnAbort) {
  std::string off = "OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 ";
  off += '\0';
  off += "C1 3\n3 0 3 2\n3 1 2 3\n";
  auto r = io::read_surface(file("assert.off", off));
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().file.find("assert.off"), std::string::npos) << r.error().message();
}

// Found by the surface fuzzer (regressions/surface/crash-1ece…): assimp 5.2.5 reads out of bounds
// (SEGV) on this OFF file. The importer runs in a child process, so it is an error, not a crash.
TEST_F(MeshIo, AnImporterThatCrashesIsAnErrorNamingTheFile) {
  std::ifstream in(fs::path(TOONFEM_SOURCE_DIR) / "tests/fuzz/regressions/surface/crash-1ece368fc430cabfd0d84cc3a54f6dec40469feb",
                   std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_GT(bytes.size(), 1u);
  auto r = io::read_surface(file("segv.off", bytes.substr(1)));  // the first byte picks the format: OFF
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().file.find("segv.off"), std::string::npos) << r.error().message();
  EXPECT_TRUE(io::read_surface(file("fine.off", "OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n")).ok());
}

TEST(AtomicFile, TemporaryNamesAreUniquePerCallAndRecognised) {
  const std::string a = io::temp_path("out/x.png"), b = io::temp_path("out/x.png");
  EXPECT_NE(a, b);
  EXPECT_NE(a.find(std::to_string(::getpid())), std::string::npos);
  for (const std::string& t : {a, std::string("a/b.mp4.tmp"), std::string("final/ball.node.tmp1234")}) EXPECT_TRUE(io::is_temp_path(t)) << t;
  for (const char* t : {"x.png", "x.tmpl", ".tmp", "notes.tmp.txt"}) EXPECT_FALSE(io::is_temp_path(t)) << t;
}

// A full disk (here a file-size limit, EFBIG) is reported in the OS's words and leaves no file.
TEST_F(MeshIo, AFailedWriteSaysWhyAndLeavesNothing) {
  const std::string target = path("big.txt");
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    ::signal(SIGXFSZ, SIG_IGN);
    const rlimit limit{1000, 1000};
    ::setrlimit(RLIMIT_FSIZE, &limit);
    auto s = io::write_file_atomic(target, std::string(5000, 'x'));
    ::_exit(!s.ok() && s.error().reason.find("File too large") != std::string::npos ? 0 : 1);
  }
  int status = 0;
  ::waitpid(child, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << "no error, or one without the OS's reason";
  EXPECT_FALSE(fs::exists(target));
  for (const auto& entry : fs::directory_iterator(dir_)) EXPECT_FALSE(io::is_temp_path(entry.path().string())) << entry.path();
}

}  // namespace
}  // namespace toonfem
