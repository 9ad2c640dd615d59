// Scene parsing: a strict reader over nlohmann::json objects that records which keys were used,
// so unknown keys are reported by name, and every value error names its key path.
#include "toonfem/scene/scene.hpp"

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "toonfem/io/mesh_io.hpp"
#include "toonfem/math/rotation.hpp"
#include "toonfem/mesh/primitives.hpp"

namespace toonfem {
namespace {

using json = nlohmann::json;

/// Coordinates read from a mesh file obey the scene's bound too (a file is as easy to mistype).
Status within_coordinate_bound(const Matrix3X& points, const std::string& file) {
  if (points.size() > 0 && !(points.cwiseAbs().maxCoeff() <= kMaxCoordinate))
    return Error{"a coordinate is beyond ±" + figure(kMaxCoordinate) + " m (got " + figure(points.cwiseAbs().maxCoeff()) + ")", file};
  return Ok{};
}

class ObjectReader {
 public:
  ObjectReader(const json& j, std::string path) : j_(j), path_(std::move(path)) {}

  Status check_object() const {
    if (!j_.is_object()) return err("", "must be an object");
    return Ok{};
  }
  bool has(const std::string& key) const { return j_.contains(key); }
  const json& raw(const std::string& key) {
    used_.insert(key);
    return j_.at(key);
  }
  std::string path(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }
  Error err(const std::string& key, const std::string& reason) const {
    return Error{reason, "", 0, key.empty() ? path_ : path(key)};
  }

  /// A number within [lo, hi] (every scene number is at most kMaxSceneNumber in size).
  Status number(const std::string& key, Real& out, Real lo = -kMaxSceneNumber, Real hi = kMaxSceneNumber) {
    if (!has(key)) return Ok{};
    const json& v = raw(key);
    if (!v.is_number()) return err(key, "must be a number");
    const Real x = v.get<Real>();
    if (!std::isfinite(x)) return err(key, "must be finite");
    if (!(x >= lo && x <= hi)) return err(key, "must be between " + figure(lo) + " and " + figure(hi) + " (got " + figure(x) + ")");
    out = x;
    return Ok{};
  }
  /// A whole number within [lo, hi] (by default, what an Index holds).
  Status integer(const std::string& key, Index& out, long lo = std::numeric_limits<Index>::min(),
                 long hi = std::numeric_limits<Index>::max()) {
    if (!has(key)) return Ok{};
    const json& v = raw(key);
    if (!v.is_number_integer()) return err(key, "must be a whole number");
    // A non-negative value may not fit int64 (JSON's unsigned range): compare it unsigned, against
    // both bounds.
    const bool fits = v.is_number_unsigned()
                          ? v.get<std::uint64_t>() <= static_cast<std::uint64_t>(hi) && (lo <= 0 || v.get<std::uint64_t>() >= static_cast<std::uint64_t>(lo))
                          : v.get<std::int64_t>() >= lo && v.get<std::int64_t>() <= hi;
    if (!fits) return err(key, "must be a whole number between " + std::to_string(lo) + " and " + std::to_string(hi));
    out = static_cast<Index>(v.get<std::int64_t>());
    return Ok{};
  }
  Status boolean(const std::string& key, bool& out) {
    if (!has(key)) return Ok{};
    const json& v = raw(key);
    if (!v.is_boolean()) return err(key, "must be true or false");
    out = v.get<bool>();
    return Ok{};
  }
  Status string(const std::string& key, std::string& out) {
    if (!has(key)) return Ok{};
    const json& v = raw(key);
    if (!v.is_string()) return err(key, "must be a string");
    out = v.get<std::string>();
    return Ok{};
  }
  /// Three numbers, each at most max_abs in size.
  Status vec3(const std::string& key, Vec3& out, Real max_abs = kMaxSceneNumber) {
    if (!has(key)) return Ok{};
    const json& v = raw(key);
    if (!v.is_array() || v.size() != 3) return err(key, "must be an array of three numbers");
    Vec3 x;
    for (int i = 0; i < 3; ++i) {
      if (!v[i].is_number()) return err(key, "must be an array of three numbers");
      x[i] = v[i].get<Real>();
    }
    if (!x.allFinite()) return err(key, "must be finite");
    if (!(x.cwiseAbs().maxCoeff() <= max_abs))
      return err(key, "each coordinate must be within ±" + figure(max_abs) + " (got " + figure(x.cwiseAbs().maxCoeff()) + ")");
    out = x;
    return Ok{};
  }
  /// A vector of length at most max_norm (a speed, an acceleration).
  Status bounded_vec3(const std::string& key, Vec3& out, Real max_norm, const char* unit) {
    if (auto s = vec3(key, out, std::numeric_limits<Real>::infinity()); !s) return s;
    if (!(out.stableNorm() <= max_norm))
      return err(key, "must be at most " + figure(max_norm) + " " + unit + " long (got " + figure(out.stableNorm()) + ")");
    return Ok{};
  }
  Status strings(const std::string& key, std::vector<std::string>& out) {
    if (!has(key)) return Ok{};
    const json& v = raw(key);
    if (!v.is_array()) return err(key, "must be an array of strings");
    out.clear();
    for (const json& s : v) {
      if (!s.is_string()) return err(key, "must be an array of strings");
      out.push_back(s.get<std::string>());
    }
    return Ok{};
  }
  Status require(const std::string& key) const {
    if (!has(key)) return err(key, "is required");
    return Ok{};
  }
  /// Every key not read is an error.
  Status finish() const {
    for (auto it = j_.begin(); it != j_.end(); ++it)
      if (!used_.count(it.key())) return Error{"unknown key", "", 0, path(it.key())};
    return Ok{};
  }

