#include <EGL/egl.h>
#include <EGL/eglext.h>

#include "toonfem/render/gl_context.hpp"

namespace toonfem::render {

Result<std::unique_ptr<HeadlessContext>> HeadlessContext::create() {
  auto get_platform_display =
      reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(eglGetProcAddress("eglGetPlatformDisplayEXT"));
  EGLDisplay dpy = EGL_NO_DISPLAY;
  if (get_platform_display) dpy = get_platform_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
  if (dpy == EGL_NO_DISPLAY) dpy = eglGetDisplay(EGL_DEFAULT_DISPLAY);
  if (dpy == EGL_NO_DISPLAY) return Error{"no EGL display (install libegl-mesa0 and libgl1-mesa-dri)"};
  EGLint major = 0, minor = 0;
  if (!eglInitialize(dpy, &major, &minor)) return Error{"eglInitialize failed"};
  if (!eglBindAPI(EGL_OPENGL_API)) return Error{"EGL has no desktop OpenGL"};
  const EGLint config_attribs[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_NONE};
  EGLConfig config = nullptr;
  EGLint count = 0;
  eglChooseConfig(dpy, config_attribs, &config, 1, &count);
  const EGLint context_attribs[] = {EGL_CONTEXT_MAJOR_VERSION, 3, EGL_CONTEXT_MINOR_VERSION, 3,
                                    EGL_CONTEXT_OPENGL_PROFILE_MASK, EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT, EGL_NONE};
  EGLContext ctx = eglCreateContext(dpy, count > 0 ? config : EGL_NO_CONFIG_KHR, EGL_NO_CONTEXT, context_attribs);
  if (ctx == EGL_NO_CONTEXT) return Error{"cannot create an OpenGL 3.3 core context through EGL"};
  if (!eglMakeCurrent(dpy, EGL_NO_SURFACE, EGL_NO_SURFACE, ctx)) {
    eglDestroyContext(dpy, ctx);
    return Error{"cannot make the EGL context current (surfaceless contexts need EGL_KHR_surfaceless_context)"};
  }
  std::unique_ptr<HeadlessContext> c(new HeadlessContext());
  c->display_ = dpy;
  c->context_ = ctx;
  return c;
}

HeadlessContext::~HeadlessContext() {
  if (!display_) return;
  eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
  eglDestroyContext(display_, context_);
  eglTerminate(display_);
}

void HeadlessContext::make_current() { eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, context_); }

}  // namespace toonfem::render
