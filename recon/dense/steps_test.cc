// Dense building blocks (COLMAP arrays, PLY, view selection) and the CPU
// PatchMatch + fusion on a rendered synthetic session against its exact
// ground truth (renderer depth, true surface).
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <open3d/geometry/PointCloud.h>

#include "fixtures/synthetic_session.h"
#include "recon/dense/depth_map_io.h"
#include "recon/cloud/ply.h"
#include "recon/dense/reconstruction.h"

namespace viewsphere {
namespace {
namespace fs = std::filesystem;

std::string TempDir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("vs_dense_test_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir.string();
}

std::string ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

TEST(ColmapArrayTest, WritesCOLMAPsLayoutAndReadsItBack) {
  const std::string dir = TempDir("array");
  cv::Mat mat(4, 5, CV_32FC3);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> uniform(-10.0f, 10.0f);
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 5; ++c) mat.at<cv::Vec3f>(r, c) = cv::Vec3f(uniform(rng), uniform(rng), uniform(rng));
  const std::string path = dir + "/a.bin";
  ASSERT_TRUE(WriteColmapArray(path, mat).ok());
  const std::string bytes = ReadBytes(path);
  // COLMAP's Mat<float>::Write: "width&height&depth&" then channel-planar floats.
  const std::string header = "5&4&3&";
  ASSERT_EQ(bytes.size(), header.size() + 5 * 4 * 3 * sizeof(float));
  EXPECT_EQ(bytes.substr(0, header.size()), header);
  float value = 0.0f;
  const size_t index = (1 * 4 + 2) * 5 + 3;  // channel 1, row 2, col 3
  std::memcpy(&value, bytes.data() + header.size() + index * sizeof(float), sizeof(float));
  EXPECT_EQ(value, mat.at<cv::Vec3f>(2, 3)[1]);

  auto back = ReadColmapArray(path);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  ASSERT_EQ(back->type(), CV_32FC3);
  EXPECT_EQ(cv::norm(*back, mat, cv::NORM_INF), 0.0);

