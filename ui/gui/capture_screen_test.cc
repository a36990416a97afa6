// The capture screen: the hint arrow points where the person must go in
// their own image (rolled camera included) and shrinks toward the target;
// the banner, the strip and the icosahedron carry the loop's data into the
// pixels, and so do the feedback lines (and the screenshot JSON lists them);
// buttons and keys give the actions (headless ImGui on llvmpipe).
#include "ui/gui/capture_screen.h"

#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include <opencv2/imgcodecs.hpp>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "guidance/live_feedback.h"
#include "ui/gui/capture_app.h"
#include "ui/gui/figures.h"
#include "ui/gui/test_util.h"

namespace viewsphere {
namespace {

constexpr double kPi = 3.14159265358979323846;

// A camera of the ring, at `azimuth`/`elevation` (degrees) and `distance` object radii, looking at the centre.
Rigid3d RingCamera(double azimuth, double elevation, double distance, double roll_deg = 0.0) {
  SphericalPose pose;
  pose.azimuth_deg = azimuth;
  pose.elevation_deg = elevation;
  pose.distance = distance;
  const Rigid3d upright = LookAt(PositionFromSpherical(pose), Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ());
  // Roll about the optical axis (positive: the image turns clockwise as seen by the person).
  const Eigen::Quaterniond roll(Eigen::AngleAxisd(roll_deg * kPi / 180.0, Eigen::Vector3d::UnitZ()));
  return Rigid3d(roll * upright.rotation, roll * upright.translation);
}

ObjectFrame UnitFrame() {
  ObjectFrame frame;  // centre 0, axes = world, radius 1
  return frame;
}

Hint HorizontalHint(const ObjectFrame& frame, double from_azimuth, double to_azimuth, double to_elevation = 10.0,
                    double to_distance = 4.0) {
  Hint hint;
  hint.kind = HintKind::kHorizontal;
  hint.from.azimuth_deg = from_azimuth;
  hint.from.elevation_deg = 10.0;
  hint.from.distance = 4.0;
  hint.target.azimuth_deg = to_azimuth;
  hint.target.elevation_deg = to_elevation;
  hint.target.distance = to_distance;
  FinishHint(frame, HintOptions(), &hint);
  return hint;
}

TEST(HintArrowTest, PointsWhereThePersonMustGoInTheirOwnImage) {
  const ObjectFrame frame = UnitFrame();
  const HintOptions options;
  const Rigid3d camera = RingCamera(0.0, 10.0, 4.0);
  // Counter-clockwise seen from above is to the right for a camera looking in.
  const HintArrow right = ComputeHintArrow(camera, frame, HorizontalHint(frame, 0.0, 30.0), options);
  ASSERT_TRUE(right.valid);
  EXPECT_GT(right.direction.x(), 0.95) << right.direction.transpose();
  EXPECT_NE(right.words.find("right"), std::string::npos) << right.words;
  const HintArrow left = ComputeHintArrow(camera, frame, HorizontalHint(frame, 0.0, -30.0), options);
  EXPECT_LT(left.direction.x(), -0.95) << left.direction.transpose();
  // Higher: up in the image (y down).
  const HintArrow up = ComputeHintArrow(camera, frame, HorizontalHint(frame, 0.0, 0.0, 45.0), options);
  EXPECT_LT(up.direction.y(), -0.9) << up.direction.transpose();
  // A camera rolled 90°: "right around the object" is along the image's vertical.
  const HintArrow rolled = ComputeHintArrow(RingCamera(0.0, 10.0, 4.0, 90.0), frame, HorizontalHint(frame, 0.0, 30.0),
                                            options);
  EXPECT_GT(std::abs(rolled.direction.y()), 0.95) << rolled.direction.transpose();
  // Upside down: mirrored.
  const HintArrow flipped = ComputeHintArrow(RingCamera(0.0, 10.0, 4.0, 180.0), frame,
                                             HorizontalHint(frame, 0.0, 30.0), options);
  EXPECT_LT(flipped.direction.x(), -0.95) << flipped.direction.transpose();
}

TEST(HintArrowTest, ShrinksTowardTheTargetAndSaysWhenThere) {
  const ObjectFrame frame = UnitFrame();
  const HintOptions options;
  const Hint hint = HorizontalHint(frame, 0.0, 40.0);
  const HintArrow far = ComputeHintArrow(RingCamera(0.0, 10.0, 4.0), frame, hint, options);
  const HintArrow nearer = ComputeHintArrow(RingCamera(25.0, 10.0, 4.0), frame, hint, options);
  const HintArrow there = ComputeHintArrow(RingCamera(39.0, 10.0, 4.1), frame, hint, options);
  EXPECT_NEAR(far.angle_to_target_deg, 40.0 * std::cos(10.0 * kPi / 180.0), 1.0);
  EXPECT_GT(far.length_fraction, nearer.length_fraction);
  EXPECT_FALSE(far.at_target);
  EXPECT_FALSE(nearer.at_target);
  EXPECT_TRUE(there.at_target);
  // At the right angle but too far away is not there.
  EXPECT_FALSE(ComputeHintArrow(RingCamera(40.0, 10.0, 6.0), frame, hint, options).at_target);
  // No target (start, complete): no arrow.
  Hint start;
  EXPECT_FALSE(ComputeHintArrow(RingCamera(0.0, 10.0, 4.0), frame, start, options).valid);
}

class CaptureScreenTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    StatusOr<std::unique_ptr<HeadlessGui>> gui = MakeHeadlessGui();
    ASSERT_TRUE(gui.ok()) << gui.status().ToString();
    gui_ = gui->release();
  }
  static void TearDownTestSuite() { delete gui_; }
  static CaptureScreen Screen() { return CaptureScreen(gui_->layer.get(), gui_->renderer.get()); }

