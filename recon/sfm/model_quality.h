// Whether a model can be trusted: statistics that a low reprojection error
// does not show (issue 11: a phone video's model at 0.76 px was 20° off).
// Short tracks and small triangulation angles mean the structure is barely
// constrained (poses drift along the ambiguity); a self-calibrated focal that
// moved far from its EXIF prior means focal and depth traded off. The engine
// reports the intrinsics it ended with and how far they moved from the prior.
#pragma once

#include <string>
#include <vector>

#include "capture/intrinsics.h"
#include "capture/status.h"
#include "recon/sfm/colmap_model.h"

namespace viewsphere {

// The camera the engine started with and the one it has now.
struct IntrinsicsReport {
  CameraIntrinsics prior;    // from calibration / the user / EXIF / the guess
  CameraIntrinsics current;  // after the adjustments so far
  bool fixed = false;        // given (calibration, --camera-params): never refined
  bool refined = false;      // self-calibrated in at least one global adjustment
  // (current - prior) / prior of the mean focal; 0 while not refined.
  double focal_change = 0.0;
  // One line: "SIMPLE_RADIAL f 1523.1 px (exif prior 1380.0 px, +10.4 %), k -0.012, principal point fixed".
  std::string Describe() const;
};
IntrinsicsReport MakeIntrinsicsReport(const CameraIntrinsics& prior, const CameraIntrinsics& current, bool fixed,
                                      bool refined);

struct ModelQualityOptions {
  // Points whose largest triangulation angle is below this count as weak (degrees).
  double small_angle_deg = 2.0;
  // Suspicious when the median triangulation angle of the points is below this (degrees) ...
  double min_median_angle_deg = 3.0;
  // ... or more than this fraction of the points are weak ...
  double max_small_angle_fraction = 0.5;
  // ... or the mean track length (observations per point) is below this:
  // nearly every point seen by two shots only (a synthetic ring at 30° steps: 2.2) ...
  double min_mean_track_length = 2.1;
  // ... or a self-calibrated focal moved more than this fraction from an EXIF prior
  // (EXIF focals are a few per cent off; a guessed prior may be far off and is not judged).
  double max_exif_focal_change = 0.25;
  Status Check() const;
};

struct ModelQuality {
  int num_images = 0;
  int num_points = 0;
  double mean_track_length = 0.0;
  // Per point the largest angle between two of its rays; median over the points (degrees).
  double median_tri_angle_deg = 0.0;
  double small_angle_deg = 2.0;       // ModelQualityOptions::small_angle_deg
  double small_angle_fraction = 0.0;  // points below it
  double rms_reprojection_px = 0.0;
  IntrinsicsReport intrinsics;
  bool suspicious = false;
  // Plain words, one per failed check, naming the value, the bound and what to do.
  std::vector<std::string> warnings;
  // "quality: 412 points, track 4.1 views, triangulation angle median 12.3° (3 % < 2°), rms 0.61 px: ok"
  std::string Describe() const;
};

// The statistics of `model` (every registered image and point).
ModelQuality AssessModel(const SparseModel& model, const IntrinsicsReport& intrinsics,
                         const ModelQualityOptions& options = ModelQualityOptions());

}  // namespace viewsphere
