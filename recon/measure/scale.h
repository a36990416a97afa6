// Metric scale of a session's model (metres per model unit) from three kinds
// of evidence, each with a relative uncertainty, and their combination:
//
//   exif       seed 002 eq. 1 per shot (FocalLength, focal-plane resolution
//              or sensor width, SubjectDistance), median over the shots, MAD spread;
//   marker     ArUco markers of known side length seen in the shots,
//              their corners triangulated with the model's cameras;
//   reference  a distance the user measured between two model points or two
//              camera centres.
//
// Seed 002 eq. 1:
//   Real(mm) x Magnification x Resolution(px)/SensorSize(mm) x ImageToCenter(unit)/Focal(px) = Virtual(unit)
// with Magnification = f / (d - f) (thin lens, f = FocalLength, d = SubjectDistance),
// Resolution/SensorSize = pixels per mm on the sensor, ImageToCenter = the
// subject's depth in the model along the shot's optical axis, and Focal(px) the
// model camera's focal length. Metres per unit = Real / (1000 Virtual).
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "capture/exif.h"
#include "capture/status.h"
#include "recon/sfm/colmap_model.h"
#include "recon/sfm/session_model.h"

namespace viewsphere {

// One estimate of the model's scale.
struct ScaleEstimate {
  std::string source;            // "exif", "marker", "reference", or "a+b" when combined
  double m_per_unit = 0.0;       // metres per model unit
  double relative_sigma = 0.0;   // 1-sigma uncertainty relative to m_per_unit
  int num_samples = 0;           // shots (exif), marker sightings (marker), 1 (reference)
  std::string detail;            // what it rests on, in words
};

// The inputs of eq. 1 for one shot.
struct ExifScaleInput {
  double focal_length_mm = 0.0;      // EXIF FocalLength (for the magnification)
  double sensor_px_per_mm = 0.0;     // Resolution / SensorSize, pixels per mm, for the image as the model sees it
  double subject_distance_m = 0.0;   // EXIF SubjectDistance
  double model_focal_px = 0.0;       // the model camera's focal length, pixels
  double subject_depth_units = 0.0;  // ImageToCenter: the subject's depth in the model, model units
};
// Eq. 1 solved for metres per model unit; nullopt when an input is not
// positive or the subject is not beyond the focal length.
std::optional<double> ExifScaleMetresPerUnit(const ExifScaleInput& input);

// Pixels per mm on the sensor for an image of image_width x image_height, from
// FocalPlaneXResolution (rescaled when PixelXDimension says the image was
// resized), else the built-in sensor-width table for Make/Model (whose width
// is the sensor's long side, as COLMAP takes it). nullopt when neither is known.
std::optional<double> SensorPixelsPerMm(const ExifInfo& exif, int image_width, int image_height = 0);

struct ExifScaleOptions {
  // What the SubjectDistance is measured to, in the model.
  enum class Subject {
    kAuto,            // the object centre when object.json exists, else kCentralPoints
    kObjectCenter,    // depth of the object volume's centre along the optical axis
    kCentralPoints,   // median depth of the shot's 3D points near the image centre (autofocus target)
  };
  Subject subject = Subject::kAuto;
  // kCentralPoints: points within this fraction of the image size around the centre.
  double central_fraction = 0.4;
  // kCentralPoints: fewest points in the central region for a shot to count.
  int min_central_points = 5;
  // Shots further than this many robust sigmas (1.4826 MAD) from the median are dropped.
  double outlier_sigmas = 3.0;
  // Uncertainty floor: EXIF focus distances are coarse (a few focus steps,
  // rounded to cm); seed 002 measured 13 % mean error. Added in quadrature.
  double systematic_relative_sigma = 0.05;
  Status Check() const;
};

// Per-shot values behind the EXIF estimate, for reports.
struct ExifShotScale {
  std::string image_name;
  ExifScaleInput input;
  double m_per_unit = 0.0;
  bool inlier = true;
};

// Eq. 1 over every shot of the model that carries FocalLength, a sensor size
// and SubjectDistance. kNotFound (saying which tags are missing and how to
// give a scale otherwise) when no shot carries them.
StatusOr<ScaleEstimate> EstimateScaleFromExif(const SessionModel& session, const ExifScaleOptions& options,
                                              std::vector<ExifShotScale>* shots = nullptr);

struct MarkerScaleOptions {
  // Side length of the printed markers (black outer square), millimetres; all markers the same size.
  double marker_side_mm = 0.0;
  // OpenCV predefined dictionary name, e.g. "DICT_4X4_50", "DICT_5X5_100", "DICT_6X6_250", "DICT_ARUCO_ORIGINAL".
  std::string dictionary = "DICT_4X4_50";
  // A marker counts when seen in at least this many model images.
  int min_views = 2;
  // Refine the detector's corners by intersecting lines fitted to the four
  // outer edges (removes the inward bias of corner refinement: +0.5 % scale
  // on 45 px markers without it).
  bool refine_edges = true;
  // Observations reprojecting further than this from the triangulated corner are dropped, pixels.
  double max_reprojection_px = 3.0;
  // Uncertainty floor (printing scale, corner localisation bias), relative.
  double systematic_relative_sigma = 0.002;
  // One line per image searched; may be empty.
  std::function<void(const std::string&)> on_progress;
  Status Check() const;
};

// One marker found and triangulated.
struct MarkerSighting {
  int marker_id = 0;
  int num_views = 0;
  std::vector<Eigen::Vector3d> corners;  // model coordinates, OpenCV's corner order
  double mean_side_units = 0.0;
  double side_spread = 0.0;              // standard deviation of the four sides / mean
  double rms_reprojection_px = 0.0;
};

// Detects the markers in every model image, triangulates each corner from the
// images that see it, and compares the mean side with marker_side_mm.
// kNotFound when no marker is seen in min_views images.
StatusOr<ScaleEstimate> EstimateScaleFromMarkers(const SessionModel& session, const MarkerScaleOptions& options,
                                                 std::vector<MarkerSighting>* sightings = nullptr);

// A model point: "X,Y,Z" (model coordinates) or the name of a model image
// (its camera centre). kInvalidArgument / kNotFound name the problem.
StatusOr<Eigen::Vector3d> ResolveModelPoint(const SparseModel& model, const std::string& spec);

struct ReferenceLength {
  std::string point_a;           // ResolveModelPoint spec
  std::string point_b;
  double distance_mm = 0.0;      // the true distance between them
  double sigma_mm = 1.0;         // how well it is known (1-sigma)
  Status Check() const;
};
StatusOr<ScaleEstimate> EstimateScaleFromReference(const SparseModel& model, const ReferenceLength& reference);

// Inverse-variance weighted mean of the estimates' log scales. The source
// names the inputs ("marker+exif"); an empty input gives kNotFound.
StatusOr<ScaleEstimate> CombineScaleEstimates(const std::vector<ScaleEstimate>& estimates);

}  // namespace viewsphere
