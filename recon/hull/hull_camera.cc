#include "recon/hull/hull_camera.h"

#include <string>

#include "recon/hull/visual_hull.h"

namespace viewsphere {

StatusOr<std::vector<HullCamera>> ColorViewCameras(const std::vector<HullView>& views) {
  if (views.empty()) return Status(StatusCode::kInvalidArgument, "comparing colours needs at least one view");
  std::vector<HullCamera> out;
  out.reserve(views.size());
  for (const HullView& view : views) {
    const std::string size = std::to_string(view.camera.width) + "x" + std::to_string(view.camera.height);
    if (view.image.empty() || view.image.type() != CV_8UC3 || view.image.cols != view.camera.width ||
        view.image.rows != view.camera.height)
      return Status(StatusCode::kInvalidArgument, "the image of " + view.name + " is not an 8-bit colour image of " +
                                                      size + " (its camera's size); load the shot in colour");
    if (view.mask.empty() || view.mask.type() != CV_8UC1 || view.mask.cols != view.camera.width ||
        view.mask.rows != view.camera.height)
      return Status(StatusCode::kInvalidArgument,
                    "the mask of " + view.name + " is not a one-channel 8-bit image of " + size + " (its shot's size)");
    StatusOr<HullCamera> camera = HullCamera::Make(view.camera, view.cam_from_world);
    if (!camera.ok()) return Status(camera.status().code(), view.name + ": " + camera.status().message());
    out.push_back(*camera);
  }
  return out;
}

}  // namespace viewsphere
