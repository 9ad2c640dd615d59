// toonfem view: the interactive viewer. One window (GLFW, OpenGL 3.3 core) drawn by the same
// Renderer as headless runs, Dear ImGui panels on top.
//
//   mouse: left-drag a body to pull it (an implicit spring to the cursor, a velocity constraint of
//          the solve: stable at any stiffness; let go to throw it), left-drag
//          the background to orbit, right-drag to pan, wheel to zoom
//   keys:  space play/pause, s single step, r reload, q or Esc quit
// The scene file is reloaded when it changes on disk. --keys feeds keys (one per frame) and
// --screenshot saves the last frame, so a test can drive the viewer under Xvfb.
// Built as libtoonfem_viewer_plugin.so (plugins.hpp): the tool maps GLFW, ImGui and GL only for `view`.
#define GL_GLEXT_PROTOTYPES 1
#include <GLFW/glfw3.h>
#include <imgui.h>
#include <imgui/backends/imgui_impl_glfw.h>
#include <imgui/backends/imgui_impl_opengl3.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <sstream>

#include "plugins.hpp"
#include "toonfem/render/renderer.hpp"
#include "toonfem/render/scene_geometry.hpp"
#include "toonfem/scene/scene.hpp"
#include "toonfem/world/world.hpp"

namespace toonfem::app {
namespace {

struct OrbitCamera {
  Vec3 target = Vec3(0, 0.5, 0);
  Real distance = 6, yaw = 0, pitch = 0.2, fov = 40;
  static OrbitCamera from(const CameraSpec& c) {
    OrbitCamera o;
    o.target = c.target;
    const Vec3 d = c.position - c.target;
    o.distance = d.norm();
    o.yaw = std::atan2(d.x(), d.z());
    o.pitch = std::asin(std::clamp(d.y() / o.distance, Real(-1), Real(1)));
    o.fov = c.fov_deg;
    return o;
  }
  Vec3 eye() const {
    return target + distance * Vec3(std::cos(pitch) * std::sin(yaw), std::sin(pitch), std::cos(pitch) * std::cos(yaw));
  }
  render::Camera camera() const { return {eye(), target, fov}; }
};

struct Drag {
  Index body = -1, node = -1;
  Real depth = 0;          // distance along the view direction of the grabbed point
  Vec3 target = Vec3::Zero();
};

struct Viewer {
  ViewArgs args;
  Tetrahedralizer tetrahedralize;  // for the surfaces a scene names (the mesher plugin)
  Scene scene;
  std::unique_ptr<World> world;
  std::vector<std::optional<SquashStretchSettings>> styles;  // each body's squash-and-stretch, kept when switched off
  bool squash_on = true;
  bool playing = true;
  long steps = 0;
  long unconverged_steps = 0, direct_solves = 0;  // since the scene was (re)loaded
  std::filesystem::file_time_type stamp;
  OrbitCamera orbit;
  Drag drag;
  double last_x = 0, last_y = 0;
  int button = -1;
  int selected = 0;
  int shown = -1;          // the body whose values the material field shows
  float young = 1e5f;
  float drag_stiffness = 400;  // k / M of the drag, 1/s²
  std::string message;
  bool quit = false;
  RenderStyle style;           // output.style, changed live by the panel (style_panel)

  Status load(bool keep_camera) {
    auto s = load_scene(args.scene);
    if (!s) return s.take_error();
    auto w = build_world(*s, tetrahedralize);
    if (!w) return w.take_error();
    scene = std::move(*s);
    world = std::move(*w);
    unconverged_steps = direct_solves = 0;
    styles.clear();
    for (Index b = 0; b < world->num_bodies(); ++b) styles.push_back(world->body(b).squash_stretch);
    if (!squash_on)
      for (Index b = 0; b < world->num_bodies(); ++b) world->body(b).squash_stretch.reset();
    if (!keep_camera) orbit = OrbitCamera::from(scene.camera);
    style = scene.output.style;
    stamp = std::filesystem::last_write_time(args.scene);
    steps = 0;
    selected = 0;
    shown = -1;
    drag = {};
    return Ok{};
  }

