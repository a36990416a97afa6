// The segmentation on a rendered session of the plain (textureless) object,
// against the renderer's true masks: the automatic guess's IoU, strokes on one
// shot raising the IoU of the other shots (the colour model is shared), the
// session step's masks and report, and its bad inputs.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#include <Eigen/Geometry>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "capture/durable_file.h"
#include "fixtures/synthetic_session.h"
#include "recon/segment/auto_segment.h"
#include "recon/segment/co_segment.h"
#include "recon/segment/mask_iou.h"
#include "recon/segment/session.h"
#include "recon/segment/strokes.h"
#include "recon/segment/test_util.h"

namespace viewsphere {
namespace {
namespace fs = std::filesystem;

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

class SegmentTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new std::string((fs::temp_directory_path() / ("vs_segment_" + std::to_string(::getpid()))).string());
    fs::remove_all(*root_);
    fs::create_directories(*root_);
    // 18 views 320x240 on two rings of the plain object; the renderer's masks are the truth.
    const std::string dir = *root_ + "/session";
    StatusOr<segment_test::TruthMasks> truth =
        segment_test::MakePlainSession(dir, SmallSessionOptions(320, 240, 300.0, 12, 6, 1500));
    ASSERT_TRUE(truth.ok()) << truth.status().ToString();
    truth_ = new std::vector<cv::Mat>(truth->masks);
    StatusOr<SegmentInput> input = LoadSegmentInput(dir);
    ASSERT_TRUE(input.ok()) << input.status().ToString();
    ASSERT_EQ(input->views.size(), truth_->size());
    for (size_t v = 0; v < truth_->size(); ++v) ASSERT_EQ(input->views[v].name, truth->names[v]);
    input_ = new SegmentInput(std::move(*input));
  }
  static void TearDownTestSuite() {
    fs::remove_all(*root_);
    delete root_;
    delete truth_;
    delete input_;
  }
  static std::string Copy(const std::string& name) {
    const std::string dir = *root_ + "/" + name;
    fs::remove_all(dir);
    fs::copy(*root_ + "/session", dir, fs::copy_options::recursive);
    return dir;
  }
  static std::vector<cv::Mat> AutomaticMasks() {
    std::vector<cv::Mat> masks;
    for (const SegmentView& view : input_->views) {
      StatusOr<cv::Mat> mask = AutoSegment(view, input_->volume, AutoSegmentOptions());
      EXPECT_TRUE(mask.ok()) << mask.status().ToString();
      masks.push_back(mask.ok() ? *mask : cv::Mat::zeros(view.image.size(), CV_8UC1));
    }
    return masks;
  }
  // Mean and minimum IoU of `masks` against the truth, leaving out shot `skip`.
  static std::pair<double, double> Iou(const std::vector<cv::Mat>& masks, int skip = -1) {
    double sum = 0.0, min = 1.0;
    int count = 0;
    for (size_t v = 0; v < masks.size(); ++v) {
      if (static_cast<int>(v) == skip) continue;
      const double iou = MaskIou(masks[v], truth_->at(v));
      sum += iou;
      min = std::min(min, iou);
      ++count;
    }
    return {sum / count, min};
  }
  static std::string* root_;
  static std::vector<cv::Mat>* truth_;
  static SegmentInput* input_;
};
std::string* SegmentTest::root_ = nullptr;
std::vector<cv::Mat>* SegmentTest::truth_ = nullptr;
SegmentInput* SegmentTest::input_ = nullptr;

TEST_F(SegmentTest, AutomaticGuessFindsThePlainObject) {
  const std::vector<cv::Mat> masks = AutomaticMasks();
  const auto [mean, min] = Iou(masks);
  std::printf("automatic: mean IoU %.3f, min %.3f over %zu shots\n", mean, min, masks.size());
  // Measured 0.939 and 0.846 (2026-12, 320x240).
  EXPECT_GE(mean, 0.92);
  EXPECT_GE(min, 0.80);
  // Seeded: the same shot gives the same mask.
  StatusOr<cv::Mat> again = AutoSegment(input_->views[1], input_->volume, AutoSegmentOptions());
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(cv::countNonZero(*again != masks[1]), 0);
}