  // A localized live pose at azimuth 0 and a hint toward `to_azimuth`, faces
  // with certainty f / 19, and shots of each status.
  static CaptureScreenData Data(double to_azimuth, bool would_register) {
    CaptureScreenData data;
    data.preview = cv::Mat(480, 640, CV_8UC3, cv::Scalar(120, 110, 100));
    data.has_frame = true;
    data.frame = UnitFrame();
    data.hint = HorizontalHint(data.frame, 0.0, to_azimuth);
    LivePose live;
    live.localized = true;
    live.would_register = would_register;
    live.message = would_register ? "" : "too few model points in view";
    live.cam_from_world = RingCamera(0.0, 10.0, 4.0);
    data.live = live;
    for (int f = 0; f < Icosahedron::kNumFaces; ++f) {
      FaceCertainty c;
      c.face = f;
      c.certainty = f / 19.0;
      c.reachable = f < 15;
      data.faces.push_back(c);
    }
    const ShotStatus statuses[] = {ShotStatus::kRegistered, ShotStatus::kRegistered, ShotStatus::kRejected,
                                   ShotStatus::kFailed, ShotStatus::kCaptured};
    for (int i = 0; i < 5; ++i) {
      ShotTile tile;
      tile.id = i + 1;
      tile.status = statuses[i];
      tile.reason = tile.status == ShotStatus::kRejected ? "upside down" : "";
      data.shots.push_back(tile);
    }
    data.last_status = ShotStatus::kRegistered;
    data.last_message = "registered (212 inliers)";
    return data;
  }

  static int CountColor(const cv::Mat& image, const Eigen::AlignedBox2d& box, const Eigen::Vector3i& rgb,
                        int tolerance, Eigen::Vector2d* centroid = nullptr) {
    int n = 0;
    Eigen::Vector2d sum = Eigen::Vector2d::Zero();
    for (int row = std::max(0, static_cast<int>(box.min().y())); row < std::min(image.rows, static_cast<int>(box.max().y())); ++row)
      for (int col = std::max(0, static_cast<int>(box.min().x())); col < std::min(image.cols, static_cast<int>(box.max().x())); ++col) {
        const cv::Vec3b p = image.at<cv::Vec3b>(row, col);
        if (std::abs(p[2] - rgb.x()) <= tolerance && std::abs(p[1] - rgb.y()) <= tolerance &&
            std::abs(p[0] - rgb.z()) <= tolerance) {
          ++n;
          sum += Eigen::Vector2d(col + 0.5, row + 0.5);
        }
      }
    if (centroid && n > 0) *centroid = sum / n;
    return n;
  }

  static HeadlessGui* gui_;
};
HeadlessGui* CaptureScreenTest::gui_ = nullptr;