 private:
  const json& j_;
  std::string path_;
  std::set<std::string> used_;
};

#define TRY(expr)                         \
  do {                                    \
    if (auto _s = (expr); !_s) return _s.take_error(); \
  } while (0)

/// A length (radius, box side) or a scale factor: within [kMinSize, kMaxSize].
Status size(ObjectReader& r, const std::string& key, Real& out) { return r.number(key, out, kMinSize, kMaxSize); }
Status size3(ObjectReader& r, const std::string& key, Vec3& out) {
  if (auto s = r.vec3(key, out, kMaxSize); !s) return s;
  if (!(out.minCoeff() >= kMinSize)) return r.err(key, "must be at least " + figure(kMinSize) + " m in every direction");
  return Ok{};
}

Result<Material> parse_material(ObjectReader r) {
  TRY(r.check_object());
  Material m;
  TRY(r.number("young_modulus", m.young_modulus, -kMaxYoungModulus, kMaxYoungModulus));
  TRY(r.number("poisson_ratio", m.poisson_ratio));
  TRY(r.number("density", m.density, -kMaxDensity, kMaxDensity));
  TRY(r.number("mass_damping", m.mass_damping, -kMaxDamping, kMaxDamping));
  TRY(r.number("stiffness_damping", m.stiffness_damping, -kMaxDamping, kMaxDamping));
  TRY(r.finish());
  if (auto s = validate(m); !s) return r.err(s.error().field, s.error().reason);
  if (m.density < kMinDensity) return r.err("density", "must be at least " + figure(kMinDensity) + " kg/m³ (air is 1.2)");
  return m;
}

Result<SquashStretchSettings> parse_squash_stretch(ObjectReader r, SquashTiming& timing) {
  TRY(r.check_object());
  SquashStretchSettings s;
  if (r.has("preset")) {  // a named style; the other keys override its values
    std::string name;
    TRY(r.string("preset", name));
    auto preset = squash_stretch_preset(name);
    if (!preset) return r.err("preset", preset.error().reason);
    s = *preset;
  }
  TRY(r.number("max_stretch", s.max_stretch));
  TRY(r.number("stretch_rate", s.stretch_rate));
  TRY(r.number("stretch_threshold", s.stretch_threshold));
  TRY(r.number("min_squash", s.min_squash));
  TRY(r.number("squash_rate", s.squash_rate));
  TRY(r.number("squash_threshold", s.squash_threshold));
  TRY(r.number("restitution", s.restitution));
  TRY(r.boolean("hold_spin", s.hold_spin));
  TRY(r.strings("squash_with", s.squash_with));
  // The animation principles beyond the paper (docs/model.md), validated below.
  TRY(r.number("exaggeration", s.exaggeration));
  TRY(r.number("timing", s.timing));
  TRY(r.number("anticipation", s.anticipation));
  TRY(r.number("anticipation_share", s.anticipation_share));
  TRY(r.number("follow_through", s.follow_through));
  // The squash's phase durations (DESIGN §4), s.
  TRY(r.number("compress_time", timing.compress));
  TRY(r.number("hold_time", timing.hold));
  TRY(r.number("release_time", timing.release));
  TRY(r.finish());
  if (auto v = validate(s); !v) return r.err(v.error().field, v.error().reason);
  if (auto v = validate(timing); !v) return r.err(v.error().field, v.error().reason);
  return s;
}

/// A body's goals: [{"time": s, "mesh": file} or {"time": s, "scale": [sx, sy, sz]}, ...], times
/// strictly increasing (the meshes' node counts are checked when the world is built).
Status parse_goals(ObjectReader& r, const std::string& base_dir, BodySpec& b) {
  const json& list = r.raw("goals");
  if (!list.is_array() || list.empty()) return r.err("goals", "must be a non-empty array of {time, mesh or scale}");
  for (std::size_t k = 0; k < list.size(); ++k) {
    ObjectReader g(list[k], r.path("goals[" + std::to_string(k) + "]"));
    TRY(g.check_object());
    GoalSpec goal;
    TRY(g.require("time"));
    TRY(g.number("time", goal.time, 0, kMaxSceneNumber));
    if (!b.goals.empty() && !(goal.time > b.goals.back().time))
      return g.err("time", "must be later than the previous goal's (" + figure(b.goals.back().time) + " s)");
    if (g.has("mesh") == g.has("scale")) return g.err("", "needs exactly one of 'mesh' and 'scale'");
    if (g.has("mesh")) {
      TRY(g.string("mesh", goal.mesh));
      goal.mesh = (std::filesystem::path(base_dir) / goal.mesh).lexically_normal().string();
    } else {
      goal.scale = Vec3::Ones();
      TRY(g.vec3("scale", *goal.scale));
      if (!(goal.scale->minCoeff() >= 0.2 && goal.scale->maxCoeff() <= 5)) return g.err("scale", "each factor must be in [0.2, 5]");
    }
    TRY(g.finish());
    b.goals.push_back(std::move(goal));
  }
  return Ok{};
}

Result<PrimitiveSpec> parse_primitive(ObjectReader r) {
  TRY(r.check_object());
  PrimitiveSpec p;
  TRY(r.require("shape"));
  TRY(r.string("shape", p.shape));
  TRY(r.integer("tets", p.tets));
  if (p.tets < 1 || p.tets > kMaxPrimitiveTets)
    return r.err("tets", "must be between 1 and " + std::to_string(kMaxPrimitiveTets));
  if (p.shape == "sphere") {
    TRY(size(r, "radius", p.radius));
  } else if (p.shape == "box") {
    TRY(size3(r, "size", p.size));
  } else {
    return r.err("shape", "unknown primitive '" + p.shape + "' (expected sphere or box)");
  }
  TRY(r.finish());
  return p;
}

Result<SolverSettings> parse_solver(ObjectReader& r) {
  SolverSettings s;
  std::string name = std::string(to_string(s.kind));
  TRY(r.string("solver", name));
  auto kind = parse_solver_kind(name);
  if (!kind) return r.err("solver", kind.error().reason);
  s.kind = *kind;
  if (r.has("solver_settings")) {
    ObjectReader o(r.raw("solver_settings"), r.path("solver_settings"));
    TRY(o.check_object());
    TRY(o.number("tolerance", s.pcg.tolerance));
    TRY(o.number("absolute_tolerance", s.pcg.absolute_tolerance));
    TRY(o.integer("max_iterations", s.pcg.max_iterations));
    TRY(o.integer("split_iterations", s.split_iterations));
    TRY(o.number("split_tolerance", s.split_tolerance));
    TRY(o.boolean("direct_fallback", s.direct_fallback));
    TRY(o.boolean("predict_warm_start", s.predict_warm_start));
    if (o.has("preconditioner")) {
      std::string p;
      TRY(o.string("preconditioner", p));
      auto pc = parse_preconditioner(p);
      if (!pc) return o.err("preconditioner", pc.error().reason);
      s.preconditioner = *pc;
    }
    TRY(o.finish());
    if (auto v = validate(s); !v) return o.err(v.error().field, v.error().reason);
  }
  return s;
}

Result<BodySpec> parse_body(ObjectReader r, const std::string& base_dir) {
  TRY(r.check_object());
  BodySpec b;
  TRY(r.require("name"));
  TRY(r.string("name", b.name));
  if (auto s = validate_name(b.name); !s) return r.err("name", s.error().reason);
  if (r.has("mesh") == r.has("primitive")) return r.err("", "needs exactly one of 'mesh' and 'primitive'");
  if (r.has("mesh")) {
    TRY(r.string("mesh", b.mesh));
    b.mesh = (std::filesystem::path(base_dir) / b.mesh).lexically_normal().string();
    TRY(r.integer("tets", b.mesh_tets));
    if (r.has("tets") && (b.mesh_tets < 4 || b.mesh_tets > kMaxPrimitiveTets))
      return r.err("tets", "must be between 4 and " + std::to_string(kMaxPrimitiveTets));
  } else {
    auto p = parse_primitive(ObjectReader(r.raw("primitive"), r.path("primitive")));
    if (!p) return p.take_error();
    b.primitive = *p;
  }
  if (r.has("surface")) {
    TRY(r.string("surface", b.surface));
    b.surface = (std::filesystem::path(base_dir) / b.surface).lexically_normal().string();
  }
  TRY(r.vec3("position", b.position, kMaxCoordinate));
  TRY(r.vec3("rotation_deg", b.rotation_deg));
  TRY(size(r, "scale", b.scale));
  TRY(r.bounded_vec3("velocity", b.velocity, kMaxSpeed, "m/s"));
  TRY(r.bounded_vec3("angular_velocity", b.angular_velocity, kMaxAngularSpeed, "rad/s"));
  if (r.has("material")) {
    auto m = parse_material(ObjectReader(r.raw("material"), r.path("material")));
    if (!m) return m.take_error();
    b.material = *m;
  }
  auto solver = parse_solver(r);
  if (!solver) return solver.take_error();
  b.solver = *solver;
  if (r.has("fixed")) {
    ObjectReader f(r.raw("fixed"), r.path("fixed"));
    TRY(f.check_object());
    TRY(f.require("inside_box"));
    ObjectReader box(f.raw("inside_box"), f.path("inside_box"));
    TRY(box.check_object());
    FixedBox fb;
    TRY(box.require("min"));
    TRY(box.require("max"));
    TRY(box.vec3("min", fb.min, kMaxCoordinate));
    TRY(box.vec3("max", fb.max, kMaxCoordinate));
    TRY(box.finish());
    TRY(f.finish());
    if ((fb.max - fb.min).minCoeff() < 0) return box.err("max", "must be ≥ min in every direction");
    b.fixed = fb;
  }
  if (r.has("goals")) TRY(parse_goals(r, base_dir, b));
  if (r.has("goal_strength") && b.goals.empty()) return r.err("goal_strength", "needs goals");
  TRY(r.number("goal_strength", b.goal_strength, 0, 1));
  TRY(r.boolean("squashable", b.squashable));
  if (r.has("squash_stretch")) {
    auto s = parse_squash_stretch(ObjectReader(r.raw("squash_stretch"), r.path("squash_stretch")), b.squash_timing);
    if (!s) return s.take_error();
    b.squash_stretch = *s;
  }
  TRY(r.finish());
  return b;
}

Status parse_rotation(ObjectReader& r, const std::string& key, Mat3& out) {
  Vec3 deg = Vec3::Zero();
  TRY(r.vec3(key, deg));
  out = rotation_from_euler_deg(deg);
  return Ok{};
}

Status parse_motion(ObjectReader r, Motion& m) {
  TRY(r.check_object());
  TRY(r.bounded_vec3("velocity", m.velocity, kMaxSpeed, "m/s"));
  TRY(r.bounded_vec3("angular_velocity", m.angular_velocity, kMaxAngularSpeed, "rad/s"));
  if (r.has("keyframes")) {
    if (r.has("velocity") || r.has("angular_velocity"))
      return r.err("keyframes", "cannot be combined with velocity or angular_velocity");
    const json& kf = r.raw("keyframes");
    if (!kf.is_array() || kf.empty()) return r.err("keyframes", "must be a non-empty array");
    for (std::size_t k = 0; k < kf.size(); ++k) {
      ObjectReader f(kf[k], r.path("keyframes[" + std::to_string(k) + "]"));
      TRY(f.check_object());
      Keyframe key;
      TRY(f.require("t"));
      TRY(f.number("t", key.t));
      TRY(f.require("position"));
      TRY(f.vec3("position", key.position, kMaxCoordinate));
      TRY(parse_rotation(f, "rotation_deg", key.rotation));
      TRY(f.finish());
      if (!m.keyframes.empty() && !(key.t > m.keyframes.back().t)) return f.err("t", "keyframe times must increase");
      m.keyframes.push_back(key);
    }
  }
  return r.finish();
}

Result<ObstacleSpec> parse_obstacle(ObjectReader r, const std::string& base_dir) {
  TRY(r.check_object());
  ObstacleSpec spec;
  Obstacle& o = spec.obstacle;
  std::string type;
  TRY(r.require("name"));
  TRY(r.string("name", o.name));
  if (auto s = validate_name(o.name); !s) return r.err("name", s.error().reason);
  TRY(r.require("type"));
  TRY(r.string("type", type));
  const auto need = [&](std::initializer_list<const char*> keys) -> Status {
    for (const char* k : keys) TRY(r.require(k));
    return Ok{};
  };
  if (type == "plane") {
    PlaneShape p;
    TRY(r.vec3("normal", p.normal));
    TRY(r.number("offset", p.offset, -kMaxCoordinate, kMaxCoordinate));
    if (!(p.normal.norm() > 1e-9)) return r.err("normal", "must be a non-zero vector");
    p.normal.normalize();
    o.shape = p;
  } else if (type == "box") {
    TRY(need({"size"}));
    Vec3 extent;
    TRY(r.vec3("center", o.pose.position, kMaxCoordinate));
    TRY(size3(r, "size", extent));
    TRY(parse_rotation(r, "rotation_deg", o.pose.rotation));
    o.shape = BoxShape{extent / 2};
  } else if (type == "sphere") {
    TRY(need({"radius"}));
    SphereShape sp;
    TRY(r.vec3("center", o.pose.position, kMaxCoordinate));
    TRY(size(r, "radius", sp.radius));
    o.shape = sp;
  } else if (type == "capsule") {
    TRY(need({"a", "b", "radius"}));
    CapsuleShape c;
    TRY(r.vec3("a", c.a, kMaxCoordinate));
    TRY(r.vec3("b", c.b, kMaxCoordinate));
    TRY(size(r, "radius", c.radius));
    o.shape = c;
  } else if (type == "mesh") {
    TRY(need({"path"}));
    std::string path;
    Real scale = 1;
    TRY(r.string("path", path));
    TRY(r.vec3("position", o.pose.position, kMaxCoordinate));
    TRY(parse_rotation(r, "rotation_deg", o.pose.rotation));
    TRY(size(r, "scale", scale));
    const std::string resolved = (std::filesystem::path(base_dir) / path).string();
    auto surface = io::read_surface(resolved);
    if (!surface) return surface.take_error().at_field(r.path("path"));
    if (auto s = within_coordinate_bound(scale * surface->vertices, resolved); !s) return s.take_error().at_field(r.path("path"));
    auto shape = TriangleMeshShape::create(scale * surface->vertices, surface->triangles);
    if (!shape) return shape.take_error().in_file(resolved);
    o.shape = *shape;
  } else {
    return r.err("type", "unknown obstacle type '" + type + "' (expected plane, box, sphere, capsule or mesh)");
  }
  TRY(r.number("friction", o.friction));
  TRY(r.number("restitution", o.restitution));
  TRY(r.boolean("squashable", spec.squashable));
  if (r.has("motion")) TRY(parse_motion(ObjectReader(r.raw("motion"), r.path("motion")), o.motion));
  TRY(r.finish());
  if (auto s = validate(o); !s) return r.err(s.error().field, s.error().reason);
  return spec;
}

Status parse_body_contact(ObjectReader r, BodyContactSettings& c) {
  TRY(r.check_object());
  TRY(r.boolean("enabled", c.enabled));
  TRY(r.number("friction", c.friction));
  TRY(r.number("restitution", c.restitution));
  Index iterations = c.iterations;
  TRY(r.integer("iterations", iterations));
  c.iterations = static_cast<int>(std::clamp<Index>(iterations, -1, 1 << 20));
  Index rounds = c.solve_rounds;
  TRY(r.integer("solve_rounds", rounds));
  c.solve_rounds = static_cast<int>(std::clamp<Index>(rounds, -1, 1 << 20));
  TRY(r.number("max_separation_speed", c.max_separation_speed));
  TRY(r.finish());
  if (auto s = validate(c); !s) return r.err(s.error().field, s.error().reason);
  return Ok{};
}

Status parse_substeps(ObjectReader r, SubstepSettings& c) {
  TRY(r.check_object());
  Index max_substeps = c.max_substeps;
  TRY(r.integer("max_substeps", max_substeps));
  c.max_substeps = static_cast<int>(std::clamp<Index>(max_substeps, -1, 1 << 20));
  TRY(r.number("motion_fraction", c.motion_fraction));
  TRY(r.finish());
  if (auto s = validate(c); !s) return r.err(s.error().field, s.error().reason);
  return Ok{};
}

Status parse_sleep(ObjectReader r, SleepSettings& c) {
  TRY(r.check_object());
  TRY(r.boolean("enabled", c.enabled));
  TRY(r.number("speed", c.speed));
  TRY(r.number("time", c.time));
  TRY(r.finish());
  if (auto s = validate(c); !s) return r.err(s.error().field, s.error().reason);
  return Ok{};
}

Status parse_sphere_tree(ObjectReader r, SphereTreeSettings& t) {
  TRY(r.check_object());
  std::string method(to_string(t.method));
  TRY(r.string("method", method));
  auto m = parse_sphere_tree_method(method);
  if (!m) return r.err("method", m.error().reason);
  t.method = *m;
  Index branching = t.branching, depth = t.max_depth, leaf = t.leaf_size;
  TRY(r.integer("branching", branching));
  TRY(r.integer("max_depth", depth));
  TRY(r.integer("leaf_size", leaf));
  TRY(r.finish());
  t.branching = static_cast<int>(std::clamp<Index>(branching, -1, 1000));
  t.max_depth = static_cast<int>(std::clamp<Index>(depth, -1, 1000));
  t.leaf_size = static_cast<int>(std::clamp<Index>(leaf, -1, 1 << 20));
  if (auto s = validate(t); !s) return r.err(s.error().field, s.error().reason);
  return Ok{};
}

Status parse_camera(ObjectReader r, CameraSpec& c) {
  TRY(r.check_object());
  TRY(r.vec3("position", c.position, kMaxCoordinate));
  TRY(r.vec3("target", c.target, kMaxCoordinate));
  TRY(r.number("fov_deg", c.fov_deg));
  TRY(r.finish());
  if (!(c.fov_deg > 1 && c.fov_deg < 179)) return r.err("fov_deg", "must be between 1 and 179 degrees");
  if ((c.position - c.target).norm() < 1e-9) return r.err("target", "must differ from the camera position");
  return Ok{};
}

/// `output.style` (render_style.hpp): each effect true/false or an object that turns it on unless
/// it says "enabled": false; a smear may also be its amount alone (0: off).
Status parse_style(ObjectReader r, RenderStyle& style) {
  TRY(r.check_object());
  const auto effect = [&](const char* key, bool& enabled, const auto& read, const std::string& forms) -> Status {
    if (!r.has(key)) return Ok{};
    const json& v = r.raw(key);
    if (v.is_boolean()) {
      enabled = v.get<bool>();
      return Ok{};
    }
    if (!v.is_object()) return r.err(key, "must be true, false" + forms);
    ObjectReader o(v, r.path(key));
    enabled = true;
    TRY(o.boolean("enabled", enabled));
    TRY(read(o));
    return o.finish();
  };
  SmearStyle& smear = style.smear;
  if (r.has("smear") && r.raw("smear").is_number()) {
    TRY(r.number("smear", smear.amount, 0, 10));
    smear.enabled = smear.amount > 0;
  } else {
    TRY(effect("smear", smear.enabled, [&](ObjectReader& o) { return o.number("amount", smear.amount); },
               ", an amount (a number) or an object {\"enabled\", \"amount\"}"));
  }
  SpeedLineStyle& lines = style.speed_lines;
  const auto read_lines = [&](ObjectReader& o) -> Status {
    Index count = lines.count;
    Vec3 color(lines.color[0], lines.color[1], lines.color[2]);
    TRY(o.number("min_speed", lines.min_speed));
    TRY(o.integer("count", count, -(1 << 20), 1 << 20));  // the range: validate(), with the value
    TRY(o.number("length", lines.length));
    TRY(o.number("width", lines.width));
    TRY(o.vec3("color", color));
    TRY(o.number("opacity", lines.opacity));
    if (!(color.minCoeff() >= 0 && color.maxCoeff() <= 1)) return o.err("color", "each component must be in [0, 1]");
    lines.count = static_cast<int>(count);
    for (int k = 0; k < 3; ++k) lines.color[k] = static_cast<float>(color[k]);
    return Ok{};
  };
  TRY(effect("speed_lines", lines.enabled, read_lines,
             " or an object {\"enabled\", \"min_speed\", \"count\", \"length\", \"width\", \"color\", \"opacity\"}"));
  TRY(r.finish());
  if (auto s = validate(style); !s) return r.err(s.error().field, s.error().reason);
  return Ok{};
}

Status parse_output(ObjectReader r, OutputSpec& o) {
  TRY(r.check_object());
  TRY(r.boolean("video", o.video));
  TRY(r.integer("fps", o.fps));
  TRY(r.integer("width", o.width));
  TRY(r.integer("height", o.height));
  TRY(r.boolean("frames", o.frames));
  Index timelapse = o.timelapse;
  TRY(r.integer("timelapse", timelapse));
  if (timelapse != 0 && (timelapse < 2 || timelapse > 200)) return r.err("timelapse", "must be 0 (none) or between 2 and 200 moments");
  o.timelapse = static_cast<int>(timelapse);
  TRY(r.strings("export", o.exports));
  if (r.has("style")) TRY(parse_style(ObjectReader(r.raw("style"), r.path("style")), o.style));
  TRY(r.finish());
  if (o.fps < 1 || o.fps > 1000) return r.err("fps", "must be between 1 and 1000");
  if (o.width < 16 || o.width > 8192) return r.err("width", "must be between 16 and 8192 pixels");
  if (o.height < 16 || o.height > 8192) return r.err("height", "must be between 16 and 8192 pixels");
  for (const std::string& e : o.exports)
    if (e != "obj" && e != "pc2" && e != "gltf" && e != "vtk")
      return r.err("export", "unknown export '" + e + "' (expected obj, pc2, gltf or vtk)");
  return Ok{};
}

int line_of_byte(const std::string& text, std::size_t byte) {
  int line = 1;
  for (std::size_t i = 0; i < std::min(byte, text.size()); ++i) line += text[i] == '\n';
  return line;
}

/// nlohmann's SAX-to-DOM builder, plus the key path of the value being read, so that a parse
/// error — a syntax error, or a number too large for a double (1e400), which nlohmann reports
/// as out_of_range — names the line and the key instead of escaping as an exception.
class KeyPathParser {
 public:
  explicit KeyPathParser(json& root) : dom_(root, false) {}

