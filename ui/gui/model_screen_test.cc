// The model screen drawn headless and driven by mouse and keys as a person
// drives it, on a ground-truth synthetic session with a labelled dense cloud:
// the viewer (layers, orbit, zoom, level of detail while moving), the cleanup
// tools against the points they must remove, undo / redo, the GUI's edit list
// replayed by `viewsphere clean --edits`, the two-point measure against the
// true distance, and the steps with progress and Cancel. On a rendered
// session of the plain object: the shots view (the shot fitted, strokes by
// mouse on its pixels, scribbles.json), Segment with strokes through the
// real `viewsphere segment`, the masks' keep_masks edit as `clean` applies it,
// and Hull, Photo hull and Measure by their buttons (the mesh layer reloaded,
// a missing mask said, the object's height).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <random>
#include <regex>
#include <set>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <open3d/geometry/PointCloud.h>
#include <open3d/geometry/TriangleMesh.h>

#include "fixtures/synthetic_session.h"
#include "recon/cloud/ply.h"
#include "recon/cloud/test_util.h"
#include "recon/segment/mask_iou.h"
#include "recon/segment/strokes.h"
#include "recon/segment/test_util.h"
#include "recon/sfm/session_model.h"
#include "tests/e2e_util.h"
#include "ui/gui/model_app.h"
#include "ui/gui/model_screen.h"
#include "ui/gui/test_util.h"

