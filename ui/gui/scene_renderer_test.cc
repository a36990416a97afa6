// The scene renderer draws where ViewCamera projects, depth-tests, and the
// figures carry their data into the pixels (headless GL on llvmpipe).
#include "ui/gui/scene_renderer.h"

#include <cmath>

#include <gtest/gtest.h>

#include "ui/gui/figures.h"
#include "ui/gui/test_util.h"

namespace viewsphere {
namespace {

class SceneRendererTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    StatusOr<std::unique_ptr<HeadlessGui>> gui = MakeHeadlessGui();
    ASSERT_TRUE(gui.ok()) << gui.status().ToString();
    gui_ = gui->release();
    renderer_ = gui_->renderer.get();
  }
  static void TearDownTestSuite() { delete gui_; }
  // BGR pixel at the projection of `x` as RGB in [0, 255].
  static Eigen::Vector3d PixelAt(const cv::Mat& image, const ViewCamera& view, const Eigen::Vector3d& x) {
    const std::optional<Eigen::Vector2d> uv = view.Project(x);
    EXPECT_TRUE(uv.has_value());
    if (!uv) return Eigen::Vector3d::Constant(-1.0);
    const int col = static_cast<int>(std::floor(uv->x())), row = static_cast<int>(std::floor(uv->y()));
    EXPECT_TRUE(col >= 0 && row >= 0 && col < image.cols && row < image.rows) << uv->transpose();
    if (!(col >= 0 && row >= 0 && col < image.cols && row < image.rows)) return Eigen::Vector3d::Constant(-1.0);
    const cv::Vec3b bgr = image.at<cv::Vec3b>(row, col);
    return Eigen::Vector3d(bgr[2], bgr[1], bgr[0]);
  }
  static Eigen::Vector3d Rgb255(const Eigen::Vector3f& color) { return 255.0 * color.cast<double>(); }
  static HeadlessGui* gui_;
  static SceneRenderer* renderer_;
};
HeadlessGui* SceneRendererTest::gui_ = nullptr;
SceneRenderer* SceneRendererTest::renderer_ = nullptr;

ViewCamera SideView() {
  ViewCamera view;
  view.eye = Eigen::Vector3d(4.0, -3.0, 2.0);
  view.target = Eigen::Vector3d(0.0, 0.0, 0.3);
  view.width = 320;
  view.height = 240;
  return view;
}

TEST_F(SceneRendererTest, PointsAndTrianglesLandWhereTheCameraProjectsThem) {
  const ViewCamera view = SideView();
  Scene scene;
  scene.point_size_px = 5.0f;
  const std::vector<Eigen::Vector3d> points = {{0.0, 0.0, 0.0}, {0.5, 0.4, 0.6}, {-0.6, 0.2, -0.3}, {0.2, -0.7, 0.9}};
  const std::vector<Eigen::Vector3f> colors = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {1, 0, 1}};
  for (size_t i = 0; i < points.size(); ++i) scene.AddPoint(points[i], colors[i]);
  const Eigen::Vector3d a(-1.0, 1.0, -0.8), b(1.0, 1.5, -0.8), c(0.0, 2.0, 0.8);
  scene.AddTriangle(a, b, c, Eigen::Vector3f(1.0f, 0.5f, 0.0f));
  SceneRenderOptions options;
  options.msaa_samples = 1;
  StatusOr<cv::Mat> image = renderer_->Render(scene, view, options);
  ASSERT_TRUE(image.ok()) << image.status().ToString();
  ASSERT_EQ(image->cols, 320);
  ASSERT_EQ(image->rows, 240);
  for (size_t i = 0; i < points.size(); ++i)
    EXPECT_LT((PixelAt(*image, view, points[i]) - Rgb255(colors[i])).norm(), 2.0) << "point " << i;
  EXPECT_LT((PixelAt(*image, view, (a + b + c) / 3.0) - Eigen::Vector3d(255, 127.5, 0)).norm(), 2.0);
  // A pixel far from everything keeps the background.
  EXPECT_EQ(image->at<cv::Vec3b>(2, 2), cv::Vec3b(255, 255, 255));
}

TEST_F(SceneRendererTest, TheNearerTriangleWinsWhateverTheDrawingOrder) {
  const ViewCamera view = SideView();
  const Eigen::Vector3d toward_camera = (view.eye - view.target).normalized();
  auto square = [](Scene* scene, const Eigen::Vector3d& center, const Eigen::Vector3f& color) {
    const Eigen::Vector3d u(0.5, 0.5, 0.0), v(0.0, 0.0, 0.5);
    scene->AddTriangle(center - u - v, center + u - v, center + u + v, color);
    scene->AddTriangle(center - u - v, center + u + v, center - u + v, color);
  };
  const Eigen::Vector3d center(0.0, 0.0, 0.3);
  for (bool near_first : {true, false}) {
    Scene scene;
    if (near_first) square(&scene, center + 0.3 * toward_camera, Eigen::Vector3f(0, 1, 0));
    square(&scene, center, Eigen::Vector3f(1, 0, 0));
    if (!near_first) square(&scene, center + 0.3 * toward_camera, Eigen::Vector3f(0, 1, 0));
    StatusOr<cv::Mat> image = renderer_->Render(scene, view);
    ASSERT_TRUE(image.ok()) << image.status().ToString();
    EXPECT_LT((PixelAt(*image, view, center + 0.3 * toward_camera) - Eigen::Vector3d(0, 255, 0)).norm(), 2.0)
        << (near_first ? "near drawn first" : "near drawn last");
  }
}

