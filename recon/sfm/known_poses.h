// Shots with known cameras: a turntable with a calibrated camera, a fixed
// rig, poses from another tool. The poses come as a COLMAP model folder
// (cameras.txt/images.txt or .bin; points3D optional), matched to the
// replayed files by image NAME; the SfM engine then places each such shot at
// its pose with its intrinsics, held fixed (IncrementalSfmOptions::known_poses),
// and only triangulates and adjusts the points.
//
// A session replayed with known poses keeps a copy of them in SESSION/poses/
// (cameras.txt, images.txt, an empty points3D.txt and poses.json with the
// unit and where they came from), so that `resume` needs nothing outside the
// session and `measure` can take its scale from them.
#pragma once

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "capture/geometry.h"
#include "capture/intrinsics.h"
#include "capture/status.h"
#include "recon/sfm/colmap_model.h"

namespace viewsphere {

// One shot's known camera.
struct KnownPose {
  Rigid3d cam_from_world;
  CameraIntrinsics intrinsics;  // model, width, height, params (source "known-pose")
};

// Known cameras by image name (the replayed file names), and where they came from.
struct KnownPoses {
  std::string source_dir;  // the model folder they were read from
  std::map<std::string, KnownPose> by_name;
  const KnownPose* Find(const std::string& name) const;
};

struct KnownPosesReadOptions {
  // Largest |norm - 1| of a stored quaternion (COLMAP writes unit
  // quaternions; a text model typed or converted by hand may round them).
  double max_quaternion_norm_error = 1e-6;
  Status Check() const;
};

// Reads the known cameras of the COLMAP model in `model_dir`. kNotFound for a
// missing folder, cameras or images file; kCorrupt (naming the file and
// image) for a quaternion that is not a rotation or an image whose camera is
// missing; kUnsupported naming the cameras file and camera for a camera model
// the engine cannot project (SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL,
// OPENCV are supported); kInvalidArgument for two images of one name or no image.
StatusOr<KnownPoses> ReadKnownPoses(const std::string& model_dir, const KnownPosesReadOptions& options = {});

// How the replayed files and the known poses matched.
struct KnownPosesMatch {
  int matched = 0;                        // files with a pose (all of them, or an error)
  std::vector<std::string> unused_names;  // images of the model not among the files (ignored)
};

// Checks every image file (matched by its file name) against the known
// poses: kNotFound naming the file and the poses folder for a file without a
// pose; kInvalidArgument naming both sizes for a file whose size differs from
// its camera's width x height; kCorrupt naming the file when its header does
// not read. Images of the model that are not among the files are counted.
StatusOr<KnownPosesMatch> MatchKnownPoses(const KnownPoses& poses, const std::vector<std::string>& image_paths);

// The known poses as a COLMAP model: one camera per distinct intrinsics,
// images named as the shots, no points.
SparseModel KnownPosesModel(const KnownPoses& poses);

// What SESSION/poses/poses.json records.
struct SessionPosesInfo {
  std::string dir;          // SESSION/poses
  std::string source_dir;   // the folder the poses were read from at replay
  std::string unit;         // "m", "mm" or "" (unknown: no metric scale)
  int num_images = 0;       // images in the poses model
  // Metres per model unit, when the unit is known.
  std::optional<double> MetresPerUnit() const;
};

// "m" and "mm" (and "" for none) are units; anything else is kInvalidArgument naming --poses-unit.
Status CheckPosesUnit(const std::string& unit);

// Writes SESSION/poses/ (cameras.txt, images.txt, empty points3D.txt,
// poses.json) durably.
Status WriteSessionPoses(const std::string& session_dir, const KnownPoses& poses, const std::string& unit);
// The poses of SESSION/poses/ (ReadKnownPoses), as written by WriteSessionPoses.
StatusOr<KnownPoses> ReadSessionPoses(const std::string& session_dir);
// SESSION/poses/poses.json: nullopt when the session has no known poses;
// kCorrupt naming the file when it does not parse.
StatusOr<std::optional<SessionPosesInfo>> ReadSessionPosesInfo(const std::string& session_dir);

// Known poses from a Middlebury multi-view *_par.txt ("name k11..k33 r11..r33
// t1 t2 t3", x_cam = R X + t): a PINHOLE camera per image from K (used as
// COLMAP's parameters, as the engine's tests use the Middlebury K), the
// image size read from the image next to the file. kNotFound / kCorrupt name
// the file or image; kUnsupported a K with skew.
StatusOr<KnownPoses> KnownPosesFromMiddlebury(const std::string& par_path);

}  // namespace viewsphere
