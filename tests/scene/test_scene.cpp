// Scene files: a valid scene builds the world it describes; every bad key or value is an error
// naming it; every example scene in scenes/ loads and runs.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <limits>
#include <tuple>
#include <nlohmann/json.hpp>

#include "toonfem/control/squash_stretch_settings.hpp"
#include "toonfem/scene/run.hpp"
#include "toonfem/mesh/primitives.hpp"
#include "toonfem/io/mesh_io.hpp"

namespace toonfem {
namespace {

namespace fs = std::filesystem;

const char* kScene = R"({
  "name": "t", "duration": 0.5, "time_step": 0.01, "gravity": [0, -9.81, 0],
  "bodies": [{"name": "ball", "primitive": {"shape": "sphere", "radius": 0.25, "tets": 156},
              "position": [0, 1, 0], "velocity": [1, 0, 0], "solver": "element",
              "material": {"young_modulus": 2e5, "poisson_ratio": 0.25, "density": 500},
              "squash_stretch": {"max_stretch": 1.5, "squash_with": ["ground"]}}],
  "obstacles": [{"name": "ground", "type": "plane", "normal": [0, 2, 0], "offset": 0, "friction": 0.3}]
})";

Error parse_error(const std::string& text) {
  auto r = parse_scene(text, "bad.json", ".");
  EXPECT_FALSE(r.ok()) << text;
  return r.ok() ? Error{} : r.error();
}

nlohmann::json base() { return nlohmann::json::parse(kScene); }

TEST(Scene, ParsesEveryKeyAndBuildsTheWorld) {
  auto scene = parse_scene(kScene, "t.json", ".");
  ASSERT_TRUE(scene.ok()) << scene.error().message();
  EXPECT_EQ(scene->name, "t");
  EXPECT_DOUBLE_EQ(scene->world.time_step, 0.01);
  ASSERT_EQ(scene->bodies.size(), 1u);
  const BodySpec& b = scene->bodies[0];
  EXPECT_EQ(b.solver.kind, SolverKind::element);
  EXPECT_DOUBLE_EQ(b.material.young_modulus, 2e5);
  ASSERT_TRUE(b.squash_stretch.has_value());
  EXPECT_DOUBLE_EQ(b.squash_stretch->max_stretch, 1.5);
  EXPECT_DOUBLE_EQ(b.squash_stretch->min_squash, 0.6);  // default
  ASSERT_EQ(scene->obstacles.size(), 1u);
  EXPECT_DOUBLE_EQ(std::get<PlaneShape>(scene->obstacles[0].obstacle.shape).normal.y(), 1.0);  // normalised
  auto world = build_world(*scene);
  ASSERT_TRUE(world.ok()) << world.error().message();
  const Body& body = (*world)->body(0);
  EXPECT_NEAR(body.center_of_mass().y(), 1.0, 1e-12);
  EXPECT_NEAR(body.com_velocity().x(), 1.0, 1e-12);
  EXPECT_NEAR(body.rest().total_mass, 500 * mesh_quality(body.rest().mesh).volume, 1e-9);
}

TEST(Scene, ReadsTheSolverSettings) {
  auto j = base();
  j["bodies"][0]["solver"] = "hybrid";
  j["bodies"][0]["solver_settings"] = {{"tolerance", 1e-6},          {"max_iterations", 50},       {"direct_fallback", false},
                                       {"predict_warm_start", false}, {"preconditioner", "laplacian"}, {"split_iterations", 3},
                                       {"split_tolerance", 0.05}};
  auto scene = parse_scene(j.dump(), "t.json", ".");
  ASSERT_TRUE(scene.ok()) << scene.error().message();
  const SolverSettings& s = scene->bodies[0].solver;
  EXPECT_EQ(s.kind, SolverKind::hybrid);
  EXPECT_DOUBLE_EQ(s.pcg.tolerance, 1e-6);
  EXPECT_EQ(s.pcg.max_iterations, 50);
  EXPECT_FALSE(s.direct_fallback);
  EXPECT_FALSE(s.predict_warm_start);
  EXPECT_EQ(s.preconditioner, Preconditioner::laplacian);
  EXPECT_EQ(s.split_iterations, 3);
  EXPECT_DOUBLE_EQ(s.split_tolerance, 0.05);
  EXPECT_TRUE(SolverSettings{}.predict_warm_start);  // the default
  j["bodies"][0]["solver_settings"] = {{"predict_warm_start", 1}};
  EXPECT_EQ(parse_error(j.dump()).field, "bodies[0].solver_settings.predict_warm_start");
}

