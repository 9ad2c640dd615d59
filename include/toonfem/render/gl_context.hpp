// An OpenGL 3.3+ core context without a window: EGL on Mesa's surfaceless platform (software
// rasteriser where there is no GPU, the GPU where there is one). The viewer uses GLFW's window
// context instead; both drive the same Renderer.
#pragma once

#include <memory>

#include "toonfem/math/result.hpp"

namespace toonfem::render {

class HeadlessContext {
 public:
  /// Creates a context and makes it current on the calling thread.
  static Result<std::unique_ptr<HeadlessContext>> create();
  ~HeadlessContext();
  HeadlessContext(const HeadlessContext&) = delete;
  HeadlessContext& operator=(const HeadlessContext&) = delete;
  void make_current();

 private:
  HeadlessContext() = default;
  void* display_ = nullptr;
  void* context_ = nullptr;
};

}  // namespace toonfem::render
