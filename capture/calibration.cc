#include "capture/calibration.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

#include <opencv2/aruco/charuco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

namespace viewsphere {

namespace {

constexpr const char* kBoardForms =
    "chessboard:COLSxROWS:SIZE_MM (inner corners, e.g. chessboard:9x6:25) or "
    "charuco:COLSxROWS:SQUARE_MM:MARKER_MM[:DICT] (squares, e.g. charuco:8x6:30:22:DICT_5X5_100)";

struct DictionaryName {
  const char* name;
  cv::aruco::PREDEFINED_DICTIONARY_NAME id;
  int size;  // markers in the dictionary
};

constexpr DictionaryName kDictionaries[] = {
    {"DICT_4X4_50", cv::aruco::DICT_4X4_50, 50},
    {"DICT_4X4_100", cv::aruco::DICT_4X4_100, 100},
    {"DICT_4X4_250", cv::aruco::DICT_4X4_250, 250},
    {"DICT_4X4_1000", cv::aruco::DICT_4X4_1000, 1000},
    {"DICT_5X5_50", cv::aruco::DICT_5X5_50, 50},
    {"DICT_5X5_100", cv::aruco::DICT_5X5_100, 100},
    {"DICT_5X5_250", cv::aruco::DICT_5X5_250, 250},
    {"DICT_5X5_1000", cv::aruco::DICT_5X5_1000, 1000},
    {"DICT_6X6_50", cv::aruco::DICT_6X6_50, 50},
    {"DICT_6X6_100", cv::aruco::DICT_6X6_100, 100},
    {"DICT_6X6_250", cv::aruco::DICT_6X6_250, 250},
    {"DICT_6X6_1000", cv::aruco::DICT_6X6_1000, 1000},
    {"DICT_7X7_50", cv::aruco::DICT_7X7_50, 50},
    {"DICT_7X7_100", cv::aruco::DICT_7X7_100, 100},
    {"DICT_7X7_250", cv::aruco::DICT_7X7_250, 250},
    {"DICT_7X7_1000", cv::aruco::DICT_7X7_1000, 1000},
    {"DICT_ARUCO_ORIGINAL", cv::aruco::DICT_ARUCO_ORIGINAL, 1024},
    {"DICT_APRILTAG_16h5", cv::aruco::DICT_APRILTAG_16h5, 30},
    {"DICT_APRILTAG_25h9", cv::aruco::DICT_APRILTAG_25h9, 35},
    {"DICT_APRILTAG_36h10", cv::aruco::DICT_APRILTAG_36h10, 2320},
    {"DICT_APRILTAG_36h11", cv::aruco::DICT_APRILTAG_36h11, 587},
};

const DictionaryName* FindDictionary(const std::string& name) {
  for (const DictionaryName& d : kDictionaries)
    if (name == d.name) return &d;
  return nullptr;
}

std::vector<std::string> Split(const std::string& s, char sep) {
  std::vector<std::string> parts;
  size_t start = 0;
  while (true) {
    size_t pos = s.find(sep, start);
    parts.push_back(s.substr(start, pos == std::string::npos ? std::string::npos : pos - start));
    if (pos == std::string::npos) return parts;
    start = pos + 1;
  }
}

bool ParsePositiveInt(const std::string& s, int* out) {
  if (s.empty() || s.size() > 6) return false;
  for (char c : s)
    if (c < '0' || c > '9') return false;
  *out = std::stoi(s);
  return *out > 0;
}

bool ParsePositiveDouble(const std::string& s, double* out) {
  if (s.empty()) return false;
  char* end = nullptr;
  *out = std::strtod(s.c_str(), &end);
  return end == s.c_str() + s.size() && std::isfinite(*out) && *out > 0;
}

std::string FormatNumber(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%g", v);
  return buffer;
}

cv::Ptr<cv::aruco::CharucoBoard> MakeCharucoBoard(const BoardSpec& board) {
  const DictionaryName* dict = FindDictionary(board.dictionary);
  VS_CHECK_MSG(dict, "unchecked board dictionary " + board.dictionary);
  return cv::aruco::CharucoBoard::create(board.cols, board.rows, static_cast<float>(board.square_mm),
                                         static_cast<float>(board.marker_mm),
                                         cv::aruco::getPredefinedDictionary(dict->id));
}

cv::Mat ToGray(const cv::Mat& image) {
  if (image.channels() == 1) return image;
  cv::Mat gray;
  cv::cvtColor(image, gray, image.channels() == 4 ? cv::COLOR_BGRA2GRAY : cv::COLOR_BGR2GRAY);
  return gray;
}

// Mean displacement of the corners the two detections share, or infinity
// when they share fewer than four.
double MeanMotion(const BoardDetection& a, const BoardDetection& b) {
  std::map<int, cv::Point2f> by_id;
  for (size_t i = 0; i < a.ids.size(); ++i) by_id[a.ids[i]] = a.image_points[i];
  double sum = 0.0;
  int shared = 0;
  for (size_t i = 0; i < b.ids.size(); ++i) {
    auto it = by_id.find(b.ids[i]);
    if (it == by_id.end()) continue;
    sum += cv::norm(it->second - b.image_points[i]);
    ++shared;
  }
  return shared < 4 ? INFINITY : sum / shared;
}

}  // namespace

std::string BoardSpec::ToString() const {
  std::string size = std::to_string(cols) + "x" + std::to_string(rows);
  if (type == Type::kChessboard) return "chessboard:" + size + ":" + FormatNumber(square_mm);
  return "charuco:" + size + ":" + FormatNumber(square_mm) + ":" + FormatNumber(marker_mm) + ":" + dictionary;
}

int BoardSpec::NumCorners() const {
  return type == Type::kChessboard ? cols * rows : (cols - 1) * (rows - 1);
}

Status BoardSpec::Check() const {
  const std::string name = ToString();
  if (!(square_mm > 0) || !std::isfinite(square_mm))
    return Status(StatusCode::kInvalidArgument, "board " + name + ": the square size must be a positive number of mm");
  if (type == Type::kChessboard) {
    if (cols < 3 || rows < 3)
      return Status(StatusCode::kInvalidArgument,
                    "board " + name + ": a chessboard needs at least 3x3 inner corners (count corners, not squares)");
    if (cols == rows)
      return Status(StatusCode::kInvalidArgument,
                    "board " + name + ": a square chessboard is ambiguous under rotation; use one with different "
                                      "corner counts across and down (e.g. 9x6)");
    return Status::Ok();
  }
  if (cols < 3 || rows < 3)
    return Status(StatusCode::kInvalidArgument, "board " + name + ": a ChArUco board needs at least 3x3 squares");
  if (!(marker_mm > 0) || marker_mm >= square_mm)
    return Status(StatusCode::kInvalidArgument,
                  "board " + name + ": the marker size must be positive and smaller than the square size");
  const DictionaryName* dict = FindDictionary(dictionary);
  if (!dict) {
    std::string known;
    for (const DictionaryName& d : kDictionaries) known += (known.empty() ? "" : ", ") + std::string(d.name);
    return Status(StatusCode::kInvalidArgument, "board " + name + ": unknown dictionary '" + dictionary +
                                                    "'; use one of " + known);
  }
  const int markers = cols * rows / 2;
  if (markers > dict->size)
    return Status(StatusCode::kInvalidArgument,
                  "board " + name + " needs " + std::to_string(markers) + " markers but " + dictionary + " has " +
                      std::to_string(dict->size) + "; use a larger dictionary");
  return Status::Ok();
}

StatusOr<BoardSpec> ParseBoardSpec(const std::string& spec) {
  const std::vector<std::string> parts = Split(spec, ':');
  auto bad = [&](const std::string& what) {
    return Status(StatusCode::kInvalidArgument, "--board '" + spec + "': " + what + "; expected " + kBoardForms);
  };
  BoardSpec board;
  if (parts[0] == "chessboard") {
    board.type = BoardSpec::Type::kChessboard;
    if (parts.size() != 3) return bad("a chessboard spec has 3 fields");
  } else if (parts[0] == "charuco") {
    board.type = BoardSpec::Type::kCharuco;
    if (parts.size() != 4 && parts.size() != 5) return bad("a charuco spec has 4 or 5 fields");
  } else {
    return bad("unknown board type '" + parts[0] + "'");
  }
  const std::vector<std::string> size = Split(parts[1], 'x');
  if (size.size() != 2 || !ParsePositiveInt(size[0], &board.cols) || !ParsePositiveInt(size[1], &board.rows))
    return bad("'" + parts[1] + "' is not COLSxROWS");
  if (!ParsePositiveDouble(parts[2], &board.square_mm))
    return bad("square size '" + parts[2] + "' is not a positive number of mm");
  if (board.type == BoardSpec::Type::kCharuco) {
    if (!ParsePositiveDouble(parts[3], &board.marker_mm))
      return bad("marker size '" + parts[3] + "' is not a positive number of mm");
    if (parts.size() == 5) board.dictionary = parts[4];
  }
  Status check = board.Check();
  if (!check.ok()) return Status(StatusCode::kInvalidArgument, "--board '" + spec + "': " + check.message());
  return board;
}

cv::Mat DrawBoard(const BoardSpec& board, double pixels_per_mm, int margin_px) {
  VS_CHECK(board.Check().ok());
  VS_CHECK(pixels_per_mm > 0 && margin_px >= 0);
  const int squares_x = board.type == BoardSpec::Type::kChessboard ? board.cols + 1 : board.cols;
  const int squares_y = board.type == BoardSpec::Type::kChessboard ? board.rows + 1 : board.rows;
  const int board_w = static_cast<int>(std::lround(squares_x * board.square_mm * pixels_per_mm));
  const int board_h = static_cast<int>(std::lround(squares_y * board.square_mm * pixels_per_mm));
  cv::Mat image(board_h + 2 * margin_px, board_w + 2 * margin_px, CV_8UC1, cv::Scalar(255));
  if (board.type == BoardSpec::Type::kCharuco) {
    MakeCharucoBoard(board)->draw(image.size(), image, margin_px, 1);
    return image;
  }
  const double square_px = board.square_mm * pixels_per_mm;
  for (int y = 0; y < squares_y; ++y) {
    for (int x = 0; x < squares_x; ++x) {
      if ((x + y) % 2 != 0) continue;
      cv::Point top_left(margin_px + static_cast<int>(std::lround(x * square_px)),
                         margin_px + static_cast<int>(std::lround(y * square_px)));
      cv::Point bottom_right(margin_px + static_cast<int>(std::lround((x + 1) * square_px)),
                             margin_px + static_cast<int>(std::lround((y + 1) * square_px)));
      cv::rectangle(image, cv::Rect(top_left, bottom_right), cv::Scalar(0), cv::FILLED);
    }
  }
  return image;
}

BoardDetection DetectBoard(const BoardSpec& board, const cv::Mat& image) {
  VS_CHECK(board.Check().ok());
  VS_CHECK(!image.empty() && image.depth() == CV_8U);
  const cv::Mat gray = ToGray(image);
  BoardDetection detection;
  if (board.type == BoardSpec::Type::kChessboard) {
    const cv::Size pattern(board.cols, board.rows);
    std::vector<cv::Point2f> corners;
    // The classic detector with its fast check costs milliseconds (a live
    // camera mostly shows no board); the sector-based one is slower (0.3 s
    // at 1280x720 here) but finds boards the classic one misses.
    if (cv::findChessboardCorners(gray, pattern, corners,
                                  cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_FAST_CHECK)) {
      // Refine within a window smaller than half a square.
      double spacing = INFINITY;
      for (int r = 0; r < board.rows; ++r)
        for (int c = 0; c + 1 < board.cols; ++c)
          spacing = std::min<double>(spacing, cv::norm(corners[r * board.cols + c + 1] - corners[r * board.cols + c]));
      const int half = std::clamp(static_cast<int>(spacing * 0.4), 2, 11);
      cv::cornerSubPix(gray, corners, cv::Size(half, half), cv::Size(-1, -1),
                       cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 40, 0.001));
    } else if (!cv::findChessboardCornersSB(gray, pattern, corners, cv::CALIB_CB_NORMALIZE_IMAGE)) {
      return detection;
    }
    detection.image_points = corners;
    for (int r = 0; r < board.rows; ++r) {
      for (int c = 0; c < board.cols; ++c) {
        // Inner corner (c, r) sits one square in from the board's outer corner.
        detection.object_points.emplace_back(static_cast<float>((c + 1) * board.square_mm),
                                             static_cast<float>((r + 1) * board.square_mm), 0.0f);
        detection.ids.push_back(r * board.cols + c);
      }
    }
    return detection;
  }
  cv::Ptr<cv::aruco::CharucoBoard> charuco = MakeCharucoBoard(board);
  std::vector<std::vector<cv::Point2f>> marker_corners, rejected;
  std::vector<int> marker_ids;
  cv::Ptr<cv::aruco::DetectorParameters> params = cv::aruco::DetectorParameters::create();
  cv::aruco::detectMarkers(gray, charuco->dictionary, marker_corners, marker_ids, params, rejected);
  if (marker_ids.empty()) return detection;
  cv::aruco::refineDetectedMarkers(gray, charuco, marker_corners, marker_ids, rejected);
  std::vector<cv::Point2f> corners;
  std::vector<int> ids;
  if (cv::aruco::interpolateCornersCharuco(marker_corners, marker_ids, gray, charuco, corners, ids) <= 0)
    return detection;
  detection.image_points = corners;
  detection.ids = ids;
  for (int id : ids) detection.object_points.push_back(charuco->chessboardCorners[id]);
  return detection;
}