TEST_F(CaptureScreenTest, TheArrowOnTheImagePointsToTheHintsSide) {
  CaptureScreen screen = Screen();
  for (const double to_azimuth : {30.0, -30.0}) {
    StatusOr<CaptureScreen::Frame> frame = screen.Draw(Data(to_azimuth, true), GuiInput(), 1280, 720);
    ASSERT_TRUE(frame.ok()) << frame.status().ToString();
    ASSERT_EQ(frame->image.cols, 1280);
    if (const char* dir = std::getenv("VIEWSPHERE_SCREENSHOTS"))
      cv::imwrite(std::string(dir) + "/capture_arrow_" + std::to_string(static_cast<int>(to_azimuth)) + ".png",
                  frame->image);
    const CaptureScreenLayout& layout = screen.layout();
    ASSERT_TRUE(layout.arrow.valid);
    Eigen::Vector2d centroid;
    // The middle band of the image (the words above it are in the arrow's colour too).
    const Eigen::Vector2d c = layout.preview.center();
    const Eigen::AlignedBox2d band(Eigen::Vector2d(layout.preview.min().x(), c.y() - 120),
                                   Eigen::Vector2d(layout.preview.max().x(), c.y() + 120));
    const int pixels = CountColor(frame->image, band, ArrowColor(), 12, &centroid);
    EXPECT_GT(pixels, 800) << "azimuth " << to_azimuth;
    // Measured on the pixels: the arrow's mass lies on the hint's side of the image centre.
    const double offset = centroid.x() - layout.preview.center().x();
    if (to_azimuth > 0) EXPECT_GT(offset, 30.0) << centroid.transpose();
    else EXPECT_LT(offset, -30.0) << centroid.transpose();
    EXPECT_LT(std::abs(centroid.y() - layout.preview.center().y()), 20.0) << centroid.transpose();
  }
}

TEST_F(CaptureScreenTest, AMonoCamerasFrameIsShownToo) {
  CaptureScreen screen = Screen();
  CaptureScreenData data = Data(30.0, true);
  data.preview = cv::Mat(480, 640, CV_8UC1, cv::Scalar(200));
  StatusOr<CaptureScreen::Frame> frame = screen.Draw(data, GuiInput(), 1280, 720);
  ASSERT_TRUE(frame.ok()) << frame.status().ToString();
  const Eigen::Vector2d corner = screen.layout().preview.max() - Eigen::Vector2d(20, 20);
  const cv::Vec3b p = frame->image.at<cv::Vec3b>(static_cast<int>(corner.y()), static_cast<int>(corner.x()));
  EXPECT_EQ(p, cv::Vec3b(200, 200, 200));
}

TEST_F(CaptureScreenTest, TheBannerSaysWhetherAShotHereWouldRegister) {
  CaptureScreen screen = Screen();
  StatusOr<CaptureScreen::Frame> yes = screen.Draw(Data(30.0, true), GuiInput(), 1280, 720);
  ASSERT_TRUE(yes.ok());
  const Eigen::AlignedBox2d banner = screen.layout().banner;
  const double area = banner.volume();
  EXPECT_GT(CountColor(yes->image, banner, WouldRegisterColor(), 25), 0.5 * area);
  EXPECT_LT(CountColor(yes->image, banner, WouldNotRegisterColor(), 25), 0.05 * area);
  StatusOr<CaptureScreen::Frame> no = screen.Draw(Data(30.0, false), GuiInput(), 1280, 720);
  ASSERT_TRUE(no.ok());
  EXPECT_GT(CountColor(no->image, banner, WouldNotRegisterColor(), 25), 0.5 * area);
  EXPECT_LT(CountColor(no->image, banner, WouldRegisterColor(), 25), 0.05 * area);
}

