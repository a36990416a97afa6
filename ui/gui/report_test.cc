// `viewsphere report` on a rendered session: the page lists what the session
// holds and every rejected or failed shot with its reason, the pictures show
// guidance's certainties and the cameras where the model has them, and bad
// sessions are refused naming the folder.
#include "ui/gui/report.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "capture/session_store.h"
#include "fixtures/synthetic_session.h"
#include "recon/sfm/colmap_model.h"
#include "tests/e2e_util.h"
#include "ui/gui/figures.h"

namespace viewsphere {
namespace {
namespace fs = std::filesystem;

using viewsphere_test::Describe;
using viewsphere_test::ReadText;
using viewsphere_test::RunResult;
using viewsphere_test::WithTimeout;

constexpr char kRejectReason[] = "facing away: the camera looks 120 degrees away from the object; turn toward it";
constexpr char kFailReason[] = "too far from earlier shots: step back toward shot 6 and shoot again";

class ReportTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new std::string((fs::temp_directory_path() / ("vs_report_" + std::to_string(::getpid()))).string());
    fs::remove_all(*root_);
    // 18 views 320x240 on two rings.
    const SyntheticSessionOptions options = SmallSessionOptions(320, 240, 300.0, 12, 6, 1500);
    StatusOr<SyntheticSession> made = MakeDefaultSyntheticSession(*root_ + "/session", options);
    ASSERT_TRUE(made.ok()) << made.status().ToString();
    // As the loop leaves a finished session: the shots registered, but two it turned down.
    StatusOr<std::unique_ptr<SessionStore>> store = SessionStore::Open(*root_ + "/session", SessionStoreOptions());
    ASSERT_TRUE(store.ok()) << store.status().ToString();
    for (int id = 1; id <= 18; ++id)
      if (id != 3 && id != 7) {
        ASSERT_TRUE((*store)->UpdateShotStatus(id, ShotStatus::kRegistered, "").ok());
      }
    ASSERT_TRUE((*store)->UpdateShotStatus(3, ShotStatus::kRejected, kRejectReason).ok());
    ASSERT_TRUE((*store)->UpdateShotStatus(7, ShotStatus::kFailed, kFailReason).ok());
    ASSERT_TRUE((*store)->Close().ok());
  }
  static void TearDownTestSuite() {
    fs::remove_all(*root_);
    delete root_;
  }
  static std::string Copy(const std::string& name) {
    const std::string dir = *root_ + "/" + name;
    fs::remove_all(dir);
    fs::copy(*root_ + "/session", dir, fs::copy_options::recursive);
    return dir;
  }
  static Eigen::Vector3d PixelAt(const cv::Mat& image, const Eigen::Vector2d& uv) {
    const int col = static_cast<int>(std::floor(uv.x())), row = static_cast<int>(std::floor(uv.y()));
    if (col < 0 || row < 0 || col >= image.cols || row >= image.rows) return Eigen::Vector3d::Constant(-1e3);
    const cv::Vec3b bgr = image.at<cv::Vec3b>(row, col);
    return Eigen::Vector3d(bgr[2], bgr[1], bgr[0]);
  }
  static std::string* root_;
};
std::string* ReportTest::root_ = nullptr;