Status CalibrationOptions::Check() const {
  if (model != "OPENCV" && model != "PINHOLE")
    return Status(StatusCode::kInvalidArgument, "--model '" + model + "': calibrate fits OPENCV or PINHOLE");
  if (min_views < 3)
    return Status(StatusCode::kInvalidArgument, "at least 3 board views are needed for a calibration (min_views)");
  if (min_corners < 6)
    return Status(StatusCode::kInvalidArgument, "a view needs at least 6 corners (min_corners)");
  if (!(min_view_motion_px >= 0))
    return Status(StatusCode::kInvalidArgument, "min_view_motion_px must be >= 0");
  return Status::Ok();
}

BoardCalibrator::BoardCalibrator(BoardSpec board, CalibrationOptions options)
    : board_(std::move(board)), options_(std::move(options)) {
  VS_CHECK(board_.Check().ok());
  VS_CHECK(options_.Check().ok());
}

StatusOr<ViewReport> BoardCalibrator::AddView(const cv::Mat& image) {
  ++num_images_;
  ViewReport report;
  report.index = num_images_;
  const std::string prefix = "view " + std::to_string(report.index) + ": ";
  if (image.empty() || image.depth() != CV_8U)
    return Status(StatusCode::kInvalidArgument, prefix + "not an 8-bit image");
  if (image_size_.empty()) {
    image_size_ = image.size();
  } else if (image.size() != image_size_) {
    return Status(StatusCode::kInvalidArgument,
                  prefix + "image is " + std::to_string(image.cols) + "x" + std::to_string(image.rows) +
                      " but the first was " + std::to_string(image_size_.width) + "x" +
                      std::to_string(image_size_.height) + "; calibrate one camera mode at a time");
  }
  BoardDetection detection = DetectBoard(board_, image);
  report.corners = static_cast<int>(detection.image_points.size());
  if (detection.empty()) {
    report.message = prefix + "no board";
  } else if (report.corners < options_.min_corners) {
    report.message = prefix + std::to_string(report.corners) + " corners (too few, need " +
                     std::to_string(options_.min_corners) + ")";
  } else if (!views_.empty() && MeanMotion(views_.back(), detection) < options_.min_view_motion_px) {
    report.message = prefix + std::to_string(report.corners) + " corners, board did not move: skipped";
  } else {
    report.kept = true;
    report.message = prefix + std::to_string(report.corners) + " corners";
    views_.push_back(std::move(detection));
  }
  return report;
}