TEST(Scene, UnknownKeysAreErrorsNamingThem) {
  auto j = base();
  j["bodies"][0]["material"]["youngs_modulus"] = 1;
  EXPECT_EQ(parse_error(j.dump()).field, "bodies[0].material.youngs_modulus");
  j = base();
  j["colour"] = "red";
  EXPECT_EQ(parse_error(j.dump()).field, "colour");
  j = base();
  j["obstacles"][0]["nromal"] = {0, 1, 0};
  EXPECT_EQ(parse_error(j.dump()).field, "obstacles[0].nromal");
  j = base();
  j["bodies"][0]["squash_stretch"]["stretchiness"] = 2;
  EXPECT_EQ(parse_error(j.dump()).field, "bodies[0].squash_stretch.stretchiness");
}

TEST(Scene, BadValuesAreErrorsNamingTheField) {
  const auto field_of = [](auto edit) {
    auto j = base();
    edit(j);
    return parse_error(j.dump());
  };
  EXPECT_EQ(field_of([](auto& j) { j["bodies"][0]["material"]["poisson_ratio"] = 0.7; }).field,
            "bodies[0].material.poisson_ratio");
  EXPECT_EQ(field_of([](auto& j) { j["bodies"][0]["material"]["density"] = -3; }).field, "bodies[0].material.density");
  // Too light to factor against its stiffness (it failed as "not positive definite" mid-run).
  EXPECT_EQ(field_of([](auto& j) { j["bodies"][0]["material"]["density"] = 1e-12; }).field, "bodies[0].material.density");
  EXPECT_EQ(field_of([](auto& j) { j["time_step"] = 0; }).field, "time_step");
  EXPECT_EQ(field_of([](auto& j) { j["duration"] = "long"; }).field, "duration");
  EXPECT_EQ(field_of([](auto& j) { j["bodies"][0]["solver"] = "magic"; }).field, "bodies[0].solver");
  EXPECT_EQ(field_of([](auto& j) { j["bodies"][0]["position"] = {1, 2}; }).field, "bodies[0].position");
  EXPECT_EQ(field_of([](auto& j) { j["bodies"][0]["squash_stretch"]["min_squash"] = 0; }).field,
            "bodies[0].squash_stretch.min_squash");
  EXPECT_EQ(field_of([](auto& j) { j["bodies"][0]["squash_stretch"]["squash_with"] = {"wall"}; }).field,
            "bodies[0].squash_stretch.squash_with");
  EXPECT_EQ(field_of([](auto& j) { j["bodies"][0]["primitive"]["shape"] = "torus"; }).field, "bodies[0].primitive.shape");
  EXPECT_EQ(field_of([](auto& j) { j["bodies"][0]["name"] = "a/b"; }).field, "bodies[0].name");
  EXPECT_EQ(field_of([](auto& j) { j["bodies"].push_back(j["bodies"][0]); }).field, "bodies[1].name");
  EXPECT_EQ(field_of([](auto& j) { j["obstacles"][0]["type"] = "teapot"; }).field, "obstacles[0].type");
  EXPECT_EQ(field_of([](auto& j) { j["obstacles"][0]["normal"] = {0, 0, 0}; }).field, "obstacles[0].normal");
  EXPECT_EQ(field_of([](auto& j) { j["bodies"][0]["mesh"] = "x.msh"; }).field, "bodies[0]");  // both mesh and primitive
  EXPECT_EQ(field_of([](auto& j) { j["output"] = {{"export", {"fbx"}}}; }).field, "output.export");
  EXPECT_EQ(field_of([](auto& j) { j.erase("bodies"); }).field, "bodies");
  EXPECT_EQ(field_of([](auto& j) { j["bodies"][0]["primitive"]["tets"] = 1000000000; }).field, "bodies[0].primitive.tets");
}