namespace viewsphere {
namespace {
namespace fs = std::filesystem;
using testing_util::PointLabel;

GuiInput Hover(const Eigen::Vector2d& p) {
  GuiInput input;
  input.mouse_x = static_cast<float>(p.x());
  input.mouse_y = static_cast<float>(p.y());
  return input;
}

cv::Mat Draw(ModelScreen* screen, const GuiInput& input) {
  StatusOr<ModelScreen::Frame> frame = screen->Draw(input, 1280, 720);
  EXPECT_TRUE(frame.ok()) << frame.status().ToString();
  return frame.ok() ? frame->image : cv::Mat();
}

// The model screen of `dir` on `gui`, steps run by the built viewsphere, its
// first frame drawn; nullptr (the failure recorded) when it does not open.
std::unique_ptr<ModelScreen> OpenScreen(const std::string& dir, ModelScreenOptions options, HeadlessGui* gui) {
  options.viewsphere_binary = viewsphere_test::ViewsphereArgv({}).front();
  StatusOr<std::unique_ptr<ModelScreen>> screen = ModelScreen::Open(dir, options, gui->layer.get(), gui->renderer.get());
  EXPECT_TRUE(screen.ok()) << screen.status().ToString();
  if (!screen.ok()) return nullptr;
  Draw(screen->get(), Hover(Eigen::Vector2d(-1, -1)));
  return std::move(*screen);
}

class ModelScreenTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new std::string((fs::temp_directory_path() / ("vs_model_screen_" + std::to_string(::getpid()))).string());
    fs::remove_all(*root_);
    const SyntheticSessionOptions options = SmallSessionOptions(320, 240, 300.0, 12, 6, 1500);
    StatusOr<SyntheticSession> made = MakeDefaultSyntheticSession(*root_ + "/session", options);
    ASSERT_TRUE(made.ok()) << made.status().ToString();
    truth_ = new SyntheticSessionTruth(made->truth);
    testing_util::LabelledCloudOptions cloud_options;
    cloud_options.object_samples = 20000;
    cloud_options.scene_samples = 30000;
    labelled_ = new testing_util::LabelledCloud(
        testing_util::MakeLabelledCloud(*made->world, truth_->model_from_world, cloud_options));
    ASSERT_TRUE(WriteCloudPly(*root_ + "/session/dense/fused.ply", labelled_->cloud).ok());
    StatusOr<std::unique_ptr<HeadlessGui>> gui = MakeHeadlessGui();
    ASSERT_TRUE(gui.ok()) << gui.status().ToString();
    gui_ = gui->release();
  }
  static void TearDownTestSuite() {
    delete gui_;
    fs::remove_all(*root_);
    delete root_;
    delete truth_;
    delete labelled_;
  }
  void SetUp() override {
    dir_ = *root_ + "/" + ::testing::UnitTest::GetInstance()->current_test_info()->name();
    fs::remove_all(dir_);
    fs::copy(*root_ + "/session", dir_, fs::copy_options::recursive);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::unique_ptr<ModelScreen> Open(ModelScreenOptions options = {}) { return OpenScreen(dir_, options, gui_); }
  static void Keys(ModelScreen* screen, const std::string& keys) {
    GuiInput input = Hover(Eigen::Vector2d(-1, -1));
    input.keys = keys;
    Draw(screen, input);
  }
  static void Drag(ModelScreen* screen, const std::vector<Eigen::Vector2d>& path, int button = 0) {
    Draw(screen, Hover(path.front()));
    for (const Eigen::Vector2d& p : path) {
      GuiInput input = Hover(p);
      input.mouse_down[button] = true;
      Draw(screen, input);
    }
    Draw(screen, Hover(path.back()));
  }
  static void Click(ModelScreen* screen, const Eigen::Vector2d& p) { Drag(screen, {p}); }
  static void ClickButton(ModelScreen* screen, const std::string& label) {
    for (const auto& [name, box] : screen->layout().buttons)
      if (name == label) return Click(screen, box.center());
    ADD_FAILURE() << "no button " << label;
  }
  // Window pixels of a model point as the last frame drew it.
  static std::optional<Eigen::Vector2d> PixelOf(const ModelScreen& screen, const Eigen::Vector3d& x) {
    std::optional<Eigen::Vector2d> p = screen.layout().view.Project(x);
    if (p) *p += screen.layout().viewport.min();
    return p;
  }
  static std::set<size_t> Removed(const ModelScreen& screen) {
    std::set<size_t> all;
    for (size_t i = 0; i < labelled_->cloud.points_.size(); ++i) all.insert(i);
    for (size_t i : screen.editor()->KeptIndices()) all.erase(i);
    return all;
  }
  // The point of `label` farthest along image x (direction -1 or +1) among
  // those that no other point hides (none within 3 px drawn nearer by more
  // than 2 mm); the cloud's size when there is none.
  // Whether another point is drawn in front of point i (within 3 px of its
  // pixel, nearer by more than 2 mm).
  static bool Hidden(const ModelScreen& screen, size_t i) {
    const auto& points = labelled_->cloud.points_;
    const Rigid3d cam_from_model = screen.layout().view.CamFromWorld();
    const double slack = 0.002 * truth_->model_from_world.scale;
    const std::optional<Eigen::Vector2d> p = PixelOf(screen, points[i]);
    if (!p) return true;
    const double depth = (cam_from_model * points[i]).z();
    for (size_t j = 0; j < points.size(); ++j) {
      const std::optional<Eigen::Vector2d> q = PixelOf(screen, points[j]);
      if (q && (*q - *p).norm() <= 3.0 && (cam_from_model * points[j]).z() < depth - slack) return true;
    }
    return false;
  }
  // The point of `label` farthest along image x (direction -1 or +1) among
  // those nothing hides; the cloud's size when there is none.
  static size_t VisibleExtreme(const ModelScreen& screen, PointLabel label, double direction) {
    const auto& points = labelled_->cloud.points_;
    std::vector<std::pair<double, size_t>> order;
    for (size_t i = 0; i < points.size(); ++i) {
      if (labelled_->labels[i] != label) continue;
      const std::optional<Eigen::Vector2d> p = PixelOf(screen, points[i]);
      if (p && screen.layout().viewport.contains(*p)) order.emplace_back(-direction * p->x(), i);
    }
    std::sort(order.begin(), order.end());
    for (const auto& [key, i] : order)
      if (!Hidden(screen, i)) return i;
    return points.size();
  }
  // `viewsphere clean` of the session with the GUI's edit list: its point count.
  size_t CleanWithEdits(const std::string& edits) {
    const viewsphere_test::RunResult r =
        viewsphere_test::RunViewsphere({"clean", dir_, "--edits", edits}, viewsphere_test::WithTimeout(300));
    EXPECT_EQ(r.exit_code, 0) << viewsphere_test::Describe(r);
    StatusOr<open3d::geometry::PointCloud> cleaned = ReadCloudPly(dir_ + "/dense/cleaned.ply");
    EXPECT_TRUE(cleaned.ok()) << cleaned.status().ToString();
    return cleaned.ok() ? cleaned->points_.size() : 0;
  }

  static std::string* root_;
  static SyntheticSessionTruth* truth_;
  static testing_util::LabelledCloud* labelled_;
  static HeadlessGui* gui_;
  std::string dir_;
};
std::string* ModelScreenTest::root_ = nullptr;
SyntheticSessionTruth* ModelScreenTest::truth_ = nullptr;
testing_util::LabelledCloud* ModelScreenTest::labelled_ = nullptr;
HeadlessGui* ModelScreenTest::gui_ = nullptr;

// The loop's words have dashes and arrows: the screens' font must have them
// (setup installs fonts-dejavu-core; ImGui's own font would draw '?').
TEST_F(ModelScreenTest, TheScreensFontHasTheLoopsPunctuation) {
  ASSERT_TRUE(gui_->layer->has_screen_font()) << "install fonts-dejavu-core (scripts/packages.txt)";
  ASSERT_TRUE(gui_->layer->BeginFrame(640, 480, GuiInput()).ok());
  for (const ImWchar c : {ImWchar(0x2014), ImWchar(0x2192), ImWchar(0x2265), ImWchar(0x00B0), ImWchar(0x00D7)})
    EXPECT_NE(ImGui::GetFont()->FindGlyphNoFallback(c), nullptr) << "U+" << std::hex << c;
  ASSERT_TRUE(gui_->layer->EndFrameToImage().ok());
}

TEST_F(ModelScreenTest, TheViewerShowsTheLayersOrbitsZoomsAndThinsThePointsOnlyWhileMoving) {
  ModelScreenOptions options;
  options.moving_points = 5000;
  std::unique_ptr<ModelScreen> screen = Open(options);
  ASSERT_TRUE(screen);
  const size_t n = labelled_->cloud.points_.size();
  EXPECT_EQ(screen->layer(), ModelLayer::kCleaned);
  EXPECT_EQ(screen->points_drawn(), n);
  // Every object point's pixel is drawn (not the background), seen from the default view.
  const cv::Mat image = Draw(screen.get(), Hover(Eigen::Vector2d(-1, -1)));
  int on_cloud = 0, tried = 0;
  for (size_t i = 0; i < n && tried < 200; i += 97) {
    if (labelled_->labels[i] != PointLabel::kObject) continue;
    const std::optional<Eigen::Vector2d> p = PixelOf(*screen, labelled_->cloud.points_[i]);
    if (!p || !screen->layout().viewport.contains(*p)) continue;
    ++tried;
    const cv::Vec3b bgr = image.at<cv::Vec3b>(static_cast<int>(p->y()), static_cast<int>(p->x()));
    on_cloud += std::abs(bgr[0] - 36) + std::abs(bgr[1] - 31) + std::abs(bgr[2] - 31) > 30 ? 1 : 0;
  }
  ASSERT_GT(tried, 50);
  EXPECT_GT(on_cloud, 0.8 * tried) << on_cloud << " of " << tried;

  // Orbit by left drag: fewer points while moving, all once still.
  const double azimuth = screen->orbit().azimuth_deg;
  const Eigen::Vector2d c = screen->layout().viewport.center();
  Draw(screen.get(), Hover(c));
  for (int i = 0; i <= 10; ++i) {
    GuiInput input = Hover(c + Eigen::Vector2d(10.0 * i, 0));
    input.mouse_down[0] = true;
    Draw(screen.get(), input);
  }
  EXPECT_LE(screen->points_drawn(), 5001u);
  EXPECT_NEAR(screen->orbit().azimuth_deg, azimuth - 0.4 * 100.0, 1e-6);
  for (int i = 0; i < 12; ++i) Draw(screen.get(), Hover(c + Eigen::Vector2d(100, 0)));
  EXPECT_EQ(screen->points_drawn(), n);
  // The wheel zooms; the axis views look along the object frame's axes.
  GuiInput wheel = Hover(c);
  wheel.wheel = 2.0f;
  Draw(screen.get(), wheel);
  EXPECT_NEAR(screen->orbit().zoom, 1.15 * 1.15, 1e-6);
  Keys(screen.get(), "Z");
  EXPECT_GT(screen->orbit().elevation_deg, 88.0);
  // The sparse layer: the model's points.
  Keys(screen.get(), "1");
  EXPECT_EQ(screen->layer(), ModelLayer::kSparse);
  EXPECT_EQ(screen->points_drawn(), screen->layers().model.points3D.size());
}

TEST_F(ModelScreenTest, TheToolsRemoveWhatTheyMarkAndCleanReplaysTheGuisEditList) {
  std::unique_ptr<ModelScreen> screen = Open();
  ASSERT_TRUE(screen);
  const auto& points = labelled_->cloud.points_;
  const size_t n = points.size();

  // 1. Delete box: the default box, dragged 40 px right, removes exactly the points inside it.
  Keys(screen.get(), "b");
  const Eigen::Vector3d before = screen->box().center;
  const Eigen::Vector2d c = screen->layout().viewport.center();
  Drag(screen.get(), {c, c + Eigen::Vector2d(20, 0), c + Eigen::Vector2d(40, 0)});
  EXPECT_GT((screen->box().center - before).norm(), 0.0);
  const DeleteBoxEdit box = screen->box();
  Keys(screen.get(), "\n");
  std::set<size_t> inside_box;
  const Eigen::Matrix3d box_from_model = box.rotation.normalized().toRotationMatrix().transpose();
  for (size_t i = 0; i < n; ++i)
    if (((box_from_model * (points[i] - box.center)).cwiseAbs().array() <= box.half_size.array()).all())
      inside_box.insert(i);
  ASSERT_GT(inside_box.size(), 100u);
  EXPECT_EQ(Removed(*screen), inside_box);

  // 2. Lasso delete: a triangle dragged on the view removes every remaining point
  // that projects inside it, through the whole depth.
  Keys(screen.get(), "l");
  const Eigen::AlignedBox2d vp = screen->layout().viewport;
  const ViewCamera view = screen->layout().view;
  const std::vector<Eigen::Vector2d> lasso = {vp.min() + Eigen::Vector2d(40, 40), vp.min() + Eigen::Vector2d(260, 60),
                                              vp.min() + Eigen::Vector2d(120, 300)};
  Drag(screen.get(), {lasso[0], lasso[1], lasso[2], lasso[0] + Eigen::Vector2d(1, 1)});
  std::set<size_t> expected = inside_box;
  auto inside_triangle = [&](const Eigen::Vector2d& p) {
    auto side = [](const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& q) {
      return (b - a).x() * (q - a).y() - (b - a).y() * (q - a).x();
    };
    const double s0 = side(lasso[0], lasso[1], p), s1 = side(lasso[1], lasso[2], p), s2 = side(lasso[2], lasso[0], p);
    return (s0 > 2 && s1 > 2 && s2 > 2) || (s0 < -2 && s1 < -2 && s2 < -2);  // clear of the edges
  };
  size_t lasso_removed = 0;
  for (size_t i = 0; i < n; ++i) {
    std::optional<Eigen::Vector2d> p = view.Project(points[i]);
    if (p && inside_triangle(*p + vp.min()) && !inside_box.count(i)) {
      expected.insert(i);
      ++lasso_removed;
    }
  }
  ASSERT_GT(lasso_removed, 50u);
  const std::set<size_t> removed = Removed(*screen);
  for (size_t i : expected) EXPECT_TRUE(removed.count(i)) << "point " << i << " should be gone";
  // Points near the lasso's edges may go either way; nothing far outside goes.
  EXPECT_LE(removed.size(), expected.size() + 0.02 * n);

  // 3. Delete plane through three picked table points (and everything below it).
  Keys(screen.get(), "p");
  std::vector<size_t> table_targets;
  Eigen::Vector3d object_center = Eigen::Vector3d::Zero();
  size_t object_count = 0;
  for (size_t i = 0; i < n; ++i)
    if (labelled_->labels[i] == PointLabel::kObject) {
      object_center += points[i];
      ++object_count;
    }
  object_center /= static_cast<double>(object_count);
  // Table points in front of the object as seen, far apart in the image.
  const Rigid3d cam_from_model = screen->layout().view.CamFromWorld();
  const std::vector<Eigen::Vector2d> wanted = {vp.min() + Eigen::Vector2d(0.2 * vp.sizes().x(), 0.85 * vp.sizes().y()),
                                               vp.min() + Eigen::Vector2d(0.5 * vp.sizes().x(), 0.95 * vp.sizes().y()),
                                               vp.min() + Eigen::Vector2d(0.8 * vp.sizes().x(), 0.85 * vp.sizes().y())};
  for (const Eigen::Vector2d& w : wanted) {
    std::vector<std::pair<double, size_t>> by_distance;
    for (size_t i = 0; i < n; ++i) {
      if (labelled_->labels[i] != PointLabel::kTable || removed.count(i)) continue;
      if ((cam_from_model * points[i]).z() > (cam_from_model * object_center).z()) continue;  // behind the object
      const std::optional<Eigen::Vector2d> p = PixelOf(*screen, points[i]);
      if (p) by_distance.emplace_back((*p - w).norm(), i);
    }
    std::sort(by_distance.begin(), by_distance.end());
    size_t best = n;
    for (const auto& [d, i] : by_distance)
      if (!Hidden(*screen, i)) {
        best = i;
        break;
      }
    ASSERT_LT(best, n);
    table_targets.push_back(best);
    Click(screen.get(), *PixelOf(*screen, points[best]));
  }
  ASSERT_TRUE(screen->plane().has_value()) << screen->message();
  // The plane is the table's (world z = 0), its normal toward the object, and
  // passes through the picks.
  const Eigen::Vector3d table_normal = truth_->model_from_world.rotation * Eigen::Vector3d::UnitZ();
  EXPECT_GT(screen->plane()->plane.head<3>().normalized().dot(table_normal), std::cos(0.5 * 3.14159265 / 180.0));
  for (size_t t : table_targets)
    EXPECT_LT(std::abs(screen->plane()->plane.head<3>().dot(points[t]) + screen->plane()->plane[3]),
              0.002 * truth_->model_from_world.scale);
  Keys(screen.get(), "\n");
  const std::vector<size_t> kept = screen->editor()->KeptIndices();
  const std::vector<double> share = testing_util::KeptShareByLabel(labelled_->labels, kept);
  EXPECT_LT(share[static_cast<int>(PointLabel::kTable)], 0.1) << "table kept";
  EXPECT_GT(share[static_cast<int>(PointLabel::kObject)], 0.5) << "object kept";
  const size_t after_three = screen->editor()->num_points();
  ASSERT_EQ(screen->editor()->applied().size(), 3u);

  // Undo three times: every point back; redo three times: the same cloud.
  Keys(screen.get(), "z");
  Keys(screen.get(), "z");
  Keys(screen.get(), "z");
  EXPECT_EQ(screen->editor()->num_points(), n);
  EXPECT_FALSE(screen->editor()->CanUndo());
  Keys(screen.get(), "y");
  Keys(screen.get(), "y");
  Keys(screen.get(), "y");
  EXPECT_EQ(screen->editor()->KeptIndices(), kept);

  // The GUI's edit list through `viewsphere clean --edits` gives the same cloud.
  ASSERT_TRUE(screen->SaveEdits().ok());
  EXPECT_EQ(CleanWithEdits(dir_ + "/dense/edits.json"), after_three);
  // ... and a list written by hand with the same box, lasso and plane does too.
  StatusOr<std::vector<CloudEdit>> saved = ReadEditList(dir_ + "/dense/edits.json");
  ASSERT_TRUE(saved.ok()) << saved.status().ToString();
  ASSERT_EQ(saved->size(), 3u);
  const PolygonEdit& polygon = std::get<PolygonEdit>((*saved)[1]);
  const DeletePlaneEdit& plane = std::get<DeletePlaneEdit>((*saved)[2]);
  PolygonEdit by_hand;
  by_hand.view = PolygonView{view.CamFromWorld(), view.FocalPx(), Eigen::Vector2d(0.5 * view.width, 0.5 * view.height)};
  by_hand.polygon_px = polygon.polygon_px;
  ASSERT_TRUE(WriteEditList(dir_ + "/by_hand.json", {box, by_hand, plane}).ok());
  EXPECT_EQ(CleanWithEdits(dir_ + "/by_hand.json"), after_three);
}

TEST_F(ModelScreenTest, TheTwoPointMeasureReadsTheTrueDistanceWithinOnePercent) {
  std::unique_ptr<ModelScreen> screen = Open();
  ASSERT_TRUE(screen);
  EXPECT_FALSE(screen->layers().scale.has_value());
  // The Measure step writes measure.json (EXIF scale); the screen reloads it.
  ClickButton(screen.get(), "Measure");
  EXPECT_TRUE(screen->steps().running() || screen->steps().progress().finished == 1);
  ASSERT_TRUE(const_cast<StepRunner&>(screen->steps()).Wait().ok()) << screen->steps().progress().last_line;
  Draw(screen.get(), Hover(Eigen::Vector2d(-1, -1)));
  ASSERT_TRUE(screen->layers().scale.has_value()) << screen->message();

  // Two object points far apart in the view that nothing hides: the leftmost
  // and rightmost of those with no point drawn nearer within 3 px.
  const auto& points = labelled_->cloud.points_;
  const size_t left = VisibleExtreme(*screen, PointLabel::kObject, -1.0);
  const size_t right = VisibleExtreme(*screen, PointLabel::kObject, 1.0);
  ASSERT_LT(left, points.size());
  ASSERT_LT(right, points.size());
  Keys(screen.get(), "m");
  Click(screen.get(), *PixelOf(*screen, points[left]));
  Click(screen.get(), *PixelOf(*screen, points[right]));
  const Measurement& m = screen->measurement();
  ASSERT_EQ(m.picks.size(), 2u) << screen->message();
  ASSERT_TRUE(m.distance_mm.has_value());
  const double true_mm = (points[right] - points[left]).norm() / truth_->model_from_world.scale * 1000.0;
  EXPECT_NEAR(*m.distance_mm, true_mm, 0.01 * true_mm);
  EXPECT_GT(m.sigma_mm, 0.0);
  // The picks are the points clicked (within a couple of millimetres).
  EXPECT_LT((m.picks[0] - points[left]).norm() / truth_->model_from_world.scale, 0.003);
  EXPECT_LT((m.picks[1] - points[right]).norm() / truth_->model_from_world.scale, 0.003);
}

TEST_F(ModelScreenTest, AStepRunsBesideTheScreenAndCancelKeepsWhatWasSaved) {
  std::unique_ptr<ModelScreen> screen = Open();
  ASSERT_TRUE(screen);
  const std::string fused = dir_ + "/dense/fused.ply";
  const auto size_before = fs::file_size(fused);
  const auto time_before = fs::last_write_time(fused);
  ClickButton(screen.get(), "Dense");
  ASSERT_TRUE(screen->steps().running()) << screen->message();
  // The screen keeps drawing while the step runs; its lines reach the screen.
  int frames = 0;
  const auto start = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - start < std::chrono::seconds(3) && screen->steps().running()) {
    Draw(screen.get(), Hover(Eigen::Vector2d(-1, -1)));
    ++frames;
  }
  ASSERT_TRUE(screen->steps().running()) << "dense ended within 3 s: " << screen->steps().progress().last_line;
  EXPECT_GE(frames, 5);
  ClickButton(screen.get(), "Cancel");
  const Status outcome = const_cast<StepRunner&>(screen->steps()).Wait();
  EXPECT_EQ(outcome.code(), StatusCode::kCancelled) << outcome.ToString();
  Draw(screen.get(), Hover(Eigen::Vector2d(-1, -1)));
  EXPECT_NE(screen->message().find("dense did not finish"), std::string::npos) << screen->message();
  EXPECT_EQ(fs::file_size(fused), size_before);
  EXPECT_EQ(fs::last_write_time(fused), time_before);
  // Nothing left running, and the next step starts.
  ClickButton(screen.get(), "Measure");
  EXPECT_TRUE(const_cast<StepRunner&>(screen->steps()).Wait().ok());
}