StatusOr<Calibration> BoardCalibrator::Calibrate() const {
  if (num_views() < options_.min_views)
    return Status(StatusCode::kFailedPrecondition,
                  "the board " + board_.ToString() + " was found in only " + std::to_string(num_views()) + " of " +
                      std::to_string(num_images_) + " images, at least " + std::to_string(options_.min_views) +
                      " views are needed: show the whole board from more angles and distances, and check that "
                      "--board matches the printed board");
  int flags = 0;
  if (options_.model == "PINHOLE")
    flags |= cv::CALIB_ZERO_TANGENT_DIST | cv::CALIB_FIX_K1 | cv::CALIB_FIX_K2 | cv::CALIB_FIX_K3;
  else
    flags |= cv::CALIB_FIX_K3;  // COLMAP's OPENCV model has k1, k2, p1, p2 only
  cv::Mat camera_matrix = cv::Mat::eye(3, 3, CV_64F);
  cv::Mat dist = cv::Mat::zeros(5, 1, CV_64F);
  double rms = 0.0;
  try {
    if (board_.type == BoardSpec::Type::kCharuco) {
      std::vector<std::vector<cv::Point2f>> corners;
      std::vector<std::vector<int>> ids;
      for (const BoardDetection& v : views_) {
        corners.push_back(v.image_points);
        ids.push_back(v.ids);
      }
      rms = cv::aruco::calibrateCameraCharuco(corners, ids, MakeCharucoBoard(board_), image_size_, camera_matrix,
                                              dist, cv::noArray(), cv::noArray(), flags);
    } else {
      std::vector<std::vector<cv::Point2f>> image_points;
      std::vector<std::vector<cv::Point3f>> object_points;
      for (const BoardDetection& v : views_) {
        image_points.push_back(v.image_points);
        object_points.push_back(v.object_points);
      }
      std::vector<cv::Mat> rvecs, tvecs;
      rms = cv::calibrateCamera(object_points, image_points, image_size_, camera_matrix, dist, rvecs, tvecs, flags);
    }
  } catch (const cv::Exception& e) {
    return Status(StatusCode::kInternal, "calibration of " + std::to_string(num_views()) +
                                             " board views failed in OpenCV: " + e.what() +
                                             "; try views with more tilt and board positions");
  }
  Calibration calibration;
  CameraIntrinsics& k = calibration.intrinsics;
  k.model = options_.model;
  k.width = image_size_.width;
  k.height = image_size_.height;
  k.source = "calibration";
  // OpenCV puts the centre of the top-left pixel at (0, 0), COLMAP at (0.5, 0.5).
  k.params = {camera_matrix.at<double>(0, 0), camera_matrix.at<double>(1, 1), camera_matrix.at<double>(0, 2) + 0.5,
              camera_matrix.at<double>(1, 2) + 0.5};
  if (options_.model == "OPENCV")
    for (int i = 0; i < 4; ++i) k.params.push_back(dist.at<double>(i));
  calibration.rms_reprojection_px = rms;
  calibration.num_views = num_views();
  calibration.board = board_.ToString();
  Status check = k.Check();
  if (!check.ok())
    return Status(StatusCode::kInternal, "calibration diverged (" + check.message() +
                                             "); take views that cover more of the image, with more tilt");
  return calibration;
}

