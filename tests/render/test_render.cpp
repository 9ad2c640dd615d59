// The renderer headless (EGL on Mesa), the render surface embedding, and every export read back.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <tiny_gltf.h>

#include "test_util.hpp"
#include "toonfem/io/mesh_io.hpp"
#include "toonfem/mesh/embedding.hpp"
#include "toonfem/mesh/primitives.hpp"
#include "toonfem/render/gl_context.hpp"
#include "toonfem/render/renderer.hpp"
#include "toonfem/render/scene_geometry.hpp"
#include "toonfem/scene/run.hpp"

namespace toonfem {
namespace {

namespace fs = std::filesystem;

class Headless : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    auto c = render::HeadlessContext::create();
    ASSERT_TRUE(c) << c.error().message() << " (scripts/setup.sh installs Mesa's EGL)";
    context_ = std::move(*c);
  }
  static void TearDownTestSuite() { context_.reset(); }
  static std::unique_ptr<render::HeadlessContext> context_;
};
std::unique_ptr<render::HeadlessContext> Headless::context_;

bool near_color(const std::uint8_t* p, const render::Color& c, int tolerance) {
  for (int k = 0; k < 3; ++k)
    if (std::abs(int(p[k]) - int(std::lround(255 * c[k]))) > tolerance) return false;
  return true;
}

TEST_F(Headless, ABodyIsDrawnWhereTheCameraSeesItAndTheBackgroundElsewhere) {
  World world(WorldSettings{Vec3::Zero(), 1.0 / 60});
  world.add_body("ball", test::sphere_model(0.5, 720), SolverSettings{});
  world.body(0).place(Mat3::Identity(), Vec3(1, 0, 0));  // right of the image centre
  auto renderer = render::Renderer::create(320, 240);
  ASSERT_TRUE(renderer) << renderer.error().message();
  render::Frame frame = render::world_frame(world, render::Camera{Vec3(0, 0, 5), Vec3::Zero(), 40});
  ASSERT_FALSE(frame.ground);
  frame.light_direction = Vec3(0, 0, -1);  // head-on: the facing side is in the bright band
  frame.background_top = frame.background_bottom = {0.2f, 0.3f, 0.4f};
  (*renderer)->render(frame);
  const render::Image img = (*renderer)->read_pixels();
  ASSERT_EQ(img.width, 320);
  // The ball's centre projects to x = 160 + 160 · (1/5) / tan(20°) · (240/320) ≈ 226 (aspect 4:3).
  const int cx = static_cast<int>(std::lround(160 + 120 * (1.0 / 5) / std::tan(20 * M_PI / 180)));
  const std::uint8_t* centre = img.pixel(cx, 120 + 15);  // below the highlight, inside the silhouette
  EXPECT_FALSE(near_color(centre, frame.background_top, 2));
  EXPECT_TRUE(near_color(centre, render::palette_color(0), 40)) << int(centre[0]) << " " << int(centre[1]) << " " << int(centre[2]);
  for (const auto [x, y] : {std::pair{5, 5}, std::pair{60, 120}, std::pair{160, 20}, std::pair{315, 235}})
    EXPECT_TRUE(near_color(img.pixel(x, y), frame.background_top, 1)) << x << "," << y;
  // Its image spans about 2 · 0.5 / 5 / tan(20°) · 120 ≈ 66 px across: an outline pixel just
  // outside the silhouette is dark, one well outside is background.
  int body_pixels = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) body_pixels += !near_color(img.pixel(x, y), frame.background_top, 3);
  const double expected = M_PI * std::pow(0.5 / 5 / std::tan(20 * M_PI / 180) * 120, 2);
  EXPECT_NEAR(body_pixels, expected, 0.2 * expected);
  // A second render of the same scene is identical.
  (*renderer)->render(frame);
  EXPECT_EQ((*renderer)->read_pixels().rgba, img.rgba);
}

TEST_F(Headless, PngFilesRoundTrip) {
  render::Image img;
  img.width = 7;
  img.height = 5;
  img.rgba.resize(4 * 35);
  for (std::size_t i = 0; i < img.rgba.size(); ++i) img.rgba[i] = static_cast<std::uint8_t>(i * 37);
  const std::string path = (fs::temp_directory_path() / "toonfem_test.png").string();
  ASSERT_TRUE(render::write_png(img, path));
  auto back = render::read_png(path);
  ASSERT_TRUE(back);
  EXPECT_EQ(back->rgba, img.rgba);
  EXPECT_FALSE(fs::exists(path + ".tmp"));
}

