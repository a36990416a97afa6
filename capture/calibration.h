// Camera calibration from views of a planar board (chessboard or ChArUco),
// for `viewsphere calibrate`. Detection and fitting are OpenCV's
// (findChessboardCornersSB; the aruco module's ChArUco interpolation;
// calibrateCamera / calibrateCameraCharuco); results are COLMAP intrinsics.
//
// Board specs:
//   chessboard:COLSxROWS:SIZE_MM                      inner corners, square size
//   charuco:COLSxROWS:SQUARE_MM:MARKER_MM[:DICT]      squares, square and marker
//                                                     size, dictionary (DICT_5X5_100)
#pragma once

#include <chrono>
#include <functional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "capture/frame_source.h"
#include "capture/intrinsics.h"
#include "capture/status.h"

namespace viewsphere {

struct BoardSpec {
  enum class Type { kChessboard, kCharuco };
  Type type = Type::kChessboard;
  int cols = 0;              // chessboard: inner corners across; charuco: squares across
  int rows = 0;              // chessboard: inner corners down; charuco: squares down
  double square_mm = 0.0;    // side of one square
  double marker_mm = 0.0;    // charuco: side of one marker (< square_mm)
  std::string dictionary = "DICT_5X5_100";  // charuco: OpenCV predefined dictionary name

  // Canonical spec text, e.g. "chessboard:9x6:25" (parses back to this board).
  std::string ToString() const;
  // Corners of a complete detection.
  int NumCorners() const;
  Status Check() const;
};

// Parses a board spec (see the top of this file); kInvalidArgument says what
// is wrong and shows the expected form.
StatusOr<BoardSpec> ParseBoardSpec(const std::string& spec);

// A printable image of the board at `pixels_per_mm`, with `margin_px` of white
// around it: the board's outer top-left corner is at pixel (margin_px,
// margin_px) and board coordinates (mm) run right (x) and down (y).
cv::Mat DrawBoard(const BoardSpec& board, double pixels_per_mm, int margin_px);

struct BoardDetection {
  std::vector<cv::Point2f> image_points;   // OpenCV pixel convention
  std::vector<cv::Point3f> object_points;  // board coordinates in mm, z = 0
  std::vector<int> ids;                    // corner ids (chessboard: row-major index)
  bool empty() const { return image_points.empty(); }
};

// Finds the board in a gray or BGR 8-bit image; an empty detection when it is
// not there (or, for a chessboard, not completely visible).
BoardDetection DetectBoard(const BoardSpec& board, const cv::Mat& image);

struct CalibrationOptions {
  // Model to fit: "OPENCV" (fx,fy,cx,cy,k1,k2,p1,p2) or "PINHOLE" (fx,fy,cx,cy).
  std::string model = "OPENCV";
  // Fewer views with a detected board than this is an error.
  int min_views = 6;
  // Corners a (partial, ChArUco) detection needs to count as a view.
  int min_corners = 8;
  // A view whose corners moved less than this (mean, pixels) from the last
  // kept view is skipped: a live camera repeats the same view many times.
  double min_view_motion_px = 10.0;

  Status Check() const;
};

// What happened to one image fed to the calibrator.
struct ViewReport {
  int index = 0;      // 1-based count of images fed
  int corners = 0;    // corners detected; 0 = no board
  bool kept = false;  // the view counts for the calibration
  std::string message;  // "view 7: 54 corners", "view 8: no board"
};
using ViewCallback = std::function<void(const ViewReport&)>;

// Collects board views one image at a time, then fits the intrinsics.
class BoardCalibrator {
 public:
  BoardCalibrator(BoardSpec board, CalibrationOptions options);

  // Detects the board in `image` and keeps the view when it is usable.
  // kInvalidArgument when the image size differs from the first image's.
  StatusOr<ViewReport> AddView(const cv::Mat& image);
  // Views kept so far.
  int num_views() const { return static_cast<int>(views_.size()); }
  // Images fed so far.
  int num_images() const { return num_images_; }
  // Fits the model to the kept views (Calibration::camera_uri left empty).
  // kFailedPrecondition when there are fewer than `min_views` views.
  StatusOr<Calibration> Calibrate() const;

 private:
  BoardSpec board_;
  CalibrationOptions options_;
  cv::Size image_size_;
  int num_images_ = 0;
  std::vector<BoardDetection> views_;
};

// Calibrates from a list of images (progress per image through `on_view`).
StatusOr<Calibration> CalibrateFromImages(const std::vector<cv::Mat>& images, const BoardSpec& board,
                                          const CalibrationOptions& options, const ViewCallback& on_view = {});

struct CollectOptions {
  // Stop once this many views are kept.
  int max_views = 20;
  // Stop waiting for views after this long (a live camera never ends).
  std::chrono::milliseconds timeout{std::chrono::minutes(5)};
  // Longest wait for a single frame before it counts as a timeout.
  std::chrono::milliseconds frame_timeout{std::chrono::seconds(5)};

  Status Check() const;
};

// Feeds frames from a streaming `source` into `calibrator` until `max_views`
// views are kept, the stream ends or `timeout` passes. Per-file errors of a
// replay (kCorrupt, kIoError, kInvalidArgument) are reported and skipped; a
// device failure is returned. kTimeout when no frame came at all.
Status CollectBoardViews(FrameSource* source, const CollectOptions& options, BoardCalibrator* calibrator,
                         const ViewCallback& on_view = {});

}  // namespace viewsphere
