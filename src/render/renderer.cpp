// The cartoon renderer: background gradient, checkered ground, planar shadows (stencilled so
// overlapping shadows do not darken twice), banded "toon" shading with a rim light and a
// highlight, and outlines drawn as inverted hulls (back faces pushed out along the normals).
// Speed lines (scene/render_style.hpp) are tapered strips facing the camera, blended last.
#define GL_GLEXT_PROTOTYPES 1
#include <GL/gl.h>
#include <GL/glext.h>

#include <Eigen/Dense>
#include <cmath>
#include <string>

#include "toonfem/render/renderer.hpp"

namespace toonfem::render {
namespace {

using Mat4f = Eigen::Matrix4f;
using Vec3f = Eigen::Vector3f;

const char* kMeshVertex = R"(#version 330 core
layout(location = 0) in vec3 position;
layout(location = 1) in vec3 normal;
uniform mat4 view_proj;
uniform mat4 model;
uniform vec3 eye;
uniform float outline;   // inverted-hull width as a fraction of the distance to the eye
out vec3 v_normal;
out vec3 v_position;
void main() {
  vec3 p = (model * vec4(position, 1.0)).xyz;
  p += outline * length(eye - p) * normal;
  v_normal = normal;
  v_position = p;
  gl_Position = view_proj * vec4(p, 1.0);
}
)";

const char* kMeshFragment = R"(#version 330 core
in vec3 v_normal;
in vec3 v_position;
uniform int mode;            // 0 toon, 1 flat, 2 ground
uniform vec3 color;
uniform float opacity;
uniform vec3 light_dir;      // towards the scene, unit
uniform vec3 eye;
uniform vec3 fog_color;
uniform vec3 ground_u;
uniform vec3 ground_v;
out vec4 frag;
void main() {
  if (mode == 1) { frag = vec4(color, opacity); return; }
  if (mode == 2) {
    vec2 uv = vec2(dot(v_position, ground_u), dot(v_position, ground_v));
    float check = mod(floor(uv.x) + floor(uv.y), 2.0);
    vec3 c = mix(color, color * 0.88, check);
    float fog = clamp((length(v_position - eye) - 8.0) / 30.0, 0.0, 1.0);
    frag = vec4(mix(c, fog_color, fog), 1.0);
    return;
  }
  vec3 n = normalize(v_normal);
  if (!gl_FrontFacing) n = -n;
  vec3 l = -light_dir;
  float d = dot(n, l);
  float band = d > 0.55 ? 1.0 : (d > 0.1 ? 0.75 : 0.5);
  vec3 v = normalize(eye - v_position);
  float rim = smoothstep(0.62, 0.72, 1.0 - max(dot(n, v), 0.0));
  float spec = step(0.965, max(dot(n, normalize(l + v)), 0.0));
  vec3 c = color * band + 0.18 * rim * vec3(1.0) + 0.35 * spec * vec3(1.0);
  frag = vec4(min(c, vec3(1.0)), opacity);
}
)";

const char* kBackgroundVertex = R"(#version 330 core
out float v_t;
void main() {
  vec2 p = vec2((gl_VertexID == 1) ? 3.0 : -1.0, (gl_VertexID == 2) ? 3.0 : -1.0);
  v_t = 0.5 * (p.y + 1.0);
  gl_Position = vec4(p, 0.0, 1.0);
}
)";

const char* kBackgroundFragment = R"(#version 330 core
in float v_t;
uniform vec3 top;
uniform vec3 bottom;
out vec4 frag;
void main() { frag = vec4(mix(bottom, top, clamp(v_t, 0.0, 1.0)), 1.0); }
)";

GLuint compile(GLenum type, const char* source, std::string& log) {
  const GLuint s = glCreateShader(type);
  glShaderSource(s, 1, &source, nullptr);
  glCompileShader(s);
  GLint ok = 0;
  glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char buffer[2048];
    glGetShaderInfoLog(s, sizeof buffer, nullptr, buffer);
    log = buffer;
  }
  return s;
}

Result<GLuint> program(const char* vs, const char* fs) {
  std::string log;
  const GLuint v = compile(GL_VERTEX_SHADER, vs, log);
  const GLuint f = compile(GL_FRAGMENT_SHADER, fs, log);
  if (!log.empty()) return Error{"shader compilation failed: " + log};
  const GLuint p = glCreateProgram();
  glAttachShader(p, v);
  glAttachShader(p, f);
  glLinkProgram(p);
  glDeleteShader(v);
  glDeleteShader(f);
  GLint ok = 0;
  glGetProgramiv(p, GL_LINK_STATUS, &ok);
  if (!ok) return Error{"shader link failed"};
  return p;
}

