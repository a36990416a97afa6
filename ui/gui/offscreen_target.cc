#include "ui/gui/offscreen_target.h"

#include <string>

#define GL_GLEXT_PROTOTYPES
#include <GL/glcorearb.h>

#include <opencv2/imgproc.hpp>

namespace viewsphere {

OffscreenTarget::~OffscreenTarget() { Free(); }

void OffscreenTarget::Free() {
  for (unsigned* fbo : {&draw_fbo_, &resolve_fbo_})
    if (*fbo) glDeleteFramebuffers(1, fbo);
  for (unsigned* rb : {&draw_color_, &draw_depth_, &resolve_color_})
    if (*rb) glDeleteRenderbuffers(1, rb);
  draw_fbo_ = resolve_fbo_ = draw_color_ = draw_depth_ = resolve_color_ = 0;
  width_ = height_ = samples_ = 0;
}

Status OffscreenTarget::Bind(int width, int height, int samples) {
  if (width != width_ || height != height_ || samples != samples_) {
    Free();
    const int storage_samples = samples > 1 ? samples : 0;
    glGenRenderbuffers(1, &draw_color_);
    glBindRenderbuffer(GL_RENDERBUFFER, draw_color_);
    glRenderbufferStorageMultisample(GL_RENDERBUFFER, storage_samples, GL_RGBA8, width, height);
    glGenRenderbuffers(1, &draw_depth_);
    glBindRenderbuffer(GL_RENDERBUFFER, draw_depth_);
    glRenderbufferStorageMultisample(GL_RENDERBUFFER, storage_samples, GL_DEPTH_COMPONENT24, width, height);
    glGenFramebuffers(1, &draw_fbo_);
    glBindFramebuffer(GL_FRAMEBUFFER, draw_fbo_);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, draw_color_);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, draw_depth_);
    const bool draw_complete = glCheckFramebufferStatus(GL_FRAMEBUFFER) == GL_FRAMEBUFFER_COMPLETE;
    glGenRenderbuffers(1, &resolve_color_);
    glBindRenderbuffer(GL_RENDERBUFFER, resolve_color_);
    glRenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, width, height);
    glGenFramebuffers(1, &resolve_fbo_);
    glBindFramebuffer(GL_FRAMEBUFFER, resolve_fbo_);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, resolve_color_);
    const bool resolve_complete = glCheckFramebufferStatus(GL_FRAMEBUFFER) == GL_FRAMEBUFFER_COMPLETE;
    glBindRenderbuffer(GL_RENDERBUFFER, 0);
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    if (!draw_complete || !resolve_complete) {
      Free();
      return Status(StatusCode::kInternal, "offscreen framebuffer of " + std::to_string(width) + "x" +
                                               std::to_string(height) + " is incomplete");
    }
    width_ = width;
    height_ = height;
    samples_ = samples;
  }
  glBindFramebuffer(GL_FRAMEBUFFER, draw_fbo_);
  glViewport(0, 0, width_, height_);
  return Status::Ok();
}

StatusOr<cv::Mat> OffscreenTarget::ReadBgr() {
  VS_CHECK(draw_fbo_ != 0);
  glBindFramebuffer(GL_READ_FRAMEBUFFER, draw_fbo_);
  glBindFramebuffer(GL_DRAW_FRAMEBUFFER, resolve_fbo_);
  glBlitFramebuffer(0, 0, width_, height_, 0, 0, width_, height_, GL_COLOR_BUFFER_BIT, GL_NEAREST);
  glBindFramebuffer(GL_READ_FRAMEBUFFER, resolve_fbo_);
  cv::Mat rgba(height_, width_, CV_8UC4);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, width_, height_, GL_RGBA, GL_UNSIGNED_BYTE, rgba.data);
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  if (const GLenum error = glGetError(); error != GL_NO_ERROR)
    return Status(StatusCode::kInternal, "OpenGL error " + std::to_string(error) + " while reading a picture back");
  // GL's rows run bottom to top.
  cv::Mat flipped, bgr;
  cv::flip(rgba, flipped, 0);
  cv::cvtColor(flipped, bgr, cv::COLOR_RGBA2BGR);
  return bgr;
}

}  // namespace viewsphere