// `viewsphere gui --session S --offscreen --script F --screenshots D`: the same screen as
// a command, driven by a script of keys, drags and waits.
TEST_F(ModelScreenTest, TheGuiCommandRunsAScriptAndItsCleanIsTheCli) {
  const std::string script = dir_ + "/script.json";
  viewsphere_test::WriteBytes(script, R"({"steps": [
    {"screenshot": "start.png"},
    {"key": "b"}, {"key": "\n"},
    {"key": "l"},
    {"drag": [[60, 60], [300, 80], [200, 400], [61, 61]]},
    {"screenshot": "edited.png"},
    {"key": "z"},
    {"screenshot": "undone.png"},
    {"key": "y"},
    {"key": "s"},
    {"wait": "steps", "at_least": 1},
    {"wait": "idle"},
    {"screenshot": "saved.png"}
  ]})");
  const viewsphere_test::RunResult r = viewsphere_test::RunViewsphere(
      {"gui", "--session", dir_, "--offscreen", "--script", script, "--screenshots", dir_ + "/shots"}, viewsphere_test::WithTimeout(300));
  ASSERT_EQ(r.exit_code, 0) << viewsphere_test::Describe(r);
  auto json_of = [&](const std::string& name) {
    return nlohmann::json::parse(viewsphere_test::ReadText(dir_ + "/shots/" + name + ".json"));
  };
  const nlohmann::json start = json_of("start"), edited = json_of("edited"), undone = json_of("undone"),
                       saved = json_of("saved");
  EXPECT_EQ(start["drawn_in"], "offscreen");
  EXPECT_EQ(start["cloud"]["points"].get<size_t>(), labelled_->cloud.points_.size());
  EXPECT_EQ(edited["cloud"]["edits"], nlohmann::json({"delete_box", "delete_polygon"}));
  EXPECT_LT(edited["cloud"]["points"].get<size_t>(), start["cloud"]["points"].get<size_t>());
  EXPECT_EQ(undone["cloud"]["edits"], nlohmann::json({"delete_box"}));
  EXPECT_GT(undone["cloud"]["points"].get<size_t>(), edited["cloud"]["points"].get<size_t>());
  EXPECT_EQ(saved["step"]["name"], "clean");
  EXPECT_EQ(saved["step"]["outcome"], "ok") << saved;
  // What Clean wrote is the screen's cloud, and the CLI on the GUI's list agrees.
  StatusOr<open3d::geometry::PointCloud> cleaned = ReadCloudPly(dir_ + "/dense/cleaned.ply");
  ASSERT_TRUE(cleaned.ok()) << cleaned.status().ToString();
  EXPECT_EQ(cleaned->points_.size(), edited["cloud"]["points"].get<size_t>());
  EXPECT_EQ(CleanWithEdits(dir_ + "/dense/edits.json"), edited["cloud"]["points"].get<size_t>());
  // The picture shows the cloud: the viewport is not one flat colour.
  const cv::Mat image = cv::imread(dir_ + "/shots/start.png");
  ASSERT_FALSE(image.empty());
  cv::Scalar mean, stddev;
  cv::meanStdDev(image(cv::Rect(0, 0, 900, 700)), mean, stddev);
  EXPECT_GT(stddev[0] + stddev[1] + stddev[2], 10.0);
}

