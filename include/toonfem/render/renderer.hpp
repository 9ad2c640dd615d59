// One OpenGL renderer for the viewer's window and for headless runs: cartoon (banded) shading
// with a rim light, black outlines (inverted hulls), a checkered ground with the bodies' planar
// shadows, 4× multisampling, and speed lines (strips facing the camera, blended last). Needs a
// current OpenGL 3.3 core context (HeadlessContext or a window).
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include "toonfem/math/result.hpp"
#include "toonfem/math/types.hpp"
#include "toonfem/render/image.hpp"

namespace toonfem::render {

using Color = std::array<float, 3>;

/// A triangle mesh to draw this frame (world coordinates).
struct DrawMesh {
  std::vector<float> positions;       ///< 3 per vertex
  std::vector<float> normals;         ///< 3 per vertex, unit
  std::vector<std::uint32_t> indices; ///< 3 per triangle, counter-clockwise seen from outside
  Color color{0.9f, 0.4f, 0.3f};
  float opacity = 1;                  ///< < 1: drawn blended after the opaque meshes (time-lapse ghosts)
  bool outline = true;
  bool shadow = true;                 ///< casts a shadow on the ground
};

/// A speed line: a stroke from its head (just behind a body) to its tail, facing the camera,
/// tapering from `width` pixels at the head to a quarter of that at the tail.
struct SpeedLine {
  Vec3 head = Vec3::Zero(), tail = Vec3::Zero();
  float width = 3;  ///< px
  Color color{0.22f, 0.2f, 0.26f};
  float opacity = 0.85f;
};

struct Camera {
  Vec3 position = Vec3(0, 1.5, 6);
  Vec3 target = Vec3(0, 0.5, 0);
  Real fov_deg = 40;
};

struct Ground {
  Vec3 normal = Vec3::UnitY();
  Real offset = 0;
};

struct Frame {
  Camera camera;
  std::vector<DrawMesh> meshes;
  std::optional<Ground> ground;
  Vec3 light_direction = Vec3(-0.4, -1.0, -0.55);  ///< towards the scene
  Color background_top{0.62f, 0.80f, 0.96f}, background_bottom{0.96f, 0.95f, 0.90f};
  std::vector<SpeedLine> speed_lines;  ///< drawn blended after the meshes
};

class Renderer {
 public:
  /// Compiles the shaders and makes a w × h multisampled target. The context must be current.
  static Result<std::unique_ptr<Renderer>> create(int width, int height);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  int width() const { return width_; }
  int height() const { return height_; }
  /// Resizes the target (the viewer's window changed).
  void resize(int width, int height);
  /// Draws the frame into the target.
  void render(const Frame& frame);
  /// The last rendered frame, resolved (row 0 at the top).
  Image read_pixels();
  /// Copies the last rendered frame to framebuffer `target` (0: the window) of size w × h.
  void blit_to(unsigned target, int width, int height);

 private:
  Renderer() = default;
  void draw_speed_lines(const Frame& frame, const Eigen::Vector3f& eye, const Eigen::Matrix4f& view_proj);
  struct Gl;
  std::unique_ptr<Gl> gl_;
  int width_ = 0, height_ = 0;
};

}  // namespace toonfem::render
