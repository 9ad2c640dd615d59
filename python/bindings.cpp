// Python bindings (pybind11): scenes, worlds, bodies and their state as numpy arrays, contact
// events, the step profile, squash-and-stretch settings. Arrays are copies: a (N, 3) array of a
// body's positions is the body's 3N vector, row i node i. Solvers are named by the strings of
// parse_solver_kind / to_string, so a solver added to the library is reachable unchanged.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "toonfem/fem/rest_model.hpp"
#include "toonfem/mesh/primitives.hpp"
#include "toonfem/scene/run.hpp"
#include "toonfem/scene/scene.hpp"
#include "toonfem/world/world.hpp"

namespace py = pybind11;
using namespace toonfem;

namespace {

/// An Error as Python's ValueError with the library's message (file, line, key, reason).
template <class T>
T value_or_throw(Result<T> r) {
  if (!r) throw py::value_error(r.error().message());
  return std::move(r).value();
}

/// Body i's index checked: Python's IndexError where the world has no such body.
Index body_index(const World& w, Index i) {
  if (i < 0 || i >= w.num_bodies()) throw py::index_error("no body " + std::to_string(i));
  return i;
}

/// A 3N vector as a (N, 3) array (a copy).
py::array_t<double> rows3(const double* data, Index n) {
  py::array_t<double> a({static_cast<py::ssize_t>(n), py::ssize_t{3}});
  std::copy(data, data + 3 * static_cast<std::size_t>(n), a.mutable_data());
  return a;
}

/// A (N, 3) array into a 3N vector of the same size.
void set_rows3(VecX& v, const py::array_t<double, py::array::c_style | py::array::forcecast>& a, const char* what) {
  if (a.ndim() != 2 || a.shape(1) != 3 || a.shape(0) * 3 != v.size())
    throw py::value_error(std::string(what) + " must be an array of shape (" + std::to_string(v.size() / 3) + ", 3)");
  std::copy(a.data(), a.data() + v.size(), v.data());
}

template <std::size_t K>
py::array_t<std::int32_t> index_rows(const std::vector<std::array<Index, K>>& rows) {
  py::array_t<std::int32_t> a({static_cast<py::ssize_t>(rows.size()), static_cast<py::ssize_t>(K)});
  auto m = a.mutable_unchecked<2>();
  for (std::size_t i = 0; i < rows.size(); ++i)
    for (std::size_t k = 0; k < K; ++k) m(i, k) = rows[i][k];
  return a;
}

const std::vector<std::pair<const char*, double StepProfile::*>> kProfileFields = {
    {"external_ms", &StepProfile::external_ms},   {"control_ms", &StepProfile::control_ms},
    {"rotations_ms", &StepProfile::rotations_ms}, {"forces_ms", &StepProfile::forces_ms},
    {"solve_ms", &StepProfile::solve_ms},         {"collision_ms", &StepProfile::collision_ms},
    {"refit_ms", &StepProfile::refit_ms},         {"broad_ms", &StepProfile::broad_ms},
    {"narrow_ms", &StepProfile::narrow_ms},       {"response_ms", &StepProfile::response_ms},
    {"integrate_ms", &StepProfile::integrate_ms}, {"total_ms", &StepProfile::total_ms},
    {"contact_rounds", &StepProfile::contact_rounds}, {"contact_space_rounds", &StepProfile::contact_space_rounds}};

/// The contact events of the last step as columns of equal length.
py::dict contact_columns(const std::vector<ContactEvent>& events) {
  const auto n = static_cast<py::ssize_t>(events.size());
  py::array_t<std::int32_t> body(n), other(n), nodes(n);
  py::array_t<double> point({n, py::ssize_t{3}}), normal({n, py::ssize_t{3}}), speed(n), impulse(n), depth(n);
  py::list obstacle, stage;
  for (py::ssize_t i = 0; i < n; ++i) {
    const ContactEvent& e = events[i];
    body.mutable_at(i) = e.body, other.mutable_at(i) = e.other_body, nodes.mutable_at(i) = e.nodes;
    for (int k = 0; k < 3; ++k) point.mutable_at(i, k) = e.point[k], normal.mutable_at(i, k) = e.normal[k];
    speed.mutable_at(i) = e.approach_speed, impulse.mutable_at(i) = e.impulse, depth.mutable_at(i) = e.max_penetration;
    obstacle.append(e.obstacle);
    stage.append(to_string(e.stage));
  }
  py::dict d;
  d["body"] = body, d["obstacle"] = obstacle, d["other_body"] = other, d["stage"] = stage, d["point"] = point;
  d["normal"] = normal, d["approach_speed"] = speed, d["impulse"] = impulse, d["nodes"] = nodes;
  d["max_penetration"] = depth;
  return d;
}

Body& body_by_name(World& w, const std::string& name) {
  for (Index b = 0; b < w.num_bodies(); ++b)
    if (w.body(b).name() == name) return w.body(b);
  throw py::key_error("no body named '" + name + "'");
}

}  // namespace