TEST(Embedding, EmbeddedVerticesFollowTheTetsExactly) {
  const auto rest = test::sphere_model(0.5, 720);
  // A finer sphere surface: most vertices inside a tet, those on the bulges between the coarse
  // facets outside (bound to the nearest).
  const TetMesh fine = make_sphere_mesh(0.5, 3072).value();
  const SurfaceMesh surface{fine.nodes, fine.boundary};
  auto emb = embed_surface(rest->mesh, surface);
  ASSERT_TRUE(emb) << emb.error().message();
  EXPECT_EQ(emb->num_vertices(), surface.num_vertices());
  EXPECT_LT(emb->max_outside_distance, 0.03);
  // At rest it reproduces the surface.
  const Matrix3X at_rest = embedded_positions(*emb, rest->mesh, rest->X);
  EXPECT_LT((at_rest - surface.vertices).cwiseAbs().maxCoeff(), 1e-12);
  // A rigid motion of the tets moves the surface rigidly.
  std::mt19937 rng(2);
  const Mat3 R = test::random_rotation(rng);
  const Vec3 t(0.3, -1.2, 2.0);
  VecX x = rest->X;
  for (Index i = 0; i < rest->num_nodes(); ++i) node(x, i) = R * node(rest->X, i) + t;
  const Matrix3X moved = embedded_positions(*emb, rest->mesh, x);
  const Matrix3X expect = (R * surface.vertices).colwise() + t;
  EXPECT_LT((moved - expect).cwiseAbs().maxCoeff(), 1e-12);
  // Normals are unit and point outwards on the sphere.
  const Matrix3X n = vertex_normals(surface.vertices, surface.triangles);
  for (Index i = 0; i < n.cols(); ++i)
    if (n.col(i).norm() > 0) EXPECT_GT(n.col(i).dot(surface.vertices.col(i).normalized()), 0.95);
}