TEST_F(CaptureScreenTest, TheStripShowsEveryShotInItsStatusColour) {
  CaptureScreen screen = Screen();
  const CaptureScreenData data = Data(30.0, true);
  StatusOr<CaptureScreen::Frame> frame = screen.Draw(data, GuiInput(), 1280, 720);
  ASSERT_TRUE(frame.ok());
  ASSERT_EQ(screen.layout().tiles.size(), data.shots.size());
  for (size_t i = 0; i < data.shots.size(); ++i) {
    const Eigen::AlignedBox2d& tile = screen.layout().tiles[i];
    ASSERT_FALSE(tile.isEmpty()) << i;
    EXPECT_GT(CountColor(frame->image, tile, StatusColor(data.shots[i].status), 10), 0.5 * tile.volume())
        << "shot " << data.shots[i].id;
  }
  // Thirty shots still all fit, smaller.
  CaptureScreenData many = data;
  for (int id = 6; id <= 30; ++id) {
    ShotTile tile;
    tile.id = id;
    tile.status = id % 3 == 0 ? ShotStatus::kFailed : ShotStatus::kRegistered;
    many.shots.push_back(tile);
  }
  StatusOr<CaptureScreen::Frame> crowded = screen.Draw(many, GuiInput(), 1280, 720);
  ASSERT_TRUE(crowded.ok());
  ASSERT_EQ(screen.layout().tiles.size(), 30u);
  for (size_t i = 0; i < many.shots.size(); ++i) {
    const Eigen::AlignedBox2d& tile = screen.layout().tiles[i];
    ASSERT_FALSE(tile.isEmpty()) << i;
    EXPECT_LE(tile.max().x(), screen.layout().preview.max().x() + 64);
    EXPECT_GT(CountColor(crowded->image, tile, StatusColor(many.shots[i].status), 10), 0.5 * tile.volume())
        << "shot " << many.shots[i].id;
  }
}

TEST_F(CaptureScreenTest, TheIcosahedronShowsTheFacesCertainties) {
  CaptureScreen screen = Screen();
  StatusOr<CaptureScreen::Frame> frame = screen.Draw(Data(30.0, true), GuiInput(), 1280, 720);
  ASSERT_TRUE(frame.ok());
  const Eigen::AlignedBox2d widget = screen.layout().icosahedron;
  // Seen from the camera's side (azimuth 0, elevation 10): several band faces
  // of different certainty, each a patch of its colour.
  int faces_seen = 0;
  for (int f = 5; f < 15; ++f) {
    const Eigen::Vector3f c = 255.0f * CertaintyColor(f / 19.0);
    faces_seen += CountColor(frame->image, widget, Eigen::Vector3i(std::lround(c.x()), std::lround(c.y()),
                                                                   std::lround(c.z())), 3) > 200;
  }
  EXPECT_GE(faces_seen, 3);
}