TEST_F(ModelScreenTest, InAWindowTheModelScreenIsWhatTheWindowShows) {
  viewsphere_test::VirtualDisplay x;
  ASSERT_TRUE(x.Start()) << "Xvfb did not start (package xvfb)";
  const std::string script = dir_ + "/window.json";
  viewsphere_test::WriteBytes(script, R"({"steps": [{"key": "m"}, {"screenshot": "window.png"}, {"key": "q"}]})");
  const viewsphere_test::RunResult r =
      viewsphere_test::RunViewsphere({"gui", "--session", dir_, "--script", script, "--screenshots", dir_ + "/win"},
                                     viewsphere_test::WithTimeout(300).Env("DISPLAY", x.display()));
  ASSERT_EQ(r.exit_code, 0) << viewsphere_test::Describe(r);
  const nlohmann::json j = nlohmann::json::parse(viewsphere_test::ReadText(dir_ + "/win/window.json"));
  EXPECT_EQ(j["drawn_in"], "window");
  EXPECT_EQ(j["tool"], "measure");
  const cv::Mat image = cv::imread(dir_ + "/win/window.png");
  ASSERT_EQ(image.cols, 1280);
  cv::Scalar mean, stddev;
  cv::meanStdDev(image(cv::Rect(0, 0, 900, 700)), mean, stddev);
  EXPECT_GT(stddev[0] + stddev[1] + stddev[2], 10.0);
}

TEST_F(ModelScreenTest, WithoutADisplayOrAModelTheGuiRefusesClearly) {
  viewsphere_test::RunResult r =
      viewsphere_test::RunViewsphere({"gui", "--session", dir_}, viewsphere_test::WithTimeout(60).Env("DISPLAY", ""));
  EXPECT_EQ(r.exit_code, 3) << viewsphere_test::Describe(r);
  EXPECT_NE(r.err.find("no display"), std::string::npos) << viewsphere_test::Describe(r);
  EXPECT_NE(r.err.find("viewsphere report"), std::string::npos) << viewsphere_test::Describe(r);
  // A folder without a model is named, with what to do.
  fs::create_directories(dir_ + "/empty");
  r = viewsphere_test::RunViewsphere({"gui", "--session", dir_ + "/empty", "--offscreen"},
                                     viewsphere_test::WithTimeout(60));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find(dir_ + "/empty"), std::string::npos) << viewsphere_test::Describe(r);
  EXPECT_NE(r.err.find("capture or replay into it first"), std::string::npos) << viewsphere_test::Describe(r);
  // A drag with one point is refused naming the file and the step.
  viewsphere_test::WriteBytes(dir_ + "/bad.json", R"({"steps": [{"key": "b"}, {"drag": [[1, 2]]}]})");
  r = viewsphere_test::RunViewsphere({"gui", "--session", dir_, "--offscreen", "--script", dir_ + "/bad.json"},
                                     viewsphere_test::WithTimeout(60));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("bad.json: step 2: drag needs at least two"), std::string::npos) << viewsphere_test::Describe(r);
  // The capture screen's waits are not the model screen's.
  viewsphere_test::WriteBytes(dir_ + "/wait.json", R"({"steps": [{"wait": "complete"}]})");
  r = viewsphere_test::RunViewsphere({"gui", "--session", dir_, "--offscreen", "--script", dir_ + "/wait.json"},
                                     viewsphere_test::WithTimeout(60));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("the model screen waits for idle, steps or any"), std::string::npos)
      << viewsphere_test::Describe(r);
}

// The shots view on a rendered session of the plain object (flat colour, no
// dense cloud), its true masks kept by the test: 18 shots of 320x240, drawn
// into the 960x720 viewport at 3 window pixels per image pixel.
class ShotsViewTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new std::string((fs::temp_directory_path() / ("vs_shots_view_" + std::to_string(::getpid()))).string());
    fs::remove_all(*root_);
    StatusOr<segment_test::TruthMasks> truth =
        segment_test::MakePlainSession(*root_ + "/session", SmallSessionOptions(320, 240, 300.0, 12, 6, 1500));
    ASSERT_TRUE(truth.ok()) << truth.status().ToString();
    truth_ = new segment_test::TruthMasks(std::move(*truth));
    StatusOr<std::unique_ptr<HeadlessGui>> gui = MakeHeadlessGui();
    ASSERT_TRUE(gui.ok()) << gui.status().ToString();
    gui_ = gui->release();
  }
  static void TearDownTestSuite() {
    delete gui_;
    fs::remove_all(*root_);
    delete root_;
    delete truth_;
  }
  void SetUp() override {
    dir_ = *root_ + "/" + ::testing::UnitTest::GetInstance()->current_test_info()->name();
    fs::remove_all(dir_);
    fs::copy(*root_ + "/session", dir_, fs::copy_options::recursive);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::unique_ptr<ModelScreen> Open() { return OpenScreen(dir_, ModelScreenOptions(), gui_); }
  static cv::Mat Keys(ModelScreen* screen, const std::string& keys) {
    GuiInput input = Hover(Eigen::Vector2d(-1, -1));
    input.keys = keys;
    return Draw(screen, input);
  }
  static void Drag(ModelScreen* screen, const std::vector<Eigen::Vector2d>& path, int button) {
    Draw(screen, Hover(path.front()));
    for (const Eigen::Vector2d& p : path) {
      GuiInput input = Hover(p);
      input.mouse_down[button] = true;
      Draw(screen, input);
    }
    Draw(screen, Hover(path.back()));
  }
  static void ClickButton(ModelScreen* screen, const std::string& label) {
    for (const auto& [name, box] : screen->layout().buttons)
      if (name == label) return Drag(screen, {box.center()}, 0);
    ADD_FAILURE() << "no button " << label;
  }
  // Where the test expects the shot: the viewport (1280 - 320 panel = 960 by
  // 720) holds a 320x240 shot exactly at 3x.
  static Eigen::AlignedBox2d ExpectedRect() {
    return Eigen::AlignedBox2d(Eigen::Vector2d(0, 0), Eigen::Vector2d(960, 720));
  }
  // The window positions a person's drag along `stroke` passes (every 4
  // image pixels along each segment).
  static std::vector<Eigen::Vector2d> DragPath(const Stroke& stroke) {
    const Eigen::AlignedBox2d rect = ExpectedRect();
    std::vector<Eigen::Vector2d> window;
    auto add = [&](const Eigen::Vector2d& pixel) { window.push_back(rect.min() + 3.0 * pixel); };
    add(stroke.points.front());
    for (size_t k = 1; k < stroke.points.size(); ++k) {
      const Eigen::Vector2d a = stroke.points[k - 1], b = stroke.points[k];
      const int steps = std::max(1, static_cast<int>(std::ceil((b - a).norm() / 4.0)));
      for (int i = 1; i <= steps; ++i) add(a + (b - a) * (static_cast<double>(i) / steps));
    }
    return window;
  }
  struct Drawn {
    std::vector<Stroke> intended;                      // image pixels, what the test meant
    std::vector<std::vector<Eigen::Vector2d>> window;  // the drag of each
  };
  // On the shown shot (index `shot`): the strokes StrokesFromMask makes from
  // its true mask, dragged with the mouse: object strokes with the left
  // button at pen 7 ("-" once from 9), background strokes at pen 9 ("+"),
  // alternately with the right button and with "g" and the left button.
  Drawn DrawStrokesOnShot(ModelScreen* screen, int shot) {
    Drawn drawn;
    drawn.intended = segment_test::StrokesFromMask(truth_->masks[shot], truth_->names[shot], 11);
    Keys(screen, "-");
    EXPECT_DOUBLE_EQ(screen->pen_width_px(), 7.0);
    bool background_right = true;
    bool pen_is_object = true;
    for (const Stroke& stroke : drawn.intended) {
      if (stroke.label == StrokeLabel::kBackground && screen->pen_width_px() != 9.0) Keys(screen, "+");
      drawn.window.push_back(DragPath(stroke));
      int button = 0;
      if (stroke.label == StrokeLabel::kObject && !pen_is_object) {
        Keys(screen, "o");
        pen_is_object = true;
      } else if (stroke.label == StrokeLabel::kBackground) {
        if (background_right) {
          button = 1;
        } else if (pen_is_object) {
          Keys(screen, "g");
          pen_is_object = false;
        }
        background_right = !background_right;
      }
      Drag(screen, drawn.window.back(), button);
    }
    return drawn;
  }
  // The renderer's masks as SESSION/masks/<shot>.png, as segment writes them.
  void WriteTruthMasks() {
    fs::create_directories(dir_ + "/masks");
    for (size_t v = 0; v < truth_->names.size(); ++v)
      ASSERT_TRUE(cv::imwrite(dir_ + "/masks/" + truth_->names[v] + ".png", truth_->masks[v])) << truth_->names[v];
  }
  // Clicks the step's button and waits for the child: its outcome, after the
  // frame that shows what the step wrote.
  static Status RunStepButton(ModelScreen* screen, const std::string& label) {
    const int before = screen->steps().progress().finished;
    ClickButton(screen, label);
    EXPECT_TRUE(screen->steps().running() || screen->steps().progress().finished == before + 1)
        << label << ": " << screen->message();
    const Status outcome = const_cast<StepRunner&>(screen->steps()).Wait();
    Keys(screen, "");
    return outcome;
  }

  static std::string* root_;
  static segment_test::TruthMasks* truth_;
  static HeadlessGui* gui_;
  std::string dir_;
};
std::string* ShotsViewTest::root_ = nullptr;
segment_test::TruthMasks* ShotsViewTest::truth_ = nullptr;
HeadlessGui* ShotsViewTest::gui_ = nullptr;