// What the capture loop leaves for a textureless object (docs/benchmarks.md,
// "Issue 14": `demo --object plain`): SfM finds points on the table and the
// clutter only, and the loop's box (sides from the radius of those points) is
// shifted off the object by 0.4 of its height, tilted 4°, holds much table and
// cuts the object's top off; the loop does not know the support height. The
// demo's measured box relative to the truth, in object heights H: centre
// 0.45 off the object's axis and 0.15 above the table, sides ±0.65, top at 0.8.
TEST_F(SegmentTest, TheLoopsLooseBoxOfATexturelessObject) {
  const std::string dir = *root_ + "/loose_box";
  StatusOr<segment_test::TruthMasks> truth =
      segment_test::MakePlainSession(dir, SmallSessionOptions(320, 240, 300.0, 12, 6, 4000));
  ASSERT_TRUE(truth.ok()) << truth.status().ToString();
  StatusOr<SegmentInput> input = LoadSegmentInput(dir);
  ASSERT_TRUE(input.ok()) << input.status().ToString();
  const ObjectVolume true_volume = input->volume;
  const double height = true_volume.box_max.z() - true_volume.box_min.z();
  ObjectVolume loose = true_volume;
  loose.source = "guidance (silhouettes: sides and top from the radius)";
  loose.model_from_object =
      true_volume.model_from_object * Eigen::AngleAxisd(4.0 * M_PI / 180.0, Eigen::Vector3d::UnitX()).toRotationMatrix();
  loose.center = true_volume.ToModel(Eigen::Vector3d(-0.15 * height, -0.42 * height, true_volume.support_z + 0.15 * height));
  loose.box_min = Eigen::Vector3d(-0.65, -0.65, -0.25) * height;
  loose.box_max = Eigen::Vector3d(0.65, 0.65, 0.65) * height;
  loose.support_z = std::numeric_limits<double>::quiet_NaN();
  // No point on the object: only the table's and the clutter's.
  auto on_object = [&](const Eigen::Vector3d& x) {
    return true_volume.Contains(x, 0.05) && true_volume.ToObject(x).z() > true_volume.support_z + 0.01 * height;
  };
  std::vector<Eigen::Vector3d> points;
  for (const auto& [id, point] : input->session.model.points3D)
    if (!on_object(point.xyz)) points.push_back(point.xyz);
  for (SegmentView& view : input->views)
    view.points.erase(std::remove_if(view.points.begin(), view.points.end(), on_object), view.points.end());
  const std::optional<Eigen::Vector4d> plane = FitSupportPlane(points, loose, AutoSegmentOptions().search_margin);
  ASSERT_TRUE(plane.has_value());
  // The table is the world's z = 0: the fitted plane is level and at the true support height.
  EXPECT_GT(plane->head<3>().dot(true_volume.model_from_object.col(2)), std::cos(1.0 * M_PI / 180.0));
  EXPECT_NEAR(SupportZFromPlane(true_volume, *plane), true_volume.support_z, 0.01 * height);

  // One round in the loose box, as the guess was made before: the table.
  std::vector<cv::Mat> one_round;
  for (const SegmentView& view : input->views) {
    StatusOr<cv::Mat> mask = AutoSegment(view, loose, AutoSegmentOptions(), nullptr, plane);
    ASSERT_TRUE(mask.ok()) << mask.status().ToString();
    one_round.push_back(*mask);
  }
  StatusOr<AutoSegmentResult> guess = AutoSegmentShots(input->views, loose, plane, AutoSegmentOptions());
  ASSERT_TRUE(guess.ok()) << guess.status().ToString();
  ASSERT_EQ(guess->masks.size(), truth->masks.size());
  double one_round_sum = 0.0, sum = 0.0, min = 1.0;
  for (size_t v = 0; v < truth->masks.size(); ++v) {
    one_round_sum += MaskIou(one_round[v], truth->masks[v]);
    const double iou = MaskIou(guess->masks[v], truth->masks[v]);
    sum += iou;
    min = std::min(min, iou);
  }
  const double count = static_cast<double>(truth->masks.size());
  std::printf("loose box, no object points: one round IoU %.3f; two rounds (carve %d voxels) mean %.3f min %.3f\n",
              one_round_sum / count, guess->carved_voxels, sum / count, min);
  EXPECT_TRUE(guess->box_from_masks);
  // The carved box holds the object's middle and is tighter than the loose box.
  EXPECT_TRUE(guess->volume.Contains(true_volume.center));
  EXPECT_LT((guess->volume.box_max - guess->volume.box_min).prod(), 0.5 * (loose.box_max - loose.box_min).prod());
  EXPECT_GE(sum / count, 0.90);
  EXPECT_GE(min, 0.75);
}

