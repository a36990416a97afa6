// An offscreen framebuffer to draw into and read back as an image: colour
// (multisampled when asked, resolved before reading) and depth. Used by the
// scene renderer and the ImGui layer; all calls need the owning GlContext
// current.
#pragma once

#include <opencv2/core.hpp>

#include "capture/status.h"

namespace viewsphere {

class OffscreenTarget {
 public:
  OffscreenTarget() = default;
  ~OffscreenTarget();  // the context must be current (or already gone)
  OffscreenTarget(const OffscreenTarget&) = delete;
  OffscreenTarget& operator=(const OffscreenTarget&) = delete;

  // (Re)allocates for `width` x `height` with `samples` colour samples (1 =
  // none) when the size or samples changed, and binds it for drawing.
  Status Bind(int width, int height, int samples);
  // Resolves and reads what was drawn: BGR, top row first. Leaves the default
  // framebuffer bound.
  StatusOr<cv::Mat> ReadBgr();
  // Frees the GL objects (the context must be current).
  void Free();

 private:
  int width_ = 0, height_ = 0, samples_ = 0;
  unsigned draw_fbo_ = 0, draw_color_ = 0, draw_depth_ = 0;
  unsigned resolve_fbo_ = 0, resolve_color_ = 0;
};

}  // namespace viewsphere