TEST_F(ShotsViewTest, TheShotIsDrawnFittedAndStrokesLandOnThePixelsUnderTheCursor) {
  std::unique_ptr<ModelScreen> screen = Open();
  ASSERT_TRUE(screen);
  const int n = static_cast<int>(truth_->names.size());
  ASSERT_EQ(n, 18);
  EXPECT_FALSE(screen->shots_view());
  cv::Mat frame = Keys(screen.get(), "5");
  ASSERT_TRUE(screen->shots_view());
  EXPECT_EQ(screen->shot_count(), n);
  EXPECT_EQ(screen->shot_name(), truth_->names[0]);
  EXPECT_TRUE(screen->shot_mask().empty());  // no masks yet
  // Fitted with its aspect kept, centred: here the whole viewport at 3x.
  const Eigen::AlignedBox2d rect = screen->layout().shot_rect;
  EXPECT_LT((rect.min() - ExpectedRect().min()).norm(), 1e-9);
  EXPECT_LT((rect.max() - ExpectedRect().max()).norm(), 1e-9);
  // ... and what is drawn there is the shot: the drawn rectangle scaled back
  // to 320x240 matches the shot's file, and matches it worse shifted by one
  // image pixel.
  StatusOr<std::string> shot_path = ResolveSessionImage(dir_, truth_->names[0]);
  ASSERT_TRUE(shot_path.ok()) << shot_path.status().ToString();
  const cv::Mat shot = cv::imread(*shot_path, cv::IMREAD_COLOR);
  ASSERT_EQ(shot.size(), cv::Size(320, 240));
  cv::Mat drawn;
  cv::resize(frame(cv::Rect(0, 0, 960, 720)), drawn, shot.size(), 0, 0, cv::INTER_AREA);
  const cv::Rect inner(0, 24, 319, 216);  // below the title text; room for the shift
  const double error = cv::mean(cv::abs(drawn(inner) - shot(inner)))[0];
  const double shifted = cv::mean(cv::abs(drawn(inner) - shot(inner + cv::Point(1, 0))))[0];
  RecordProperty("drawn_vs_shot_mean_abs", std::to_string(error));
  RecordProperty("drawn_vs_shifted_shot_mean_abs", std::to_string(shifted));
  EXPECT_LT(error, 4.0);
  EXPECT_GT(shifted, 1.5 * error) << error;

  // [ and ] step through the shots, wrapping around.
  Keys(screen.get(), "]]]");
  EXPECT_EQ(screen->shot_index(), 3);
  Keys(screen.get(), "[[[[");
  EXPECT_EQ(screen->shot_index(), n - 1);
  EXPECT_EQ(screen->shot_name(), truth_->names[n - 1]);
  Keys(screen.get(), "]");
  EXPECT_EQ(screen->shot_index(), 0);
  Keys(screen.get(), "]]]");
  ASSERT_EQ(screen->shot_name(), truth_->names[3]);

  const Drawn strokes = DrawStrokesOnShot(screen.get(), 3);
  const size_t count = strokes.intended.size();
  ASSERT_GE(count, 5u);
  ASSERT_EQ(screen->strokes().size(), count) << screen->message();
  size_t frames = 0;
  for (const auto& w : strokes.window) frames += w.size();
  RecordProperty("drag_frames", std::to_string(frames));
  // The file holds each stroke with its label and width, at the image pixels
  // under the cursor of every frame of its drag.
  StatusOr<std::vector<Stroke>> saved = ReadStrokes(dir_ + "/masks/scribbles.json");
  ASSERT_TRUE(saved.ok()) << saved.status().ToString();
  ASSERT_EQ(saved->size(), count);
  int object = 0, background = 0;
  for (size_t i = 0; i < count; ++i) {
    const Stroke& s = (*saved)[i];
    EXPECT_EQ(s.image, truth_->names[3]);
    EXPECT_EQ(s.label, strokes.intended[i].label) << "stroke " << i;
    EXPECT_DOUBLE_EQ(s.width_px, s.label == StrokeLabel::kObject ? 7.0 : 9.0) << "stroke " << i;
    (s.label == StrokeLabel::kObject ? object : background)++;
    ASSERT_EQ(s.points.size(), strokes.window[i].size()) << "stroke " << i;
    for (size_t k = 0; k < s.points.size(); ++k) {
      const Eigen::Vector2d under_cursor = (strokes.window[i][k] - ExpectedRect().min()) / 3.0;
      EXPECT_LT((s.points[k] - under_cursor).norm(), 1.0) << "stroke " << i << " point " << k;
    }
  }
  EXPECT_GE(object, 3);
  EXPECT_GE(background, 2);
  // Drawn in image pixels: green over an object stroke's middle, red over a background one's.
  frame = Keys(screen.get(), "");
  for (size_t i = 0; i < count; ++i) {
    const Eigen::Vector2d middle = strokes.window[i][strokes.window[i].size() / 2];
    const cv::Vec3b bgr = frame.at<cv::Vec3b>(static_cast<int>(middle.y()), static_cast<int>(middle.x()));
    if ((*saved)[i].label == StrokeLabel::kObject) {
      EXPECT_TRUE(bgr[1] > 180 && bgr[2] < 100) << "stroke " << i << " " << bgr;
    } else {
      EXPECT_TRUE(bgr[2] > 180 && bgr[1] < 100) << "stroke " << i << " " << bgr;
    }
  }

  // z removes the newest stroke, from the screen and the file.
  Keys(screen.get(), "z");
  ASSERT_EQ(screen->strokes().size(), count - 1);
  StatusOr<std::vector<Stroke>> after_undo = ReadStrokes(dir_ + "/masks/scribbles.json");
  ASSERT_TRUE(after_undo.ok()) << after_undo.status().ToString();
  ASSERT_EQ(after_undo->size(), count - 1);
  for (size_t i = 0; i + 1 < count; ++i) EXPECT_EQ((*after_undo)[i].points, (*saved)[i].points) << "stroke " << i;
  // The file round-trips: what ReadStrokes makes of it writes the same text.
  EXPECT_EQ(StrokesToJson(*after_undo), viewsphere_test::ReadText(dir_ + "/masks/scribbles.json"));
  // A layer's key leaves the shots view; the strokes survive a restart.
  Keys(screen.get(), "1");
  EXPECT_FALSE(screen->shots_view());
  screen.reset();
  std::unique_ptr<ModelScreen> reopened = Open();
  ASSERT_TRUE(reopened);
  ASSERT_EQ(reopened->strokes().size(), count - 1);
  for (size_t i = 0; i + 1 < count; ++i) {
    EXPECT_EQ(reopened->strokes()[i].points, (*saved)[i].points) << "stroke " << i;
    EXPECT_EQ(reopened->strokes()[i].label, (*saved)[i].label) << "stroke " << i;
  }
}