  void step() {
    if (drag.body >= 0) {
      // The grabbed node pulled by an implicit spring (control/drag.hpp), k = drag_stiffness × M.
      NodeDrag d;
      d.node = drag.node;
      d.target = drag.target;
      d.stiffness_per_mass = drag_stiffness;
      world->body(drag.body).drag = d;
    }
    const StepStatus st = world->step();
    if (st.failed() || st.code == StepCode::energy_growth) message = std::string(to_string(st.code)) + ": " + st.message;
    // What the solvers could not do cleanly, shown until the next reload.
    if (st.code == StepCode::not_converged) ++unconverged_steps;
    direct_solves += world->last_profile().direct_solves;
    ++steps;
  }

  void key(int k) {
    if (k == GLFW_KEY_SPACE) playing = !playing;
    if (k == GLFW_KEY_S || k == GLFW_KEY_PERIOD) {
      playing = false;
      step();
    }
    if (k == GLFW_KEY_R)
      if (auto s = load(true); !s) message = s.error().message();
    if (k == GLFW_KEY_Q || k == GLFW_KEY_ESCAPE) quit = true;
  }

  /// The ray through window pixel (x, y).
  std::pair<Vec3, Vec3> ray(double x, double y, int w, int h) const {
    const render::Camera cam = orbit.camera();
    const Vec3 f = (cam.target - cam.position).normalized();
    const Vec3 r = f.cross(Vec3::UnitY()).normalized(), u = r.cross(f);
    const Real t = std::tan(cam.fov_deg * M_PI / 360);
    const Real px = (2 * x / w - 1) * t * w / h, py = (1 - 2 * y / h) * t;
    return {cam.position, (f + px * r + py * u).normalized()};
  }

  /// Picks the body surface under the cursor; grabs its node nearest the hit.
  void pick(double x, double y, int w, int h) {
    const auto [o, d] = ray(x, y, w, h);
    Real best = 1e30;
    for (Index b = 0; b < world->num_bodies(); ++b) {
      const Body& body = world->body(b);
      const Matrix3X p = body.surface_positions();
      for (const Tri& t : body.surface_triangles()) {
        const Vec3 a = p.col(t[0]), e1 = Vec3(p.col(t[1])) - a, e2 = Vec3(p.col(t[2])) - a;
        const Vec3 q = d.cross(e2);
        const Real det = e1.dot(q);
        if (std::abs(det) < 1e-12) continue;
        const Vec3 s = o - a;
        const Real u = s.dot(q) / det;
        const Vec3 r = s.cross(e1);
        const Real v = d.dot(r) / det, dist = e2.dot(r) / det;
        if (u < 0 || v < 0 || u + v > 1 || dist <= 0 || dist >= best) continue;
        best = dist;
        drag.body = b;
      }
    }
    if (drag.body < 0) return;
    const Vec3 hit = o + best * d;
    const Body& body = world->body(drag.body);
    Real nearest = 1e30;
    for (Index i = 0; i < body.num_nodes(); ++i)
      if ((Vec3(node(body.x, i)) - hit).norm() < nearest) nearest = (Vec3(node(body.x, i)) - hit).norm(), drag.node = i;
    drag.depth = (hit - o).dot((orbit.target - orbit.eye()).normalized());
    drag.target = hit;
    selected = drag.body;
  }

  void release() {
    if (drag.body >= 0) world->body(drag.body).drag.reset();
    drag = {};
  }

  void move(double x, double y, int w, int h) {
    const double dx = x - last_x, dy = y - last_y;
    if (drag.body >= 0) {
      const auto [o, d] = ray(x, y, w, h);
      const Vec3 f = (orbit.target - orbit.eye()).normalized();
      drag.target = o + (drag.depth / d.dot(f)) * d;
    } else if (button == GLFW_MOUSE_BUTTON_LEFT) {
      orbit.yaw -= dx * 0.01;
      orbit.pitch = std::clamp(orbit.pitch + dy * 0.01, -1.5, 1.5);
    } else if (button == GLFW_MOUSE_BUTTON_RIGHT) {
      const Vec3 f = (orbit.target - orbit.eye()).normalized(), r = f.cross(Vec3::UnitY()).normalized(), u = r.cross(f);
      orbit.target += orbit.distance * 0.0015 * (-dx * r + dy * u);
    }
    last_x = x;
    last_y = y;
  }