Mat4f look_at(const Vec3f& eye, const Vec3f& target, Vec3f up) {
  const Vec3f f = (target - eye).normalized();
  if (std::abs(f.dot(up)) > 0.999f) up = Vec3f::UnitZ();
  const Vec3f s = f.cross(up).normalized();
  const Vec3f u = s.cross(f);
  Mat4f m = Mat4f::Identity();
  m.block<1, 3>(0, 0) = s.transpose();
  m.block<1, 3>(1, 0) = u.transpose();
  m.block<1, 3>(2, 0) = -f.transpose();
  m(0, 3) = -s.dot(eye);
  m(1, 3) = -u.dot(eye);
  m(2, 3) = f.dot(eye);
  return m;
}

Mat4f perspective(float fov_y_rad, float aspect, float near, float far) {
  const float t = 1.0f / std::tan(fov_y_rad / 2);
  Mat4f m = Mat4f::Zero();
  m(0, 0) = t / aspect;
  m(1, 1) = t;
  m(2, 2) = (far + near) / (near - far);
  m(2, 3) = 2 * far * near / (near - far);
  m(3, 2) = -1;
  return m;
}

/// Projects points onto the plane n·p = d along the direction l (a directional light).
Mat4f planar_shadow(const Vec3f& n, float d, const Vec3f& l) {
  const float nl = n.dot(l);
  Mat4f m = Mat4f::Identity();
  m.block<3, 3>(0, 0) -= l * n.transpose() / nl;
  m.block<3, 1>(0, 3) = l * d / nl;
  return m;
}

}  // namespace

struct Renderer::Gl {
  GLuint mesh_program = 0, background_program = 0;
  GLuint msaa_fbo = 0, msaa_color = 0, msaa_depth = 0;
  GLuint resolve_fbo = 0, resolve_color = 0;
  GLuint empty_vao = 0;
  GLuint ground_vao = 0, ground_buffers[2] = {0, 0};
  GLuint lines_vao = 0, lines_buffer = 0;
  struct Slot {
    GLuint vao = 0, positions = 0, normals = 0, indices = 0;
  };
  std::vector<Slot> slots;
  GLint u(const char* name) const { return glGetUniformLocation(mesh_program, name); }
};

Result<std::unique_ptr<Renderer>> Renderer::create(int width, int height) {
  if (width < 1 || height < 1 || width > 16384 || height > 16384) return Error{"render size out of range"};
  std::unique_ptr<Renderer> r(new Renderer());
  r->gl_ = std::make_unique<Gl>();
  auto mesh = program(kMeshVertex, kMeshFragment);
  if (!mesh) return mesh.take_error();
  auto background = program(kBackgroundVertex, kBackgroundFragment);
  if (!background) return background.take_error();
  r->gl_->mesh_program = *mesh;
  r->gl_->background_program = *background;
  glGenVertexArrays(1, &r->gl_->empty_vao);
  r->resize(width, height);
  if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE) return Error{"render target incomplete"};
  return r;
}

Renderer::~Renderer() {
  if (!gl_) return;
  for (auto& s : gl_->slots) {
    glDeleteVertexArrays(1, &s.vao);
    GLuint b[] = {s.positions, s.normals, s.indices};
    glDeleteBuffers(3, b);
  }
  glDeleteFramebuffers(1, &gl_->msaa_fbo);
  glDeleteFramebuffers(1, &gl_->resolve_fbo);
  GLuint rb[] = {gl_->msaa_color, gl_->msaa_depth, gl_->resolve_color};
  glDeleteRenderbuffers(3, rb);
  glDeleteVertexArrays(1, &gl_->empty_vao);
  glDeleteVertexArrays(1, &gl_->ground_vao);
  glDeleteBuffers(2, gl_->ground_buffers);
  glDeleteVertexArrays(1, &gl_->lines_vao);
  glDeleteBuffers(1, &gl_->lines_buffer);
  glDeleteProgram(gl_->mesh_program);
  glDeleteProgram(gl_->background_program);
}