StatusOr<Calibration> CalibrateFromImages(const std::vector<cv::Mat>& images, const BoardSpec& board,
                                          const CalibrationOptions& options, const ViewCallback& on_view) {
  VS_RETURN_IF_ERROR(board.Check());
  VS_RETURN_IF_ERROR(options.Check());
  BoardCalibrator calibrator(board, options);
  for (const cv::Mat& image : images) {
    StatusOr<ViewReport> report = calibrator.AddView(image);
    if (!report.ok()) return report.status();
    if (on_view) on_view(*report);
  }
  return calibrator.Calibrate();
}

Status CollectOptions::Check() const {
  if (max_views < 1) return Status(StatusCode::kInvalidArgument, "--views must be at least 1");
  if (timeout.count() <= 0 || frame_timeout.count() <= 0)
    return Status(StatusCode::kInvalidArgument, "calibration timeouts must be positive");
  return Status::Ok();
}

Status CollectBoardViews(FrameSource* source, const CollectOptions& options, BoardCalibrator* calibrator,
                         const ViewCallback& on_view) {
  VS_RETURN_IF_ERROR(options.Check());
  VS_CHECK(source && calibrator);
  if (source->state() != SourceState::kStreaming)
    return Status(StatusCode::kFailedPrecondition, "CollectBoardViews needs a started source, it is " +
                                                       std::string(SourceStateName(source->state())));
  const auto deadline = std::chrono::steady_clock::now() + options.timeout;
  int frames = 0;
  bool ended = false;
  while (calibrator->num_views() < options.max_views) {
    const auto now = std::chrono::steady_clock::now();
    if (now >= deadline) break;
    const auto wait = std::min<std::chrono::milliseconds>(
        options.frame_timeout, std::chrono::duration_cast<std::chrono::milliseconds>(deadline - now) +
                                   std::chrono::milliseconds(1));
    Frame frame;
    Status status = source->Next(&frame, wait);
    if (status.code() == StatusCode::kEndOfStream) {
      ended = true;
      break;
    }
    if (status.code() == StatusCode::kTimeout) continue;
    if (status.code() == StatusCode::kCorrupt || status.code() == StatusCode::kIoError ||
        status.code() == StatusCode::kInvalidArgument) {
      // One bad file of a replay: say so and go on with the next.
      ViewReport report;
      report.index = calibrator->num_images() + 1;
      report.message = "skipped: " + status.message();
      if (on_view) on_view(report);
      continue;
    }
    if (!status.ok()) return status;
    ++frames;
    StatusOr<ViewReport> report = calibrator->AddView(frame.image);
    if (!report.ok()) {
      ViewReport failed;
      failed.index = calibrator->num_images();
      failed.message = report.status().message();
      if (on_view) on_view(failed);
      continue;
    }
    if (on_view) on_view(*report);
  }
  if (frames == 0 && ended)
    return Status(StatusCode::kNotFound, source->Info().uri + " ended without delivering a usable image");
  if (frames == 0)
    return Status(StatusCode::kTimeout, "no frame arrived from " + source->Info().uri + " within " +
                                            std::to_string(options.timeout.count() / 1000) +
                                            " s; check the camera is streaming");
  return Status::Ok();
}

}  // namespace viewsphere