  /// The animation principles of the selected body (docs/model.md): sliders over a copy, kept only
  /// when valid (an exaggeration that would flatten the squash is refused), and the goals' strength.
  void principle_controls(Body& body, SquashStretchSettings* style) {
    if (style) {
      SquashStretchSettings s = *style;
      float v[5] = {float(s.exaggeration), float(s.timing), float(s.anticipation), float(s.anticipation_share),
                    float(s.follow_through)};
      bool changed = ImGui::SliderFloat("exaggeration", &v[0], 0.1f, 4.0f);
      changed |= ImGui::SliderFloat("timing", &v[1], 0.1f, 4.0f);
      changed |= ImGui::SliderFloat("anticipation", &v[2], 0.0f, 0.5f, "%.3f s");
      changed |= ImGui::SliderFloat("anticipation share", &v[3], 0.0f, 1.0f);
      changed |= ImGui::SliderFloat("follow-through", &v[4], 0.0f, 1.0f);
      if (changed) {
        s.exaggeration = v[0], s.timing = v[1], s.anticipation = v[2], s.anticipation_share = v[3], s.follow_through = v[4];
        if (validate(s)) {
          *style = s;
          if (squash_on) body.squash_stretch = s;
        }
      }
    }
    if (!body.goals.empty()) {
      float g = float(body.goals.strength);
      if (ImGui::SliderFloat("goal strength", &g, 0.0f, 1.0f)) body.goals.strength = g;
    }
  }

  void panels() {
    ImGui::SetNextWindowPos(ImVec2(10, 10), ImGuiCond_FirstUseEver);
    ImGui::Begin("toonfem");
    ImGui::Text("%s: t = %.2f s, %ld steps", scene.name.c_str(), world->time(), steps);
    if (ImGui::Button(playing ? "pause" : "play")) playing = !playing;
    ImGui::SameLine();
    if (ImGui::Button("step")) key(GLFW_KEY_S);
    ImGui::SameLine();
    if (ImGui::Button("reload")) key(GLFW_KEY_R);
    if (ImGui::Checkbox("squash and stretch", &squash_on))
      for (Index b = 0; b < world->num_bodies(); ++b) {
        Body& body = world->body(b);
        body.squash_stretch = squash_on ? styles[b] : std::nullopt;
        if (!squash_on) body.control_strain.clear();
      }
    const StepProfile& p = world->last_profile();
    ImGui::Text("ms/step %.2f: rot %.2f  forces %.2f  solve %.2f  collide %.2f", p.total_ms, p.rotations_ms, p.forces_ms,
                p.solve_ms, p.collision_ms);
    ImGui::Text("contacts %zu events, %zu body contacts", world->contacts().size(), world->body_contacts().size());
    ImGui::Text("body contact rounds %.0f (in contact space %.0f)", p.contact_rounds, p.contact_space_rounds);
    ImGui::Text("asleep: %d of %d bodies (at rest, not stepped; dragging one wakes it)", world->num_asleep(), world->num_bodies());
    ImGui::Text("PCG iterations %ld (split: passes), factor %.1f ms", p.iterations, p.factor_ms);
    if (unconverged_steps > 0)
      ImGui::TextColored(ImVec4(1, 0.6f, 0.2f, 1), "warning: %ld steps kept a solve that missed its tolerance", unconverged_steps);
    if (direct_solves > 0)
      ImGui::TextColored(ImVec4(1, 0.6f, 0.2f, 1), "warning: %ld solves PCG did not finish were solved directly (slow)", direct_solves);
    if (world->num_bodies() > 0) {
      ImGui::SliderInt("body", &selected, 0, world->num_bodies() - 1);
      Body& body = world->body(selected);
      if (shown != selected) {  // the fields show the selected body's values
        shown = selected;
        young = static_cast<float>(scene.bodies[selected].material.young_modulus);
      }
      ImGui::Text("%s: %d nodes, %d tets", body.name().c_str(), body.num_nodes(), body.rest().num_tets());
      int kind = static_cast<int>(body.solver_settings().kind);
      if (ImGui::Combo("solver", &kind, "element (ERS)\0global (GRS)\0hybrid\0split\0")) {
        SolverSettings s = body.solver_settings();
        s.kind = static_cast<SolverKind>(kind);
        body.set_solver(s);
      }
      if (ImGui::SliderFloat("Young's modulus", &young, 1e3f, 1e8f, "%.3g Pa", ImGuiSliderFlags_Logarithmic) ||
          ImGui::IsItemDeactivatedAfterEdit()) {
      }
      if (ImGui::Button("apply material")) apply_material();
      ImGui::SliderFloat("drag stiffness", &drag_stiffness, 1.0f, 1e6f, "%.3g /s^2", ImGuiSliderFlags_Logarithmic);
      if (styles[selected]) {
        SquashStretchSettings& s = *styles[selected];
        bool changed = false;
        float v[6] = {float(s.max_stretch), float(s.stretch_rate), float(s.stretch_threshold), float(s.min_squash),
                      float(s.squash_rate), float(s.restitution)};
        changed |= ImGui::SliderFloat("max stretch", &v[0], 1.0f, 3.0f);
        changed |= ImGui::SliderFloat("stretch rate", &v[1], 0.0f, 2.0f);
        changed |= ImGui::SliderFloat("stretch threshold", &v[2], 0.0f, 10.0f, "%.2f m/s");
        changed |= ImGui::SliderFloat("min squash", &v[3], 0.2f, 1.0f);
        changed |= ImGui::SliderFloat("squash rate", &v[4], 0.0f, 2.0f);
        changed |= ImGui::SliderFloat("restitution", &v[5], 0.0f, 1.0f);
        changed |= ImGui::Checkbox("hold spin", &s.hold_spin);
        if (changed) {
          s.max_stretch = v[0], s.stretch_rate = v[1], s.stretch_threshold = v[2], s.min_squash = v[3], s.squash_rate = v[4],
          s.restitution = v[5];
          if (validate(s) && squash_on) body.squash_stretch = s;
        }
      } else {
        ImGui::TextDisabled("no squash_stretch on this body");
      }
      principle_controls(body, styles[selected] ? &*styles[selected] : nullptr);
    }
    style_panel();
    if (!message.empty()) ImGui::TextColored(ImVec4(1, 0.3f, 0.3f, 1), "%s", message.c_str());
    ImGui::TextDisabled("drag a body to pull it; space play, s step, r reload, q quit");
    ImGui::End();
  }