TEST_F(SegmentTest, StrokesOnOneShotRaiseTheOthers) {
  const std::vector<cv::Mat> automatic = AutomaticMasks();
  StatusOr<CoSegmentation> prepared = CoSegmentation::Prepare(input_->views, automatic, CoSegmentOptions());
  ASSERT_TRUE(prepared.ok()) << prepared.status().ToString();
  const int stroked = 0;
  const std::vector<Stroke> strokes =
      segment_test::StrokesFromMask(truth_->at(stroked), input_->views[stroked].name, 11);
  ASSERT_TRUE(CheckStrokes(strokes, ShotSizes(*input_), "strokes").ok());
  StatusOr<CoSegmentResult> result = prepared->Segment(strokes);
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  ASSERT_EQ(result->masks.size(), automatic.size());
  const auto [auto_mean, auto_min] = Iou(automatic, stroked);
  const auto [mean, min] = Iou(result->masks, stroked);
  const double stroked_iou = MaskIou(result->masks[stroked], truth_->at(stroked));
  std::printf("%zu strokes on shot %d: the other shots' IoU mean %.3f min %.3f (automatic %.3f, %.3f); the stroked "
              "shot %.3f; superpixels %.2f s, colour model %.2f s, cuts %.2f s\n",
              strokes.size(), stroked, mean, min, auto_mean, auto_min, stroked_iou, prepared->prepare_seconds(),
              result->model_seconds, result->cut_seconds);
  // Measured: mean 0.968, min 0.940 (automatic 0.939, 0.846); stroked shot 0.976.
  EXPECT_GE(mean, 0.95);
  EXPECT_GE(min, 0.90);
  EXPECT_GE(mean, auto_mean + 0.015);
  EXPECT_GE(stroked_iou, 0.95);
  // The colour model came from the strokes alone; only shot 0 has hard constraints.
  EXPECT_FALSE(result->object_from_prior);
  EXPECT_FALSE(result->background_from_prior);
  for (size_t v = 0; v < result->shots.size(); ++v) {
    const int hard = result->shots[v].stroked_object + result->shots[v].stroked_background;
    EXPECT_EQ(hard > 0, static_cast<int>(v) == stroked) << v;
  }
  EXPECT_GT(result->shots[stroked].stroked_object, 5);
  EXPECT_GT(result->shots[stroked].stroked_background, 5);
  // Seeded: the same strokes give the same masks.
  StatusOr<CoSegmentResult> again = prepared->Segment(strokes);
  ASSERT_TRUE(again.ok());
  for (size_t v = 0; v < again->masks.size(); ++v) EXPECT_EQ(cv::countNonZero(again->masks[v] != result->masks[v]), 0);

  // The model is global: the same strokes with their labels swapped turn the
  // other shots' masks around (the table and clutter become "object").
  std::vector<Stroke> swapped = strokes;
  for (Stroke& stroke : swapped)
    stroke.label = stroke.label == StrokeLabel::kObject ? StrokeLabel::kBackground : StrokeLabel::kObject;
  StatusOr<CoSegmentResult> wrong = prepared->Segment(swapped);
  ASSERT_TRUE(wrong.ok()) << wrong.status().ToString();
  const auto [wrong_mean, wrong_min] = Iou(wrong->masks, stroked);
  std::printf("swapped labels: the other shots' IoU mean %.3f (min %.3f)\n", wrong_mean, wrong_min);
  EXPECT_LT(wrong_mean, 0.5);
}