// The small 3D view: each registered camera's centre is drawn in the frustum
// colour, the live one in its own, each point in its colour, where the
// recorded view camera projects them (the view is shown 1:1 in its box); with
// no model none of them is there. Redrawn only when the model or the live
// pose changed.
TEST_F(CaptureScreenTest, TheModelViewShowsThePointsAndTheCamerasFrusta) {
  const Eigen::Vector3i point_rgb(250, 230, 30);
  auto model = std::make_shared<CaptureModelView>();
  const std::vector<Eigen::Vector3d> points = {{0.0, 0.0, 0.0}, {0.4, 0.0, 0.2}, {0.0, 0.4, 0.4}};
  for (const Eigen::Vector3d& x : points) {
    model->points.push_back(x);
    model->colors.push_back(point_rgb.cast<float>() / 255.0f);
  }
  for (double azimuth : {60.0, 120.0, 180.0, -120.0}) {
    FigureCamera camera;
    camera.cam_from_world = RingCamera(azimuth, 20.0, 4.0);
    camera.color = ModelViewCameraColor().cast<float>() / 255.0f;
    model->cameras.push_back(camera);
  }
  CaptureScreenData data = Data(30.0, true);  // live at azimuth 0
  data.model = model;
  data.model_revision = 1;

  CaptureScreen screen = Screen();
  StatusOr<CaptureScreen::Frame> frame = screen.Draw(data, GuiInput(), 1280, 720);
  ASSERT_TRUE(frame.ok()) << frame.status().ToString();
  const CaptureScreenLayout layout = screen.layout();
  ASSERT_FALSE(layout.model_view.isEmpty());
  EXPECT_EQ(layout.model_view_cameras, 4);
  EXPECT_EQ(layout.model_view_points, 3);
  const ViewCamera view = layout.model_view_camera;
  EXPECT_NEAR(layout.model_view.sizes().x(), view.width, 0.5);
  EXPECT_NEAR(layout.model_view.sizes().y(), view.height, 0.5);
  EXPECT_GE(layout.model_view.min().y(), layout.icosahedron.max().y());
  // The closest colour to `rgb` within a pixel of where `x` projects (lines and
  // points are antialiased), as the largest channel difference.
  auto distance_at = [&](const cv::Mat& image, const Eigen::Vector3d& x, const Eigen::Vector3i& rgb) {
    const std::optional<Eigen::Vector2d> uv = view.Project(x);
    if (!uv) return 999;
    const int col = static_cast<int>(layout.model_view.min().x() + std::floor(uv->x()));
    const int row = static_cast<int>(layout.model_view.min().y() + std::floor(uv->y()));
    int best = 999;
    for (int dr = -1; dr <= 1; ++dr)
      for (int dc = -1; dc <= 1; ++dc) {
        if (!layout.model_view.contains(Eigen::Vector2d(col + dc + 0.5, row + dr + 0.5))) continue;
        const cv::Vec3b p = image.at<cv::Vec3b>(row + dr, col + dc);
        best = std::min(best, std::max({std::abs(p[2] - rgb.x()), std::abs(p[1] - rgb.y()), std::abs(p[0] - rgb.z())}));
      }
    return best;
  };
  for (const FigureCamera& camera : model->cameras)
    EXPECT_LE(distance_at(frame->image, CameraCenter(camera.cam_from_world), ModelViewCameraColor()), 40)
        << CameraCenter(camera.cam_from_world).transpose();
  EXPECT_LE(distance_at(frame->image, CameraCenter(data.live->cam_from_world), ModelViewLiveColor()), 40);
  for (const Eigen::Vector3d& x : points) EXPECT_LE(distance_at(frame->image, x, point_rgb), 20) << x.transpose();

  // The same data again: the cached view, the same pixels.
  StatusOr<CaptureScreen::Frame> again = screen.Draw(data, GuiInput(), 1280, 720);
  ASSERT_TRUE(again.ok());
  cv::Mat diff;
  const cv::Rect box(static_cast<int>(layout.model_view.min().x()), static_cast<int>(layout.model_view.min().y()),
                     view.width, view.height);
  cv::absdiff((*frame).image(box), again->image(box), diff);
  EXPECT_EQ(cv::countNonZero(diff.reshape(1)), 0);
  // The live camera moved: redrawn, its frustum where it now is.
  data.live->cam_from_world = RingCamera(-60.0, 10.0, 3.0);
  StatusOr<CaptureScreen::Frame> moved = screen.Draw(data, GuiInput(), 1280, 720);
  ASSERT_TRUE(moved.ok());
  EXPECT_LE(distance_at(moved->image, CameraCenter(data.live->cam_from_world), ModelViewLiveColor()), 40);

  // No model: the view is there, blank of points and frusta.
  data.model = nullptr;
  StatusOr<CaptureScreen::Frame> blank = screen.Draw(data, GuiInput(), 1280, 720);
  ASSERT_TRUE(blank.ok());
  EXPECT_FALSE(screen.layout().model_view.isEmpty());
  EXPECT_EQ(screen.layout().model_view_cameras, 0);
  for (const FigureCamera& camera : model->cameras)
    EXPECT_GT(distance_at(blank->image, CameraCenter(camera.cam_from_world), ModelViewCameraColor()), 60);
  for (const Eigen::Vector3d& x : points) EXPECT_GT(distance_at(blank->image, x, point_rgb), 60);
}

TEST_F(CaptureScreenTest, ButtonsAndKeysGiveTheActions) {
  CaptureScreen screen = Screen();
  CaptureScreenData data = Data(30.0, true);
  data.can_remove_shots = true;
  ASSERT_TRUE(screen.Draw(data, GuiInput(), 1280, 720).ok());
  const Eigen::Vector2d shoot = screen.layout().shoot_button.center();
  GuiInput press;
  press.mouse_x = static_cast<float>(shoot.x());
  press.mouse_y = static_cast<float>(shoot.y());
  press.mouse_down[0] = true;
  StatusOr<CaptureScreen::Frame> down = screen.Draw(data, press, 1280, 720);
  ASSERT_TRUE(down.ok());
  EXPECT_FALSE(down->actions.shoot);  // a click is a press and a release
  GuiInput release = press;
  release.mouse_down[0] = false;
  StatusOr<CaptureScreen::Frame> up = screen.Draw(data, release, 1280, 720);
  ASSERT_TRUE(up.ok());
  EXPECT_TRUE(up->actions.shoot);
  EXPECT_FALSE(up->actions.finish);
  // Right click on the failed shot's tile asks to remove it.
  const Eigen::Vector2d tile = screen.layout().tiles[3].center();
  GuiInput right;
  right.mouse_x = static_cast<float>(tile.x());
  right.mouse_y = static_cast<float>(tile.y());
  right.mouse_down[1] = true;
  StatusOr<CaptureScreen::Frame> clicked = screen.Draw(data, right, 1280, 720);
  ASSERT_TRUE(clicked.ok());
  EXPECT_EQ(clicked->actions.remove_shot, 4);
  // Keys.
  GuiInput keys;
  keys.keys = " af";
  StatusOr<CaptureScreen::Frame> typed = screen.Draw(data, keys, 1280, 720);
  ASSERT_TRUE(typed.ok());
  EXPECT_TRUE(typed->actions.shoot);
  EXPECT_TRUE(typed->actions.toggle_auto);
  EXPECT_TRUE(typed->actions.finish);
  EXPECT_FALSE(typed->actions.undo);
  // A loop that cannot take shots back: Undo and remove do nothing.
  data.can_remove_shots = false;
  keys.keys = "u";
  StatusOr<CaptureScreen::Frame> refused = screen.Draw(data, keys, 1280, 720);
  ASSERT_TRUE(refused.ok());
  EXPECT_FALSE(refused->actions.undo);
  StatusOr<CaptureScreen::Frame> right_again = screen.Draw(data, right, 1280, 720);
  ASSERT_TRUE(right_again.ok());
  EXPECT_EQ(right_again->actions.remove_shot, -1);
}