  /// output.style live: smear and speed lines on/off and their settings (over the scene's frame
  /// interval, 1 / output.fps), within the ranges the scene file allows; open when the scene has a style.
  void style_panel() {
    const bool styled = scene.output.style.smear.enabled || scene.output.style.speed_lines.enabled;
    if (!ImGui::CollapsingHeader("smears and speed lines", styled ? ImGuiTreeNodeFlags_DefaultOpen : 0)) return;
    SmearStyle& m = style.smear;
    SpeedLineStyle& l = style.speed_lines;
    float amount = float(m.amount), min_speed = float(l.min_speed), length = float(l.length), width = float(l.width),
          opacity = float(l.opacity);
    ImGui::Checkbox("smear", &m.enabled);
    ImGui::SliderFloat("smear amount", &amount, 0.0f, 4.0f, "%.2f frames", ImGuiSliderFlags_AlwaysClamp);
    ImGui::Checkbox("speed lines", &l.enabled);
    ImGui::SliderFloat("line min speed", &min_speed, 0.0f, 30.0f, "%.1f m/s", ImGuiSliderFlags_AlwaysClamp);
    ImGui::SliderInt("line count", &l.count, 1, 16, "%d", ImGuiSliderFlags_AlwaysClamp);
    ImGui::SliderFloat("line length", &length, 0.01f, 1.0f, "%.2f s", ImGuiSliderFlags_AlwaysClamp);
    ImGui::SliderFloat("line width", &width, 0.5f, 12.0f, "%.1f px", ImGuiSliderFlags_AlwaysClamp);
    ImGui::SliderFloat("line opacity", &opacity, 0.05f, 1.0f, "%.2f", ImGuiSliderFlags_AlwaysClamp);
    ImGui::ColorEdit3("line colour", l.color.data());
    m.amount = amount, l.min_speed = min_speed, l.length = length, l.width = width, l.opacity = opacity;
  }