TEST_F(SegmentTest, WithoutStrokesTheGuessTeachesTheColourModel) {
  const std::vector<cv::Mat> automatic = AutomaticMasks();
  StatusOr<CoSegmentResult> result = CoSegment(input_->views, automatic, {}, CoSegmentOptions());
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  EXPECT_TRUE(result->object_from_prior);
  EXPECT_TRUE(result->background_from_prior);
  EXPECT_GT(result->object_superpixels, 100);
  EXPECT_GT(result->background_superpixels, 100);
  const auto [auto_mean, auto_min] = Iou(automatic);
  const auto [mean, min] = Iou(result->masks);
  std::printf("no strokes: IoU mean %.3f min %.3f (automatic %.3f, %.3f)\n", mean, min, auto_mean, auto_min);
  // Measured 0.955 (automatic 0.939): the shared model mends some of the guess.
  EXPECT_GE(mean, auto_mean - 0.01);
}

TEST(StrokesTest, ParseCheckAndRasterize) {
  StatusOr<std::vector<Stroke>> strokes = ParseStrokes(
      R"({"strokes":[{"image":"0001.jpg","label":"object","width_px":5,"points":[[10.5,20.5],[30.5,20.5]]},
                     {"image":"0001.jpg","label":"background","points":[[100,100]]}]})",
      "s.json");
  ASSERT_TRUE(strokes.ok()) << strokes.status().ToString();
  ASSERT_EQ(strokes->size(), 2u);
  EXPECT_EQ((*strokes)[0].label, StrokeLabel::kObject);
  EXPECT_EQ((*strokes)[1].label, StrokeLabel::kBackground);
  EXPECT_EQ((*strokes)[1].width_px, 9.0);  // the default pen
  // Round trip.
  StatusOr<std::vector<Stroke>> again = ParseStrokes(StrokesToJson(*strokes), "again.json");
  ASSERT_TRUE(again.ok());
  ASSERT_EQ(again->size(), 2u);
  EXPECT_EQ((*again)[0].points, (*strokes)[0].points);
  EXPECT_EQ((*again)[1].width_px, 9.0);

  const cv::Mat painted = RasterizeStrokes(*strokes, "0001.jpg", cv::Size(200, 150));
  EXPECT_EQ(painted.at<uint8_t>(20, 10), kStrokeObject);
  EXPECT_EQ(painted.at<uint8_t>(22, 30), kStrokeObject);
  EXPECT_EQ(painted.at<uint8_t>(26, 20), kStrokeNone);
  EXPECT_EQ(painted.at<uint8_t>(100, 99), kStrokeBackground);  // the dot of width 9 around (99.5, 99.5)
  EXPECT_EQ(painted.at<uint8_t>(100, 110), kStrokeNone);
  EXPECT_EQ(cv::countNonZero(RasterizeStrokes(*strokes, "0002.jpg", cv::Size(200, 150))), 0);

  const std::map<std::string, cv::Size> sizes = {{"0001.jpg", cv::Size(200, 150)}};
  EXPECT_TRUE(CheckStrokes(*strokes, sizes, "s.json").ok());
  std::vector<Stroke> outside = *strokes;
  outside[1].points.push_back(Eigen::Vector2d(200.0, 10.0));
  Status status = CheckStrokes(outside, sizes, "s.json");
  EXPECT_EQ(status.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("s.json: stroke 1 (background) on 0001.jpg has the point [200, 10] outside the "
                                  "image (200x150)"),
            std::string::npos)
      << status.ToString();
  std::vector<Stroke> unknown = *strokes;
  unknown[0].image = "0042.jpg";
  status = CheckStrokes(unknown, sizes, "s.json");
  EXPECT_EQ(status.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("s.json: stroke 0 (object) names the shot \"0042.jpg\", which is not a registered "
                                  "shot"),
            std::string::npos)
      << status.ToString();

  const std::pair<std::string, std::string> bad[] = {
      {"{\"strokes\": [", "s.json: is not valid JSON"},
      {"{\"lines\": []}", "s.json: has no \"strokes\" array"},
      {R"({"strokes":[{"image":"0001.jpg","label":"foreground","points":[[1,1]]}]})",
       "s.json: stroke 0 (0001.jpg) has the unknown label \"foreground\""},
      {R"({"strokes":[{"label":"object","points":[[1,1]]}]})", "s.json: stroke 0 has no \"image\""},
      {R"({"strokes":[{"image":"0001.jpg","label":"object","points":[]}]})",
       "s.json: stroke 0 (0001.jpg) has no \"points\""},
      {R"({"strokes":[{"image":"0001.jpg","label":"object","points":[[1]]}]})",
       "s.json: stroke 0 (0001.jpg) has a point that is not [x, y]"},
      {R"({"strokes":[{"image":"0001.jpg","label":"object","width_px":0,"points":[[1,1]]}]})",
       "s.json: stroke 0 (0001.jpg): \"width_px\" must be in (0, 1000]"},
  };
  for (const auto& [text, message] : bad) {
    StatusOr<std::vector<Stroke>> parsed = ParseStrokes(text, "s.json");
    ASSERT_FALSE(parsed.ok()) << text;
    EXPECT_EQ(parsed.status().code(), StatusCode::kInvalidArgument) << text;
    EXPECT_NE(parsed.status().message().find(message), std::string::npos) << parsed.status().ToString();
  }
  StatusOr<std::vector<Stroke>> missing = ReadStrokes("/nonexistent/strokes.json");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  EXPECT_NE(missing.status().message().find("/nonexistent/strokes.json"), std::string::npos);
}

