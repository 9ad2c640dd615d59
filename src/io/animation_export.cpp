#include "toonfem/io/animation_export.hpp"

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "export_formats.hpp"
#include "toonfem/io/mesh_io.hpp"

namespace toonfem::io {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

const char* const kFormats[] = {"obj", "pc2", "gltf", "vtk"};

std::string numbered(const std::string& name, long frame, const char* ext) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "_%05ld%s", frame, ext);
  return name + buf;
}

/// The surface vertices the triangles use (ascending) and the triangles renumbered over them.
void exported_surface(const std::vector<Tri>& triangles, Index surface_vertices, BodyTrack& track) {
  std::vector<Index> to_new(surface_vertices, -1);
  for (const Tri& t : triangles)
    for (Index v : t) to_new[v] = 0;
  for (Index v = 0; v < surface_vertices; ++v)
    if (to_new[v] == 0) {
      to_new[v] = static_cast<Index>(track.vertices.size());
      track.vertices.push_back(v);
    }
  track.triangles.reserve(triangles.size());
  for (const Tri& t : triangles) track.triangles.push_back({to_new[t[0]], to_new[t[1]], to_new[t[2]]});
}

json vec(const Vec3& v) { return {v.x(), v.y(), v.z()}; }

}  // namespace

bool is_export_format(const std::string& name) {
  return std::find(std::begin(kFormats), std::end(kFormats), name) != std::end(kFormats);
}

ExportSettings export_settings(const Scene& scene) {
  ExportSettings s;
  s.scene_name = scene.name;
  s.formats = scene.output.exports;
  s.fps = scene.output.fps;
  s.camera = scene.camera;
  s.aspect = static_cast<double>(scene.output.width) / scene.output.height;
  s.duration = scene.duration;
  s.time_step = scene.world.time_step;
  return s;
}

AnimationExporter::~AnimationExporter() = default;

bool AnimationExporter::has(const char* f) const {
  return std::find(settings_.formats.begin(), settings_.formats.end(), f) != settings_.formats.end();
}

const std::vector<Index>& AnimationExporter::exported_vertices(Index b) const { return bodies_[b].vertices; }

Result<std::unique_ptr<AnimationExporter>> AnimationExporter::create(const World& world, const std::string& out_dir,
                                                                    const std::string& scene_name,
                                                                    std::vector<std::string> formats, int fps) {
  ExportSettings s;
  s.scene_name = scene_name;
  s.formats = std::move(formats);
  s.fps = fps;
  s.time_step = world.settings().time_step;
  return create(world, out_dir, s);
}

Result<std::unique_ptr<AnimationExporter>> AnimationExporter::create(const World& world, const std::string& out_dir,
                                                                    const ExportSettings& settings) {
  for (const std::string& f : settings.formats)
    if (!is_export_format(f)) return Error{"unknown export format '" + f + "' (expected obj, pc2, gltf or vtk)", "", 0, "output.export"};
  if (settings.fps < 1) return Error{"fps must be at least 1", "", 0, "output.fps"};
  std::unique_ptr<AnimationExporter> e(new AnimationExporter());
  e->dir_ = (fs::path(out_dir) / "exports").string();
  e->settings_ = settings;
  for (Index b = 0; b < world.num_bodies(); ++b) {
    const Body& body = world.body(b);
    BodyTrack t;
    t.name = body.name();
    t.color = body_color(b);
    t.tet_boundary = !body.render_surface;
    exported_surface(body.surface_triangles(), static_cast<Index>(body.surface_positions().cols()), t);
    e->bodies_.push_back(std::move(t));
  }
  for (const Obstacle& o : world.obstacles()) {
    ObstacleTrack t;
    t.name = o.name;
    t.moving = o.motion.moving();
    t.color = obstacle_color(t.moving);
    t.mesh = shape_mesh(o.shape);
    const auto* mesh = std::get_if<std::shared_ptr<const TriangleMeshShape>>(&o.shape);
    t.double_sided = std::holds_alternative<PlaneShape>(o.shape) || (mesh && !(*mesh)->closed());
    e->obstacles_.push_back(std::move(t));
  }
  return e;
}