TEST(Scene, EveryObstacleTypeParsesWithItsMotion) {
  auto j = base();
  j["obstacles"].push_back({{"name", "crate"}, {"type", "box"}, {"center", {1, 0.5, 0}}, {"size", {1, 1, 0.5}},
                            {"rotation_deg", {0, 30, 0}}, {"squashable", true}});
  j["obstacles"].push_back({{"name", "boulder"}, {"type", "sphere"}, {"center", {-1, 0, 0}}, {"radius", 0.4},
                            {"motion", {{"velocity", {0, 0, 1}}, {"angular_velocity", {0, 1, 0}}}}});
  j["obstacles"].push_back({{"name", "rail"}, {"type", "capsule"}, {"a", {0, 0, 0}}, {"b", {0, 1, 0}}, {"radius", 0.1},
                            {"motion", {{"keyframes", {{{"t", 0}, {"position", {0, 0, 0}}},
                                                       {{"t", 1}, {"position", {1, 0, 0}}, {"rotation_deg", {0, 0, 90}}}}}}}});
  j["obstacles"].push_back({{"name", "ramp"}, {"type", "mesh"}, {"path", "third_party/bunny/bunny.obj"}, {"scale", 0.01}});
  j["body_contact"] = {{"friction", 0.4}, {"solve_rounds", 2}};
  j["sphere_tree"] = {{"method", "octree"}, {"branching", 8}};
  auto scene = parse_scene(j.dump(), "obstacles.json", TOONFEM_SOURCE_DIR);
  ASSERT_TRUE(scene) << scene.error().message();
  ASSERT_EQ(scene->obstacles.size(), 5u);
  EXPECT_TRUE(std::holds_alternative<BoxShape>(scene->obstacles[1].obstacle.shape));
  EXPECT_TRUE(scene->obstacles[1].squashable);
  EXPECT_TRUE(scene->obstacles[2].obstacle.motion.moving());
  EXPECT_EQ(scene->obstacles[3].obstacle.motion.keyframes.size(), 2u);
  EXPECT_TRUE(std::holds_alternative<std::shared_ptr<const TriangleMeshShape>>(scene->obstacles[4].obstacle.shape));
  EXPECT_EQ(scene->world.sphere_tree.method, SphereTreeMethod::octree);
  EXPECT_DOUBLE_EQ(scene->world.body_contact.friction, 0.4);
  // A squashable obstacle squashes every squash-and-stretch body.
  auto world = build_world(*scene);
  ASSERT_TRUE(world);
  const auto& with = (*world)->body(0).squash_stretch->squash_with;
  EXPECT_NE(std::find(with.begin(), with.end(), "crate"), with.end());
}