  /// New material for the selected body: the world is rebuilt from the scene with it and carries
  /// on where it was: the clock (kinematic obstacles do not jump back), every body's state, its
  /// controllers' state and its drag (transfer_state).
  void apply_material() {
    Scene changed = scene;
    changed.bodies[selected].material.young_modulus = young;
    auto w = build_world(changed, tetrahedralize);
    if (!w) {
      message = w.error().message();
      return;
    }
    transfer_state(*world, **w);
    scene = std::move(changed);
    world = std::move(*w);
  }
};

Viewer* g_viewer = nullptr;

int run_viewer(const ViewArgs& args, const Tetrahedralizer& tetrahedralize) {
  Viewer v;
  v.args = args;
  v.tetrahedralize = tetrahedralize;
  if (auto s = v.load(false); !s) {
    std::cerr << "toonfem: " << s.error().message() << "\n";
    return kExitBadInput;
  }
  if (!glfwInit()) {
    std::cerr << "toonfem: no display (run under Xvfb, e.g. xvfb-run -a toonfem view ...)\n";
    return kExitFailure;
  }
  glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
  glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
  GLFWwindow* window = glfwCreateWindow(args.width, args.height, ("toonfem — " + v.scene.name).c_str(), nullptr, nullptr);
  if (!window) {
    glfwTerminate();
    std::cerr << "toonfem: cannot open an OpenGL 3.3 window\n";
    return kExitFailure;
  }
  glfwMakeContextCurrent(window);
  glfwSwapInterval(1);
  g_viewer = &v;
  IMGUI_CHECKVERSION();
  ImGui::CreateContext();
  ImGui::GetIO().IniFilename = nullptr;
  glfwSetKeyCallback(window, [](GLFWwindow*, int key, int, int action, int) {
    if (action == GLFW_PRESS && !ImGui::GetIO().WantCaptureKeyboard) g_viewer->key(key);
  });
  glfwSetMouseButtonCallback(window, [](GLFWwindow* w, int b, int action, int) {
    if (ImGui::GetIO().WantCaptureMouse) return;
    int width, height;
    glfwGetWindowSize(w, &width, &height);
    glfwGetCursorPos(w, &g_viewer->last_x, &g_viewer->last_y);
    if (action == GLFW_PRESS) {
      g_viewer->button = b;
      if (b == GLFW_MOUSE_BUTTON_LEFT) g_viewer->pick(g_viewer->last_x, g_viewer->last_y, width, height);
    } else {
      g_viewer->button = -1;
      g_viewer->release();
    }
  });
  glfwSetCursorPosCallback(window, [](GLFWwindow* w, double x, double y) {
    int width, height;
    glfwGetWindowSize(w, &width, &height);
    g_viewer->move(x, y, width, height);
  });
  glfwSetScrollCallback(window, [](GLFWwindow*, double, double dy) {
    if (!ImGui::GetIO().WantCaptureMouse) g_viewer->orbit.distance = std::clamp(g_viewer->orbit.distance * std::pow(0.9, dy), 0.2, 500.0);
  });

  // ImGui's GLFW backend chains to the callbacks installed before it.
  ImGui_ImplGlfw_InitForOpenGL(window, true);
  ImGui_ImplOpenGL3_Init("#version 330");
  int fb_w = 0, fb_h = 0;
  glfwGetFramebufferSize(window, &fb_w, &fb_h);
  auto renderer = render::Renderer::create(std::max(fb_w, 16), std::max(fb_h, 16));
  if (!renderer) {
    std::cerr << "toonfem: " << renderer.error().message() << "\n";
    return kExitFailure;
  }
  // Scripted keys, one per frame (for tests and demos).
  std::vector<int> script;
  for (char c : args.keys) {
    if (c == ' ') script.push_back(GLFW_KEY_SPACE);
    else if (c == 's') script.push_back(GLFW_KEY_S);
    else if (c == 'r') script.push_back(GLFW_KEY_R);
    else if (c == 'q') script.push_back(GLFW_KEY_Q);
    else if (c == 'p') script.push_back(-1);  // a frame with no key
  }
  std::size_t next_key = 0;
  auto last = std::chrono::steady_clock::now();
  double accumulated = 0, last_check = 0;
  long frames = 0;
  while (!glfwWindowShouldClose(window) && !v.quit) {
    glfwPollEvents();
    if (next_key < script.size()) {
      if (script[next_key] >= 0) v.key(script[next_key]);
      ++next_key;
    }
    const auto now = std::chrono::steady_clock::now();
    const double dt = std::chrono::duration<double>(now - last).count();
    last = now;
    // Real time while playing, at most 8 steps per frame (slower than real time beyond that).
    if (v.playing) {
      accumulated = std::min(accumulated + dt, 8 * v.world->settings().time_step);
      while (accumulated >= v.world->settings().time_step) {
        v.step();
        accumulated -= v.world->settings().time_step;
      }
    }
    // The scene file changed on disk: reload (keeping the camera).
    last_check += dt;
    if (last_check > 0.5) {
      last_check = 0;
      std::error_code ec;
      const auto stamp = std::filesystem::last_write_time(args.scene, ec);
      if (!ec && stamp != v.stamp)
        if (auto s = v.load(true); !s) v.message = s.error().message(), v.stamp = stamp;
    }
    glfwGetFramebufferSize(window, &fb_w, &fb_h);
    if (fb_w > 0 && fb_h > 0 && (fb_w != (*renderer)->width() || fb_h != (*renderer)->height())) (*renderer)->resize(fb_w, fb_h);
    render::Frame frame = render::world_frame(*v.world, v.orbit.camera(), v.style, 1.0 / v.scene.output.fps);
    (*renderer)->render(frame);
    (*renderer)->blit_to(0, fb_w, fb_h);
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    glViewport(0, 0, fb_w, fb_h);
    ImGui_ImplOpenGL3_NewFrame();
    ImGui_ImplGlfw_NewFrame();
    ImGui::NewFrame();
    v.panels();
    ImGui::Render();
    ImGui_ImplOpenGL3_RenderDrawData(ImGui::GetDrawData());
    ++frames;
    const bool last_frame = v.quit || glfwWindowShouldClose(window) || (args.max_frames > 0 && frames >= args.max_frames);
    if (last_frame && !args.screenshot.empty()) {
      // The window as shown, panels included: the back buffer before the swap.
      render::Image shot;
      shot.width = fb_w;
      shot.height = fb_h;
      shot.rgba.resize(4u * fb_w * fb_h);
      std::vector<std::uint8_t> rows(shot.rgba.size());
      glReadBuffer(GL_BACK);
      glPixelStorei(GL_PACK_ALIGNMENT, 1);
      glReadPixels(0, 0, fb_w, fb_h, GL_RGBA, GL_UNSIGNED_BYTE, rows.data());
      for (int y = 0; y < fb_h; ++y) std::copy_n(rows.data() + 4u * fb_w * (fb_h - 1 - y), 4u * fb_w, shot.rgba.data() + 4u * fb_w * y);
      for (std::size_t i = 3; i < shot.rgba.size(); i += 4) shot.rgba[i] = 255;
      if (auto s = render::write_png(shot, args.screenshot); !s) std::cerr << "toonfem: " << s.error().message() << "\n";
    }
    glfwSwapBuffers(window);
    if (last_frame) break;
  }
  std::printf("viewed %s: %ld frames, %ld steps, t = %.3f s\n", v.scene.name.c_str(), frames, v.steps, v.world->time());
  renderer->reset();
  ImGui_ImplOpenGL3_Shutdown();
  ImGui_ImplGlfw_Shutdown();
  ImGui::DestroyContext();
  glfwDestroyWindow(window);
  glfwTerminate();
  return kExitOk;
}

class ViewerEntry final : public ViewerPlugin {
 public:
  int view(const ViewArgs& args, const Tetrahedralizer& tetrahedralize) const override { return run_viewer(args, tetrahedralize); }
};

}  // namespace
}  // namespace toonfem::app

TOONFEM_DEFINE_PLUGIN(toonfem_viewer_plugin, toonfem::app::ViewerEntry)