void Renderer::resize(int width, int height) {
  width_ = width;
  height_ = height;
  Gl& g = *gl_;
  if (!g.msaa_fbo) {
    glGenFramebuffers(1, &g.msaa_fbo);
    glGenFramebuffers(1, &g.resolve_fbo);
    glGenRenderbuffers(1, &g.msaa_color);
    glGenRenderbuffers(1, &g.msaa_depth);
    glGenRenderbuffers(1, &g.resolve_color);
  }
  glBindRenderbuffer(GL_RENDERBUFFER, g.msaa_color);
  glRenderbufferStorageMultisample(GL_RENDERBUFFER, 4, GL_RGBA8, width, height);
  glBindRenderbuffer(GL_RENDERBUFFER, g.msaa_depth);
  glRenderbufferStorageMultisample(GL_RENDERBUFFER, 4, GL_DEPTH24_STENCIL8, width, height);
  glBindFramebuffer(GL_FRAMEBUFFER, g.msaa_fbo);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, g.msaa_color);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_STENCIL_ATTACHMENT, GL_RENDERBUFFER, g.msaa_depth);
  glBindRenderbuffer(GL_RENDERBUFFER, g.resolve_color);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, width, height);
  glBindFramebuffer(GL_FRAMEBUFFER, g.resolve_fbo);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, g.resolve_color);
  glBindFramebuffer(GL_FRAMEBUFFER, g.msaa_fbo);
}