TEST(Scene, BadObstaclesAreErrorsNamingTheField) {
  const auto field_of = [](nlohmann::json o) {
    auto j = base();
    j["obstacles"].push_back(o);
    return parse_error(j.dump());
  };
  EXPECT_EQ(field_of({{"name", "b"}, {"type", "box"}}).field, "obstacles[1].size");
  EXPECT_EQ(field_of({{"name", "b"}, {"type", "box"}, {"size", {1, 0, 1}}}).field, "obstacles[1].size");
  EXPECT_EQ(field_of({{"name", "s"}, {"type", "sphere"}, {"radius", -1}}).field, "obstacles[1].radius");
  EXPECT_EQ(field_of({{"name", "c"}, {"type", "capsule"}, {"a", {0, 0, 0}}, {"b", {0, 1, 0}}}).field, "obstacles[1].radius");
  EXPECT_EQ(field_of({{"name", "m"}, {"type", "mesh"}, {"path", "missing.obj"}}).field, "obstacles[1].path");
  EXPECT_EQ(field_of({{"name", "k"}, {"type", "sphere"}, {"radius", 1},
                      {"motion", {{"keyframes", {{{"t", 1}, {"position", {0, 0, 0}}}, {{"t", 0.5}, {"position", {1, 0, 0}}}}}}}})
                .field,
            "obstacles[1].motion.keyframes[1].t");
  EXPECT_EQ(field_of({{"name", "k"}, {"type", "sphere"}, {"radius", 1}, {"motion", {{"spin", 1}}}}).field,
            "obstacles[1].motion.spin");
  EXPECT_EQ(field_of({{"name", "ground"}, {"type", "sphere"}, {"radius", 1}}).field, "obstacles[1].name");
  // A world setting given the value: the field its error names.
  const auto setting_field = [](const char* key, nlohmann::json value) {
    auto j = base();
    j[key] = std::move(value);
    return parse_error(j.dump()).field;
  };
  EXPECT_EQ(setting_field("sphere_tree", {{"method", "octree"}, {"branching", 3}}), "sphere_tree.branching");
  EXPECT_EQ(setting_field("body_contact", {{"friction", -1}}), "body_contact.friction");
  EXPECT_EQ(setting_field("substeps", {{"max_substeps", 0}}), "substeps.max_substeps");
  EXPECT_EQ(setting_field("substeps", {{"motion_fraction", 1.5}}), "substeps.motion_fraction");
  EXPECT_EQ(setting_field("substeps", {{"max_steps", 4}}), "substeps.max_steps");
  EXPECT_EQ(setting_field("sleep", {{"speed", -0.1}}), "sleep.speed");
  EXPECT_EQ(setting_field("sleep", {{"time", "soon"}}), "sleep.time");
  EXPECT_EQ(setting_field("sleep", {{"enabled", 1}}), "sleep.enabled");
  EXPECT_EQ(setting_field("sleep", {{"after", 2}}), "sleep.after");
  EXPECT_EQ(setting_field("sleep", true), "sleep");
  auto j = base();
  j["substeps"] = {{"max_substeps", 8}, {"motion_fraction", 0.5}};
  auto scene = parse_scene(j.dump(), "substeps.json", ".");
  ASSERT_TRUE(scene.ok()) << scene.error().message();
  EXPECT_EQ(scene->world.substeps.max_substeps, 8);
  EXPECT_DOUBLE_EQ(scene->world.substeps.motion_fraction, 0.5);
  j = base();
  scene = parse_scene(j.dump(), "sleep.json", ".");
  ASSERT_TRUE(scene.ok()) << scene.error().message();
  EXPECT_TRUE(scene->world.sleep.enabled);  // on unless the scene says otherwise
  j["sleep"] = {{"enabled", false}, {"speed", 0.002}, {"time", 1.5}};
  scene = parse_scene(j.dump(), "sleep.json", ".");
  ASSERT_TRUE(scene.ok()) << scene.error().message();
  EXPECT_FALSE(scene->world.sleep.enabled);
  EXPECT_DOUBLE_EQ(scene->world.sleep.speed, 0.002);
  EXPECT_DOUBLE_EQ(scene->world.sleep.time, 1.5);
}

TEST(Scene, SquashStretchPresetsAreValidAndOverridable) {
  for (const std::string& name : squash_stretch_preset_names()) {
    auto p = squash_stretch_preset(name);
    ASSERT_TRUE(p.ok()) << name;
    EXPECT_TRUE(validate(*p).ok()) << name;
  }
  EXPECT_LT(squash_stretch_preset("subtle")->max_stretch, squash_stretch_preset("rubbery")->max_stretch);
  auto j = base();
  j["bodies"][0]["squash_stretch"] = {{"preset", "jelly"}, {"restitution", 0.2}, {"squash_with", {"ground"}}};
  auto scene = parse_scene(j.dump(), "t.json", ".");
  ASSERT_TRUE(scene.ok()) << scene.error().message();
  const SquashStretchSettings& s = *scene->bodies[0].squash_stretch;
  EXPECT_DOUBLE_EQ(s.max_stretch, squash_stretch_preset("jelly")->max_stretch);
  EXPECT_DOUBLE_EQ(s.restitution, 0.2);
  j["bodies"][0]["squash_stretch"]["preset"] = "wobbly";
  EXPECT_EQ(parse_error(j.dump()).field, "bodies[0].squash_stretch.preset");
}

