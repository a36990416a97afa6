// `viewsphere measure`: the object's size in millimetres. The metric scale of
// the model comes from recon/measure/scale.h (EXIF eq. 1, ArUco markers, a
// reference length), combined by inverse variance; the object's dimensions
// from the best point set of the session, in the object frame of
// SESSION/model/object.json (z up from the support plane):
//
//   height  the high quantile of z above the support plane (support_z), or
//           the high minus the low quantile when the support is unknown;
//   width, depth  the sides of the smallest-area rectangle holding the
//           low..high quantiles of the points' xy in the object frame
//           (width the longer side), or the x/y extents (Footprint::kObjectAxes).
//
// Result: SESSION/measure.json (MeasureResultToJson). Without any scale source
// the dimensions are reported in model units and the result says how to give
// a scale; it is an error (kFailedPrecondition) only when the caller requires one.
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "capture/status.h"
#include "recon/sfm/object_volume.h"
#include "recon/measure/scale.h"
#include "recon/sfm/session_model.h"

namespace viewsphere {

struct MeasureOptions {
  // Scale sources. EXIF is tried whenever enabled; a missing tag is a note, not an error.
  bool use_exif = true;
  ExifScaleOptions exif;
  // Set (marker_side_mm > 0) to look for ArUco markers of that size.
  std::optional<MarkerScaleOptions> marker;
  // A distance the user knows between two model points or camera centres.
  std::optional<ReferenceLength> reference;
  // Known camera poses with a unit (replay --poses --poses-unit, SESSION/poses/):
  // the model is in that unit by construction, so they are the scale and the
  // other sources only checks of it; this is their relative uncertainty (a
  // calibrated rig or turntable: its calibration's, assumed 0.1 %).
  double poses_relative_sigma = 0.001;
  // Fail (kFailedPrecondition) when no scale source gives a scale.
  bool require_scale = false;

  // Two model points ("X,Y,Z" or image names) whose distance is reported.
  std::optional<std::pair<std::string, std::string>> points;

  // Dimensions: robust extents between these quantiles of the object points.
  double low_quantile = 0.01;
  double high_quantile = 0.99;
  enum class Footprint {
    kMinAreaRectangle,  // the smallest-area rectangle in the object frame's xy plane
    kObjectAxes,        // the extents along the object frame's x and y
  };
  Footprint footprint = Footprint::kMinAreaRectangle;
  // Points inside the object box grown by this fraction per side count as the object.
  double box_margin = 0.05;
  // Points less than this fraction of the box height above the support are the table, not the object.
  double support_clearance = 0.02;
  // At most this many points are used for the dimensions (an even subsample of larger clouds).
  int max_points = 200000;
  // Fewest object points to measure.
  int min_points = 20;

  // One line per step (scale sources, point set); may be empty.
  std::function<void(const std::string&)> on_progress;
  Status Check() const;
};

struct MeasureResult {
  std::string session_dir;
  // The combined scale, when any source gave one.
  std::optional<ScaleEstimate> scale;
  // Every source that gave an estimate, and why others did not.
  std::vector<ScaleEstimate> estimates;
  std::vector<std::string> notes;
  std::vector<ExifShotScale> exif_shots;
  std::vector<MarkerSighting> markers;

  // Object dimensions in model units: width, depth, height.
  Eigen::Vector3d dimensions_units = Eigen::Vector3d::Zero();
  // Footprint rectangle: angle of the width side from the object frame's x, degrees.
  double footprint_angle_deg = 0.0;
  // Which point set: "dense/cleaned.ply", "hull/hull.ply", "dense/fused.ply", "mesh/mesh.ply", "sparse".
  std::string points_source;
  int num_points = 0;
  // Where the object frame came from ("object.json (guidance)", "cameras").
  std::string volume_source;
  ObjectVolume volume;

  // --points: the distance in model units.
  std::optional<double> distance_units;
  std::pair<std::string, std::string> distance_points;

  // Dimensions in millimetres (nullopt without a scale).
  std::optional<Eigen::Vector3d> DimensionsMm() const;
};

// An object frame from the cameras alone, for models without object.json:
// centre = the point closest to all optical axes, z = the normal of the plane
// fitted to the camera centres, on the side the cameras' "up" points to; the box
// holds the model points within `radius_fraction` x the median camera distance
// of the centre (quantiles 1-99 %). kFailedPrecondition for fewer than 3 cameras
// or no points near the centre.
StatusOr<ObjectVolume> EstimateObjectVolumeFromCameras(const SparseModel& model, double radius_fraction = 0.5);

// Robust extents of object points given in the object frame (relative to the
// volume centre): width, depth, height as documented above.
struct Dimensions {
  Eigen::Vector3d size = Eigen::Vector3d::Zero();  // width, depth, height
  double footprint_angle_deg = 0.0;
};
Dimensions MeasureDimensions(const std::vector<Eigen::Vector3d>& points_object, double support_z,
                             const MeasureOptions& options);

// Scale sources, point set, dimensions and the --points distance for a session.
// kNotFound/kCorrupt for a missing or damaged model, kFailedPrecondition for a
// model with too few object points (or no scale when required).
StatusOr<MeasureResult> MeasureSession(const std::string& session_dir, const MeasureOptions& options);

// The measure.json document: {"scale_m_per_unit", "scale_source", "relative_uncertainty",
// "dimensions_mm": {"height", "width", "depth"}, ...}; scale fields are null without a scale.
nlohmann::json MeasureResultToJson(const MeasureResult& result);
// Writes SESSION/measure.json atomically.
Status WriteMeasureJson(const std::string& session_dir, const MeasureResult& result);

// The scale recorded in SESSION/measure.json: nullopt when the file is absent
// or has no scale; kCorrupt when it does not parse.
StatusOr<std::optional<ScaleEstimate>> ReadMeasuredScale(const std::string& session_dir);

}  // namespace viewsphere
