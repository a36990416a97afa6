// A session's reconstruction as the steps after capture see it (dense,
// cleanup, mesh, measure, export):
//
//   SESSION/model/{cameras,images,points3D}.bin   COLMAP model of the accepted shots
//   SESSION/model/object.json                     the object volume (recon/sfm/object_volume.h)
//   SESSION/shots/NNNN.jpg                        the shots (capture/session_store.h)
//   SESSION/masks/<image name>.png                optional object masks (255 = object)
//
// Model image names are the shot file names ("0001.jpg") for live capture and
// the input file names for replays; ResolveSessionImage finds the file either way.
#pragma once

#include <map>
#include <optional>
#include <string>

#include "capture/status.h"
#include "recon/sfm/colmap_model.h"
#include "recon/sfm/object_volume.h"

namespace viewsphere {

struct SessionModel {
  std::string session_dir;
  std::string model_dir;  // SESSION/model
  SparseModel model;
  // Image file of every model image (absolute or relative to the working directory).
  std::map<image_id_t, std::string> image_paths;
  // Object mask of a model image, where SESSION/masks/<name>.png exists.
  std::map<image_id_t, std::string> mask_paths;
  // SESSION/model/object.json, when present and valid.
  std::optional<ObjectVolume> volume;
};

// The file of model image `name` in session `session_dir`: SESSION/shots/<name>,
// else the manifest's shot whose source_name is `name`, else SESSION/images/<name>.
// kNotFound names the image and the session.
StatusOr<std::string> ResolveSessionImage(const std::string& session_dir, const std::string& name);

// What a step needs of a session's model.
struct SessionModelNeeds {
  int min_images = 2;
  // Check every camera up front against the models the steps after capture
  // can project and undistort (CameraIntrinsics': SIMPLE_PINHOLE, PINHOLE,
  // SIMPLE_RADIAL, RADIAL, OPENCV) and against CameraIntrinsics::Check().
  // Off for steps that pass the cameras on untouched (COLMAP export, COLMAP's
  // own dense backend).
  bool supported_cameras = true;
  // The step, for messages ("dense (CPU backend)", "measure"); empty = the steps in general.
  std::string step;
};

// Loads SESSION/model and resolves every image. kNotFound when there is no
// model (says to run replay/capture/demo first), kCorrupt for a damaged
// model (image names leading outside the session included) or object.json,
// kFailedPrecondition for fewer than `min_images` registered images, and
// CheckSessionCameras' outcomes when `supported_cameras`.
StatusOr<SessionModel> LoadSessionModel(const std::string& session_dir, const SessionModelNeeds& needs);
// The same with supported cameras required (measure, mesh).
StatusOr<SessionModel> LoadSessionModel(const std::string& session_dir, int min_images = 2);

// kUnsupported naming the model's cameras file, the camera and its model
// when a camera uses a model `step` cannot use (says to undistort with
// `colmap image_undistorter`); kCorrupt when its parameters fail
// CameraIntrinsics::Check() (non-positive focal, principal point outside).
Status CheckSessionCameras(const SessionModel& session, const std::string& step = "");

}  // namespace viewsphere