TEST(Scene, InvalidJsonNamesTheLine) {
  const Error e = parse_error("{\n  \"name\": \"x\",\n  \"duration\": ,\n}");
  EXPECT_EQ(e.file, "bad.json");
  EXPECT_EQ(e.line, 3);
  EXPECT_NE(e.reason.find("invalid JSON"), std::string::npos);
}

TEST(Scene, MissingMeshFileIsAnInputError) {
  auto j = base();
  j["bodies"][0].erase("primitive");
  j["bodies"][0]["mesh"] = "does_not_exist.msh";
  auto scene = parse_scene(j.dump(), "t.json", "/tmp");
  ASSERT_TRUE(scene.ok());
  auto world = build_world(*scene);
  ASSERT_FALSE(world.ok());
  EXPECT_NE(world.error().file.find("does_not_exist.msh"), std::string::npos) << world.error().message();
}

TEST(Scene, AMeshBodyBelowTheSmallestSizeIsAnErrorNamingTheMesh) {
  const fs::path dir = fs::temp_directory_path() / "toonfem_scene_tiny";
  fs::create_directories(dir);
  auto box = make_box_mesh_cells(Vec3::Ones(), {1, 1, 1});
  ASSERT_TRUE(box.ok());
  for (const auto& [size, scale, ok] : {std::tuple{1e-7, 1.0, false}, std::tuple{1e-7, 100.0, true}, std::tuple{1.0, 1e-7, false}}) {
    TetMesh m = *box;
    m.nodes *= size;
    ASSERT_TRUE(io::write_tet_mesh(m, (dir / "tiny.msh").string()).ok());
    auto j = base();
    j["bodies"][0].erase("primitive");
    j["bodies"][0]["mesh"] = "tiny.msh";
    j["bodies"][0]["scale"] = scale;
    auto scene = parse_scene(j.dump(), "t.json", dir.string());
    if (!scene) {  // a scale below the smallest size is the scene's own error
      EXPECT_FALSE(ok);
      EXPECT_NE(scene.error().field.find("scale"), std::string::npos) << scene.error().message();
      continue;
    }
    auto world = build_world(*scene);
    EXPECT_EQ(world.ok(), ok) << size << " × " << scale << (world ? "" : ": " + world.error().message());
    if (!world) {
      EXPECT_NE(world.error().reason.find("below the smallest size"), std::string::npos) << world.error().message();
      EXPECT_EQ(world.error().field, "bodies[0].mesh");
      EXPECT_NE(world.error().file.find("tiny.msh"), std::string::npos);
    }
  }
  fs::remove_all(dir);
}

TEST(Scene, FixedBoxPinsNodesAndEmptyBoxIsAnError) {
  auto j = base();
  j["bodies"][0]["fixed"] = {{"inside_box", {{"min", {-1, 0.9, -1}}, {"max", {1, 1.0, 1}}}}};
  auto scene = parse_scene(j.dump(), "t.json", ".");
  ASSERT_TRUE(scene.ok()) << scene.error().message();
  auto world = build_world(*scene);
  ASSERT_TRUE(world.ok());
  Body& body = (*world)->body(0);
  std::vector<Vec3> pinned;
  for (Index i = 0; i < body.num_nodes(); ++i)
    if (body.fixed[i]) pinned.push_back(node(body.x, i));
  ASSERT_FALSE(pinned.empty());
  for (int n = 0; n < 30; ++n) (*world)->step();
  Index k = 0;
  for (Index i = 0; i < body.num_nodes(); ++i)
    if (body.fixed[i]) {
      EXPECT_EQ(Vec3(node(body.x, i)), pinned[k++]);
    }
  j["bodies"][0]["fixed"]["inside_box"]["min"] = {5, 5, 5};
  j["bodies"][0]["fixed"]["inside_box"]["max"] = {6, 6, 6};
  auto empty = build_world(parse_scene(j.dump(), "t.json", ".").value());
  ASSERT_FALSE(empty.ok());
  EXPECT_EQ(empty.error().field, "bodies[0].fixed.inside_box");
}

