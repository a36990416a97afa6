#include "ui/gui/scene_renderer.h"

#include <algorithm>
#include <cmath>
#include <vector>

#define GL_GLEXT_PROTOTYPES
#include <GL/glcorearb.h>

#include "ui/gui/offscreen_target.h"


namespace viewsphere {
namespace {

const char* kVertexShader = R"(#version 330 core
layout(location = 0) in vec3 a_position;
layout(location = 1) in vec3 a_color;
uniform mat4 u_clip_from_world;
uniform float u_point_size;
out vec3 v_color;
void main() {
  gl_Position = u_clip_from_world * vec4(a_position, 1.0);
  gl_PointSize = u_point_size;
  v_color = a_color;
}
)";

const char* kFragmentShader = R"(#version 330 core
in vec3 v_color;
out vec4 o_color;
void main() { o_color = vec4(v_color, 1.0); }
)";

}  // namespace

Status SceneRenderOptions::Check() const {
  if (msaa_samples != 1 && msaa_samples != 2 && msaa_samples != 4 && msaa_samples != 8)
    return Status(StatusCode::kInvalidArgument, "scene msaa_samples must be 1, 2, 4 or 8");
  if (!background.allFinite() || background.minCoeff() < 0.0f || background.maxCoeff() > 1.0f)
    return Status(StatusCode::kInvalidArgument, "scene background must be RGB in [0, 1]");
  return Status::Ok();
}

struct SceneRenderer::Impl {
  GlContext* gl = nullptr;
  GLuint program = 0;
  GLint u_clip_from_world = -1, u_point_size = -1;
  int max_samples = 1;
  GLuint vao = 0;
  // One buffer per primitive kind (triangles, lines, points), refilled for
  // every scene unless the scene's cache_key says they already hold it.
  GLuint vbo[3] = {0, 0, 0};
  uint64_t cached_key = 0;
  Eigen::AlignedBox3d cached_bounds;  // of the cached scene (walking 5 M points costs a frame)
  OffscreenTarget target;

  // Draws `positions`/`colors` as `mode` from buffer `slot` (interleaved
  // upload unless `reuse`).
  void DrawArrays(GLenum mode, int slot, bool reuse, const std::vector<Eigen::Vector3f>& positions,
                  const std::vector<Eigen::Vector3f>& colors) {
    if (positions.empty()) return;
    glBindBuffer(GL_ARRAY_BUFFER, vbo[slot]);
    if (!reuse) {
      std::vector<float> data;
      data.reserve(positions.size() * 6);
      for (size_t i = 0; i < positions.size(); ++i) {
        data.insert(data.end(), positions[i].data(), positions[i].data() + 3);
        data.insert(data.end(), colors[i].data(), colors[i].data() + 3);
      }
      glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(data.size() * sizeof(float)), data.data(),
                   GL_DYNAMIC_DRAW);
    }
    glEnableVertexAttribArray(0);
    glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 6 * sizeof(float), nullptr);
    glEnableVertexAttribArray(1);
    glVertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, 6 * sizeof(float), reinterpret_cast<void*>(3 * sizeof(float)));
    glDrawArrays(mode, 0, static_cast<GLsizei>(positions.size()));
  }
};

SceneRenderer::SceneRenderer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

SceneRenderer::~SceneRenderer() {
  if (!impl_ || !impl_->gl || !impl_->gl->MakeCurrent().ok()) return;
  impl_->target.Free();
  glDeleteBuffers(3, impl_->vbo);
  if (impl_->vao) glDeleteVertexArrays(1, &impl_->vao);
  if (impl_->program) glDeleteProgram(impl_->program);
  impl_->gl->Release();
}

StatusOr<std::unique_ptr<SceneRenderer>> SceneRenderer::Create(GlContext* context) {
  VS_CHECK(context != nullptr);
  auto impl = std::make_unique<Impl>();
  impl->gl = context;
  VS_RETURN_IF_ERROR(context->MakeCurrent());
  StatusOr<unsigned> program = LinkGlProgram(kVertexShader, kFragmentShader);
  if (!program.ok()) {
    context->Release();
    return program.status();
  }
  impl->program = *program;
  impl->u_clip_from_world = glGetUniformLocation(impl->program, "u_clip_from_world");
  impl->u_point_size = glGetUniformLocation(impl->program, "u_point_size");
  glGetIntegerv(GL_MAX_SAMPLES, &impl->max_samples);
  glGenVertexArrays(1, &impl->vao);
  glGenBuffers(3, impl->vbo);
  const bool ok = glGetError() == GL_NO_ERROR;
  context->Release();
  std::unique_ptr<SceneRenderer> renderer(new SceneRenderer(std::move(impl)));
  if (!ok) return Status(StatusCode::kInternal, "OpenGL error while setting up the scene renderer");
  return renderer;
}