  bool null() { return value(dom_.null()); }
  bool boolean(bool v) { return value(dom_.boolean(v)); }
  bool number_integer(json::number_integer_t v) { return value(dom_.number_integer(v)); }
  bool number_unsigned(json::number_unsigned_t v) { return value(dom_.number_unsigned(v)); }
  bool number_float(json::number_float_t v, const json::string_t& s) { return value(dom_.number_float(v, s)); }
  bool string(json::string_t& v) { return value(dom_.string(v)); }
  bool binary(json::binary_t& v) { return value(dom_.binary(v)); }
  bool start_object(std::size_t n) {
    path_.push_back({false, {}, 0});
    return dom_.start_object(n);
  }
  bool key(json::string_t& k) {
    path_.back().key = k;
    return dom_.key(k);
  }
  bool end_object() {
    path_.pop_back();
    return value(dom_.end_object());
  }
  bool start_array(std::size_t n) {
    path_.push_back({true, {}, 0});
    return dom_.start_array(n);
  }
  bool end_array() {
    path_.pop_back();
    return value(dom_.end_array());
  }
  bool parse_error(std::size_t position, const std::string& /*last_token*/, const nlohmann::detail::exception& e) {
    error_position_ = position;
    error_id_ = e.id;
    error_text_ = e.what();
    return false;
  }