TEST(Run, WritesStatsTracesAndFinalNodes) {
  auto scene = parse_scene(kScene, "t.json", ".");
  ASSERT_TRUE(scene.ok());
  const fs::path out = fs::path(TOONFEM_BINARY_DIR) / "test_run";
  fs::remove_all(out);
  RunOptions opt;
  opt.out_dir = out.string();
  auto summary = run_scene(*scene, opt);
  ASSERT_TRUE(summary.ok()) << summary.error().message();
  EXPECT_EQ(summary->status, "ok");
  EXPECT_EQ(summary->steps, 50);
  std::ifstream stats(out / "stats.json");
  const auto j = nlohmann::json::parse(stats);
  for (const char* key : {"status", "steps", "time_step", "wall_time_s", "profile_ms", "bodies"}) EXPECT_TRUE(j.contains(key)) << key;
  for (const char* key : {"rotations", "forces", "solve", "collision", "total"}) EXPECT_TRUE(j["profile_ms"].contains(key)) << key;
  const auto& b = j["bodies"][0];
  for (const char* key : {"name", "nodes", "tets", "finite", "min_volume_ratio", "max_penetration", "final_aabb",
                          "worst_volume_ratio", "worst_penetration"})
    EXPECT_TRUE(b.contains(key)) << key;
  EXPECT_EQ(b["finite"], true);
  std::ifstream trace(out / "trace" / "ball.csv");
  std::string header, line;
  std::getline(trace, header);
  EXPECT_EQ(header, "t,com_x,com_y,com_z,vel_x,vel_y,vel_z,ext_x,ext_y,ext_z,kinetic,elastic,stretch,squash,phase");
  int rows = 0;
  while (std::getline(trace, line)) ++rows;
  EXPECT_EQ(rows, 50);
  EXPECT_TRUE(fs::exists(out / "final" / "ball.node"));
}

// Issue 12: a number beyond a double (1e400) escaped the JSON library as an exception (exit 134).
TEST(Scene, NumbersBeyondADoubleNameTheirKeyAndLine) {
  const Error e = parse_error("{\"name\": \"x\",\n \"bodies\": [{\"name\": \"a\",\n  \"velocity\": [0, 1e400, 0]}]}");
  EXPECT_EQ(e.field, "bodies[0].velocity[1]") << e.message();
  EXPECT_EQ(e.line, 3);
  EXPECT_NE(e.reason.find("out of range"), std::string::npos) << e.message();
  EXPECT_EQ(parse_error("{\"duration\": -1e999}").field, "duration");
}

// Issue 12: JSON errors were cut to fragments like "invalid JSON: N'".
TEST(Scene, InvalidJsonKeepsTheParsersWholeReason) {
  const Error e = parse_error("{\"name\": \"x\", N}");
  EXPECT_NE(e.reason.find("invalid JSON at column"), std::string::npos) << e.message();
  EXPECT_NE(e.reason.find("invalid literal"), std::string::npos) << e.message();
  const Error unterminated = parse_error("{\"name\": \"" + std::string(100000, 'x'));
  EXPECT_LT(unterminated.message().size(), 400u) << "a long token is not echoed whole";
}

// Issue 12: a scene named ".." wrote into the current folder; a 300-character or 100 MB name failed
// only after the whole run, with the name echoed whole.
TEST(Scene, NamesAreCheckedUpFrontAndQuotedShort) {
  const auto error_for = [](const std::string& where, const std::string& name) {
    auto j = base();
    if (where == "scene") j["name"] = name;
    if (where == "body") j["bodies"][0]["name"] = name;
    if (where == "obstacle") j["obstacles"][0]["name"] = name, j["bodies"][0]["squash_stretch"]["squash_with"] = {name};
    return parse_error(j.dump());
  };
  const std::string huge(1'000'000, 'n');
  for (const std::string& name : {std::string(".."), std::string("."), std::string("a/b"), std::string("a\\b"),
                                 std::string(".hidden"), std::string(""), std::string(65, 'x'), std::string("tab\tname"), huge}) {
    EXPECT_EQ(error_for("scene", name).field, "name") << name.substr(0, 80);
    EXPECT_EQ(error_for("body", name).field, "bodies[0].name") << name.substr(0, 80);
    EXPECT_EQ(error_for("obstacle", name).field, "obstacles[0].name") << name.substr(0, 80);
  }
  EXPECT_LT(error_for("scene", huge).message().size(), 300u);
  EXPECT_TRUE(validate_name(std::string(64, 'x')).ok());
  EXPECT_TRUE(validate_name("ball_1-final.v2").ok());
  auto from_file = parse_scene(R"({"bodies": [{"name": "a", "primitive": {"shape": "sphere"}}]})", "dir/my scene.json", ".");
  ASSERT_FALSE(from_file.ok());
  EXPECT_NE(from_file.error().reason.find("from the file name"), std::string::npos) << from_file.error().message();
}