void Renderer::render(const Frame& frame) {
  Gl& g = *gl_;
  glBindFramebuffer(GL_FRAMEBUFFER, g.msaa_fbo);
  glViewport(0, 0, width_, height_);
  glClearColor(0, 0, 0, 1);
  glClearStencil(0);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT | GL_STENCIL_BUFFER_BIT);

  // Background gradient.
  glDisable(GL_DEPTH_TEST);
  glDisable(GL_CULL_FACE);
  glUseProgram(g.background_program);
  glUniform3fv(glGetUniformLocation(g.background_program, "top"), 1, frame.background_top.data());
  glUniform3fv(glGetUniformLocation(g.background_program, "bottom"), 1, frame.background_bottom.data());
  glBindVertexArray(g.empty_vao);
  glDrawArrays(GL_TRIANGLES, 0, 3);

  const Vec3f eye = frame.camera.position.cast<float>();
  const Mat4f view = look_at(eye, frame.camera.target.cast<float>(), Vec3f::UnitY());
  const Mat4f proj = perspective(static_cast<float>(frame.camera.fov_deg * M_PI / 180), float(width_) / height_, 0.05f, 300.0f);
  const Mat4f view_proj = proj * view;
  const Vec3f light = frame.light_direction.cast<float>().normalized();
  glUseProgram(g.mesh_program);
  glUniformMatrix4fv(g.u("view_proj"), 1, GL_FALSE, view_proj.data());
  glUniform3fv(g.u("eye"), 1, eye.data());
  glUniform3fv(g.u("light_dir"), 1, light.data());
  glUniform3fv(g.u("fog_color"), 1, frame.background_bottom.data());
  const Mat4f identity = Mat4f::Identity();
  const auto set_common = [&](int mode, const Color& c, float opacity, float outline, const Mat4f& model) {
    glUniform1i(g.u("mode"), mode);
    glUniform3fv(g.u("color"), 1, c.data());
    glUniform1f(g.u("opacity"), opacity);
    glUniform1f(g.u("outline"), outline);
    glUniformMatrix4fv(g.u("model"), 1, GL_FALSE, model.data());
  };

  // Upload this frame's meshes.
  while (g.slots.size() < frame.meshes.size()) {
    Gl::Slot s;
    glGenVertexArrays(1, &s.vao);
    glGenBuffers(1, &s.positions);
    glGenBuffers(1, &s.normals);
    glGenBuffers(1, &s.indices);
    glBindVertexArray(s.vao);
    glBindBuffer(GL_ARRAY_BUFFER, s.positions);
    glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 0, nullptr);
    glEnableVertexAttribArray(0);
    glBindBuffer(GL_ARRAY_BUFFER, s.normals);
    glVertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, 0, nullptr);
    glEnableVertexAttribArray(1);
    glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, s.indices);
    g.slots.push_back(s);
  }
  for (std::size_t i = 0; i < frame.meshes.size(); ++i) {
    const DrawMesh& m = frame.meshes[i];
    const Gl::Slot& s = g.slots[i];
    glBindVertexArray(s.vao);
    glBindBuffer(GL_ARRAY_BUFFER, s.positions);
    glBufferData(GL_ARRAY_BUFFER, m.positions.size() * sizeof(float), m.positions.data(), GL_STREAM_DRAW);
    glBindBuffer(GL_ARRAY_BUFFER, s.normals);
    glBufferData(GL_ARRAY_BUFFER, m.normals.size() * sizeof(float), m.normals.data(), GL_STREAM_DRAW);
    glBufferData(GL_ELEMENT_ARRAY_BUFFER, m.indices.size() * sizeof(std::uint32_t), m.indices.data(), GL_STREAM_DRAW);
  }
  const auto draw = [&](std::size_t i) {
    glBindVertexArray(g.slots[i].vao);
    glDrawElements(GL_TRIANGLES, static_cast<GLsizei>(frame.meshes[i].indices.size()), GL_UNSIGNED_INT, nullptr);
  };

  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LEQUAL);
  // Ground: a large quad on the plane, centred under the camera target.
  if (frame.ground) {
    const Vec3f n = frame.ground->normal.cast<float>().normalized();
    const float d = static_cast<float>(frame.ground->offset);
    const Vec3f u = n.unitOrthogonal(), v = n.cross(u);
    Vec3f c = frame.camera.target.cast<float>();
    c -= (n.dot(c) - d) * n;
    const float size = 80;
    DrawMesh quad;
    for (int k = 0; k < 4; ++k) {
      const Vec3f p = c + size * (((k & 1) ? 1.f : -1.f) * u + ((k & 2) ? 1.f : -1.f) * v);
      quad.positions.insert(quad.positions.end(), {p.x(), p.y(), p.z()});
      quad.normals.insert(quad.normals.end(), {n.x(), n.y(), n.z()});
    }
    if (!g.ground_vao) {
      glGenVertexArrays(1, &g.ground_vao);
      glGenBuffers(2, g.ground_buffers);
    }
    glBindVertexArray(g.ground_vao);
    glBindBuffer(GL_ARRAY_BUFFER, g.ground_buffers[0]);
    glBufferData(GL_ARRAY_BUFFER, quad.positions.size() * sizeof(float), quad.positions.data(), GL_STREAM_DRAW);
    glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 0, nullptr);
    glEnableVertexAttribArray(0);
    glBindBuffer(GL_ARRAY_BUFFER, g.ground_buffers[1]);
    glBufferData(GL_ARRAY_BUFFER, quad.normals.size() * sizeof(float), quad.normals.data(), GL_STREAM_DRAW);
    glVertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, 0, nullptr);
    glEnableVertexAttribArray(1);
    const Vec3f gu = u * 0.5f, gv = v * 0.5f;  // 2 m checker squares
    glUniform3fv(g.u("ground_u"), 1, gu.data());
    glUniform3fv(g.u("ground_v"), 1, gv.data());
    set_common(2, Color{0.93f, 0.90f, 0.82f}, 1, 0, identity);
    glDrawArrays(GL_TRIANGLE_STRIP, 0, 4);

    // Shadows: every mesh projected onto the ground along the light, stencilled (one darkening).
    glEnable(GL_BLEND);
    glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
    glEnable(GL_STENCIL_TEST);
    glStencilFunc(GL_EQUAL, 0, 0xFF);
    glStencilOp(GL_KEEP, GL_KEEP, GL_INCR);
    glDepthMask(GL_FALSE);
    const Mat4f shadow = planar_shadow(n, d + 0.002f, light);
    for (std::size_t i = 0; i < frame.meshes.size(); ++i) {
      if (!frame.meshes[i].shadow || n.dot(light) >= 0) continue;
      set_common(1, Color{0.25f, 0.22f, 0.3f}, 0.35f * frame.meshes[i].opacity, 0, shadow);
      draw(i);
    }
    glDepthMask(GL_TRUE);
    glDisable(GL_STENCIL_TEST);
    glDisable(GL_BLEND);
  }

  // Opaque meshes, then their outlines; then the translucent ones (time-lapse ghosts).
  glEnable(GL_CULL_FACE);
  for (int translucent = 0; translucent < 2; ++translucent) {
    if (translucent) {
      glEnable(GL_BLEND);
      glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
    }
    for (std::size_t i = 0; i < frame.meshes.size(); ++i) {
      const DrawMesh& m = frame.meshes[i];
      if ((m.opacity < 1) != (translucent == 1)) continue;
      glCullFace(GL_BACK);
      set_common(0, m.color, m.opacity, 0, identity);
      draw(i);
      if (m.outline) {
        glCullFace(GL_FRONT);
        set_common(1, Color{0.08f, 0.06f, 0.08f}, m.opacity, 0.0035f, identity);
        draw(i);
      }
    }
  }
  glDisable(GL_BLEND);
  glDisable(GL_CULL_FACE);
  draw_speed_lines(frame, eye, view_proj);
  glBindVertexArray(0);
}