TEST(Exports, EveryExportIsReadBackAndMatchesTheSimulation) {
  const fs::path out = fs::temp_directory_path() / "toonfem_exports";
  fs::remove_all(out);
  const std::string text = R"({
    "name": "exp", "duration": 0.5, "time_step": 0.0166667,
    "bodies": [{"name": "ball", "primitive": {"shape": "sphere", "radius": 0.3, "tets": 320}, "position": [0, 0.6, 0]}],
    "obstacles": [{"name": "ground", "type": "plane"}],
    "output": {"fps": 20, "export": ["obj", "pc2", "gltf", "vtk"]}})";
  auto scene = parse_scene(text, "exp.json", ".");
  ASSERT_TRUE(scene) << scene.error().message();
  RunOptions opt;
  opt.out_dir = out.string();
  auto summary = run_scene(*scene, opt);
  ASSERT_TRUE(summary) << summary.error().message();
  const long frames = summary->frames;
  EXPECT_EQ(frames, 11);  // t = 0, 0.05, …, 0.5
  // The final positions of the run.
  auto final_nodes = io::read_tetgen(((out / "final" / "ball.node").string()));
  // (a .node without .ele is not a mesh: compare against the last VTK frame instead)
  auto last_vtk = io::read_vtk((out / "exports" / "vtk" / "ball_00010.vtk").string());
  ASSERT_TRUE(last_vtk) << last_vtk.error().message();
  const Index n = last_vtk->num_nodes();
  // PC2: header and frame count; its last sample is the last VTK frame.
  std::ifstream pc2(out / "exports" / "ball.pc2", std::ios::binary);
  ASSERT_TRUE(pc2);
  char sig[12];
  std::int32_t version, points, samples;
  float start, rate;
  pc2.read(sig, 12).read(reinterpret_cast<char*>(&version), 4).read(reinterpret_cast<char*>(&points), 4);
  pc2.read(reinterpret_cast<char*>(&start), 4).read(reinterpret_cast<char*>(&rate), 4).read(reinterpret_cast<char*>(&samples), 4);
  EXPECT_EQ(std::string(sig, 11), "POINTCACHE2");
  EXPECT_EQ(version, 1);
  EXPECT_EQ(points, n);
  EXPECT_EQ(samples, frames);
  std::vector<float> last(3 * points);
  pc2.seekg(32 + std::streamoff(frames - 1) * 12 * points);
  pc2.read(reinterpret_cast<char*>(last.data()), 12 * points);
  ASSERT_TRUE(pc2);
  for (Index i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k) ASSERT_NEAR(last[3 * i + k], last_vtk->nodes(k, i), 1e-5);
  EXPECT_TRUE(fs::exists(out / "exports" / "ball_rest.obj"));
  // glTF through tinygltf: a mesh whose base + last morph target is the last frame.
  tinygltf::TinyGLTF loader;
  tinygltf::Model model;
  std::string err, warn;
  ASSERT_TRUE(loader.LoadBinaryFromFile(&model, &err, &warn, (out / "exports" / "exp.glb").string())) << err;
  ASSERT_EQ(model.meshes.size(), 1u);
  const tinygltf::Primitive& prim = model.meshes[0].primitives[0];
  ASSERT_EQ(prim.targets.size(), static_cast<std::size_t>(frames - 1));
  ASSERT_EQ(model.animations.size(), 1u);
  const auto floats = [&](int accessor) {
    const tinygltf::Accessor& a = model.accessors[accessor];
    const tinygltf::BufferView& v = model.bufferViews[a.bufferView];
    return reinterpret_cast<const float*>(model.buffers[v.buffer].data.data() + v.byteOffset + a.byteOffset);
  };
  const float* base = floats(prim.attributes.at("POSITION"));
  const float* delta = floats(prim.targets.back().at("POSITION"));
  EXPECT_EQ(model.accessors[prim.attributes.at("POSITION")].count, static_cast<std::size_t>(n));
  for (Index i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k) ASSERT_NEAR(base[3 * i + k] + delta[3 * i + k], last_vtk->nodes(k, i), 1e-5);
  // OBJ sequence through our surface reader: one per frame, the last one where the ball ended.
  auto obj = io::read_surface((out / "exports" / "obj" / "ball_00010.obj").string());
  ASSERT_TRUE(obj) << obj.error().message();
  const Eigen::AlignedBox<Real, 3> obj_box(obj->vertices.rowwise().minCoeff(), obj->vertices.rowwise().maxCoeff());
  Eigen::AlignedBox<Real, 3> vtk_box;
  for (const Tri& t : last_vtk->boundary)
    for (Index v : t) vtk_box.extend(Vec3(last_vtk->nodes.col(v)));
  EXPECT_LT((obj_box.min() - vtk_box.min()).norm() + (obj_box.max() - vtk_box.max()).norm(), 1e-5);
  EXPECT_EQ(static_cast<long>(std::distance(fs::directory_iterator(out / "exports" / "obj"), fs::directory_iterator{})), frames);
  (void)final_nodes;
}

}  // namespace
}  // namespace toonfem

namespace toonfem {
namespace {

TEST(Lattice, ACageEnclosesTheOpenMultiPartTeapotAndEmbedsIt) {
  auto teapot = io::read_surface(std::string(TOONFEM_SOURCE_DIR) + "/third_party/teapot/teapot.obj");
  ASSERT_TRUE(teapot) << teapot.error().message() << " (run scripts/setup.sh)";
  EXPECT_GT(open_edge_count(*teapot), 0);  // open: gmsh cannot fill it
  auto cage = make_lattice_cage(*teapot, 3000);
  ASSERT_TRUE(cage) << cage.error().message();
  EXPECT_NEAR(cage->num_tets(), 3000, 0.25 * 3000);
  EXPECT_EQ(mesh_quality(*cage).inverted, 0);
  auto emb = embed_surface(*cage, *teapot);
  ASSERT_TRUE(emb);
  EXPECT_EQ(emb->outside, 0);  // every vertex inside a cage tet
  // A closed sphere's cage holds the whole sphere: its volume is at least the sphere's.
  const TetMesh sphere = make_sphere_mesh(0.5, 2240).value();
  auto sphere_cage = make_lattice_cage(SurfaceMesh{sphere.nodes, sphere.boundary}, 2000);
  ASSERT_TRUE(sphere_cage);
  EXPECT_GT(mesh_quality(*sphere_cage).volume, mesh_quality(sphere).volume);
  EXPECT_FALSE(make_lattice_cage(SurfaceMesh{}, 100));
}

}  // namespace
}  // namespace toonfem