TEST_F(ShotsViewTest, SegmentWithStrokesRunsTheStepAndEveryShotShowsItsNewMask) {
  std::unique_ptr<ModelScreen> screen = Open();
  ASSERT_TRUE(screen);
  Keys(screen.get(), "5]]]");
  ASSERT_EQ(screen->shot_index(), 3);
  const std::string stroked = truth_->names[3];
  DrawStrokesOnShot(screen.get(), 3);
  const std::vector<Stroke> strokes = screen->strokes();
  ASSERT_GE(strokes.size(), 5u);

  ClickButton(screen.get(), "Segment with strokes");
  ASSERT_TRUE(screen->steps().running() || screen->steps().progress().finished == 1) << screen->message();
  // The panel holds every button, Cancel included, inside the window.
  Keys(screen.get(), "");
  for (const auto& [label, box] : screen->layout().buttons) EXPECT_LE(box.max().y(), 720.0) << label;
  const Status outcome = const_cast<StepRunner&>(screen->steps()).Wait();
  ASSERT_TRUE(outcome.ok()) << outcome.ToString() << " " << screen->steps().progress().last_line;
  Keys(screen.get(), "");
  EXPECT_NE(screen->message().find("segment done"), std::string::npos) << screen->message();
  EXPECT_EQ(nlohmann::json::parse(viewsphere_test::ReadText(dir_ + "/masks/segment.json"))["method"],
            "co-segmentation");

  // Every registered shot has its mask; the stroked pixels of the stroked shot
  // have the strokes' labels (they are hard constraints), and the masks are
  // the object's (the strokes on one shot segment them all).
  double iou_sum = 0.0;
  for (size_t v = 0; v < truth_->names.size(); ++v) {
    const cv::Mat mask = cv::imread(dir_ + "/masks/" + truth_->names[v] + ".png", cv::IMREAD_GRAYSCALE);
    ASSERT_FALSE(mask.empty()) << truth_->names[v];
    iou_sum += MaskIou(mask, truth_->masks[v]);
  }
  EXPECT_GE(iou_sum / truth_->names.size(), 0.9);
  const cv::Mat mask = cv::imread(dir_ + "/masks/" + stroked + ".png", cv::IMREAD_GRAYSCALE);
  const cv::Mat labels = RasterizeStrokes(strokes, stroked, mask.size());
  ASSERT_GT(cv::countNonZero(labels == kStrokeObject), 500);
  ASSERT_GT(cv::countNonZero(labels == kStrokeBackground), 500);
  const cv::Mat object_stroked = labels == kStrokeObject, background_stroked = labels == kStrokeBackground;
  const cv::Mat not_object = mask != 255, not_background = mask != 0;
  cv::Mat wrong_object, wrong_background;
  cv::bitwise_and(object_stroked, not_object, wrong_object);
  cv::bitwise_and(background_stroked, not_background, wrong_background);
  EXPECT_EQ(cv::countNonZero(wrong_object), 0);
  EXPECT_EQ(cv::countNonZero(wrong_background), 0);

  // The overlays reloaded: the shown shot's mask, and every other shot's as it is stepped to.
  for (int i = 0; i < screen->shot_count(); ++i) {
    const std::string name = screen->shot_name();
    const cv::Mat file = cv::imread(dir_ + "/masks/" + name + ".png", cv::IMREAD_GRAYSCALE);
    ASSERT_EQ(screen->shot_mask().size(), file.size()) << name;
    EXPECT_EQ(cv::countNonZero(screen->shot_mask() != file), 0) << name;
    Keys(screen.get(), "]");
  }
  // The mask is seen on the picture: the background drawn darker than the shot.
  ASSERT_EQ(screen->shot_name(), stroked);
  const cv::Mat frame = Keys(screen.get(), "");
  StatusOr<std::string> shot_path = ResolveSessionImage(dir_, stroked);
  ASSERT_TRUE(shot_path.ok());
  const cv::Mat shot = cv::imread(*shot_path, cv::IMREAD_COLOR);
  cv::Mat drawn;
  cv::resize(frame(cv::Rect(0, 0, 960, 720)), drawn, shot.size(), 0, 0, cv::INTER_AREA);
  cv::Mat far_background;
  cv::erode(mask == 0, far_background, cv::Mat(), cv::Point(-1, -1), 4);
  const cv::Mat unstroked = labels == kStrokeNone;
  cv::bitwise_and(far_background, unstroked, far_background);
  far_background(cv::Rect(0, 0, 320, 24)) = 0;  // the title
  ASSERT_GT(cv::countNonZero(far_background), 1000);
  cv::Mat drawn_grey, shot_grey;
  cv::cvtColor(drawn, drawn_grey, cv::COLOR_BGR2GRAY);
  cv::cvtColor(shot, shot_grey, cv::COLOR_BGR2GRAY);
  EXPECT_LT(cv::mean(drawn_grey, far_background)[0], 0.7 * cv::mean(shot_grey, far_background)[0]);

  // The screenshot's JSON records the view, the shot, its rectangle, the strokes.
  ASSERT_TRUE(WriteModelScreenshot(dir_ + "/shots_view.png", frame, *screen, false).ok());
  const nlohmann::json j = nlohmann::json::parse(viewsphere_test::ReadText(dir_ + "/shots_view.json"));
  EXPECT_EQ(j["mode"], "shots");
  EXPECT_EQ(j["shots"]["shot"], stroked);
  EXPECT_EQ(j["shots"]["index"], 3);
  EXPECT_EQ(j["shots"]["count"], 18);
  EXPECT_EQ(j["shots"]["strokes"].get<size_t>(), strokes.size());
  EXPECT_EQ(j["shots"]["strokes_on_shot"].get<size_t>(), strokes.size());
  EXPECT_EQ(j["shots"]["mask_shown"], true);
  EXPECT_EQ(j["shots"]["image_rect"], nlohmann::json({0.0, 0.0, 960.0, 720.0}));
}

// Hull and Photo hull from the window, on the renderer's masks: the real
// `viewsphere hull` (and `hull --photo`) runs, and the mesh layer shows what
// it wrote, vertex for vertex, once each step ends.
TEST_F(ShotsViewTest, HullAndPhotoHullFromTheButtonsShowTheirNewMesh) {
  WriteTruthMasks();
  std::unique_ptr<ModelScreen> screen = Open();
  ASSERT_TRUE(screen);
  EXPECT_FALSE(screen->layers().mesh);
  EXPECT_EQ(screen->layer(), ModelLayer::kSparse);

  const auto started = std::chrono::steady_clock::now();
  Status outcome = RunStepButton(screen.get(), "Hull");
  ASSERT_TRUE(outcome.ok()) << outcome.ToString() << " " << screen->steps().progress().last_line;
  RecordProperty("hull_s",
                 std::to_string(std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count()));
  EXPECT_NE(screen->message().find("hull done"), std::string::npos) << screen->message();
  ASSERT_TRUE(fs::is_regular_file(dir_ + "/hull/hull.ply"));
  ASSERT_TRUE(fs::is_regular_file(dir_ + "/hull/hull.json"));
  nlohmann::json report = nlohmann::json::parse(viewsphere_test::ReadText(dir_ + "/hull/hull.json"));
  EXPECT_EQ(report["views"], 18);
  EXPECT_TRUE(report["photo"].is_null()) << report["photo"].dump();
  EXPECT_FALSE(fs::exists(dir_ + "/hull/visual_hull.ply"));
  StatusOr<open3d::geometry::TriangleMesh> hull = ReadMeshPly(dir_ + "/hull/hull.ply");
  ASSERT_TRUE(hull.ok()) << hull.status().ToString();
  ASSERT_GT(hull->vertices_.size(), 100u);
  // The mesh layer is the hull, shown: every vertex of the file drawn.
  ASSERT_TRUE(screen->layers().mesh);
  EXPECT_EQ(screen->layers().mesh_source, "hull/hull.ply");
  EXPECT_EQ(screen->layers().mesh->vertices_, hull->vertices_);
  EXPECT_EQ(screen->layer(), ModelLayer::kMesh);
  EXPECT_EQ(screen->points_drawn(), hull->vertices_.size());
  EXPECT_NE(screen->message().find("hull/hull.ply"), std::string::npos) << screen->message();
  const std::shared_ptr<const open3d::geometry::TriangleMesh> visual = screen->layers().mesh;

  outcome = RunStepButton(screen.get(), "Photo hull");
  ASSERT_TRUE(outcome.ok()) << outcome.ToString() << " " << screen->steps().progress().last_line;
  EXPECT_NE(screen->message().find("photo hull done"), std::string::npos) << screen->message();
  report = nlohmann::json::parse(viewsphere_test::ReadText(dir_ + "/hull/hull.json"));
  ASSERT_TRUE(report["photo"].is_object()) << report.dump(1);
  EXPECT_GE(report["photo"]["sweeps"].get<int>(), 1);
  EXPECT_TRUE(report["fill"].is_null());  // no dense cloud to fill
  // `hull --photo` keeps the visual hull aside: it is the mesh shown before.
  StatusOr<open3d::geometry::TriangleMesh> kept = ReadMeshPly(dir_ + "/hull/visual_hull.ply");
  ASSERT_TRUE(kept.ok()) << kept.status().ToString();
  EXPECT_EQ(kept->vertices_, visual->vertices_);
  StatusOr<open3d::geometry::TriangleMesh> photo = ReadMeshPly(dir_ + "/hull/hull.ply");
  ASSERT_TRUE(photo.ok()) << photo.status().ToString();
  ASSERT_GT(photo->vertices_.size(), 100u);
  // The screen reloaded: a new mesh, the photo hull's, vertex for vertex.
  ASSERT_TRUE(screen->layers().mesh);
  EXPECT_NE(screen->layers().mesh.get(), visual.get());
  EXPECT_EQ(screen->layers().mesh->vertices_, photo->vertices_);
  EXPECT_EQ(screen->layer(), ModelLayer::kMesh);
  EXPECT_EQ(screen->points_drawn(), photo->vertices_.size());
  RecordProperty("hull_vertices", std::to_string(visual->vertices_.size()));
  RecordProperty("photo_hull_vertices", std::to_string(photo->vertices_.size()));
  RecordProperty("photo_cells_carved", report["photo"]["carved"].dump());
}