void Renderer::draw_speed_lines(const Frame& frame, const Vec3f& eye, const Mat4f& view_proj) {
  if (frame.speed_lines.empty()) return;
  Gl& g = *gl_;
  // A line is a strip of 4 vertices facing the eye: its half width at a point p is width/2 pixels
  // at p's distance, (width/2) · 2 tan(fov/2) |p − eye| / image height metres.
  const float per_pixel = 2 * std::tan(static_cast<float>(frame.camera.fov_deg * M_PI / 360)) / height_;
  std::vector<float> strips;
  strips.reserve(12 * frame.speed_lines.size());
  for (const SpeedLine& l : frame.speed_lines) {
    const Vec3f head = l.head.cast<float>(), tail = l.tail.cast<float>();
    Vec3f side = (tail - head).cross(eye - head);
    if (side.norm() > 0) side.normalize();
    const float head_half = 0.5f * l.width * per_pixel * (head - eye).norm();
    const float tail_half = 0.25f * 0.5f * l.width * per_pixel * (tail - eye).norm();
    for (const Vec3f& p : {Vec3f(head + head_half * side), Vec3f(head - head_half * side), Vec3f(tail + tail_half * side),
                           Vec3f(tail - tail_half * side)})
      strips.insert(strips.end(), {p.x(), p.y(), p.z()});
  }
  if (!g.lines_vao) {
    glGenVertexArrays(1, &g.lines_vao);
    glGenBuffers(1, &g.lines_buffer);
  }
  glBindVertexArray(g.lines_vao);
  glBindBuffer(GL_ARRAY_BUFFER, g.lines_buffer);
  glBufferData(GL_ARRAY_BUFFER, strips.size() * sizeof(float), strips.data(), GL_STREAM_DRAW);
  glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 0, nullptr);
  glEnableVertexAttribArray(0);
  glUseProgram(g.mesh_program);
  glUniformMatrix4fv(g.u("view_proj"), 1, GL_FALSE, view_proj.data());
  const Mat4f identity = Mat4f::Identity();
  glUniformMatrix4fv(g.u("model"), 1, GL_FALSE, identity.data());
  glUniform1f(g.u("outline"), 0);
  glUniform1i(g.u("mode"), 1);
  glEnable(GL_BLEND);
  glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
  glDepthMask(GL_FALSE);
  for (std::size_t i = 0; i < frame.speed_lines.size(); ++i) {
    glUniform3fv(g.u("color"), 1, frame.speed_lines[i].color.data());
    glUniform1f(g.u("opacity"), frame.speed_lines[i].opacity);
    glDrawArrays(GL_TRIANGLE_STRIP, static_cast<GLint>(4 * i), 4);
  }
  glDepthMask(GL_TRUE);
  glDisable(GL_BLEND);
}

Image Renderer::read_pixels() {
  Gl& g = *gl_;
  glBindFramebuffer(GL_READ_FRAMEBUFFER, g.msaa_fbo);
  glBindFramebuffer(GL_DRAW_FRAMEBUFFER, g.resolve_fbo);
  glBlitFramebuffer(0, 0, width_, height_, 0, 0, width_, height_, GL_COLOR_BUFFER_BIT, GL_NEAREST);
  glBindFramebuffer(GL_READ_FRAMEBUFFER, g.resolve_fbo);
  Image img;
  img.width = width_;
  img.height = height_;
  img.rgba.resize(4u * width_ * height_);
  std::vector<std::uint8_t> rows(img.rgba.size());
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, width_, height_, GL_RGBA, GL_UNSIGNED_BYTE, rows.data());
  const std::size_t stride = 4u * width_;
  for (int y = 0; y < height_; ++y)
    std::copy_n(rows.data() + stride * (height_ - 1 - y), stride, img.rgba.data() + stride * y);
  glBindFramebuffer(GL_FRAMEBUFFER, g.msaa_fbo);
  return img;
}

void Renderer::blit_to(unsigned target, int width, int height) {
  Gl& g = *gl_;
  glBindFramebuffer(GL_READ_FRAMEBUFFER, g.msaa_fbo);
  glBindFramebuffer(GL_DRAW_FRAMEBUFFER, g.resolve_fbo);
  glBlitFramebuffer(0, 0, width_, height_, 0, 0, width_, height_, GL_COLOR_BUFFER_BIT, GL_NEAREST);
  glBindFramebuffer(GL_READ_FRAMEBUFFER, g.resolve_fbo);
  glBindFramebuffer(GL_DRAW_FRAMEBUFFER, target);
  glBlitFramebuffer(0, 0, width_, height_, 0, 0, width, height, GL_COLOR_BUFFER_BIT, GL_LINEAR);
  glBindFramebuffer(GL_FRAMEBUFFER, g.msaa_fbo);
}

}  // namespace toonfem::render
