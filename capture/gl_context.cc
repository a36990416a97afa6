#include "capture/gl_context.h"

#define EGL_EGLEXT_PROTOTYPES
#include <EGL/egl.h>
#include <EGL/eglext.h>
#define GL_GLEXT_PROTOTYPES
#include <GL/glcorearb.h>

namespace viewsphere {
namespace {

Status Unavailable(const std::string& what) {
  return Status(StatusCode::kUnavailable,
                what + "; install libegl-mesa0 libgl1-mesa-dri (Mesa EGL + llvmpipe) or a GPU driver with EGL");
}

class HeadlessGlContext : public GlContext {
 public:
  ~HeadlessGlContext() override {
    if (context_ != EGL_NO_CONTEXT) {
      Release();
      eglDestroyContext(display_, context_);
    }
    // The EGL display is shared by the whole process: it is not terminated.
  }

  Status Initialize() {
    auto get_platform_display =
        reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(eglGetProcAddress("eglGetPlatformDisplayEXT"));
    if (!get_platform_display) return Unavailable("no EGL display: eglGetPlatformDisplayEXT is missing");
    display_ = get_platform_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
    if (display_ == EGL_NO_DISPLAY) return Unavailable("no EGL display (surfaceless Mesa platform)");
    EGLint major = 0, minor = 0;
    if (!eglInitialize(display_, &major, &minor))
      return Unavailable("no EGL display: eglInitialize failed (EGL error " + std::to_string(eglGetError()) + ")");
    if (!eglBindAPI(EGL_OPENGL_API)) return Unavailable("EGL cannot bind the desktop OpenGL API");
    const EGLint config_attributes[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_NONE};
    EGLConfig config = nullptr;
    EGLint num_configs = 0;
    if (!eglChooseConfig(display_, config_attributes, &config, 1, &num_configs) || num_configs < 1)
      config = nullptr;  // EGL_KHR_no_config_context
    const EGLint context_attributes[] = {EGL_CONTEXT_MAJOR_VERSION, 3, EGL_CONTEXT_MINOR_VERSION, 3,
                                         EGL_CONTEXT_OPENGL_PROFILE_MASK, EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT,
                                         EGL_NONE};
    context_ = eglCreateContext(display_, config, EGL_NO_CONTEXT, context_attributes);
    if (context_ == EGL_NO_CONTEXT)
      return Unavailable("EGL cannot create an OpenGL 3.3 core context (EGL error " + std::to_string(eglGetError()) +
                         ")");
    VS_RETURN_IF_ERROR(MakeCurrent());
    const char* gl_renderer = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
    const char* gl_version = reinterpret_cast<const char*>(glGetString(GL_VERSION));
    description_ = std::string(gl_renderer ? gl_renderer : "?") + ", OpenGL " + (gl_version ? gl_version : "?");
    Release();
    return Status::Ok();
  }

  Status MakeCurrent() override {
    if (!eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, context_))
      return Status(StatusCode::kInternal, "eglMakeCurrent failed (EGL error " + std::to_string(eglGetError()) + ")");
    return Status::Ok();
  }

  void Release() override { eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT); }

  const std::string& description() const override { return description_; }

 private:
  EGLDisplay display_ = EGL_NO_DISPLAY;
  EGLContext context_ = EGL_NO_CONTEXT;
  std::string description_;
};

GLuint CompileShader(GLenum type, const char* source, std::string* log) {
  GLuint shader = glCreateShader(type);
  glShaderSource(shader, 1, &source, nullptr);
  glCompileShader(shader);
  GLint ok = GL_FALSE;
  glGetShaderiv(shader, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char buffer[2048] = {};
    glGetShaderInfoLog(shader, sizeof(buffer), nullptr, buffer);
    *log = buffer;
    glDeleteShader(shader);
    return 0;
  }
  return shader;
}

}  // namespace

StatusOr<unsigned> LinkGlProgram(const char* vertex_shader, const char* fragment_shader) {
  std::string log;
  GLuint vs = CompileShader(GL_VERTEX_SHADER, vertex_shader, &log);
  if (!vs) return Status(StatusCode::kInternal, "vertex shader does not compile: " + log);
  GLuint fs = CompileShader(GL_FRAGMENT_SHADER, fragment_shader, &log);
  if (!fs) {
    glDeleteShader(vs);
    return Status(StatusCode::kInternal, "fragment shader does not compile: " + log);
  }
  GLuint program = glCreateProgram();
  glAttachShader(program, vs);
  glAttachShader(program, fs);
  glLinkProgram(program);
  glDeleteShader(vs);
  glDeleteShader(fs);
  GLint linked = GL_FALSE;
  glGetProgramiv(program, GL_LINK_STATUS, &linked);
  if (!linked) {
    char buffer[2048] = {};
    glGetProgramInfoLog(program, sizeof(buffer), nullptr, buffer);
    glDeleteProgram(program);
    return Status(StatusCode::kInternal, std::string("shader program does not link: ") + buffer);
  }
  return static_cast<unsigned>(program);
}

StatusOr<std::unique_ptr<GlContext>> CreateHeadlessGlContext() {
  auto context = std::make_unique<HeadlessGlContext>();
  VS_RETURN_IF_ERROR(context->Initialize());
  return std::unique_ptr<GlContext>(std::move(context));
}

}  // namespace viewsphere