Status AnimationExporter::add_frame(const World& world) {
  for (Index b = 0; b < world.num_bodies(); ++b) {
    const Body& body = world.body(b);
    BodyTrack& track = bodies_[b];
    const Matrix3X p = body.surface_positions();
    std::vector<float> sample(3 * track.vertices.size());
    for (std::size_t i = 0; i < track.vertices.size(); ++i)
      for (int k = 0; k < 3; ++k) sample[3 * i + k] = static_cast<float>(p(k, track.vertices[i]));
    if (has("obj")) {
      const fs::path dir = fs::path(dir_) / "obj";
      if (frames_ == 0)
        if (auto s = write_file_atomic((dir / (track.name + ".mtl")).string(), mtl_text(track.name, track.color)); !s) return s;
      if (auto s = write_file_atomic((dir / numbered(track.name, frames_, ".obj")).string(), obj_text(sample, track.triangles, track.name)); !s)
        return s;
    }
    if (has("vtk"))
      if (auto s = write_file_atomic((fs::path(dir_) / "vtk" / numbered(track.name, frames_, ".vtu")).string(), vtu_file(body, world.time()));
          !s)
        return s;
    if (has("pc2") || has("gltf")) track.samples.push_back(std::move(sample));
  }
  for (std::size_t o = 0; o < obstacles_.size(); ++o)
    if (frames_ == 0 || obstacles_[o].moving) obstacles_[o].poses.push_back(world.obstacles()[o].pose_at(world.time()));
  times_.push_back(world.time());
  ++frames_;
  return Ok{};
}

