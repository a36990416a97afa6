// Draws a Scene through a ViewCamera into an image, in any GlContext (the
// headless one for tests and `report`, the window's for the screens): an
// offscreen framebuffer object, read back top row first.
#pragma once

#include <memory>

#include <opencv2/core.hpp>

#include "capture/gl_context.h"
#include "capture/status.h"
#include "ui/gui/scene.h"

namespace viewsphere {

struct SceneRenderOptions {
  // Multisample antialiasing: 1 (off), 2, 4 or 8 samples (clamped to what the
  // driver offers). Interiors of triangles keep their exact colour either way.
  int msaa_samples = 4;
  // Colour where nothing is drawn, RGB in [0, 1].
  Eigen::Vector3f background = Eigen::Vector3f(1.0f, 1.0f, 1.0f);
  Status Check() const;
};

class SceneRenderer {
 public:
  // Compiles the program in `context` (not owned; must outlive the renderer).
  static StatusOr<std::unique_ptr<SceneRenderer>> Create(GlContext* context);
  ~SceneRenderer();
  SceneRenderer(const SceneRenderer&) = delete;
  SceneRenderer& operator=(const SceneRenderer&) = delete;

  // CV_8UC3 BGR image of camera.width x camera.height; depth-tested points,
  // lines and triangles. Not thread-safe: one caller at a time.
  StatusOr<cv::Mat> Render(const Scene& scene, const ViewCamera& camera, const SceneRenderOptions& options = {});

 private:
  struct Impl;
  explicit SceneRenderer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace viewsphere