// Issue 12: position or velocity 1e300 ran "ok, finite: true" with inf/nan in the trace.
TEST(Scene, ValuesBeyondTheDocumentedLimitsAreErrorsNamingTheKey) {
  const auto field_of = [](auto edit) {
    auto j = base();
    edit(j);
    return parse_error(j.dump()).field;
  };
  EXPECT_EQ(field_of([](auto& j) { j["bodies"][0]["position"] = {0, 1e300, 0}; }), "bodies[0].position");
  EXPECT_EQ(field_of([](auto& j) { j["bodies"][0]["position"] = {0, 2e5, 0}; }), "bodies[0].position");
  EXPECT_EQ(field_of([](auto& j) { j["bodies"][0]["velocity"] = {1e300, 0, 0}; }), "bodies[0].velocity");
  EXPECT_EQ(field_of([](auto& j) { j["bodies"][0]["velocity"] = {8e3, 8e3, 0}; }), "bodies[0].velocity");
  EXPECT_EQ(field_of([](auto& j) { j["bodies"][0]["angular_velocity"] = {0, 1e5, 0}; }), "bodies[0].angular_velocity");
  EXPECT_EQ(field_of([](auto& j) { j["bodies"][0]["scale"] = 1e-300; }), "bodies[0].scale");
  EXPECT_EQ(field_of([](auto& j) { j["bodies"][0]["primitive"]["radius"] = 1e300; }), "bodies[0].primitive.radius");
  EXPECT_EQ(field_of([](auto& j) { j["bodies"][0]["material"]["young_modulus"] = 1e300; }), "bodies[0].material.young_modulus");
  EXPECT_EQ(field_of([](auto& j) { j["bodies"][0]["material"]["density"] = 1e300; }), "bodies[0].material.density");
  EXPECT_EQ(field_of([](auto& j) { j["gravity"] = {0, -1e300, 0}; }), "gravity");
  EXPECT_EQ(field_of([](auto& j) { j["obstacles"][0]["offset"] = 1e300; }), "obstacles[0].offset");
  EXPECT_EQ(field_of([](auto& j) { j["output"] = {{"fps", 1e12}}; }), "output.fps");
  EXPECT_EQ(field_of([](auto& j) { j["output"] = {{"width", 4294967312LL}}; }), "output.width");  // 2³² + 16 wrapped to 16
  EXPECT_EQ(field_of([](auto& j) { j["bodies"][0]["squash_stretch"]["max_stretch"] = 1e300; }),
            "bodies[0].squash_stretch.max_stretch");
  auto j = base();
  j["bodies"][0]["position"] = {1e5, -1e5, 0};  // the limits themselves are fine
  j["bodies"][0]["velocity"] = {1e4, 0, 0};
  EXPECT_TRUE(parse_scene(j.dump(), "t.json", ".").ok());
}