Status AnimationExporter::finish() {
  if (frames_ == 0) return Ok{};
  const fs::path dir(dir_);
  if (has("pc2")) {
    for (const BodyTrack& t : bodies_) {
      // POINTCACHE2: 12-byte signature, version 1, points, start frame, sample rate, samples; floats.
      std::string out("POINTCACHE2\0", 12);
      put(out, std::int32_t{1});
      put(out, static_cast<std::int32_t>(t.vertices.size()));
      put(out, 0.0f);
      put(out, 1.0f);
      put(out, static_cast<std::int32_t>(t.samples.size()));
      for (const auto& s : t.samples) out.append(reinterpret_cast<const char*>(s.data()), s.size() * sizeof(float));
      if (auto s = write_file_atomic((dir / (t.name + ".pc2")).string(), out); !s) return s;
      if (auto s = write_file_atomic((dir / (t.name + "_rest.obj")).string(), obj_text(t.samples.front(), t.triangles, t.name)); !s)
        return s;
      if (auto s = write_file_atomic((dir / (t.name + ".mtl")).string(), mtl_text(t.name, t.color)); !s) return s;
    }
    for (const ObstacleTrack& o : obstacles_) {
      std::vector<Tri> tris;
      for (std::size_t i = 0; i < o.mesh.indices.size(); i += 3)
        tris.push_back({Index(o.mesh.indices[i]), Index(o.mesh.indices[i + 1]), Index(o.mesh.indices[i + 2])});
      if (auto s = write_file_atomic((dir / "obstacles" / (o.name + ".obj")).string(), obj_text(o.mesh.positions, tris, o.name)); !s) return s;
      if (auto s = write_file_atomic((dir / "obstacles" / (o.name + ".mtl")).string(), mtl_text(o.name, o.color)); !s) return s;
    }
  }
  // Frame k of the run is Blender frame k: the glTF importer keys time t at frame t · fps.
  const json extras = {{"fps", settings_.fps},
                       {"frame_start", 0},
                       {"frame_end", frames_ - 1},
                       {"frames", frames_},
                       {"duration", settings_.duration},
                       {"time_step", settings_.time_step}};
  if (has("gltf")) {
    const ExportedScene scene{settings_.scene_name, settings_.fps, settings_.camera, settings_.aspect, extras};
    if (auto s = write_file_atomic((dir / (settings_.scene_name + ".glb")).string(), glb_file(scene, bodies_, obstacles_)); !s)
      return s;
  }
  if (has("vtk")) {
    std::vector<PvdEntry> entries;
    for (long f = 0; f < frames_; ++f)
      for (std::size_t b = 0; b < bodies_.size(); ++b)
        entries.push_back({times_[f], static_cast<int>(b), bodies_[b].name, "vtk/" + numbered(bodies_[b].name, f, ".vtu")});
    if (auto s = write_file_atomic((dir / (settings_.scene_name + ".pvd")).string(), pvd_file(entries)); !s) return s;
  }
  // The manifest the Blender add-on reads (and anyone else who wants the look of the scene).
  json m = extras;
  m["format"] = "toonfem-export";
  m["version"] = 1;
  m["scene"] = settings_.scene_name;
  m["exports"] = settings_.formats;
  m["times"] = times_;
  m["camera"] = {{"position", vec(settings_.camera.position)}, {"target", vec(settings_.camera.target)},
                 {"fov_deg", settings_.camera.fov_deg}, {"aspect", settings_.aspect}};
  if (has("gltf")) m["glb"] = settings_.scene_name + ".glb";
  if (has("vtk")) m["pvd"] = settings_.scene_name + ".pvd";
  m["bodies"] = json::array();
  for (const BodyTrack& t : bodies_) {
    json b = {{"name", t.name},
              {"color", linear_from_srgb(t.color)},
              {"color_srgb", t.color},
              {"vertices", t.vertices.size()},
              {"triangles", t.triangles.size()},
              {"vertex_source", t.tet_boundary ? "tet_boundary" : "render_surface"},
              {"vertex_indices", t.vertices}};
    if (has("pc2")) b["pc2"] = t.name + ".pc2", b["rest_obj"] = t.name + "_rest.obj";
    if (has("obj")) b["obj_sequence"] = "obj/" + t.name + "_%05d.obj";
    m["bodies"].push_back(b);
  }
  m["obstacles"] = json::array();
  for (const ObstacleTrack& o : obstacles_) {
    json poses = json::array();
    for (const Pose& p : o.poses) {
      const Quat q(p.rotation);
      poses.push_back({p.position.x(), p.position.y(), p.position.z(), q.w(), q.x(), q.y(), q.z()});
    }
    json ob = {{"name", o.name}, {"color", linear_from_srgb(o.color)}, {"color_srgb", o.color}, {"moving", o.moving},
               {"poses", poses}};
    if (has("pc2")) ob["obj"] = "obstacles/" + o.name + ".obj";
    m["obstacles"].push_back(ob);
  }
  return write_file_atomic((dir / "toonfem.json").string(), m.dump(1) + "\n");
}

std::string obj_text(const std::vector<float>& p, const std::vector<Tri>& tris, const std::string& material) {
  std::string s = "# toonfem\n";
  if (!material.empty()) s += "mtllib " + material + ".mtl\no " + material + "\nusemtl " + material + "\n";
  char line[96];
  for (std::size_t i = 0; i < p.size(); i += 3) {
    std::snprintf(line, sizeof line, "v %.9g %.9g %.9g\n", p[i], p[i + 1], p[i + 2]);
    s += line;
  }
  for (const Tri& t : tris) {
    std::snprintf(line, sizeof line, "f %d %d %d\n", t[0] + 1, t[1] + 1, t[2] + 1);
    s += line;
  }
  return s;
}

std::string mtl_text(const std::string& material, const Rgb& srgb) {
  const Rgb c = linear_from_srgb(srgb);
  char kd[96];
  std::snprintf(kd, sizeof kd, "Kd %.6f %.6f %.6f\n", c[0], c[1], c[2]);
  return "# toonfem\nnewmtl " + material + "\n" + kd + "Ka 0 0 0\nKs 0 0 0\nd 1\nillum 1\n";
}

}  // namespace toonfem::io