TEST_F(ReportTest, ThePageListsTheShotsTheirReasonsAndThePictures) {
  const std::string dir = Copy("cli");
  const RunResult r = viewsphere_test::RunViewsphere({"report", dir}, WithTimeout(240));
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  EXPECT_NE(r.out.find("report: " + dir + "/report.html"), std::string::npos) << Describe(r);
  EXPECT_NE(r.out.find("18 shots (16 registered, 1 rejected, 1 failed), 6 pictures"), std::string::npos)
      << Describe(r);
  EXPECT_NE(r.err.find("report: drew report/cameras_top.png"), std::string::npos) << Describe(r);
  const std::string html = ReadText(dir + "/report.html");
  EXPECT_NE(html.find("<b>18</b> shots: 16 registered, 1 rejected, 1 failed"), std::string::npos);
  EXPECT_NE(html.find(kRejectReason), std::string::npos);
  EXPECT_NE(html.find(kFailReason), std::string::npos);
  EXPECT_NE(html.find("Shots rejected or failed (2)"), std::string::npos);
  EXPECT_NE(html.find("reachable faces covered"), std::string::npos);
  EXPECT_NE(html.find("Not measured yet"), std::string::npos);
  // Every picture the page shows exists and decodes at the asked size.
  for (const char* file : {"coverage_front.png", "coverage_back.png", "cameras_side.png", "cameras_top.png",
                           "model_front.png", "model_back.png"}) {
    EXPECT_NE(html.find(std::string("report/") + file), std::string::npos) << file;
    const cv::Mat image = cv::imread(dir + "/report/" + file);
    ASSERT_FALSE(image.empty()) << file;
    EXPECT_EQ(image.cols, 800) << file;
    EXPECT_EQ(image.rows, 600) << file;
    // Something is drawn: at least 1 % of the pixels differ from the white background.
    cv::Mat grey;
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
    EXPECT_GT(cv::countNonZero(grey < 250), 0.01 * image.total()) << file;
  }
  // Thumbnails of the two turned-down shots, and of no other.
  for (int id : {3, 7}) {
    const cv::Mat thumbnail = cv::imread(dir + "/report/shots/" + std::to_string(id) + ".jpg");
    ASSERT_FALSE(thumbnail.empty()) << id;
    EXPECT_EQ(std::max(thumbnail.cols, thumbnail.rows), 240);
  }
  EXPECT_EQ(std::distance(fs::directory_iterator(dir + "/report/shots"), fs::directory_iterator()), 2);
}

TEST_F(ReportTest, PicturesShowGuidancesCertaintiesAndTheModelsCameras) {
  const std::string dir = Copy("pixels");
  StatusOr<std::unique_ptr<GlContext>> gl = CreateHeadlessGlContext();
  ASSERT_TRUE(gl.ok()) << gl.status().ToString();
  StatusOr<ReportResult> report = WriteSessionReport(dir, ReportOptions(), gl->get());
  ASSERT_TRUE(report.ok()) << report.status().ToString();
  ASSERT_TRUE(report->has_coverage);
  ASSERT_EQ(report->coverage.faces.size(), 20u);
  EXPECT_EQ(report->model_surface, "sparse model");
  auto figure = [&](const std::string& file) -> const ReportFigure* {
    for (const ReportFigure& f : report->figures)
      if (f.file == file) return &f;
    ADD_FAILURE() << "no figure " << file;
    return nullptr;
  };

  // Each face turned toward the viewer has the colour of its certainty.
  const Icosahedron icosahedron;
  int faces_checked = 0;
  std::set<int> distinct_colors;
  for (const char* file : {"report/coverage_front.png", "report/coverage_back.png"}) {
    const ReportFigure* f = figure(file);
    ASSERT_NE(f, nullptr);
    const cv::Mat image = cv::imread(dir + "/" + file);
    ASSERT_FALSE(image.empty());
    for (const FaceCertainty& c : report->coverage.faces) {
      const IcosahedronFace& face = icosahedron.face(c.face);
      const Eigen::Vector3d centroid =
          (icosahedron.vertices()[face.vertices[0]] + icosahedron.vertices()[face.vertices[1]] +
           icosahedron.vertices()[face.vertices[2]]) / 3.0;
      if (face.normal.dot((f->view.eye - centroid).normalized()) < 0.4) continue;
      const Eigen::Vector3f expected = c.reachable ? CertaintyColor(c.certainty) : UnreachableColor();
      const Eigen::Vector3d pixel = PixelAt(image, *f->view.Project(centroid));
      EXPECT_LT((pixel - 255.0 * expected.cast<double>()).norm(), 4.0) << file << " face " << c.face;
      distinct_colors.insert(static_cast<int>(pixel.x()) * 65536 + static_cast<int>(pixel.y()) * 256 +
                             static_cast<int>(pixel.z()));
      ++faces_checked;
    }
  }
  EXPECT_GE(faces_checked, 8);
  EXPECT_GE(distinct_colors.size(), 3u);  // the session's faces differ in certainty

  // From above, every camera's centre carries its frustum's colour.
  StatusOr<SparseModel> model = ReadSparseModel(dir + "/model");
  ASSERT_TRUE(model.ok());
  const ReportFigure* top = figure("report/cameras_top.png");
  ASSERT_NE(top, nullptr);
  const cv::Mat image = cv::imread(dir + "/report/cameras_top.png");
  const Eigen::Vector3d frustum = 255.0 * FigureCamera().color.cast<double>();
  int found = 0;
  for (const auto& [id, shot] : model->images) {
    const std::optional<Eigen::Vector2d> uv = top->view.Project(CameraCenter(shot.cam_from_world));
    ASSERT_TRUE(uv.has_value());
    bool hit = false;
    for (int dy = -2; dy <= 2 && !hit; ++dy)
      for (int dx = -2; dx <= 2 && !hit; ++dx)
        hit = (PixelAt(image, *uv + Eigen::Vector2d(dx, dy)) - frustum).norm() < 60.0;
    found += hit ? 1 : 0;
  }
  EXPECT_EQ(found, static_cast<int>(model->images.size()));
  // And nowhere near the middle of the ring, where the object stands.
  const Eigen::Vector2d middle = *top->view.Project(top->view.target);
  EXPECT_GT((PixelAt(image, middle) - frustum).norm(), 60.0);
}

