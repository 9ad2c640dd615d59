// The renderer headless (EGL on Mesa), the render surface embedding, and every export read back.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <tiny_gltf.h>

#include "render/headless_test.hpp"
#include "test_util.hpp"
#include "toonfem/io/mesh_io.hpp"
#include "toonfem/mesh/embedding.hpp"
#include "toonfem/mesh/primitives.hpp"
#include "toonfem/render/gl_context.hpp"
#include "toonfem/render/renderer.hpp"
#include "toonfem/render/scene_geometry.hpp"
#include "toonfem/scene/appearance.hpp"
#include "toonfem/scene/run.hpp"

namespace toonfem {
namespace {

namespace fs = std::filesystem;

class Headless : public test::HeadlessTest {};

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
  for (const auto& [x, y] : {std::pair{5, 5}, std::pair{60, 120}, std::pair{160, 20}, std::pair{315, 235}})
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
    if (n.col(i).norm() > 0) {
      EXPECT_GT(n.col(i).dot(surface.vertices.col(i).normalized()), 0.95);
    }
}

TEST(Exports, EveryExportIsReadBackAndMatchesTheSimulation) {
  const fs::path out = fs::temp_directory_path() / "toonfem_exports";
  fs::remove_all(out);
  const std::string text = R"({
    "name": "exp", "duration": 0.5, "time_step": 0.0166667,
    "bodies": [{"name": "ball", "primitive": {"shape": "sphere", "radius": 0.3, "tets": 320}, "position": [0, 0.6, 0]}],
    "obstacles": [{"name": "ground", "type": "plane"},
                  {"name": "slider", "type": "box", "center": [1, 0.2, 0], "size": [0.2, 0.2, 0.2], "motion": {"velocity": [0.5, 0, 0]}}],
    "camera": {"position": [0, 1, 4], "target": [0, 0.5, 0], "fov_deg": 35},
    "output": {"fps": 20, "width": 640, "height": 480, "export": ["obj", "pc2", "gltf", "vtk"]}})";
  auto scene = parse_scene(text, "exp.json", ".");
  ASSERT_TRUE(scene) << scene.error().message();
  RunOptions opt;
  opt.out_dir = out.string();
  std::vector<Matrix3X> surfaces;  // the body's surface at every output frame
  std::vector<Tri> boundary;
  opt.on_frame = [&](const World& world, long) -> Status {
    surfaces.push_back(world.body(0).surface_positions());
    boundary = world.body(0).surface_triangles();
    return Ok{};
  };
  auto summary = run_scene(*scene, opt);
  ASSERT_TRUE(summary) << summary.error().message();
  const long frames = summary->frames;
  EXPECT_EQ(frames, 11);  // t = 0, 0.05, …, 0.5
  ASSERT_EQ(static_cast<long>(surfaces.size()), frames);
  // The exported vertices: the boundary's nodes, ascending (no interior node).
  std::vector<Index> used;
  for (const Tri& t : boundary) used.insert(used.end(), t.begin(), t.end());
  std::sort(used.begin(), used.end());
  used.erase(std::unique(used.begin(), used.end()), used.end());
  const auto n = static_cast<Index>(used.size());
  EXPECT_LT(n, surfaces[0].cols());
  const auto expect = [&](long f, Index i, int k) { return surfaces[f](k, used[i]); };

  // PC2: header and frame count; every sample is the frame's surface.
  std::ifstream pc2(out / "exports" / "ball.pc2", std::ios::binary);
  ASSERT_TRUE(pc2);
  char sig[12];
  std::int32_t version, points, samples;
  float start, rate;
  pc2.read(sig, 12).read(reinterpret_cast<char*>(&version), 4).read(reinterpret_cast<char*>(&points), 4);
  pc2.read(reinterpret_cast<char*>(&start), 4).read(reinterpret_cast<char*>(&rate), 4).read(reinterpret_cast<char*>(&samples), 4);
  EXPECT_EQ(std::string(sig, 11), "POINTCACHE2");
  EXPECT_EQ(version, 1);
  ASSERT_EQ(points, n);
  EXPECT_EQ(samples, frames);
  for (long f = 0; f < frames; ++f) {
    std::vector<float> sample(3 * points);
    pc2.read(reinterpret_cast<char*>(sample.data()), 12 * points);
    ASSERT_TRUE(pc2);
    for (Index i = 0; i < n; ++i)
      for (int k = 0; k < 3; ++k) ASSERT_NEAR(sample[3 * i + k], expect(f, i, k), 1e-6);
  }
  // The rest OBJ and every OBJ of the sequence: the same vertices, every one used by a face.
  const auto obj_counts = [](const fs::path& p) {
    std::ifstream f(p);
    std::string line;
    long v = 0, faces = 0;
    std::vector<char> seen;
    while (std::getline(f, line)) {
      if (line.rfind("v ", 0) == 0) ++v, seen.push_back(0);
      if (line.rfind("f ", 0) == 0) {
        ++faces;
        std::istringstream s(line.substr(2));
        for (long i; s >> i;) seen.at(i - 1) = 1;
      }
    }
    return std::tuple(v, faces, std::count(seen.begin(), seen.end(), 0));
  };
  EXPECT_EQ(obj_counts(out / "exports" / "ball_rest.obj"), std::tuple(long(n), long(boundary.size()), 0L));
  EXPECT_EQ(obj_counts(out / "exports" / "obj" / "ball_00010.obj"), std::tuple(long(n), long(boundary.size()), 0L));
  EXPECT_EQ(static_cast<long>(std::distance(fs::directory_iterator(out / "exports" / "obj"), fs::directory_iterator{})),
            frames + 1);  // + ball.mtl
  EXPECT_TRUE(fs::exists(out / "exports" / "obstacles" / "slider.obj"));

  // glTF through tinygltf: a body mesh with normals whose base + last morph target is the last
  // frame, a mesh per obstacle, materials, the camera, the frame rate and range.
  tinygltf::TinyGLTF loader;
  tinygltf::Model model;
  std::string err, warn;
  ASSERT_TRUE(loader.LoadBinaryFromFile(&model, &err, &warn, (out / "exports" / "exp.glb").string())) << err;
  ASSERT_EQ(model.meshes.size(), 3u);  // ball, ground, slider
  ASSERT_EQ(model.materials.size(), 3u);
  ASSERT_EQ(model.cameras.size(), 1u);
  EXPECT_NEAR(model.cameras[0].perspective.yfov, 35 * M_PI / 180, 1e-9);
  EXPECT_NEAR(model.cameras[0].perspective.aspectRatio, 640.0 / 480, 1e-9);
  const tinygltf::Primitive& prim = model.meshes[0].primitives[0];
  ASSERT_EQ(prim.targets.size(), static_cast<std::size_t>(frames - 1));
  ASSERT_TRUE(prim.attributes.count("NORMAL"));
  ASSERT_EQ(model.animations.size(), 1u);
  EXPECT_EQ(model.animations[0].channels.size(), 3u);  // ball weights, slider translation and rotation
  const tinygltf::Value& extras = model.scenes[0].extras.Get("toonfem");
  EXPECT_EQ(extras.Get("fps").GetNumberAsInt(), 20);
  EXPECT_EQ(extras.Get("frame_start").GetNumberAsInt(), 0);
  EXPECT_EQ(extras.Get("frame_end").GetNumberAsInt(), frames - 1);
  const auto floats = [&](int accessor) {
    const tinygltf::Accessor& a = model.accessors[accessor];
    const tinygltf::BufferView& v = model.bufferViews[a.bufferView];
    return reinterpret_cast<const float*>(model.buffers[v.buffer].data.data() + v.byteOffset + a.byteOffset);
  };
  const float* base = floats(prim.attributes.at("POSITION"));
  const float* delta = floats(prim.targets.back().at("POSITION"));
  const float* normal = floats(prim.attributes.at("NORMAL"));
  EXPECT_EQ(model.accessors[prim.attributes.at("POSITION")].count, static_cast<std::size_t>(n));
  for (Index i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) ASSERT_NEAR(base[3 * i + k] + delta[3 * i + k], expect(frames - 1, i, k), 1e-5);
    EXPECT_NEAR(Vec3(normal[3 * i], normal[3 * i + 1], normal[3 * i + 2]).norm(), 1, 1e-6);
  }
  const std::vector<float> color = {0.95f, 0.42f, 0.36f};  // body 0's palette colour, in linear light
  const Rgb lin = linear_from_srgb(body_color(0));
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(model.materials[0].pbrMetallicRoughness.baseColorFactor[k], lin[k], 1e-6);
    EXPECT_LT(lin[k], color[k]);
  }

  // VTK: a .vtu per frame and a .pvd that lists each with its time.
  EXPECT_TRUE(fs::exists(out / "exports" / "vtk" / "ball_00010.vtu"));
  std::ifstream pvd(out / "exports" / "exp.pvd");
  const std::string collection((std::istreambuf_iterator<char>(pvd)), std::istreambuf_iterator<char>());
  EXPECT_NE(collection.find("type=\"Collection\""), std::string::npos);
  EXPECT_NE(collection.find("file=\"vtk/ball_00010.vtu\""), std::string::npos);
  EXPECT_EQ(std::count(collection.begin(), collection.end(), '\n'), 3 + frames + 2);

  // The manifest the Blender add-on reads.
  std::ifstream manifest(out / "exports" / "toonfem.json");
  const std::string m((std::istreambuf_iterator<char>(manifest)), std::istreambuf_iterator<char>());
  EXPECT_NE(m.find("\"frame_end\": 10"), std::string::npos);
  EXPECT_NE(m.find("\"vertex_source\": \"tet_boundary\""), std::string::npos);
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