TEST_F(SegmentTest, SessionWritesEveryMaskAndItsReport) {
  const std::string dir = Copy("written");
  const std::string strokes_path = *root_ + "/written_strokes.json";
  const std::vector<Stroke> strokes = segment_test::StrokesFromMask(truth_->at(0), input_->views[0].name, 11);
  ASSERT_TRUE(WriteFileDurably(strokes_path, StrokesToJson(strokes)).ok());
  SegmentSessionOptions options;
  options.strokes_path = strokes_path;
  std::vector<std::string> lines;
  StatusOr<SegmentSessionReport> report =
      SegmentSession(dir, options, [&lines](const std::string& line) { lines.push_back(line); });
  ASSERT_TRUE(report.ok()) << report.status().ToString();
  EXPECT_EQ(report->method, "co-segmentation");
  ASSERT_EQ(report->shots.size(), truth_->size());
  EXPECT_EQ(report->strokes, static_cast<int>(strokes.size()));
  EXPECT_EQ(report->stroked_shots, 1);
  // A line per shot for the guess, per shot for superpixels and cuts, one for the model.
  EXPECT_GE(lines.size(), 3 * truth_->size() + 1);
  std::vector<cv::Mat> written;
  for (size_t v = 0; v < truth_->size(); ++v) {
    written.push_back(cv::imread(dir + "/masks/" + input_->views[v].name + ".png", cv::IMREAD_UNCHANGED));
    ASSERT_FALSE(written.back().empty()) << v;
    ASSERT_EQ(written.back().type(), CV_8UC1);
    EXPECT_EQ(cv::countNonZero((written.back() != 0) & (written.back() != 255)), 0) << "masks are 0/255";
    EXPECT_NEAR(report->shots[v].object_fraction, ObjectFraction(written.back()), 1e-9);
  }
  EXPECT_GE(Iou(written, 0).first, 0.95);
  const nlohmann::json j = nlohmann::json::parse(ReadFile(dir + "/masks/segment.json"));
  EXPECT_EQ(j["method"], "co-segmentation");
  EXPECT_EQ(j["shots"].size(), truth_->size());
  EXPECT_EQ(j["shots"][0]["image"], input_->views[0].name);
  EXPECT_EQ(j["shots"][0]["strokes"], static_cast<int>(strokes.size()));
  EXPECT_EQ(j["shots"][1]["strokes"], 0);
  EXPECT_EQ(j["strokes"]["file"], strokes_path);
  EXPECT_EQ(j["strokes"]["count"], static_cast<int>(strokes.size()));
  EXPECT_GT(j["seconds"]["total"].get<double>(), 0.0);

  // Without strokes: the automatic guess, said so.
  StatusOr<SegmentSessionReport> automatic = SegmentSession(dir, SegmentSessionOptions());
  ASSERT_TRUE(automatic.ok()) << automatic.status().ToString();
  EXPECT_EQ(nlohmann::json::parse(ReadFile(dir + "/masks/segment.json"))["method"], "automatic");
}