// Issue 12: `--duration inf` ran one step and said ok; `--duration 1e9` ignored the step cap.
TEST(Scene, TheDurationOverrideObeysTheScenesRule) {
  for (Real d : {std::numeric_limits<Real>::infinity(), std::numeric_limits<Real>::quiet_NaN(), -1.0, 0.0, 1e9}) {
    EXPECT_FALSE(validate_duration(d, 1.0 / 60, "--duration").ok()) << d;
    auto scene = parse_scene(kScene, "t.json", ".");
    ASSERT_TRUE(scene.ok());
    RunOptions opt;
    opt.duration = d;
    opt.out_dir = (fs::path(TOONFEM_BINARY_DIR) / "test_run_duration").string();
    auto run = run_scene(*scene, opt);
    ASSERT_FALSE(run.ok()) << d;
    EXPECT_EQ(run.error().field, "--duration") << run.error().message();
  }
  EXPECT_EQ(parse_error(R"({"duration": 1e9, "bodies": [{"name": "a", "primitive": {"shape": "sphere"}}]})").field, "duration");
  EXPECT_TRUE(validate_duration(2.0, 1.0 / 60).ok());
}

// Issue 12: stats.json ("ok") was renamed before the video, and a killed re-run left the old one
// beside new frames. Now the folder is cleared of it first and it is written after everything.
TEST(Run, StatsJsonIsWrittenLastAndAnUnfinishedRunHasNone) {
  auto scene = parse_scene(kScene, "t.json", ".");
  ASSERT_TRUE(scene.ok());
  const fs::path out = fs::path(TOONFEM_BINARY_DIR) / "test_run_last";
  fs::remove_all(out);
  RunOptions opt;
  opt.out_dir = out.string();
  bool finished = false;
  opt.on_finish = [&](const World&) -> Status {
    finished = true;
    EXPECT_FALSE(fs::exists(out / "stats.json")) << "stats.json before the last output";
    EXPECT_TRUE(fs::exists(out / "trace" / "ball.csv"));
    EXPECT_TRUE(fs::exists(out / "final" / "ball.node"));
    return Ok{};
  };
  ASSERT_TRUE(run_scene(*scene, opt).ok());
  EXPECT_TRUE(finished);
  ASSERT_TRUE(fs::exists(out / "stats.json"));
  // A re-run that fails part-way (a frame that cannot be written) leaves no stats.json at all.
  RunOptions again;
  again.out_dir = out.string();
  again.on_frame = [](const World&, long k) -> Status { return k < 3 ? Status(Ok{}) : Status(Error{"disk full"}); };
  auto failed = run_scene(*scene, again);
  ASSERT_FALSE(failed.ok());
  EXPECT_FALSE(fs::exists(out / "stats.json"));
  // And an output that fails at the end (the video) keeps stats.json away too.
  RunOptions last;
  last.out_dir = out.string();
  last.on_finish = [](const World&) -> Status { return Error{"cannot finish the MP4"}; };
  ASSERT_FALSE(run_scene(*scene, last).ok());
  EXPECT_FALSE(fs::exists(out / "stats.json"));
}

TEST(Run, ARunOnAFolderAnotherRunHoldsIsRefused) {
  auto scene = parse_scene(kScene, "t.json", ".");
  ASSERT_TRUE(scene.ok());
  const fs::path out = fs::path(TOONFEM_BINARY_DIR) / "test_run_locked";
  auto holder = io::OutputFolder::open(out.string(), "t");
  ASSERT_TRUE(holder.ok());
  RunOptions opt;
  opt.out_dir = out.string();
  auto r = run_scene(*scene, opt);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().reason.find("in use"), std::string::npos) << r.error().message();
  opt.folder = holder->get();  // the holder itself may run into it
  EXPECT_TRUE(run_scene(*scene, opt).ok());
}

TEST(Scene, EveryExampleSceneLoadsAndRunsAShortTime) {
  int count = 0;
  for (const auto& entry : fs::directory_iterator(fs::path(TOONFEM_SOURCE_DIR) / "scenes")) {
    if (entry.path().extension() != ".json") continue;
    ++count;
    auto scene = load_scene(entry.path().string());
    ASSERT_TRUE(scene.ok()) << scene.error().message();
    RunOptions opt;
    opt.duration = 0.25;
    opt.out_dir = (fs::path(TOONFEM_BINARY_DIR) / "test_scenes" / scene->name).string();
    auto summary = run_scene(*scene, opt);
    ASSERT_TRUE(summary.ok()) << summary.error().message();
    EXPECT_EQ(summary->status, "ok") << entry.path();
  }
  EXPECT_GE(count, 3);
}

}  // namespace
}  // namespace toonfem