// Hull before Segment: the child's error is on the screen (the missing mask,
// named), and what the session held before is untouched.
TEST_F(ShotsViewTest, HullWithoutMasksShowsTheChildsErrorAndKeepsWhatWasSaved) {
  // A dense cloud and a cleaned one (the sparse points), as earlier steps leave them.
  StatusOr<SessionModel> session = LoadSessionModel(dir_, SessionModelNeeds{2, false, "test"});
  ASSERT_TRUE(session.ok()) << session.status().ToString();
  open3d::geometry::PointCloud fused, cleaned;
  for (const auto& [id, point] : session->model.points3D) {
    fused.points_.push_back(point.xyz);
    fused.colors_.emplace_back(point.rgb[0] / 255.0, point.rgb[1] / 255.0, point.rgb[2] / 255.0);
    if (fused.points_.size() % 2 == 0) {
      cleaned.points_.push_back(point.xyz);
      cleaned.colors_.push_back(fused.colors_.back());
    }
  }
  ASSERT_GT(fused.points_.size(), 100u);
  fs::create_directories(dir_ + "/dense");
  ASSERT_TRUE(WriteCloudPly(dir_ + "/dense/fused.ply", fused).ok());
  ASSERT_TRUE(WriteCloudPly(dir_ + "/dense/cleaned.ply", cleaned).ok());
  const std::string fused_bytes = viewsphere_test::ReadText(dir_ + "/dense/fused.ply");
  const std::string cleaned_bytes = viewsphere_test::ReadText(dir_ + "/dense/cleaned.ply");
  const auto fused_time = fs::last_write_time(dir_ + "/dense/fused.ply");
  const auto cleaned_time = fs::last_write_time(dir_ + "/dense/cleaned.ply");
  ASSERT_FALSE(fs::exists(dir_ + "/masks"));

  std::unique_ptr<ModelScreen> screen = Open();
  ASSERT_TRUE(screen);
  ASSERT_TRUE(screen->layers().fused);
  const ModelLayer shown = screen->layer();
  const Status outcome = RunStepButton(screen.get(), "Hull");
  EXPECT_FALSE(outcome.ok());
  // The screen says the step failed and why: the first shot's mask, by path.
  const std::string& message = screen->message();
  RecordProperty("message", message);
  EXPECT_NE(message.find("hull did not finish"), std::string::npos) << message;
  EXPECT_NE(message.find(dir_ + "/masks/" + truth_->names[0] + ".png is missing"), std::string::npos) << message;
  EXPECT_NE(message.find("Segment"), std::string::npos) << message;
  // Nothing written, nothing lost, the screen as it was.
  EXPECT_FALSE(fs::exists(dir_ + "/hull"));
  EXPECT_FALSE(fs::exists(dir_ + "/dense/filled.ply"));
  EXPECT_EQ(viewsphere_test::ReadText(dir_ + "/dense/fused.ply"), fused_bytes);
  EXPECT_EQ(viewsphere_test::ReadText(dir_ + "/dense/cleaned.ply"), cleaned_bytes);
  EXPECT_EQ(fs::last_write_time(dir_ + "/dense/fused.ply"), fused_time);
  EXPECT_EQ(fs::last_write_time(dir_ + "/dense/cleaned.ply"), cleaned_time);
  ASSERT_TRUE(screen->layers().fused);
  EXPECT_EQ(screen->layers().fused->points_.size(), fused.points_.size());
  EXPECT_EQ(screen->layer(), shown);
  EXPECT_FALSE(screen->layers().mesh);
  // The panel shows the message: the frame is drawn and the next step starts.
  EXPECT_FALSE(screen->steps().running());
}

// The silhouette chain from the window, no strokes: Segment (the automatic
// masks), Hull, Mesh (the hull's own mesh: there is no dense cloud), Measure
// (the EXIF scale the synthetic shots carry, on the hull as measure takes it
// without a cleaned cloud): the object's height.
TEST_F(ShotsViewTest, SegmentHullMeshAndMeasureFromTheWindowGiveTheObjectsHeight) {
  std::unique_ptr<ModelScreen> screen = Open();
  ASSERT_TRUE(screen);
  EXPECT_FALSE(screen->layers().dimensions_mm);
  Status outcome = RunStepButton(screen.get(), "Segment");
  ASSERT_TRUE(outcome.ok()) << outcome.ToString() << " " << screen->steps().progress().last_line;
  EXPECT_NE(screen->message().find("segment done"), std::string::npos) << screen->message();
  EXPECT_EQ(nlohmann::json::parse(viewsphere_test::ReadText(dir_ + "/masks/segment.json"))["method"], "automatic");
  outcome = RunStepButton(screen.get(), "Hull");
  ASSERT_TRUE(outcome.ok()) << outcome.ToString() << " " << screen->steps().progress().last_line;
  ASSERT_TRUE(screen->layers().mesh);
  EXPECT_EQ(screen->layers().mesh_source, "hull/hull.ply");
  EXPECT_EQ(screen->layer(), ModelLayer::kMesh);
  // Mesh without a dense cloud: the hull's own watertight mesh becomes the session's mesh.
  const size_t hull_vertices = screen->layers().mesh->vertices_.size();
  outcome = RunStepButton(screen.get(), "Mesh");
  ASSERT_TRUE(outcome.ok()) << outcome.ToString() << " " << screen->steps().progress().last_line;
  ASSERT_TRUE(fs::exists(dir_ + "/mesh/mesh.ply"));
  ASSERT_TRUE(screen->layers().mesh);
  EXPECT_EQ(screen->layers().mesh_source, "mesh/mesh.ply");
  EXPECT_EQ(screen->layers().mesh->vertices_.size(), hull_vertices);
  outcome = RunStepButton(screen.get(), "Measure");
  ASSERT_TRUE(outcome.ok()) << outcome.ToString() << " " << screen->steps().progress().last_line;
  EXPECT_NE(screen->message().find("measure done"), std::string::npos) << screen->message();
  const nlohmann::json measured = nlohmann::json::parse(viewsphere_test::ReadText(dir_ + "/measure.json"));
  EXPECT_EQ(measured["points_source"], "hull/hull.ply") << measured.dump(1);
  // The screen reloaded measure.json: its scale and the dimensions in the panel.
  ASSERT_TRUE(screen->layers().scale.has_value()) << screen->message();
  ASSERT_TRUE(screen->layers().dimensions_mm.has_value()) << screen->message();
  const double height_mm = screen->layers().dimensions_mm->z();
  const double true_mm = truth_->object_dimensions_mm.z();
  RecordProperty("height_mm", std::to_string(height_mm));
  RecordProperty("true_height_mm", std::to_string(true_mm));
  std::printf("window chain: height %.1f mm (true %.1f), width %.1f, depth %.1f (true %.1f x %.1f)\n", height_mm,
              true_mm, screen->layers().dimensions_mm->x(), screen->layers().dimensions_mm->y(),
              truth_->object_dimensions_mm.x(), truth_->object_dimensions_mm.y());
  EXPECT_NEAR(height_mm / true_mm, 1.0, 0.05);
}