TEST_F(SceneRendererTest, IcosahedronFacesShowTheCertaintyGuidanceReports) {
  const Icosahedron icosahedron;
  IcosahedronFigure figure;
  for (int f = 0; f < Icosahedron::kNumFaces; ++f) {
    FaceCertainty c;
    c.face = f;
    c.certainty = f / 19.0;
    c.reachable = f < 15;  // the bottom five face the table
    figure.faces.push_back(c);
  }
  figure.camera_direction = Eigen::Vector3d(1.0, 0.2, 0.3);
  const Scene scene = IcosahedronScene(icosahedron, figure);
  int checked = 0;
  for (const double elevation : {35.0, -35.0})
    for (const double azimuth : {0.0, 90.0, 180.0, 270.0}) {
      const ViewCamera view =
          ViewCamera::Orbit(Eigen::Vector3d::Zero(), 1.5, Eigen::Matrix3d::Identity(), azimuth, elevation, 400, 300);
      StatusOr<cv::Mat> image = renderer_->Render(scene, view);
      ASSERT_TRUE(image.ok()) << image.status().ToString();
      for (int f = 0; f < Icosahedron::kNumFaces; ++f) {
        const IcosahedronFace& face = icosahedron.face(f);
        const Eigen::Vector3d centroid = (icosahedron.vertices()[face.vertices[0]] +
                                          icosahedron.vertices()[face.vertices[1]] +
                                          icosahedron.vertices()[face.vertices[2]]) / 3.0;
        // Faces turned well toward the camera and not behind the marker.
        if (face.normal.dot((view.eye - centroid).normalized()) < 0.4) continue;
        if (face.normal.dot(figure.camera_direction->normalized()) > 0.9) continue;
        const Eigen::Vector3f expected = f < 15 ? CertaintyColor(f / 19.0) : UnreachableColor();
        EXPECT_LT((PixelAt(*image, view, centroid) - Rgb255(expected)).norm(), 4.0)
            << "face " << f << " seen from azimuth " << azimuth << ", elevation " << elevation;
        ++checked;
      }
    }
  EXPECT_GE(checked, 30);
  // The camera marker's dot, outside the sphere.
  const ViewCamera view =
      ViewCamera::Orbit(Eigen::Vector3d::Zero(), 1.5, Eigen::Matrix3d::Identity(), 10.0, 20.0, 400, 300);
  StatusOr<cv::Mat> image = renderer_->Render(scene, view);
  ASSERT_TRUE(image.ok());
  EXPECT_LT((PixelAt(*image, view, 1.45 * figure.camera_direction->normalized()) - Rgb255(CameraMarkerColor())).norm(),
            4.0);
}

TEST_F(SceneRendererTest, CertaintyColoursRunFromRedToGreenAndClamp) {
  EXPECT_GT(CertaintyColor(0.0).x(), 2.0f * CertaintyColor(0.0).y());
  EXPECT_GT(CertaintyColor(1.0).y(), 2.0f * CertaintyColor(1.0).x());
  EXPECT_EQ(CertaintyColor(-3.0), CertaintyColor(0.0));
  EXPECT_EQ(CertaintyColor(7.0), CertaintyColor(1.0));
  EXPECT_EQ(CertaintyColor(std::nan("")), CertaintyColor(0.0));
  // Ever greener, less red: green minus red grows with the certainty.
  auto greenness = [](double c) { return CertaintyColor(c).y() - CertaintyColor(c).x(); };
  for (int i = 0; i < 10; ++i) EXPECT_LT(greenness(i / 10.0), greenness((i + 1) / 10.0)) << i;
}

TEST_F(SceneRendererTest, AFrustumStartsAtItsCameraAndOpensAlongTheView) {
  const Rigid3d cam_from_world = LookAt(Eigen::Vector3d(2, 0, 1), Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ());
  Scene scene;
  scene.AddFrustum(cam_from_world, 0.5, 4.0 / 3.0, 1.0, Eigen::Vector3f(0, 0, 0));
  ASSERT_EQ(scene.line_positions.size(), 20u);  // 4 rays, 4 edges, 2 for the up marker
  const Eigen::Vector3d center = CameraCenter(cam_from_world);
  EXPECT_LT((scene.line_positions[0].cast<double>() - center).norm(), 1e-6);
  // Every corner lies 0.5 in front of the camera.
  for (int i = 1; i < 16; i += 4)
    EXPECT_NEAR((cam_from_world * scene.line_positions[i].cast<double>()).z(), 0.5, 1e-6);
}

TEST_F(SceneRendererTest, BadCamerasAreRefused) {
  ViewCamera view = SideView();
  view.width = 4;
  EXPECT_EQ(renderer_->Render(Scene(), view).status().code(), StatusCode::kInvalidArgument);
  view = SideView();
  view.target = view.eye;
  EXPECT_EQ(renderer_->Render(Scene(), view).status().code(), StatusCode::kInvalidArgument);
  view = SideView();
  view.vertical_fov_deg = 180.0;
  EXPECT_EQ(renderer_->Render(Scene(), view).status().code(), StatusCode::kInvalidArgument);
  SceneRenderOptions options;
  options.msaa_samples = 3;
  EXPECT_EQ(renderer_->Render(Scene(), SideView(), options).status().code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace viewsphere
