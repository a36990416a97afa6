// `viewsphere dense SESSION`: SESSION/model (+ object.json, masks) ->
// SESSION/dense/fused.ply, a coloured point cloud with normals in model
// coordinates, plus a COLMAP dense workspace in SESSION/dense:
//
//   images/NAME                               undistorted images at the working resolution
//   sparse/{cameras,images,points3D}.bin      the model with PINHOLE cameras for those images
//   stereo/depth_maps/NAME.geometric.bin      depth maps (COLMAP array format, recon/dense/depth_map_io.h)
//   stereo/normal_maps/NAME.geometric.bin     normal maps
//   stereo/patch-match.cfg, stereo/fusion.cfg the source views used, the views to fuse
//
// so `colmap stereo_fusion --workspace_path SESSION/dense --input_type geometric`
// can fuse our maps too. Backends: when the colmap on PATH was built with
// CUDA, its image_undistorter + patch_match_stereo + stereo_fusion run;
// otherwise (the usual case here) our CPU PatchMatch (recon/dense/patch_match.h)
// restricted to the object's box and masks. See docs/dense.md.
#pragma once

#include <functional>
#include <string>

#include "capture/status.h"
#include "recon/sfm/colmap_runner.h"
#include "recon/dense/fusion.h"
#include "recon/dense/patch_match.h"
#include "recon/dense/view_selection.h"
#include "recon/sfm/session_model.h"

namespace viewsphere {

enum class DenseBackend {
  kAuto,    // COLMAP's CUDA patch_match_stereo when available, else kCpu
  kCpu,     // our PatchMatch
  kColmap,  // COLMAP only (kUnavailable without CUDA)
};
const char* DenseBackendName(DenseBackend backend);

struct DenseOptions {
  // Working resolution: images are downscaled so their longer side is at most this (pixels).
  int max_image_size = 480;
  // Worker threads (views run in parallel); 0 = std::thread::hardware_concurrency().
  int threads = 0;
  DenseBackend backend = DenseBackend::kAuto;
  // The object's box is grown by this fraction of its size per side for the
  // ROI, the depth range and the point filter.
  double box_margin = 0.05;
  // Points less than this fraction of the box height above the support plane
  // (object.json support_z, when known) are dropped: the table, not the object.
  double support_margin = 0.01;
  // Use SESSION/masks/<name>.png where present (255 = object), dilated by this many working pixels.
  bool use_masks = true;
  int mask_dilation_px = 2;
  // Also write the unfiltered maps as NAME.photometric.bin.
  bool write_photometric = false;
  ViewSelectionOptions view_selection;
  PatchMatchOptions patch_match;
  FusionOptions fusion;
  // colmap executable and log folder for the COLMAP backend and the CUDA probe.
  ColmapRunnerOptions colmap;
  Status Check() const;
};

struct DenseSummary {
  std::string backend;         // "cpu" or "colmap-cuda"
  std::string workspace_dir;   // SESSION/dense
  std::string fused_path;      // SESSION/dense/fused.ply
  int num_views = 0;           // model images
  int num_views_with_depth = 0;
  int width = 0, height = 0;   // working resolution of the first view
  size_t num_points = 0;       // fused points
  double load_s = 0.0, patch_match_s = 0.0, filter_s = 0.0, fusion_s = 0.0, write_s = 0.0, total_s = 0.0;
};

// Whether `colmap -h` reports a CUDA build ("... with CUDA"); false when colmap is missing.
bool ColmapHasCuda(const ColmapRunnerOptions& options);

// One model image prepared for the CPU backend: read, downscaled to
// max_image_size, undistorted to pinhole, ROI from the object box and mask,
// depth range from the box (else from the image's sparse points).
// kCorrupt naming an unreadable image or mask; kFailedPrecondition when no
// depth range can be found (no object.json and no sparse points).
StatusOr<DenseView> PrepareDenseView(const SessionModel& session, image_id_t image_id, const DenseOptions& options);

// Runs the dense step on a session (see the file comment). Progress: one line
// per view and per phase. Outcomes: LoadSessionModel's (no model, < 2 images,
// missing image, image names leading outside the session), kUnsupported for
// a camera model the CPU backend cannot undistort (CheckSessionCameras),
// kFailedPrecondition when no view has neighbours or nothing is fused,
// kUnavailable for kColmap without CUDA, kCancelled when colmap was stopped
// by SIGINT/SIGTERM, kIoError writing.
StatusOr<DenseSummary> RunDenseReconstruction(const std::string& session_dir, const DenseOptions& options,
                                              const std::function<void(const std::string&)>& progress = {});

}  // namespace viewsphere