TEST_F(ReportTest, AfterMeasureThePageGivesTheSizeAndItsScale) {
  const std::string dir = Copy("measured");
  const RunResult measure = viewsphere_test::RunViewsphere({"measure", dir}, WithTimeout(240));
  ASSERT_EQ(measure.exit_code, 0) << Describe(measure);
  const nlohmann::json j = nlohmann::json::parse(ReadText(dir + "/measure.json"));
  const RunResult r = viewsphere_test::RunViewsphere({"report", dir}, WithTimeout(240));
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  const std::string html = ReadText(dir + "/report.html");
  char height[32];
  std::snprintf(height, sizeof(height), "<td>%.1f", j["dimensions_mm"]["height"].get<double>());
  EXPECT_NE(html.find(height), std::string::npos) << height;
  EXPECT_NE(html.find("Scale from <b>" + j["scale_source"].get<std::string>() + "</b>"), std::string::npos);
  EXPECT_EQ(html.find("Not measured yet"), std::string::npos);
}

TEST_F(ReportTest, ASessionWithoutAModelStillShowsItsShots) {
  const std::string dir = Copy("no_model");
  fs::remove_all(dir + "/model");
  const RunResult r = viewsphere_test::RunViewsphere({"report", dir}, WithTimeout(120));
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  EXPECT_NE(r.out.find("0 pictures, model drawn from nothing (no model yet)"), std::string::npos) << Describe(r);
  const std::string html = ReadText(dir + "/report.html");
  EXPECT_NE(html.find("no model: "), std::string::npos);
  EXPECT_NE(html.find(kFailReason), std::string::npos);
}

TEST_F(ReportTest, NotASessionIsRefusedNamingTheFolder) {
  const std::string dir = *root_ + "/not_a_session";
  fs::create_directories(dir);
  const RunResult r = viewsphere_test::RunViewsphere({"report", dir}, WithTimeout(60));
  EXPECT_NE(r.exit_code, 0) << Describe(r);
  EXPECT_NE(r.err.find(dir), std::string::npos) << Describe(r);
  EXPECT_FALSE(fs::exists(dir + "/report.html"));
  EXPECT_FALSE(fs::exists(dir + "/report"));
  const RunResult bad = viewsphere_test::RunViewsphere({"report", Copy("bad_size"), "--width", "10"}, WithTimeout(60));
  EXPECT_EQ(bad.exit_code, 2) << Describe(bad);
  EXPECT_NE(bad.err.find("64 to 4096"), std::string::npos) << Describe(bad);
}

}  // namespace
}  // namespace viewsphere