TEST_F(SegmentTest, BadInputsAreNamedAndLeaveTheMasksAlone) {
  const std::string dir = Copy("bad");
  // Masks already there (the truth) must survive every refused run.
  fs::create_directories(dir + "/masks");
  for (size_t v = 0; v < truth_->size(); ++v)
    ASSERT_TRUE(cv::imwrite(dir + "/masks/" + input_->views[v].name + ".png", truth_->at(v)));
  const std::string before = ReadFile(dir + "/masks/" + input_->views[2].name + ".png");
  const std::string name = input_->views[2].name;
  auto run = [&](const std::string& strokes_text) {
    const std::string path = *root_ + "/bad_strokes.json";
    EXPECT_TRUE(WriteFileDurably(path, strokes_text).ok());
    SegmentSessionOptions options;
    options.strokes_path = path;
    StatusOr<SegmentSessionReport> report = SegmentSession(dir, options);
    EXPECT_EQ(ReadFile(dir + "/masks/" + name + ".png"), before);
    EXPECT_FALSE(fs::exists(dir + "/masks/segment.json"));
    return report.ok() ? Status::Ok() : report.status();
  };
  const std::string path = *root_ + "/bad_strokes.json";
  Status status = run(R"({"strokes":[{"image":"9999.jpg","label":"object","points":[[5,5]]}]})");
  EXPECT_EQ(status.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find(path + ": stroke 0 (object) names the shot \"9999.jpg\""), std::string::npos)
      << status.ToString();
  status = run(R"({"strokes":[{"image":")" + name + R"(","label":"object","points":[[5,5],[5,240]]}]})");
  EXPECT_EQ(status.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find(path + ": stroke 0 (object) on " + name + " has the point [5, 240] outside the image "
                                  "(320x240)"),
            std::string::npos)
      << status.ToString();
  status = run("{\"strokes\": [{\"image\": ");
  EXPECT_EQ(status.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find(path + ": is not valid JSON"), std::string::npos) << status.ToString();
  status = run(R"({"strokes":[{"image":")" + name + R"(","label":"table","points":[[5,5]]}]})");
  EXPECT_EQ(status.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("has the unknown label \"table\""), std::string::npos) << status.ToString();

  SegmentSessionOptions missing_file;
  missing_file.strokes_path = *root_ + "/no_such_strokes.json";
  StatusOr<SegmentSessionReport> report = SegmentSession(dir, missing_file);
  ASSERT_FALSE(report.ok());
  EXPECT_EQ(report.status().code(), StatusCode::kNotFound);
  EXPECT_NE(report.status().message().find(missing_file.strokes_path), std::string::npos);

  fs::remove(dir + "/model/object.json");
  report = SegmentSession(dir, SegmentSessionOptions());
  ASSERT_FALSE(report.ok());
  EXPECT_EQ(report.status().code(), StatusCode::kNotFound);
  EXPECT_NE(report.status().message().find(dir + "/model/object.json is missing"), std::string::npos)
      << report.status().ToString();
  EXPECT_EQ(ReadFile(dir + "/masks/" + name + ".png"), before);

  const std::string empty = *root_ + "/empty";
  fs::create_directories(empty);
  report = SegmentSession(empty, SegmentSessionOptions());
  ASSERT_FALSE(report.ok());
  EXPECT_EQ(report.status().code(), StatusCode::kNotFound) << report.status().ToString();
  EXPECT_FALSE(fs::exists(empty + "/masks"));

  SegmentSessionOptions bad_options;
  bad_options.co_segment.superpixel_size = 2;
  report = SegmentSession(dir, bad_options);
  ASSERT_FALSE(report.ok());
  EXPECT_EQ(report.status().code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace viewsphere