StatusOr<cv::Mat> SceneRenderer::Render(const Scene& scene, const ViewCamera& camera,
                                        const SceneRenderOptions& options) {
  VS_RETURN_IF_ERROR(camera.Check());
  VS_RETURN_IF_ERROR(options.Check());
  VS_CHECK(scene.point_positions.size() == scene.point_colors.size());
  VS_CHECK(scene.line_positions.size() == scene.line_colors.size() && scene.line_positions.size() % 2 == 0);
  VS_CHECK(scene.triangle_positions.size() == scene.triangle_colors.size() &&
           scene.triangle_positions.size() % 3 == 0);
  const int width = camera.width, height = camera.height;

  // Near and far planes around what lies in front of the camera.
  const Rigid3d cam_from_world = camera.CamFromWorld();
  double z_max = 0.0;
  const bool cached = scene.cache_key != 0 && scene.cache_key == impl_->cached_key;
  const Eigen::AlignedBox3d box = cached ? impl_->cached_bounds : scene.Bounds();
  if (!box.isEmpty())
    for (int i = 0; i < 8; ++i)
      z_max = std::max(z_max, (cam_from_world * box.corner(static_cast<Eigen::AlignedBox3d::CornerType>(i))).z());
  const double z_far = std::max(1.5 * z_max, 1e-3);
  const double z_near = z_far * 1e-4;

  // Window coordinates (origin bottom-left) of a point are (u, height - v),
  // u, v its ViewCamera::Project pixel coordinates.
  const double f = camera.FocalPx();
  Eigen::Matrix4d clip_from_cam = Eigen::Matrix4d::Zero();
  clip_from_cam(0, 0) = 2.0 * f / width;
  clip_from_cam(1, 1) = -2.0 * f / height;
  clip_from_cam(2, 2) = (z_far + z_near) / (z_far - z_near);
  clip_from_cam(2, 3) = -2.0 * z_far * z_near / (z_far - z_near);
  clip_from_cam(3, 2) = 1.0;
  Eigen::Matrix4d cam_from_world_h = Eigen::Matrix4d::Identity();
  cam_from_world_h.topRows<3>() = cam_from_world.ToMatrix();
  const Eigen::Matrix4f clip_from_world = (clip_from_cam * cam_from_world_h).cast<float>();

  Impl& r = *impl_;
  VS_RETURN_IF_ERROR(r.gl->MakeCurrent());
  const int samples = std::max(1, std::min(options.msaa_samples, r.max_samples));
  if (Status bound = r.target.Bind(width, height, samples); !bound.ok()) {
    r.gl->Release();
    return bound;
  }
  glClearColor(options.background.x(), options.background.y(), options.background.z(), 1.0f);
  glClearDepth(1.0);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LEQUAL);
  glDisable(GL_CULL_FACE);
  glEnable(GL_PROGRAM_POINT_SIZE);
  glUseProgram(r.program);
  glUniformMatrix4fv(r.u_clip_from_world, 1, GL_FALSE, clip_from_world.data());
  glUniform1f(r.u_point_size, scene.point_size_px);
  glBindVertexArray(r.vao);
  // Triangles first, pushed back a little so that lines and points on their
  // surface (edges, markers) win the depth test.
  glEnable(GL_POLYGON_OFFSET_FILL);
  glPolygonOffset(1.0f, 1.0f);
  const bool reuse = cached;
  r.DrawArrays(GL_TRIANGLES, 0, reuse, scene.triangle_positions, scene.triangle_colors);
  glDisable(GL_POLYGON_OFFSET_FILL);
  r.DrawArrays(GL_LINES, 1, reuse, scene.line_positions, scene.line_colors);
  r.DrawArrays(GL_POINTS, 2, reuse, scene.point_positions, scene.point_colors);
  r.cached_key = scene.cache_key;
  r.cached_bounds = box;
  // llvmpipe runs slower on the next frame when these stay bound.
  glBindVertexArray(0);
  glBindBuffer(GL_ARRAY_BUFFER, 0);
  glUseProgram(0);

  StatusOr<cv::Mat> image = r.target.ReadBgr();
  r.gl->Release();
  return image;
}

}  // namespace viewsphere