  std::size_t error_position() const { return error_position_; }
  int error_id() const { return error_id_; }
  /// nlohmann's words without its "[json.exception.…] parse error at line L, column C: " prefix.
  std::string error_text() const {
    std::string t = error_text_;
    if (const auto b = t.find("] "); b != std::string::npos) t = t.substr(b + 2);
    if (t.rfind("parse error", 0) == 0)
      if (const auto c = t.find(": "); c != std::string::npos) t = t.substr(c + 2);
    return excerpt(t, 160);
  }
  /// "bodies[0].position[1]": where the parser was when it stopped.
  std::string key_path() const {
    std::string p;
    for (const Frame& f : path_) {
      if (f.array) p += "[" + std::to_string(f.index) + "]";
      else if (!f.key.empty()) p += (p.empty() ? "" : ".") + excerpt(f.key);
      else break;  // between keys: the object is the place
    }
    return p;
  }

 private:
  struct Frame {
    bool array;
    std::string key;
    std::size_t index;
  };
  /// A value is complete: an array moves to its next index, an object forgets the key.
  bool value(bool ok) {
    if (!path_.empty()) path_.back().array ? void(++path_.back().index) : path_.back().key.clear();
    return ok;
  }
  nlohmann::detail::json_sax_dom_parser<json> dom_;
  std::vector<Frame> path_;
  std::size_t error_position_ = 0;
  int error_id_ = 0;
  std::string error_text_;
};

Result<json> parse_json(const std::string& text, const std::string& name) {
  json j;
  KeyPathParser parser(j);
  if (json::sax_parse(text, &parser)) return j;
  const int line = line_of_byte(text, parser.error_position());
  if (parser.error_id() == 406)  // out_of_range.406: a number beyond what a double holds
    return Error{"number out of range (a double holds at most ±1.8e308): " + parser.error_text(), name, line,
                 parser.key_path()};
  const std::size_t line_start = text.rfind('\n', parser.error_position() > 0 ? parser.error_position() - 1 : 0);
  const std::size_t column = parser.error_position() - (line_start == std::string::npos ? 0 : line_start + 1);
  return Error{"invalid JSON at column " + std::to_string(column) + ": " + parser.error_text(), name, line, parser.key_path()};
}

}  // namespace

std::string excerpt(std::string_view text, std::size_t max) {
  std::string out;
  for (std::size_t i = 0; i < std::min(text.size(), max); ++i)
    out += static_cast<unsigned char>(text[i]) < 0x20 || text[i] == 0x7f ? '?' : text[i];
  if (text.size() > max) out += "… (" + std::to_string(text.size()) + " characters)";
  return out;
}

Status validate_name(const std::string& name) {
  const auto safe = [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.'; };
  const bool ok = !name.empty() && name.size() <= kMaxNameLength && name[0] != '.' && std::all_of(name.begin(), name.end(), safe);
  if (ok) return Ok{};
  return Error{"must be 1 to " + std::to_string(kMaxNameLength) +
               " letters, digits, '_', '-' or '.', not starting with '.' (it names files and folders); got '" +
               excerpt(name) + "'"};
}

Status validate_duration(Real duration, Real time_step, const std::string& field) {
  if (!std::isfinite(duration) || !(duration > 0))
    return Error{"must be a positive, finite number of seconds (got " + figure(duration) + ")", "", 0, field};
  if (!(duration / time_step <= static_cast<Real>(kMaxSteps)))
    return Error{"needs more than " + std::to_string(kMaxSteps) + " steps of " + figure(time_step) + " s (got " +
                 figure(duration) + " s)", "", 0, field};
  return Ok{};
}

Result<Scene> parse_scene(const std::string& text, const std::string& name, const std::string& base_dir) {
  auto parsed = parse_json(text, name);
  if (!parsed) return parsed.take_error();
  const json& j = *parsed;
  const auto in_file = [&](Error e) { return std::move(e).in_file(name); };
  ObjectReader r(j, "");
  if (auto s = r.check_object(); !s) return in_file(Error{"a scene must be a JSON object"});
  Scene scene;
  scene.source = name;
  scene.name = std::filesystem::path(name).stem().string();
  if (auto s = r.string("name", scene.name); !s) return in_file(s.take_error());
  if (auto s = validate_name(scene.name); !s)
    return in_file(r.err("name", s.error().reason + (r.has("name") ? "" : " (from the file name: give the scene a \"name\")")));
  if (auto s = r.number("duration", scene.duration); !s) return in_file(s.take_error());
  if (auto s = r.number("time_step", scene.world.time_step); !s) return in_file(s.take_error());
  if (!(scene.world.time_step > 0 && scene.world.time_step <= 1))
    return in_file(r.err("time_step", "must be in (0, 1] seconds"));
  if (auto s = validate_duration(scene.duration, scene.world.time_step); !s) return in_file(s.take_error());
  if (auto s = r.bounded_vec3("gravity", scene.world.gravity, kMaxAcceleration, "m/s²"); !s) return in_file(s.take_error());
  if (r.has("body_contact"))
    if (auto s = parse_body_contact(ObjectReader(r.raw("body_contact"), "body_contact"), scene.world.body_contact); !s)
      return in_file(s.take_error());
  if (r.has("substeps"))
    if (auto s = parse_substeps(ObjectReader(r.raw("substeps"), "substeps"), scene.world.substeps); !s)
      return in_file(s.take_error());
  if (r.has("sleep"))
    if (auto s = parse_sleep(ObjectReader(r.raw("sleep"), "sleep"), scene.world.sleep); !s) return in_file(s.take_error());
  if (r.has("sphere_tree"))
    if (auto s = parse_sphere_tree(ObjectReader(r.raw("sphere_tree"), "sphere_tree"), scene.world.sphere_tree); !s)
      return in_file(s.take_error());
  if (!r.has("bodies")) return in_file(r.err("bodies", "is required"));
  const json& bodies = r.raw("bodies");
  if (!bodies.is_array() || bodies.empty()) return in_file(r.err("bodies", "must be a non-empty array"));
  std::set<std::string> names;
  for (std::size_t i = 0; i < bodies.size(); ++i) {
    auto b = parse_body(ObjectReader(bodies[i], "bodies[" + std::to_string(i) + "]"), base_dir);
    if (!b) return in_file(b.take_error());
    if (!names.insert(b->name).second)
      return in_file(Error{"body name '" + b->name + "' is used twice", "", 0, "bodies[" + std::to_string(i) + "].name"});
    scene.bodies.push_back(std::move(*b));
  }
  if (r.has("obstacles")) {
    const json& obstacles = r.raw("obstacles");
    if (!obstacles.is_array()) return in_file(r.err("obstacles", "must be an array"));
    for (std::size_t i = 0; i < obstacles.size(); ++i) {
      auto o = parse_obstacle(ObjectReader(obstacles[i], "obstacles[" + std::to_string(i) + "]"), base_dir);
      if (!o) return in_file(o.take_error());
      if (!names.insert(o->obstacle.name).second)
        return in_file(Error{"name '" + o->obstacle.name + "' is used twice", "", 0, "obstacles[" + std::to_string(i) + "].name"});
      scene.obstacles.push_back(std::move(*o));
    }
  }
  for (std::size_t i = 0; i < scene.bodies.size(); ++i)
    if (scene.bodies[i].squash_stretch)
      for (const std::string& other : scene.bodies[i].squash_stretch->squash_with)
        if (!names.count(other))
          return in_file(Error{"names '" + other + "', which is no body or obstacle of this scene", "", 0,
                               "bodies[" + std::to_string(i) + "].squash_stretch.squash_with"});
  if (r.has("camera"))
    if (auto s = parse_camera(ObjectReader(r.raw("camera"), "camera"), scene.camera); !s) return in_file(s.take_error());
  if (r.has("output"))
    if (auto s = parse_output(ObjectReader(r.raw("output"), "output"), scene.output); !s) return in_file(s.take_error());
  if (auto s = r.finish(); !s) return in_file(s.take_error());
  return scene;
}

Result<Scene> load_scene(const std::string& path) {
  if (auto s = io::check_input_file(path); !s) return s.take_error();
  std::ifstream in(path, std::ios::binary);
  if (!in) return Error{"cannot open scene file", path};
  std::ostringstream s;
  s << in.rdbuf();
  return parse_scene(s.str(), path, std::filesystem::path(path).parent_path().string());
}

Result<TetMesh> body_mesh(const BodySpec& spec, const Tetrahedralizer& tetrahedralize) {
  if (spec.primitive) {
    const PrimitiveSpec& p = *spec.primitive;
    auto mesh = p.shape == "box" ? make_box_mesh(p.size, p.tets) : make_sphere_mesh(p.radius, p.tets);
    if (!mesh) return mesh.take_error().at_field("primitive");
    return mesh;
  }
  if (io::is_tet_mesh_path(spec.mesh)) {
    auto mesh = io::read_tet_mesh(spec.mesh);
    if (!mesh) return mesh;
    if (auto s = within_coordinate_bound(mesh->nodes, spec.mesh); !s) return s.take_error();
    return remove_unreferenced_nodes(*mesh);
  }
  auto surface = io::read_surface(spec.mesh);
  if (!surface) return surface.take_error();
  if (auto s = within_coordinate_bound(surface->vertices, spec.mesh); !s) return s.take_error();
  if (!tetrahedralize)
    return Error{"a surface mesh needs tetrahedralising, and this program has no tetrahedraliser; "
                 "convert it with 'toonfem mesh' first", spec.mesh};
  auto mesh = tetrahedralize(*surface, spec.mesh_tets > 0 ? spec.mesh_tets : 1000);
  if (!mesh) return mesh.take_error().in_file(spec.mesh);
  return mesh;
}

/// The body's keyed poses: affine ones from the rest model, mesh ones read (a tet mesh with the
/// body's node count, scaled like the body). Errors name the goal's field.
Result<GoalShapes> goal_shapes(const BodySpec& spec, const RestModel& rest) {
  GoalShapes goals;
  goals.strength = spec.goal_strength;
  for (std::size_t k = 0; k < spec.goals.size(); ++k) {
    const GoalSpec& g = spec.goals[k];
    const std::string field = "goals[" + std::to_string(k) + "]";
    if (g.scale) {
      goals.poses.push_back(scaled_pose(rest, g.time, *g.scale));
      continue;
    }
    auto mesh = io::read_tet_mesh(g.mesh);
    if (!mesh) return mesh.take_error().at_field(field + ".mesh");
    if (mesh->num_nodes() != rest.num_nodes())
      return Error{"has " + std::to_string(mesh->num_nodes()) + " nodes, the body has " + std::to_string(rest.num_nodes()), g.mesh,
                   0, field + ".mesh"};
    if (auto s = within_coordinate_bound(mesh->nodes, g.mesh); !s) return s.take_error().at_field(field + ".mesh");
    GoalPose pose;
    pose.time = g.time;
    pose.targets = spec.scale * Eigen::Map<const VecX>(mesh->nodes.data(), mesh->nodes.size());
    goals.poses.push_back(std::move(pose));
  }
  return goals;
}

Result<std::unique_ptr<World>> build_world(const Scene& scene, const Tetrahedralizer& tetrahedralize,
                                           std::unique_ptr<Executor> executor) {
  if (auto s = validate(scene.world); !s) return s.take_error();
  auto world = std::make_unique<World>(scene.world, std::move(executor));
  // Bodies with the same mesh source, scale and material share one rest model.
  std::map<std::string, std::shared_ptr<const RestModel>> cache;
  std::map<std::string, std::shared_ptr<const SurfaceEmbedding>> embeddings;
  for (std::size_t i = 0; i < scene.bodies.size(); ++i) {
    const BodySpec& spec = scene.bodies[i];
    const std::string where = "bodies[" + std::to_string(i) + "]";
    std::ostringstream key;
    key.precision(17);
    if (spec.primitive)
      key << "primitive:" << spec.primitive->shape << ':' << spec.primitive->radius << ':' << spec.primitive->size.transpose()
          << ':' << spec.primitive->tets;
    else
      key << "file:" << spec.mesh << ':' << spec.mesh_tets;
    const Material& m = spec.material;
    key << '|' << spec.scale << '|' << m.young_modulus << ',' << m.poisson_ratio << ',' << m.density << ','
        << m.mass_damping << ',' << m.stiffness_damping;
    std::shared_ptr<const RestModel>& rest = cache[key.str()];
    if (!rest) {
      auto mesh = body_mesh(spec, tetrahedralize);
      if (!mesh) return mesh.take_error().at_field(where);
      TetMesh scaled = spec.scale == 1.0 ? std::move(*mesh) : transformed(*mesh, spec.scale * Mat3::Identity(), Vec3::Zero());
      // A mesh file's body is held to the sizes a primitive's are (a cube 1e-7 m across fell on
      // the ground and left at the speed bound).
      if (const Real across = (scaled.nodes.rowwise().maxCoeff() - scaled.nodes.rowwise().minCoeff()).maxCoeff(); !(across >= kMinSize))
        return Error{"the body is " + figure(across) + " m across, below the smallest size, " + figure(kMinSize) +
                         " m (\"scale\" enlarges it)",
                     spec.mesh, 0, where + ".mesh"};
      auto model = RestModel::create(std::move(scaled), spec.material);
      if (!model) return model.take_error().at_field(where);
      rest = *model;
    }
    Body& body = world->add_body(spec.name, rest, spec.solver);
    // The render surface: the one the spec names, else the surface file the tets were made from.
    const std::string surface_path = !spec.surface.empty()                                       ? spec.surface
                                     : (!spec.mesh.empty() && !io::is_tet_mesh_path(spec.mesh)) ? spec.mesh
                                                                                                : std::string();
    if (!surface_path.empty()) {
      std::shared_ptr<const SurfaceEmbedding>& emb = embeddings[key.str() + "|" + surface_path];
      if (!emb) {
        auto surface = io::read_surface(surface_path);
        if (!surface) return surface.take_error().at_field(where + ".surface");
        surface->vertices *= spec.scale;
        auto e = embed_surface(rest->mesh, *surface);
        if (!e) return e.take_error().in_file(surface_path).at_field(where + ".surface");
        emb = std::make_shared<const SurfaceEmbedding>(std::move(*e));
      }
      body.render_surface = emb;
    }
    body.place(rotation_from_euler_deg(spec.rotation_deg), spec.position);
    body.set_rigid_velocity(spec.velocity, spec.angular_velocity);
    body.squash_stretch = spec.squash_stretch;
    body.squash_timing = spec.squash_timing;
    if (auto goals = goal_shapes(spec, *rest); !goals) return goals.take_error().at_field(where);
    else body.goals = std::move(*goals);
    if (spec.fixed) {
      Index count = 0;
      for (Index n = 0; n < body.num_nodes(); ++n) {
        const Vec3 p = node(body.x, n);
        const bool inside = (p.array() >= spec.fixed->min.array()).all() && (p.array() <= spec.fixed->max.array()).all();
        body.fixed[n] = inside;
        if (inside) {
          node(body.v, n).setZero();
          ++count;
        }
      }
      if (count == 0) return Error{"the box contains no node of the body", "", 0, where + ".fixed.inside_box"};
    }
  }
  for (const ObstacleSpec& o : scene.obstacles) world->add_obstacle(o.obstacle);
  // Squashable obstacles and bodies squash every body that has squash-and-stretch settings.
  std::vector<std::string> squashable;
  for (const ObstacleSpec& o : scene.obstacles)
    if (o.squashable) squashable.push_back(o.obstacle.name);
  for (const BodySpec& b : scene.bodies)
    if (b.squashable) squashable.push_back(b.name);
  for (Index i = 0; i < world->num_bodies(); ++i) {
    Body& body = world->body(i);
    if (!body.squash_stretch) continue;
    for (const std::string& name : squashable) {
      auto& with = body.squash_stretch->squash_with;
      if (name != body.name() && std::find(with.begin(), with.end(), name) == with.end()) with.push_back(name);
    }
  }
  return world;
}

void transfer_state(const World& from, World& to) {
  to.set_time(from.time());
  for (Index j = 0; j < to.num_bodies(); ++j) {
    Body& b = to.body(j);
    for (Index i = 0; i < from.num_bodies(); ++i) {
      const Body& a = from.body(i);
      if (a.name() != b.name() || a.num_nodes() != b.num_nodes()) continue;
      b.x = a.x;
      b.v = a.v;
      b.user_force = a.user_force;
      b.drag = a.drag;
      b.control_strain = a.control_strain;
      b.squash_stretch = a.squash_stretch;
      b.squash_timing = a.squash_timing;
      b.squash_state = a.squash_state;
      b.stretch_state = a.stretch_state;
      b.follow_through_state = a.follow_through_state;
      // Warm starts for the rotations: the body's shape-matching rotation.
      const Vec3 c = b.center_of_mass();
      Mat3 Apq = Mat3::Zero();
      for (Index n = 0; n < b.num_nodes(); ++n)
        Apq += b.rest().mass[n] * (node(b.x, n) - c) * (node(b.rest().X, n) - b.rest().rest_com).transpose();
      Mat3 R, S;
      polar_decomposition(Apq, R, S);
      b.solver().reset_rotations(R);
      break;
    }
  }
}

}  // namespace toonfem
