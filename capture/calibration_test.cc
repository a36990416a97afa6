#include "capture/calibration.h"

#include <cmath>
#include <deque>

#include <gtest/gtest.h>

#include "capture/calibration_test_util.h"

namespace viewsphere {
namespace {

using testing_util::BoardTestCamera;
using testing_util::RenderBoardViews;

BoardSpec Board(const std::string& spec) {
  StatusOr<BoardSpec> board = ParseBoardSpec(spec);
  EXPECT_TRUE(board.ok()) << board.status().ToString();
  return board.ok() ? *board : BoardSpec{};
}

TEST(BoardSpecTest, ParsesBothBoardTypes) {
  BoardSpec chess = Board("chessboard:9x6:25");
  EXPECT_EQ(chess.type, BoardSpec::Type::kChessboard);
  EXPECT_EQ(chess.cols, 9);
  EXPECT_EQ(chess.rows, 6);
  EXPECT_EQ(chess.square_mm, 25);
  EXPECT_EQ(chess.NumCorners(), 54);
  EXPECT_EQ(chess.ToString(), "chessboard:9x6:25");

  BoardSpec charuco = Board("charuco:8x6:30:22.5");
  EXPECT_EQ(charuco.type, BoardSpec::Type::kCharuco);
  EXPECT_EQ(charuco.marker_mm, 22.5);
  EXPECT_EQ(charuco.dictionary, "DICT_5X5_100");
  EXPECT_EQ(charuco.NumCorners(), 35);
  EXPECT_EQ(charuco.ToString(), "charuco:8x6:30:22.5:DICT_5X5_100");
  EXPECT_EQ(Board("charuco:5x7:40:30:DICT_4X4_50").dictionary, "DICT_4X4_50");
  EXPECT_EQ(Board(charuco.ToString()).ToString(), charuco.ToString());
}

TEST(BoardSpecTest, RejectsMalformedSpecsWithTheExpectedForm) {
  for (const char* spec : {"chessboard:9x6", "chessboard:9x:25", "chessboard:9x6:-1", "chessboard:2x6:25",
                           "chessboard:7x7:25", "checkerboard:9x6:25", "charuco:8x6:30", "charuco:8x6:30:35",
                           "charuco:8x6:30:22:DICT_9X9_1", "charuco:20x20:30:22:DICT_4X4_50", ""}) {
    StatusOr<BoardSpec> board = ParseBoardSpec(spec);
    EXPECT_FALSE(board.ok()) << spec;
    EXPECT_EQ(board.status().code(), StatusCode::kInvalidArgument) << spec;
    EXPECT_NE(board.status().message().find(std::string("'") + spec + "'"), std::string::npos)
        << board.status().message();
  }
  EXPECT_NE(ParseBoardSpec("charuco:8x6:30:22:DICT_9X9_1").status().message().find("DICT_5X5_100"),
            std::string::npos);
  EXPECT_NE(ParseBoardSpec("circles:4x11:20").status().message().find("chessboard:COLSxROWS:SIZE_MM"),
            std::string::npos);
}

TEST(DetectBoardTest, FindsEveryCornerOfAFlatBoardImage) {
  for (const char* spec : {"chessboard:9x6:25", "charuco:8x6:30:22"}) {
    const BoardSpec board = Board(spec);
    const cv::Mat image = DrawBoard(board, 3.0, 40);
    BoardDetection detection = DetectBoard(board, image);
    ASSERT_EQ(static_cast<int>(detection.image_points.size()), board.NumCorners()) << spec;
    ASSERT_EQ(detection.object_points.size(), detection.image_points.size());
    // Image and board coordinates are one scale apart: the metric layout is right.
    const double scale = cv::norm(detection.image_points[1] - detection.image_points[0]) /
                         cv::norm(detection.object_points[1] - detection.object_points[0]);
    EXPECT_NEAR(scale, 3.0, 0.05) << spec;
    EXPECT_TRUE(DetectBoard(board, cv::Mat(480, 640, CV_8UC1, cv::Scalar(128))).empty());
  }
}

struct Recovered {
  Calibration calibration;
  std::vector<ViewReport> reports;
};

Recovered CalibrateRendered(const std::string& spec, const std::string& model, int views, uint64_t seed) {
  const BoardSpec board = Board(spec);
  const std::vector<cv::Mat> images = RenderBoardViews(board, BoardTestCamera(), views, seed);
  EXPECT_EQ(static_cast<int>(images.size()), views);
  CalibrationOptions options;
  options.model = model;
  Recovered out;
  StatusOr<Calibration> calibration =
      CalibrateFromImages(images, board, options, [&](const ViewReport& r) { out.reports.push_back(r); });
  EXPECT_TRUE(calibration.ok()) << calibration.status().ToString();
  if (calibration.ok()) out.calibration = *calibration;
  return out;
}

void ExpectNearTruth(const Calibration& c) {
  const CameraIntrinsics truth = BoardTestCamera();
  const CameraIntrinsics& k = c.intrinsics;
  ASSERT_TRUE(k.Check().ok());
  EXPECT_EQ(k.width, 1280);
  EXPECT_EQ(k.height, 720);
  EXPECT_EQ(k.source, "calibration");
  EXPECT_LT(std::abs(k.fx() - truth.fx()) / truth.fx(), 0.005) << "fx " << k.fx();
  EXPECT_LT(std::abs(k.fy() - truth.fy()) / truth.fy(), 0.005) << "fy " << k.fy();
  EXPECT_NEAR(k.cx(), truth.cx(), 3.0);
  EXPECT_NEAR(k.cy(), truth.cy(), 3.0);
  EXPECT_GT(c.rms_reprojection_px, 0.0);
  EXPECT_LT(c.rms_reprojection_px, 0.5);
}

TEST(CalibrationTest, ChessboardRecoversKnownIntrinsics) {
  Recovered r = CalibrateRendered("chessboard:9x6:25", "PINHOLE", 12, 7);
  ExpectNearTruth(r.calibration);
  EXPECT_EQ(r.calibration.intrinsics.model, "PINHOLE");
  EXPECT_EQ(r.calibration.num_views, 12);
  EXPECT_EQ(r.calibration.board, "chessboard:9x6:25");
  ASSERT_EQ(r.reports.size(), 12u);
  EXPECT_EQ(r.reports[6].message, "view 7: 54 corners");
  for (const ViewReport& report : r.reports) EXPECT_TRUE(report.kept) << report.message;
}

TEST(CalibrationTest, CharucoRecoversKnownIntrinsicsWithOpencvModel) {
  Recovered r = CalibrateRendered("charuco:8x6:30:22", "OPENCV", 12, 11);
  ExpectNearTruth(r.calibration);
  const CameraIntrinsics& k = r.calibration.intrinsics;
  ASSERT_EQ(k.model, "OPENCV");
  // The rendering has no distortion.
  EXPECT_LT(std::abs(k.params[4]), 0.05) << "k1";
  EXPECT_LT(std::abs(k.params[6]), 0.005) << "p1";
  EXPECT_LT(std::abs(k.params[7]), 0.005) << "p2";
  for (const ViewReport& report : r.reports) EXPECT_GE(report.corners, 20) << report.message;
}

TEST(CalibrationTest, TooFewViewsIsAClearError) {
  const BoardSpec board = Board("chessboard:9x6:25");
  std::vector<cv::Mat> images = RenderBoardViews(board, BoardTestCamera(), 3, 3);
  images.push_back(cv::Mat(720, 1280, CV_8UC1, cv::Scalar(90)));  // no board in this one
  std::vector<ViewReport> reports;
  StatusOr<Calibration> c =
      CalibrateFromImages(images, board, CalibrationOptions{}, [&](const ViewReport& r) { reports.push_back(r); });
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(c.status().message().find("found in only 3 of 4 images, at least 6"), std::string::npos)
      << c.status().message();
  ASSERT_EQ(reports.size(), 4u);
  EXPECT_EQ(reports[3].message, "view 4: no board");
  EXPECT_FALSE(reports[3].kept);
}

TEST(CalibrationTest, RepeatedViewAndSizeChangeAreRejected) {
  const BoardSpec board = Board("chessboard:9x6:25");
  std::vector<cv::Mat> images = RenderBoardViews(board, BoardTestCamera(), 1, 5);
  BoardCalibrator calibrator(board, CalibrationOptions{});
  StatusOr<ViewReport> first = calibrator.AddView(images[0]);
  ASSERT_TRUE(first.ok());
  EXPECT_TRUE(first->kept);
  StatusOr<ViewReport> again = calibrator.AddView(images[0]);
  ASSERT_TRUE(again.ok());
  EXPECT_FALSE(again->kept);
  EXPECT_EQ(again->message, "view 2: 54 corners, board did not move: skipped");
  StatusOr<ViewReport> smaller = calibrator.AddView(cv::Mat(480, 640, CV_8UC1, cv::Scalar(0)));
  ASSERT_FALSE(smaller.ok());
  EXPECT_EQ(smaller.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(smaller.status().message().find("image is 640x480 but the first was 1280x720"), std::string::npos);
  EXPECT_EQ(calibrator.num_views(), 1);
  EXPECT_EQ(calibrator.num_images(), 3);
}

// A replay source over images in memory, with a per-file error in between.
class MemorySource : public FrameSource {
 public:
  explicit MemorySource(std::deque<StatusOr<cv::Mat>> items) : items_(std::move(items)) {}
  SourceInfo Info() const override { return {"memory:test", "memory", "", "", 0.0}; }

 protected:
  Status DoOpen() override { return Status::Ok(); }
  ConfigStatus DoConfigure(StreamConfig*, std::string*) override { return ConfigStatus::kValid; }
  Status DoStart() override { return Status::Ok(); }
  Status DoNext(Frame* frame, std::chrono::milliseconds) override {
    if (items_.empty()) return Status(StatusCode::kEndOfStream, "end");
    StatusOr<cv::Mat> item = std::move(items_.front());
    items_.pop_front();
    if (!item.ok()) return item.status();
    frame->image = *item;
    return Status::Ok();
  }
  Status DoStop() override { return Status::Ok(); }
  void DoClose() override {}

 private:
  std::deque<StatusOr<cv::Mat>> items_;
};

TEST(CollectBoardViewsTest, ReadsAStreamSkippingBadFilesUntilEnoughViews) {
  const BoardSpec board = Board("chessboard:9x6:25");
  std::vector<cv::Mat> images = RenderBoardViews(board, BoardTestCamera(), 8, 21);
  std::deque<StatusOr<cv::Mat>> items;
  for (size_t i = 0; i < images.size(); ++i) {
    items.push_back(images[i]);
    if (i == 2) items.push_back(Status(StatusCode::kCorrupt, "frame_0003.jpg is truncated"));
  }
  MemorySource source(std::move(items));
  ASSERT_TRUE(source.Open().ok());
  StreamConfig config;
  ASSERT_NE(source.Configure(&config), ConfigStatus::kInvalid);
  ASSERT_TRUE(source.Start().ok());
  BoardCalibrator calibrator(board, CalibrationOptions{});
  std::vector<ViewReport> reports;
  CollectOptions collect;
  collect.max_views = 7;
  ASSERT_TRUE(CollectBoardViews(&source, collect, &calibrator, [&](const ViewReport& r) { reports.push_back(r); }).ok());
  EXPECT_EQ(calibrator.num_views(), 7);  // stopped at max_views, one image left unread
  ASSERT_EQ(reports.size(), 8u);
  EXPECT_EQ(reports[3].message, "skipped: frame_0003.jpg is truncated");
  StatusOr<Calibration> c = calibrator.Calibrate();
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  EXPECT_EQ(c->num_views, 7);

  // A stream that ends before anything arrives is reported as such.
  MemorySource empty({});
  ASSERT_TRUE(empty.Open().ok());
  ASSERT_NE(empty.Configure(&config), ConfigStatus::kInvalid);
  ASSERT_TRUE(empty.Start().ok());
  BoardCalibrator unused(board, CalibrationOptions{});
  EXPECT_EQ(CollectBoardViews(&empty, collect, &unused).code(), StatusCode::kNotFound);
  // A source that is not streaming is a lifecycle error.
  MemorySource closed({});
  EXPECT_EQ(CollectBoardViews(&closed, collect, &unused).code(), StatusCode::kFailedPrecondition);
}

TEST(CalibrationOptionsTest, CheckRejectsBadValues) {
  CalibrationOptions options;
  EXPECT_TRUE(options.Check().ok());
  options.model = "SIMPLE_RADIAL";
  EXPECT_NE(options.Check().message().find("OPENCV or PINHOLE"), std::string::npos);
  options = CalibrationOptions{};
  options.min_views = 1;
  EXPECT_FALSE(options.Check().ok());
  CollectOptions collect;
  collect.max_views = 0;
  EXPECT_FALSE(collect.Check().ok());
}

}  // namespace
}  // namespace viewsphere