PYBIND11_MODULE(_toonfem, m) {
  m.doc() = "toonfem: physically based cartoon deformation (co-rotational FEM, squash and stretch)";
  m.attr("__version__") = "0.1.0";

  py::class_<TetMesh>(m, "TetMesh", "A tetrahedral mesh: nodes (N, 3) m, tets (T, 4), boundary (F, 3).")
      .def_property_readonly("nodes", [](const TetMesh& t) { return rows3(t.nodes.data(), t.num_nodes()); })
      .def_property_readonly("tets", [](const TetMesh& t) { return index_rows(t.tets); })
      .def_property_readonly("boundary", [](const TetMesh& t) { return index_rows(t.boundary); })
      .def_property_readonly("num_nodes", &TetMesh::num_nodes)
      .def_property_readonly("num_tets", &TetMesh::num_tets);
  m.def("make_sphere_mesh", [](Real r, Index tets) { return value_or_throw(make_sphere_mesh(r, tets)); },
        py::arg("radius"), py::arg("tets"), "A ball of the radius (m) with about that many tets.");
  m.def("make_box_mesh", [](const Vec3& size, Index tets) { return value_or_throw(make_box_mesh(size, tets)); },
        py::arg("size"), py::arg("tets"), "A box of the size (m) with about that many tets.");

  py::class_<Material>(m, "Material", "Elastic material: E (Pa), ν, ρ (kg/m³), Rayleigh α_M (1/s) and β_K (s).")
      .def(py::init([](Real E, Real nu, Real rho, Real am, Real bk) { return Material{E, nu, rho, am, bk}; }),
           py::arg("young_modulus") = 1e5, py::arg("poisson_ratio") = 0.3, py::arg("density") = 1000,
           py::arg("mass_damping") = 0.0, py::arg("stiffness_damping") = 0.01)
      .def_readwrite("young_modulus", &Material::young_modulus)
      .def_readwrite("poisson_ratio", &Material::poisson_ratio)
      .def_readwrite("density", &Material::density)
      .def_readwrite("mass_damping", &Material::mass_damping)
      .def_readwrite("stiffness_damping", &Material::stiffness_damping);

  py::class_<RestModel, std::shared_ptr<RestModel>>(m, "RestModel", "What never changes about a body; shareable.")
      .def_static("create",
                  [](const TetMesh& mesh, const Material& mat) {
                    return std::const_pointer_cast<RestModel>(value_or_throw(RestModel::create(mesh, mat)));
                  },
                  py::arg("mesh"), py::arg("material") = Material{})
      .def_property_readonly("mesh", [](const RestModel& r) { return r.mesh; })
      .def_property_readonly("mass", [](const RestModel& r) { return r.mass; })
      .def_readonly("total_mass", &RestModel::total_mass);

  py::class_<SquashStretchSettings>(m, "SquashStretchSettings", "Squash-and-stretch parameters (DESIGN §4).")
      .def(py::init<>())
      .def_static("preset", [](const std::string& name) { return value_or_throw(squash_stretch_preset(name)); },
                  py::arg("name"), "A named style: subtle, classic, rubbery, jelly.")
      .def_static("preset_names", &squash_stretch_preset_names)
      .def_readwrite("max_stretch", &SquashStretchSettings::max_stretch)
      .def_readwrite("stretch_rate", &SquashStretchSettings::stretch_rate)
      .def_readwrite("stretch_threshold", &SquashStretchSettings::stretch_threshold)
      .def_readwrite("min_squash", &SquashStretchSettings::min_squash)
      .def_readwrite("squash_rate", &SquashStretchSettings::squash_rate)
      .def_readwrite("squash_threshold", &SquashStretchSettings::squash_threshold)
      .def_readwrite("restitution", &SquashStretchSettings::restitution)
      .def_readwrite("hold_spin", &SquashStretchSettings::hold_spin)
      .def_readwrite("squash_with", &SquashStretchSettings::squash_with)
      .def_readwrite("exaggeration", &SquashStretchSettings::exaggeration)
      .def_readwrite("timing", &SquashStretchSettings::timing)
      .def_readwrite("anticipation", &SquashStretchSettings::anticipation)
      .def_readwrite("anticipation_share", &SquashStretchSettings::anticipation_share)
      .def_readwrite("follow_through", &SquashStretchSettings::follow_through)
      .def("validate", [](const SquashStretchSettings& s) { value_or_throw(validate(s)); });

  py::class_<StepStatus>(m, "StepStatus")
      .def_property_readonly("code", [](const StepStatus& s) { return std::string(to_string(s.code)); })
      .def_readonly("body", &StepStatus::body)
      .def_readonly("message", &StepStatus::message)
      .def_property_readonly("ok", &StepStatus::ok)
      .def_property_readonly("failed", &StepStatus::failed)
      .def("__bool__", &StepStatus::ok);

  py::class_<StepProfile> profile(m, "StepProfile", "Milliseconds per phase of a step (DESIGN §7).");
  profile.def_readonly("iterations", &StepProfile::iterations);
  profile.def_readonly("sleeping_bodies", &StepProfile::sleeping_bodies);
  py::list field_names;
  for (const auto& [name, member] : kProfileFields) {
    profile.def_readonly(name, member);
    field_names.append(name);
  }
  profile.attr("fields") = py::tuple(field_names);
  profile.def("as_array", [](const StepProfile& p) {
    py::array_t<double> a(static_cast<py::ssize_t>(kProfileFields.size()));
    for (std::size_t i = 0; i < kProfileFields.size(); ++i) a.mutable_at(i) = p.*(kProfileFields[i].second);
    return a;
  }, "The phases' milliseconds in the order of StepProfile.fields.");
  profile.def("as_dict", [](const StepProfile& p) {
    py::dict d;
    for (const auto& [name, member] : kProfileFields) d[name] = p.*member;
    return d;
  });

  py::class_<Body>(m, "Body", "A deformable body of a World (lives as long as its world).")
      .def_property_readonly("name", &Body::name)
      .def_property_readonly("num_nodes", &Body::num_nodes)
      .def_property_readonly("num_tets", [](const Body& b) { return b.rest().num_tets(); })
      .def_property("positions", [](const Body& b) { return rows3(b.x.data(), b.num_nodes()); },
                    [](Body& b, const py::array_t<double, py::array::c_style | py::array::forcecast>& a) { set_rows3(b.x, a, "positions"); },
                    "Node positions (N, 3), m.")
      .def_property("velocities", [](const Body& b) { return rows3(b.v.data(), b.num_nodes()); },
                    [](Body& b, const py::array_t<double, py::array::c_style | py::array::forcecast>& a) { set_rows3(b.v, a, "velocities"); },
                    "Node velocities (N, 3), m/s.")
      .def_property_readonly("rest_positions", [](const Body& b) { return rows3(b.rest().X.data(), b.num_nodes()); })
      .def_property_readonly("tets", [](const Body& b) { return index_rows(b.rest().mesh.tets); })
      .def_property_readonly("masses", [](const Body& b) { return b.rest().mass; })
      .def("surface_positions", [](const Body& b) {
        const Matrix3X p = b.surface_positions();
        return rows3(p.data(), static_cast<Index>(p.cols()));
      }, "The drawn surface's vertices (V, 3), m: the render surface, or every node for the tet boundary.")
      .def_property_readonly("surface_triangles", [](const Body& b) { return index_rows(b.surface_triangles()); })
      .def("center_of_mass", &Body::center_of_mass)
      .def("com_velocity", &Body::com_velocity)
      .def("kinetic_energy", &Body::kinetic_energy)
      .def("elastic_energy", &Body::elastic_energy)
      .def("min_volume_ratio", &Body::min_volume_ratio)
      .def("place", &Body::place, py::arg("rotation"), py::arg("translation"), "x = R X + t (rest shape placed rigidly).")
      .def("set_rigid_velocity", &Body::set_rigid_velocity, py::arg("linear"), py::arg("angular") = Vec3::Zero())
      .def_property("solver", [](const Body& b) { return std::string(to_string(b.solver_settings().kind)); },
                    [](Body& b, const std::string& name) {
                      SolverSettings s = b.solver_settings();
                      s.kind = value_or_throw(parse_solver_kind(name));
                      b.set_solver(s);
                    },
                    "The solver by name (as in scene files); setting it switches live, the state kept.")
      .def_property("squash_stretch", [](const Body& b) { return b.squash_stretch; },
                    [](Body& b, const std::optional<SquashStretchSettings>& s) {
                      if (s) value_or_throw(validate(*s));
                      b.squash_stretch = s;
                      if (!s) b.control_strain.clear();
                    },
                    "A copy of the settings (None: plain FEM); assign a changed copy back to apply it.")
      .def_property_readonly("squash_phase", [](const Body& b) { return std::string(to_string(b.squash_state.phase)); })
      .def_property_readonly("stretch", [](const Body& b) {
        return b.squash_state.phase == SquashPhase::free ? b.stretch_state.stretch : 1.0;
      }, "s of (18) in the last step (1 while squashed), as in the trace.")
      .def_property_readonly("squash", [](const Body& b) { return b.squash_state.current; });

  py::class_<World>(m, "World", "Bodies and obstacles stepped together (DESIGN §7).")
      .def(py::init([](const Vec3& gravity, Real h) { return std::make_unique<World>(WorldSettings{.gravity = gravity, .time_step = h}); }),
           py::arg("gravity") = Vec3(0, -9.81, 0), py::arg("time_step") = 1.0 / 60)
      .def("add_body",
           [](World& w, const std::string& name, std::shared_ptr<RestModel> rest, const std::string& solver) -> Body& {
             SolverSettings s;
             s.kind = value_or_throw(parse_solver_kind(solver));
             return w.add_body(name, rest, s);
           },
           py::arg("name"), py::arg("rest"), py::arg("solver") = "global", py::return_value_policy::reference_internal)
      .def("add_plane",
           [](World& w, const std::string& name, const Vec3& normal, Real offset, Real friction, Real restitution) {
             const GroundPlane p{name, normal, offset, friction, restitution};
             value_or_throw(validate(p));
             w.add_plane(p);
           },
           py::arg("name") = "ground", py::arg("normal") = Vec3::UnitY(), py::arg("offset") = 0.0,
           py::arg("friction") = 0.5, py::arg("restitution") = 0.0)
      .def("step", &World::step, "One step of time_step; never raises: see the status.")
      .def("body", [](World& w, Index i) -> Body& { return w.body(body_index(w, i)); }, py::return_value_policy::reference_internal)
      .def("body", &body_by_name, py::return_value_policy::reference_internal)
      .def_property_readonly("bodies", [](py::object self) {
        World& w = self.cast<World&>();
        py::list l;
        for (Index b = 0; b < w.num_bodies(); ++b) l.append(py::cast(&w.body(b), py::return_value_policy::reference_internal, self));
        return l;
      })
      .def_property_readonly("num_bodies", &World::num_bodies)
      .def_property_readonly("obstacles", [](const World& w) {
        py::list l;
        for (const Obstacle& o : w.obstacles()) l.append(o.name);
        return l;
      }, "The obstacles' names.")
      .def_property_readonly("time", &World::time)
      .def_property_readonly("steps", &World::steps)
      .def_property("time_step", [](const World& w) { return w.settings().time_step; }, &World::set_time_step)
      .def_property("gravity", [](const World& w) { return w.settings().gravity; }, &World::set_gravity)
      .def_property(
          "sleep",
          [](const World& w) {
            const SleepSettings& s = w.settings().sleep;
            py::dict d;
            d["enabled"] = s.enabled, d["speed"] = s.speed, d["time"] = s.time;
            return d;
          },
          [](World& w, const py::dict& d) {
            SleepSettings s = w.settings().sleep;
            for (const auto& [key, value] : d) {
              const std::string k = py::str(key);
              const bool flag = k == "enabled";
              if (!flag && k != "speed" && k != "time") throw py::key_error("sleep has no setting '" + k + "' (enabled, speed, time)");
              // Only a bool for enabled, only a number (not a string, not a bool) for the others.
              const bool fits = flag ? py::isinstance<py::bool_>(value)
                                     : (py::isinstance<py::float_>(value) || py::isinstance<py::int_>(value)) && !py::isinstance<py::bool_>(value);
              if (!fits) throw py::value_error("sleep." + k + (flag ? " must be True or False" : " must be a number"));
              if (flag) s.enabled = value.cast<bool>();
              else (k == "speed" ? s.speed : s.time) = value.cast<Real>();
            }
            value_or_throw(validate(s));
            w.set_sleep(s);
          },
          "Sleeping of bodies at rest: {'enabled': bool, 'speed': m/s, 'time': s} (assign a dict with any of them).")
      .def("asleep", [](const World& w, Index i) { return w.asleep(body_index(w, i)); }, "Whether body i sleeps (at rest, not stepped).")
      .def("wake", [](World& w, Index i) { w.wake(body_index(w, i)); }, "Wakes body i (and its island) at the next step.")
      .def_property_readonly("num_asleep", &World::num_asleep)
      .def("last_profile", &World::last_profile, "Milliseconds per phase of the last step.")
      .def("contacts", [](const World& w) { return contact_columns(w.contacts()); },
           "The last step's contact events as columns: body, obstacle, other_body, stage, point (n, 3), normal (n, 3), "
           "approach_speed, impulse, nodes, max_penetration.")
      .def("total_energy", &World::total_energy);

  py::class_<Scene>(m, "Scene", "A scene file, parsed and checked.")
      .def_readonly("name", &Scene::name)
      .def_readonly("source", &Scene::source)
      .def_readwrite("duration", &Scene::duration)
      .def_property_readonly("time_step", [](const Scene& s) { return s.world.time_step; })
      .def_property_readonly("fps", [](const Scene& s) { return s.output.fps; })
      .def_property_readonly("bodies", [](const Scene& s) {
        py::list l;
        for (const BodySpec& b : s.bodies) l.append(b.name);
        return l;
      });
  m.def("load_scene", [](const std::string& path) { return value_or_throw(load_scene(path)); }, py::arg("path"));
  m.def("parse_scene", [](const std::string& text, const std::string& base_dir) { return value_or_throw(parse_scene(text, "<string>", base_dir)); },
        py::arg("text"), py::arg("base_dir") = ".");
  m.def("build_world", [](const Scene& s) { return value_or_throw(build_world(s)); }, py::arg("scene"),
        "The scene's world at t = 0 (scenes whose meshes are surface files need `toonfem mesh` first: no gmsh here).");
}