  cv::Mat depth(3, 2, CV_32F, cv::Scalar(1.5f));
  ASSERT_TRUE(WriteColmapArray(dir + "/d.bin", depth).ok());
  EXPECT_EQ(ReadBytes(dir + "/d.bin").substr(0, 6), "2&3&1&");
  EXPECT_FALSE(WriteColmapArray(dir + "/x.bin", cv::Mat(2, 2, CV_8U)).ok());
  fs::remove_all(dir);
}

TEST(ColmapArrayTest, BadFilesAreNamed) {
  const std::string dir = TempDir("array_bad");
  EXPECT_EQ(ReadColmapArray(dir + "/missing.bin").status().code(), StatusCode::kNotFound);
  std::ofstream(dir + "/text.bin") << "hello world";
  auto bad = ReadColmapArray(dir + "/text.bin");
  EXPECT_EQ(bad.status().code(), StatusCode::kCorrupt);
  EXPECT_NE(bad.status().message().find("text.bin"), std::string::npos);
  std::ofstream(dir + "/short.bin", std::ios::binary) << "4&4&1&" << std::string(10, '\0');
  EXPECT_EQ(ReadColmapArray(dir + "/short.bin").status().code(), StatusCode::kCorrupt);
  fs::remove_all(dir);
}

// Twelve cameras on a ring looking at the origin, radius 1.
SparseModel RingModel(int n, bool with_points) {
  SparseModel model;
  CameraIntrinsics k;
  k.model = "PINHOLE";
  k.width = 100;
  k.height = 100;
  k.params = {100, 100, 50, 50};
  model.cameras[1] = ModelCamera{1, k};
  for (int i = 0; i < n; ++i) {
    const double a = 2 * 3.14159265358979 * i / n;
    ModelImage image;
    image.image_id = i + 1;
    image.camera_id = 1;
    image.name = std::to_string(i) + ".png";
    image.cam_from_world = LookAt(Eigen::Vector3d(std::cos(a), std::sin(a), 0.0), Eigen::Vector3d::Zero(),
                                  Eigen::Vector3d::UnitZ());
    model.images[image.image_id] = image;
  }
  if (with_points) {
    // Points near the origin seen by every camera.
    for (int p = 0; p < 50; ++p) {
      ModelPoint3D point;
      point.point3D_id = p + 1;
      point.xyz = Eigen::Vector3d(0.01 * (p % 7), 0.01 * (p % 5), 0.01 * (p % 3));
      for (auto& [id, image] : model.images) {
        point.track.push_back({id, static_cast<uint32_t>(image.points2D.size())});
        image.points2D.push_back({Eigen::Vector2d(50, 50), point.point3D_id});
      }
      model.points3D[point.point3D_id] = point;
    }
  }
  return model;
}

TEST(ViewSelectionTest, PrefersModerateAnglesWithSharedPoints) {
  ViewSelectionOptions options;
  options.num_neighbors = 2;
  for (bool with_points : {true, false}) {
    const SparseModel model = RingModel(24, with_points);  // 15 degrees apart
    const auto selected = SelectSourceViews(model, options, Eigen::Vector3d::Zero());
    ASSERT_EQ(selected.size(), 24u);
    // The ring neighbours at +-15 degrees (theta0 = 10) beat +-30 and beyond.
    const auto& first = selected.at(1);
    ASSERT_EQ(first.size(), 2u) << with_points;
    EXPECT_EQ(std::min(first[0], first[1]), 2u);
    EXPECT_EQ(std::max(first[0], first[1]), 24u);
  }
  // Too few shared points: no neighbours.
  SparseModel few = RingModel(6, true);
  while (few.points3D.size() > 3) few.points3D.erase(few.points3D.begin());
  for (auto& [id, image] : few.images)
    for (ModelPoint2D& p : image.points2D)
      if (!few.points3D.count(p.point3D_id)) p.point3D_id = kInvalidPoint3DId;
  EXPECT_TRUE(SelectSourceViews(few, options).at(1).empty());
}

// A SIMPLE_RADIAL image is undistorted to the pinhole with the same K: a blob
// drawn at a point's distorted pixel ends up at its pinhole pixel.
TEST(PrepareDenseViewTest, UndistortsToPinholeAndTakesTheDepthRangeFromTheBox) {
  const std::string dir = TempDir("undistort");
  const double f = 150.0, cx = 100.0, cy = 75.0, k = 0.2;
  const Eigen::Vector2d normalised(0.5, 0.3);
  const double factor = 1.0 + k * normalised.squaredNorm();
  // COLMAP pixel coordinates; array coordinates are 0.5 smaller.
  const Eigen::Vector2d distorted = f * factor * normalised + Eigen::Vector2d(cx, cy);
  const Eigen::Vector2d pinhole = f * normalised + Eigen::Vector2d(cx, cy);
  cv::Mat image(150, 200, CV_8UC3, cv::Scalar(0, 0, 0));
  cv::circle(image, cv::Point2d(distorted.x() - 0.5, distorted.y() - 0.5), 3, cv::Scalar(255, 255, 255), cv::FILLED,
             cv::LINE_AA, 0);
  ASSERT_TRUE(cv::imwrite(dir + "/a.png", image));

  SessionModel session;
  session.session_dir = dir;
  CameraIntrinsics camera;
  camera.model = "SIMPLE_RADIAL";
  camera.width = 200;
  camera.height = 150;
  camera.params = {f, cx, cy, k};
  session.model.cameras[1] = ModelCamera{1, camera};
  ModelImage model_image;
  model_image.image_id = 1;
  model_image.camera_id = 1;
  model_image.name = "a.png";
  session.model.images[1] = model_image;
  session.image_paths[1] = dir + "/a.png";
  ObjectVolume volume;
  volume.center = Eigen::Vector3d(0.0, 0.0, 2.0);
  volume.box_min = Eigen::Vector3d::Constant(-0.5);
  volume.box_max = Eigen::Vector3d::Constant(0.5);
  session.volume = volume;
  DenseOptions options;
  options.box_margin = 0.0;
  auto view = PrepareDenseView(session, 1, options);
  ASSERT_TRUE(view.ok()) << view.status().ToString();
  ASSERT_EQ(view->width(), 200);
  EXPECT_DOUBLE_EQ(view->fx, f);
  EXPECT_DOUBLE_EQ(view->cx, cx);
  // Box corners at z = 1.5 and 2.5.
  EXPECT_NEAR(view->min_depth, 1.5, 1e-9);
  EXPECT_NEAR(view->max_depth, 2.5, 1e-9);
  // The ROI is the box's projection: the centre is in, a far corner is out.
  EXPECT_EQ(view->roi.at<uint8_t>(75, 100), 255);
  EXPECT_EQ(view->roi.at<uint8_t>(2, 2), 0);
  const cv::Moments m = cv::moments(view->gray, false);
  ASSERT_GT(m.m00, 0.0);
  EXPECT_NEAR(m.m10 / m.m00, pinhole.x() - 0.5, 0.5);
  EXPECT_NEAR(m.m01 / m.m00, pinhole.y() - 0.5, 0.5);
  EXPECT_GT((distorted - pinhole).norm(), 5.0);  // the test means something
  fs::remove_all(dir);
}

// The CPU backend on a rendered session: depth maps against the renderer's
// ground truth and the fused cloud against the true surface. One test, so the
// session is rendered and reconstructed once per process.
TEST(DenseSyntheticTest, DepthMatchesRendererAndCloudMatchesSurface) {
  const std::string dir = TempDir("synthetic") + "/session";
  // 10 + 6 views, the ring's 36 degrees apart: sparse, as a quick capture is.
  SyntheticSessionOptions so = SmallSessionOptions(320, 240, 300.0, 10, 6, 1500);
  auto session = MakeDefaultSyntheticSession(dir, so);
  ASSERT_TRUE(session.ok()) << session.status().ToString();
  const SyntheticWorld& world = *session->world;
  const SyntheticSessionTruth* truth = &session->truth;

  DenseOptions options;
  options.backend = DenseBackend::kCpu;
  options.max_image_size = 320;
  int progress_lines = 0;
  auto summary = RunDenseReconstruction(dir, options, [&](const std::string& line) {
    if (line.find("dense: view") == 0) ++progress_lines;
  });
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  EXPECT_EQ(summary->backend, "cpu");
  EXPECT_EQ(progress_lines, 16);
  EXPECT_EQ(summary->num_views_with_depth, 16);
  EXPECT_EQ(summary->width, 320);

  // Depth maps (model units) against the renderer's depth (metres) * scale.
  const double scale = truth->model_from_world.scale;
  const double object_size_m = truth->object_dimensions_mm.maxCoeff() / 1000.0;
  // 1 % of the object size: 2 mm on the 20 cm object, 1.4 pixels at 0.42 m.
  const double tolerance_m = 0.01 * object_size_m;
  long object_pixels = 0, estimated = 0, within = 0, within_half = 0, off_object = 0;
  for (size_t v = 0; v < truth->image_names.size(); ++v) {
    auto gt = session->renderer->Render(world, truth->intrinsics, truth->cam_from_world[v], so.render);
    ASSERT_TRUE(gt.ok());
    const std::string name = truth->image_names[v];
    auto depth = ReadColmapArray(dir + "/dense/stereo/depth_maps/" + name + ".geometric.bin");
    ASSERT_TRUE(depth.ok()) << depth.status().ToString();
    auto normal = ReadColmapArray(dir + "/dense/stereo/normal_maps/" + name + ".geometric.bin");
    ASSERT_TRUE(normal.ok()) << normal.status().ToString();
    ASSERT_EQ(depth->size(), gt->depth.size());
    ASSERT_EQ(normal->channels(), 3);
    for (int r = 0; r < depth->rows; ++r)
      for (int c = 0; c < depth->cols; ++c) {
        const float d = depth->at<float>(r, c);
        const bool object = gt->mask.at<uint8_t>(r, c) != 0;
        if (d > 0.0f) {
          const cv::Vec3f n = normal->at<cv::Vec3f>(r, c);
          EXPECT_NEAR(cv::norm(n), 1.0, 1e-3);
          const cv::Vec3f ray((c + 0.5f - 160.0f) / 300.0f, (r + 0.5f - 120.0f) / 300.0f, 1.0f);
          EXPECT_LT(n.dot(ray), 0.0f);  // faces the camera
        }
        if (!object) {
          off_object += d > 0.0f;
          continue;
        }
        ++object_pixels;
        if (!(d > 0.0f)) continue;
        ++estimated;
        const double error = std::abs(d / scale - gt->depth.at<float>(r, c));
        within += error < tolerance_m;
        within_half += error < 0.5 * tolerance_m;
      }
  }
  const double coverage = double(estimated) / object_pixels, inliers = double(within) / estimated;
  std::printf("depth: %.3f of object pixels estimated, %.3f of them within %.1f mm, %.3f within %.1f mm; %ld "
              "off-object depths\n",
              coverage, inliers, 1000 * tolerance_m, double(within_half) / estimated, 500 * tolerance_m, off_object);
  // Measured 0.62 / 0.94 / 0.84 (edges and grazing parts carry the errors).
  EXPECT_GT(coverage, 0.55);
  EXPECT_GT(inliers, 0.9);
  EXPECT_GT(double(within_half) / estimated, 0.75);
  EXPECT_LT(off_object, estimated / 20);

  // Fused cloud against the true object surface at tau = 1 % of the object size.
  auto cloud = ReadCloudPly(summary->fused_path);
  ASSERT_TRUE(cloud.ok()) << cloud.status().ToString();
  ASSERT_EQ(cloud->points_.size(), summary->num_points);
  ASSERT_EQ(cloud->normals_.size(), summary->num_points);
  ASSERT_EQ(cloud->colors_.size(), summary->num_points);
  std::vector<Eigen::Vector3d> points, reference;
  points = cloud->points_;
  for (const SurfaceSample& s : world.SampleSurface(50000, 5, true))
    reference.push_back(truth->model_from_world.Apply(s.position));
  const CloudAccuracy acc = EvaluatePointCloud(points, reference, 0.01 * object_size_m * scale);
  std::printf("fused %zu points: accuracy %.3f completeness %.3f F %.3f\n", points.size(), acc.accuracy,
              acc.completeness, acc.fscore);
  // Measured 0.990 / 0.60 / 0.75 with 16 views at 320x240 (bench_dense: F 0.99 with 50 views).
  EXPECT_GT(acc.accuracy, 0.97);
  EXPECT_GT(acc.completeness, 0.55);
  EXPECT_GT(acc.fscore, 0.7);

  // The workspace colmap stereo_fusion reads.
  for (const char* file : {"sparse/cameras.bin", "sparse/images.bin", "sparse/points3D.bin", "stereo/fusion.cfg",
                           "stereo/patch-match.cfg"})
    EXPECT_TRUE(fs::is_regular_file(fs::path(dir) / "dense" / file)) << file;
  auto workspace = ReadSparseModel(dir + "/dense/sparse");
  ASSERT_TRUE(workspace.ok()) << workspace.status().ToString();
  EXPECT_TRUE(workspace->Validate().ok());
  EXPECT_EQ(workspace->cameras.begin()->second.intrinsics.model, "PINHOLE");
  fs::remove_all(fs::path(dir).parent_path());
}

}  // namespace
}  // namespace viewsphere