// A strokes file the screen cannot read is said, and kept aside (not
// overwritten) when the first new stroke is saved.
TEST_F(ShotsViewTest, ADamagedStrokesFileIsKeptAsideNotOverwritten) {
  fs::create_directories(dir_ + "/masks");
  const std::string damaged = R"({"strokes": [{"image": "0001.jpg", "label": "objekt", "points": [[1, 1]]}]})";
  viewsphere_test::WriteBytes(dir_ + "/masks/scribbles.json", damaged);
  std::unique_ptr<ModelScreen> screen = Open();
  ASSERT_TRUE(screen);
  EXPECT_TRUE(screen->strokes().empty());
  Keys(screen.get(), "5");
  // A click is a dot of the pen's width at the pixel under the cursor.
  Drag(screen.get(), {Eigen::Vector2d(300.0, 150.0)}, 1);
  ASSERT_EQ(screen->strokes().size(), 1u) << screen->message();
  EXPECT_EQ(viewsphere_test::ReadText(dir_ + "/masks/scribbles.json.unreadable"), damaged);
  StatusOr<std::vector<Stroke>> saved = ReadStrokes(dir_ + "/masks/scribbles.json");
  ASSERT_TRUE(saved.ok()) << saved.status().ToString();
  ASSERT_EQ(saved->size(), 1u);
  EXPECT_EQ((*saved)[0].label, StrokeLabel::kBackground);
  ASSERT_EQ((*saved)[0].points.size(), 1u);
  EXPECT_LT(((*saved)[0].points[0] - Eigen::Vector2d(100.0, 50.0)).norm(), 1e-4);
  EXPECT_EQ((*saved)[0].image, truth_->names[0]);
}

// `viewsphere gui --offscreen --script`: the shots view by keys and a right
// drag, and the screenshot's JSON of it.
TEST_F(ShotsViewTest, TheGuiCommandsScriptDrawsAStrokeInTheShotsView) {
  const std::string script = dir_ + "/script.json";
  viewsphere_test::WriteBytes(script, R"({"steps": [
    {"key": "5"}, {"key": "]"}, {"key": "+"},
    {"drag": [[30, 30], [90, 30], [150, 60]], "button": "right"},
    {"screenshot": "shots.png"}
  ]})");
  const viewsphere_test::RunResult r = viewsphere_test::RunViewsphere(
      {"gui", "--session", dir_, "--offscreen", "--script", script, "--screenshots", dir_ + "/shots"},
      viewsphere_test::WithTimeout(120));
  ASSERT_EQ(r.exit_code, 0) << viewsphere_test::Describe(r);
  const nlohmann::json j = nlohmann::json::parse(viewsphere_test::ReadText(dir_ + "/shots/shots.json"));
  EXPECT_EQ(j["mode"], "shots");
  EXPECT_EQ(j["shots"]["shot"], truth_->names[1]);
  EXPECT_EQ(j["shots"]["index"], 1);
  EXPECT_EQ(j["shots"]["strokes"], 1);
  EXPECT_EQ(j["shots"]["mask_shown"], false);
  EXPECT_EQ(j["shots"]["pen"]["width_px"], 11.0);
  EXPECT_EQ(j["shots"]["image_rect"], nlohmann::json({0.0, 0.0, 960.0, 720.0}));
  StatusOr<std::vector<Stroke>> saved = ReadStrokes(dir_ + "/masks/scribbles.json");
  ASSERT_TRUE(saved.ok()) << saved.status().ToString();
  ASSERT_EQ(saved->size(), 1u);
  EXPECT_EQ((*saved)[0].label, StrokeLabel::kBackground);
  EXPECT_EQ((*saved)[0].width_px, 11.0);
  ASSERT_EQ((*saved)[0].points.size(), 3u);
  EXPECT_LT(((*saved)[0].points[2] - Eigen::Vector2d(50.0, 20.0)).norm(), 1e-4);
}

// The masks feed the window's cleanup as they feed `viewsphere clean`: an
// edit list with keep_masks replays on the screen to the CLI's cloud, and
// Clean with nothing edited runs keep_masks before the automatic cleanup.
TEST_F(ShotsViewTest, KeepMasksReplaysInTheWindowAsOnTheCli) {
  WriteTruthMasks();
  // A dense cloud: the sparse points and as many seeded points in the air
  // around them (the background the masks remove).
  StatusOr<SessionModel> session = LoadSessionModel(dir_, SessionModelNeeds{2, false, "test"});
  ASSERT_TRUE(session.ok()) << session.status().ToString();
  open3d::geometry::PointCloud fused;
  Eigen::AlignedBox3d box;
  for (const auto& [id, point] : session->model.points3D) {
    fused.points_.push_back(point.xyz);
    fused.colors_.emplace_back(point.rgb[0] / 255.0, point.rgb[1] / 255.0, point.rgb[2] / 255.0);
    box.extend(point.xyz);
  }
  const size_t sparse = fused.points_.size();
  ASSERT_GT(sparse, 100u);
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (size_t i = 0; i < sparse; ++i) {
    const Eigen::Vector3d offset(u(rng), u(rng), u(rng));
    fused.points_.push_back(box.center() + box.sizes().cwiseProduct(offset));
    fused.colors_.emplace_back(0.5, 0.5, 0.5);
  }
  fs::create_directories(dir_ + "/dense");
  ASSERT_TRUE(WriteCloudPly(dir_ + "/dense/fused.ply", fused).ok());
  ASSERT_TRUE(WriteEditList(dir_ + "/dense/edits.json", {MaskEdit()}).ok());

  std::unique_ptr<ModelScreen> screen = Open();
  ASSERT_TRUE(screen);
  EXPECT_EQ(screen->layers().masks.size(), truth_->names.size());
  ASSERT_TRUE(screen->editor());
  ASSERT_EQ(screen->editor()->applied().size(), 1u) << ::testing::PrintToString(screen->layers().notes);
  const size_t on_screen = screen->editor()->num_points();
  std::printf("keep_masks in the window: %zu of %zu points kept\n", on_screen, fused.points_.size());
  // It did remove points and kept some (the air seen by two shots or more
  // goes, the table and the rest of the scene's sparse points partly stay).
  EXPECT_LT(on_screen, fused.points_.size() * 9 / 10);
  EXPECT_GT(on_screen, sparse / 4);
  const viewsphere_test::RunResult r = viewsphere_test::RunViewsphere(
      {"clean", dir_, "--edits", dir_ + "/dense/edits.json"}, viewsphere_test::WithTimeout(120));
  ASSERT_EQ(r.exit_code, 0) << viewsphere_test::Describe(r);
  StatusOr<open3d::geometry::PointCloud> cleaned = ReadCloudPly(dir_ + "/dense/cleaned.ply");
  ASSERT_TRUE(cleaned.ok()) << cleaned.status().ToString();
  EXPECT_EQ(cleaned->points_.size(), on_screen);

  // Nothing edited: Clean writes [keep_masks, automatic] for the step.
  fs::remove(dir_ + "/dense/edits.json");
  fs::remove(dir_ + "/dense/clean_edits.json");
  screen = Open();
  ASSERT_TRUE(screen);
  ASSERT_TRUE(screen->editor());
  ASSERT_TRUE(screen->editor()->Edits().empty());
  const Status outcome = RunStepButton(screen.get(), "Save edits + Clean [s]");
  EXPECT_TRUE(outcome.ok()) << outcome.ToString() << " " << screen->steps().progress().last_line;
  StatusOr<std::vector<CloudEdit>> written = ReadEditList(dir_ + "/dense/edits.json");
  ASSERT_TRUE(written.ok()) << written.status().ToString();
  ASSERT_EQ(written->size(), 2u);
  EXPECT_EQ(EditName((*written)[0]), "keep_masks");
  EXPECT_EQ(EditName((*written)[1]), "automatic");
}

TEST(StepRunnerTest, ProgressLinesGiveTheFraction) {
  EXPECT_DOUBLE_EQ(*ProgressFraction("dense: view 12/40 depth map"), 0.3);
  EXPECT_DOUBLE_EQ(*ProgressFraction("fusion 35%"), 0.35);
  EXPECT_FALSE(ProgressFraction("loading the model").has_value());
  EXPECT_FALSE(ProgressFraction("date 2026/12").has_value());  // 2026 > 12: not progress
}

}  // namespace
}  // namespace viewsphere