TEST_F(CaptureScreenTest, TheFeedbackLinesAreDrawnAndListedInTheScreenshotsJson) {
  // A dark camera image held upside down at the hint's distance: guidance's
  // live feedback says exactly those two, and the screen shows and lists them.
  CaptureScreenData data = Data(30.0, true);
  data.preview = cv::Mat(480, 640, CV_8UC3, cv::Scalar(20, 20, 20));
  data.live->cam_from_world = RingCamera(0.0, 10.0, 4.0, 180.0);
  LiveFeedback feedback;
  data.feedback = feedback.Evaluate(data.preview, &*data.live, &data.frame, data.hint, nullptr).items;
  ASSERT_EQ(data.feedback.size(), 2u);
  EXPECT_EQ(data.feedback[0].kind, LiveFeedbackKind::kTooDark);
  EXPECT_EQ(data.feedback[1].kind, LiveFeedbackKind::kUpsideDown);

  CaptureScreen screen = Screen();
  StatusOr<CaptureScreen::Frame> frame = screen.Draw(data, GuiInput(), 1280, 720);
  ASSERT_TRUE(frame.ok()) << frame.status().ToString();
  const std::vector<Eigen::AlignedBox2d> lines = screen.layout().feedback_lines;
  ASSERT_EQ(lines.size(), 2u);
  for (const Eigen::AlignedBox2d& line : lines) {
    ASSERT_TRUE(screen.layout().preview.contains(line));
    EXPECT_GT(line.sizes().x(), 150.0);
    EXPECT_GT(CountColor(frame->image, line, FeedbackColor(), 30), 40);
  }
  EXPECT_LE(lines[0].max().y(), lines[1].min().y());

  const std::string dir = ::testing::TempDir() + "/capture_screen_feedback_" + std::to_string(::getpid());
  std::filesystem::create_directories(dir);
  ASSERT_TRUE(WriteCaptureScreenshot(dir + "/dark.png", frame->image, screen.layout(), data, "", false).ok());
  std::ifstream in(dir + "/dark.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  ASSERT_EQ(j["feedback"].size(), 2u) << j["feedback"];
  EXPECT_EQ(j["feedback"][0]["kind"], "too-dark");
  EXPECT_EQ(j["feedback"][0]["message"], "too dark: add light or open the aperture");
  EXPECT_EQ(j["feedback"][1]["kind"], "upside-down");
  EXPECT_EQ(j["feedback"][1]["line"][1].get<double>(), lines[1].min().y());
  std::filesystem::remove_all(dir);

  // Without feedback nothing there is in its colour.
  StatusOr<CaptureScreen::Frame> quiet = screen.Draw(Data(30.0, true), GuiInput(), 1280, 720);
  ASSERT_TRUE(quiet.ok());
  EXPECT_TRUE(screen.layout().feedback_lines.empty());
  for (const Eigen::AlignedBox2d& line : lines) EXPECT_EQ(CountColor(quiet->image, line, FeedbackColor(), 30), 0);
}

}  // namespace
}  // namespace viewsphere
