// Building blocks of the SfM engine on synthetic data with known answers:
// camera models, triangulation, absolute pose, two-view verification, bundle
// adjustment, pose comparison; SIFT and matching on a real image and its
// known warp; the database against the COLMAP database reader.
#include "recon/sfm/geometry.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>

#include "recon/sfm/colmap_database.h"
#include "recon/sfm/bundle.h"
#include "recon/sfm/camera.h"
#include "recon/sfm/database.h"
#include "recon/sfm/eval.h"
#include "recon/sfm/features.h"

namespace viewsphere {
namespace {

const std::string kTempleDir = std::string(VIEWSPHERE_SOURCE_DIR) + "/../shared/datasets/middlebury_templeSparseRing";

Rigid3d RandomPose(std::mt19937* rng, double radius) {
  // A camera on a sphere around the origin looking at it.
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::Vector3d eye(normal(*rng), normal(*rng), normal(*rng));
  eye = eye.normalized() * radius;
  return LookAt(eye, Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ());
}

std::vector<Eigen::Vector3d> RandomPoints(std::mt19937* rng, int n, double extent) {
  std::uniform_real_distribution<double> uniform(-extent, extent);
  std::vector<Eigen::Vector3d> points(n);
  for (Eigen::Vector3d& p : points) p = Eigen::Vector3d(uniform(*rng), uniform(*rng), uniform(*rng));
  return points;
}

Eigen::Vector2d Normalized(const Rigid3d& cam_from_world, const Eigen::Vector3d& X) {
  const Eigen::Vector3d p = cam_from_world * X;
  return p.head<2>() / p.z();
}

TEST(SfmCameraTest, PixelToNormalizedInvertsProjectionForEveryModel) {
  const std::vector<std::pair<SfmCameraModel, std::vector<double>>> cameras = {
      {SfmCameraModel::kSimplePinhole, {800, 320, 240}},
      {SfmCameraModel::kPinhole, {800, 810, 320, 240}},
      {SfmCameraModel::kSimpleRadial, {819.23, 504, 378, 0.032}},
      {SfmCameraModel::kRadial, {819.23, 504, 378, -0.08, 0.01}},
      {SfmCameraModel::kOpenCv, {800, 805, 320, 240, -0.1, 0.02, 0.001, -0.0005}},
  };
  for (const auto& [model, params] : cameras) {
    for (double x : {-0.5, -0.1, 0.0, 0.3, 0.6}) {
      for (double y : {-0.4, 0.0, 0.25}) {
        const Eigen::Vector2d normalized(x, y);
        const Eigen::Vector2d pixel = SfmProject(model, params, normalized);
        const Eigen::Vector2d back = SfmPixelToNormalized(model, params, pixel);
        EXPECT_NEAR((back - normalized).norm(), 0.0, 1e-9) << "model " << static_cast<int>(model);
      }
    }
  }
  CameraIntrinsics fisheye;
  fisheye.model = "OPENCV_FISHEYE";
  fisheye.width = 640;
  fisheye.height = 480;
  fisheye.params = {300, 300, 320, 240, 0, 0, 0, 0};
  EXPECT_FALSE(CheckSfmCamera(fisheye).ok());
}

// The engine's projection is OpenCV's model, which dense undistorts with
// (cv::initUndistortRectifyMap, cv::undistortPoints on OpenCvK and
// DistortionCoeffs): on a grid over a whole 1008x756 image, corners included,
// SfmProject agrees with cv::projectPoints, SfmPixelToNormalized inverts it,
// and cv::undistortPoints finds the same rays.
TEST(SfmCameraTest, ProjectionAgreesWithOpenCvUpToTheImageCorners) {
  const std::vector<std::pair<std::string, std::vector<double>>> cameras = {
      {"SIMPLE_RADIAL", {819.23, 504, 378, -0.08}},
      {"RADIAL", {819.23, 504, 378, -0.12, 0.03}},
      {"OPENCV", {820, 815, 500, 380, -0.15, 0.05, 0.001, -0.0008}},
  };
  for (const auto& [name, params] : cameras) {
    SCOPED_TRACE(name);
    CameraIntrinsics intrinsics;
    intrinsics.model = name;
    intrinsics.width = 1008;
    intrinsics.height = 756;
    intrinsics.params = params;
    ASSERT_TRUE(CheckSfmCamera(intrinsics).ok());
    const SfmCameraModel model = *SfmCameraModelFromName(name);
    const cv::Mat K(intrinsics.OpenCvK());
    const std::vector<double> coefficients = intrinsics.DistortionCoeffs();
    std::vector<Eigen::Vector2d> pixels;
    for (int i = 0; i <= 20; ++i)
      for (int j = 0; j <= 15; ++j)
        pixels.emplace_back(0.5 + i * (intrinsics.width - 1) / 20.0, 0.5 + j * (intrinsics.height - 1) / 15.0);
    std::vector<cv::Point3d> rays;
    std::vector<cv::Point2d> opencv_pixels;  // OpenCV's pixel convention: centres at integers
    for (const Eigen::Vector2d& pixel : pixels) {
      const Eigen::Vector2d normalized = SfmPixelToNormalized(model, params, pixel);
      rays.emplace_back(normalized.x(), normalized.y(), 1.0);
      opencv_pixels.emplace_back(pixel.x() - 0.5, pixel.y() - 0.5);
    }
    std::vector<cv::Point2d> projected, undistorted, undistorted_default;
    cv::projectPoints(rays, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, coefficients, projected);
    cv::undistortPoints(opencv_pixels, undistorted, K, coefficients, cv::noArray(), cv::noArray(),
                        cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-15));
    // OpenCV's default stops after 5 iterations (what dense's points2D go through).
    cv::undistortPoints(opencv_pixels, undistorted_default, K, coefficients);
    double round_trip_px = 0.0, opencv_px = 0.0, undistort_px = 0.0, default_px = 0.0, distortion_px = 0.0;
    for (size_t k = 0; k < pixels.size(); ++k) {
      const Eigen::Vector2d ray(rays[k].x, rays[k].y);
      round_trip_px = std::max(round_trip_px, (SfmProject(model, params, ray) - pixels[k]).norm());
      opencv_px = std::max(opencv_px, (Eigen::Vector2d(projected[k].x + 0.5, projected[k].y + 0.5) - pixels[k]).norm());
      undistort_px = std::max(
          undistort_px, intrinsics.fx() * (Eigen::Vector2d(undistorted[k].x, undistorted[k].y) - ray).norm());
      default_px = std::max(default_px, intrinsics.fx() * (Eigen::Vector2d(undistorted_default[k].x,
                                                                             undistorted_default[k].y) - ray).norm());
      const Eigen::Vector2d pinhole(intrinsics.fx() * ray.x() + intrinsics.cx(), intrinsics.fy() * ray.y() + intrinsics.cy());
      distortion_px = std::max(distortion_px, (pinhole - pixels[k]).norm());
    }
    std::printf("%s: round trip %.3g px, vs cv::projectPoints %.3g px, vs cv::undistortPoints %.3g px (%.3g px "
                "after its default 5 iterations), distortion up to %.1f px\n",
                name.c_str(), round_trip_px, opencv_px, undistort_px, default_px, distortion_px);
    EXPECT_LT(round_trip_px, 1e-6);
    EXPECT_LT(opencv_px, 1e-6);
    EXPECT_LT(undistort_px, 1e-6);
    EXPECT_GT(distortion_px, 20.0);  // the comparison means something
  }
}

TEST(SfmGeometryTest, TriangulatesExactObservations) {
  std::mt19937 rng(7);
  const Rigid3d cam1 = RandomPose(&rng, 5.0);
  const Rigid3d cam2 = RandomPose(&rng, 5.0);
  for (const Eigen::Vector3d& X : RandomPoints(&rng, 50, 1.0)) {
    const std::optional<Eigen::Vector3d> Y = TriangulatePoint(cam1, cam2, Normalized(cam1, X), Normalized(cam2, X));
    ASSERT_TRUE(Y.has_value());
    EXPECT_NEAR((*Y - X).norm(), 0.0, 1e-8);
  }
  const double angle =
      TriangulationAngle(Eigen::Vector3d(-1, 0, 0), Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0, 1, 0));
  EXPECT_NEAR(angle, M_PI / 2, 1e-12);
}

TEST(SfmGeometryTest, AbsolutePoseRecoversCameraDespiteOutliers) {
  std::mt19937 rng(11);
  const Rigid3d truth = RandomPose(&rng, 6.0);
  std::vector<Eigen::Vector3d> points = RandomPoints(&rng, 200, 1.5);
  std::vector<Eigen::Vector2d> normalized;
  std::normal_distribution<double> noise(0.0, 0.5 / 1000.0);  // 0.5 px at f = 1000
  std::uniform_real_distribution<double> anywhere(-0.3, 0.3);
  for (size_t i = 0; i < points.size(); ++i) {
    Eigen::Vector2d x = Normalized(truth, points[i]) + Eigen::Vector2d(noise(rng), noise(rng));
    if (i % 4 == 0) x = Eigen::Vector2d(anywhere(rng), anywhere(rng));  // 25 % outliers
    normalized.push_back(x);
  }
  const AbsolutePoseResult result = EstimateAbsolutePose(normalized, points, 1000.0, AbsolutePoseOptions{});
  ASSERT_TRUE(result.found);
  EXPECT_GE(result.inliers.size(), 140u);
  EXPECT_LE(result.inliers.size(), 160u);
  EXPECT_LT(result.cam_from_world.rotation.angularDistance(truth.rotation) * 180 / M_PI, 0.2);
  EXPECT_LT((CameraCenter(result.cam_from_world) - CameraCenter(truth)).norm(), 0.05);
}

TEST(SfmGeometryTest, TwoViewVerificationFindsInliersAndRelativePose) {
  std::mt19937 rng(5);
  const Rigid3d cam1;
  const Rigid3d cam2(Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitY())), Eigen::Vector3d(-1, 0, 0.2));
  std::vector<Eigen::Vector2d> n1, n2;
  std::vector<FeatureMatch> matches;
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  for (int i = 0; i < 300; ++i) {
    const Eigen::Vector3d X(uniform(rng), uniform(rng), 5.0 + uniform(rng));
    n1.push_back(Normalized(cam1, X));
    n2.push_back(i < 240 ? Normalized(cam2, X) : Eigen::Vector2d(uniform(rng) * 0.3, uniform(rng) * 0.3));
    matches.push_back({static_cast<uint32_t>(i), static_cast<uint32_t>(i)});
  }
  const TwoViewResult result = VerifyCalibratedPair(n1, n2, matches, 1000.0, TwoViewOptions{});
  ASSERT_TRUE(result.verified);
  EXPECT_GE(result.inliers.size(), 235u);
  EXPECT_LE(result.inliers.size(), 250u);
  EXPECT_LT(result.cam2_from_cam1.rotation.angularDistance(cam2.rotation) * 180 / M_PI, 0.1);
  EXPECT_GT(result.cam2_from_cam1.translation.normalized().dot(cam2.translation.normalized()), 0.999);
  // Pure outliers do not verify.
  std::vector<Eigen::Vector2d> random(300);
  for (Eigen::Vector2d& x : random) x = Eigen::Vector2d(uniform(rng) * 0.3, uniform(rng) * 0.3);
  EXPECT_FALSE(VerifyCalibratedPair(n1, random, matches, 1000.0, TwoViewOptions{}).verified);
}

// A synthetic model: `num_images` cameras around the origin seeing `num_points` points.
SparseModel SyntheticModel(std::mt19937* rng, int num_images, int num_points, double noise_px) {
  SparseModel model;
  ModelCamera camera;
  camera.camera_id = 1;
  camera.intrinsics.model = "PINHOLE";
  camera.intrinsics.width = 1000;
  camera.intrinsics.height = 800;
  camera.intrinsics.params = {900, 905, 500, 400};
  model.cameras[1] = camera;
  const std::vector<Eigen::Vector3d> points = RandomPoints(rng, num_points, 1.0);
  std::normal_distribution<double> noise(0.0, noise_px);
  for (int i = 0; i < num_images; ++i) {
    ModelImage image;
    image.image_id = i + 1;
    image.camera_id = 1;
    image.name = "img" + std::to_string(i) + ".png";
    const double azimuth = 0.35 * i;
    image.cam_from_world = LookAt(Eigen::Vector3d(6 * std::cos(azimuth), 6 * std::sin(azimuth), 1.0),
                                  Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ());
    for (int j = 0; j < num_points; ++j) {
      const Eigen::Vector2d pixel =
          SfmProject(SfmCameraModel::kPinhole, camera.intrinsics.params, Normalized(image.cam_from_world, points[j]));
      ModelPoint2D point2D;
      point2D.xy = pixel + Eigen::Vector2d(noise(*rng), noise(*rng));
      point2D.point3D_id = j + 1;
      image.points2D.push_back(point2D);
    }
    model.images[image.image_id] = image;
  }
  for (int j = 0; j < num_points; ++j) {
    ModelPoint3D point;
    point.point3D_id = j + 1;
    point.xyz = points[j];
    for (int i = 0; i < num_images; ++i)
      point.track.push_back({static_cast<image_id_t>(i + 1), static_cast<uint32_t>(j)});
    model.points3D[point.point3D_id] = point;
  }
  return model;
}

TEST(SfmBundleTest, GlobalAdjustmentRecoversPerturbedPosesAndPoints) {
  std::mt19937 rng(3);
  const SparseModel truth = SyntheticModel(&rng, 6, 150, 0.5);
  SparseModel model = truth;
  std::normal_distribution<double> noise(0.0, 1.0);
  for (auto& [id, image] : model.images) {
    if (id == 1) continue;  // gauge
    image.cam_from_world.rotation = (image.cam_from_world.rotation *
                                     Eigen::Quaterniond(Eigen::AngleAxisd(0.01 * noise(rng), Eigen::Vector3d::UnitX())))
                                        .normalized();
    image.cam_from_world.translation += 0.03 * Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
  }
  for (auto& [id, point] : model.points3D) point.xyz += 0.02 * Eigen::Vector3d(noise(rng), noise(rng), noise(rng));

  StatusOr<PoseErrors> initial_errors = ComparePoses(ModelPoses(model), ModelPoses(truth));
  ASSERT_TRUE(initial_errors.ok());
  BundleAdjustmentConfig config;
  for (const auto& [id, image] : model.images) config.variable_images.insert(id);
  config.all_points = true;
  config.has_fixed_pose_image = true;
  config.fixed_pose_image = 1;
  BundleAdjustmentOptions options;
  options.loss_scale_px = 0.0;
  StatusOr<BundleAdjustmentSummary> summary = AdjustBundle(&model, config, options);
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  EXPECT_EQ(summary->num_residuals, 6 * 150);
  EXPECT_GT(summary->initial_rms_px, 5.0);
  // 0.5 px per coordinate is 0.71 px per observation, less the fitted degrees of freedom.
  EXPECT_LT(summary->final_rms_px, 0.65);
  EXPECT_GT(summary->final_rms_px, 0.5);
  StatusOr<PoseErrors> errors = ComparePoses(ModelPoses(model), ModelPoses(truth));
  ASSERT_TRUE(errors.ok());
  EXPECT_LT(errors->median_rotation_deg, 0.2);
  EXPECT_LT(errors->median_rotation_deg, initial_errors->median_rotation_deg / 3);
  EXPECT_EQ(model.images.at(1).cam_from_world.translation, truth.images.at(1).cam_from_world.translation);
}

TEST(SfmBundleTest, LocalAdjustmentMovesOnlyVariablePoses) {
  std::mt19937 rng(4);
  SparseModel model = SyntheticModel(&rng, 5, 100, 0.3);
  const SparseModel before = model;
  model.images.at(5).cam_from_world.translation += Eigen::Vector3d(0.05, -0.03, 0.02);
  BundleAdjustmentConfig config;
  config.variable_images = {5};
  for (const auto& [id, point] : model.points3D) config.variable_points.insert(id);
  StatusOr<BundleAdjustmentSummary> summary = AdjustBundle(&model, config, BundleAdjustmentOptions{});
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  EXPECT_EQ(summary->num_variable_images, 1);
  for (image_id_t id : {1u, 2u, 3u, 4u})
    EXPECT_EQ(model.images.at(id).cam_from_world.translation, before.images.at(id).cam_from_world.translation);
  EXPECT_LT((model.images.at(5).cam_from_world.translation - before.images.at(5).cam_from_world.translation).norm(),
            0.01);
}

TEST(SfmEvalTest, ComparePosesUndoesASimilarityAndMeasuresRotationErrors) {
  std::mt19937 rng(9);
  std::map<std::string, Rigid3d> reference, estimated;
  const Eigen::Quaterniond q(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()));
  const double s = 0.25;
  const Eigen::Vector3d t(3, -1, 2);
  for (int i = 0; i < 8; ++i) {
    const Rigid3d pose = RandomPose(&rng, 2.0);
    reference["img" + std::to_string(i)] = pose;
    // The same camera in a frame where x_est = (q^-1 (x_ref - t)) / s.
    const Eigen::Vector3d center_est = q.conjugate() * (CameraCenter(pose) - t) / s;
    const Eigen::Quaterniond rotation_est = pose.rotation * q;
    estimated["img" + std::to_string(i)] = Rigid3d(rotation_est, -(rotation_est * center_est));
  }
  // One camera's rotation off by 2 degrees.
  Rigid3d& off = estimated["img3"];
  off = Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(2.0 * M_PI / 180, Eigen::Vector3d::UnitZ())) * off.rotation,
                Eigen::Quaterniond(Eigen::AngleAxisd(2.0 * M_PI / 180, Eigen::Vector3d::UnitZ())) * off.translation);
  StatusOr<PoseErrors> errors = ComparePoses(estimated, reference);
  ASSERT_TRUE(errors.ok());
  EXPECT_EQ(errors->num_compared, 8);
  EXPECT_NEAR(errors->alignment.scale, s, 1e-9);
  EXPECT_LT(errors->median_rotation_deg, 1e-6);
  EXPECT_NEAR(errors->rotation_deg.at("img3"), 2.0, 1e-6);
  EXPECT_NEAR(errors->max_rotation_deg, 2.0, 1e-6);
  EXPECT_EQ(ComparePoses({}, reference).status().code(), StatusCode::kInvalidArgument);
}

TEST(SfmEvalTest, ReadsMiddleburyGroundTruth) {
  StatusOr<std::map<std::string, MiddleburyCamera>> cameras = ReadMiddleburyCameras(kTempleDir + "/templeSR_par.txt");
  ASSERT_TRUE(cameras.ok()) << cameras.status().ToString();
  ASSERT_EQ(cameras->size(), 16u);
  const MiddleburyCamera& first = cameras->at("templeSR0001.png");
  EXPECT_DOUBLE_EQ(first.K(0, 0), 1520.4);
  EXPECT_DOUBLE_EQ(first.K(1, 1), 1525.9);
  EXPECT_DOUBLE_EQ(first.K(0, 2), 302.32);
  EXPECT_DOUBLE_EQ(first.K(1, 2), 246.87);
  // Cameras are ~0.5-0.6 m from the object (README).
  const double distance = CameraCenter(first.cam_from_world).norm();
  EXPECT_GT(distance, 0.4);
  EXPECT_LT(distance, 0.8);
  EXPECT_EQ(ReadMiddleburyCameras(kTempleDir + "/missing.txt").status().code(), StatusCode::kNotFound);
}

TEST(SfmFeaturesTest, SiftMatchesAnImageWithItsKnownWarp) {
  const cv::Mat image = cv::imread(kTempleDir + "/templeSR0001.png", cv::IMREAD_COLOR);
  ASSERT_FALSE(image.empty()) << "dataset missing: " << kTempleDir;
  // Rotate by 20 degrees and scale by 0.9 about the centre.
  const cv::Mat A = cv::getRotationMatrix2D(cv::Point2f(320, 240), 20.0, 0.9);
  cv::Mat warped;
  cv::warpAffine(image, warped, A, image.size(), cv::INTER_LINEAR);
  SiftOptions options;
  const SiftFeatures f1 = ExtractSiftFeatures(image, options);
  const SiftFeatures f2 = ExtractSiftFeatures(warped, options);
  ASSERT_GT(f1.keypoints.size(), 300u);
  EXPECT_EQ(f1.image_width, 640);
  EXPECT_EQ(f1.descriptors.rows(), static_cast<Eigen::Index>(f1.keypoints.size()));
  // COLMAP's normalization: L1-root rows have unit L2 norm before the x512 quantization.
  for (Eigen::Index r = 0; r < f1.descriptors.rows(); r += 37) {
    const double norm = (f1.descriptors.row(r).cast<double>() / 512.0).norm();
    EXPECT_GT(norm, 0.95);
    EXPECT_LT(norm, 1.01);
  }
  const std::vector<FeatureMatch> matches = MatchSiftFeatures(f1.descriptors, f2.descriptors, SiftMatchOptions{});
  ASSERT_GT(matches.size(), 150u);
  int consistent = 0;
  for (const FeatureMatch& m : matches) {
    // Keypoints are in COLMAP's convention: undo the 0.5 offset around the warp.
    const cv::Point2d p(f1.keypoints[m.idx1].x - 0.5, f1.keypoints[m.idx1].y - 0.5);
    const cv::Point2d expected(A.at<double>(0, 0) * p.x + A.at<double>(0, 1) * p.y + A.at<double>(0, 2),
                               A.at<double>(1, 0) * p.x + A.at<double>(1, 1) * p.y + A.at<double>(1, 2));
    const cv::Point2d actual(f2.keypoints[m.idx2].x - 0.5, f2.keypoints[m.idx2].y - 0.5);
    if (cv::norm(expected - actual) < 2.0) ++consistent;
  }
  EXPECT_GT(consistent, 0.9 * matches.size());
  // A blank image has no features and matches nothing.
  const SiftFeatures blank = ExtractSiftFeatures(cv::Mat(480, 640, CV_8UC3, cv::Scalar(128, 128, 128)), options);
  EXPECT_TRUE(blank.keypoints.empty());
  EXPECT_TRUE(MatchSiftFeatures(f1.descriptors, blank.descriptors, SiftMatchOptions{}).empty());
}

TEST(SfmDatabaseTest, ColmapDatabaseReaderSeesWhatWasWritten) {
  const std::string dir = ::testing::TempDir() + "/sfm_database_test";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const std::string path = dir + "/database.db";
  StatusOr<SfmDatabase> database = SfmDatabase::Create(path);
  ASSERT_TRUE(database.ok()) << database.status().ToString();
  CameraIntrinsics camera;
  camera.model = "PINHOLE";
  camera.width = 640;
  camera.height = 480;
  camera.params = {1520.4, 1525.9, 302.32, 246.87};
  ASSERT_TRUE(database->WriteCamera(1, camera, true).ok());
  SiftFeatures features;
  features.keypoints.resize(5);
  features.descriptors = SiftDescriptors::Zero(5, 128);
  ASSERT_TRUE(database->BeginTransaction().ok());
  ASSERT_TRUE(database->WriteImage(1, "a.png", 1).ok());
  ASSERT_TRUE(database->WriteFeatures(1, features).ok());
  ASSERT_TRUE(database->WriteImage(2, "b.png", 1).ok());
  ASSERT_TRUE(database->WriteFeatures(2, features).ok());
  ASSERT_TRUE(database->Commit().ok());
  // Written with the ids swapped: stored in COLMAP's order.
  ASSERT_TRUE(database->WriteMatches(2, 1, {{0, 1}, {1, 2}, {2, 3}}).ok());
  DatabaseTwoViewGeometry geometry;
  geometry.config = 2;
  geometry.inliers = {{0, 1}, {1, 2}};
  ASSERT_TRUE(database->WriteTwoViewGeometry(2, 1, geometry).ok());
  EXPECT_EQ(SfmDatabase::Create(path).status().code(), StatusCode::kFailedPrecondition);

  StatusOr<ColmapDatabase> reader = ColmapDatabase::Open(path);
  ASSERT_TRUE(reader.ok()) << reader.status().ToString();
  StatusOr<std::vector<ColmapCamera>> cameras = reader->Cameras();
  ASSERT_TRUE(cameras.ok());
  ASSERT_EQ(cameras->size(), 1u);
  EXPECT_EQ(cameras->front().model, "PINHOLE");
  EXPECT_EQ(cameras->front().params, camera.params);
  StatusOr<std::map<image_id_t, int>> keypoints = reader->KeypointCounts();
  ASSERT_TRUE(keypoints.ok());
  EXPECT_EQ(keypoints->at(1), 5);
  StatusOr<std::vector<ColmapImagePair>> pairs = reader->ImagePairs();
  ASSERT_TRUE(pairs.ok());
  ASSERT_EQ(pairs->size(), 1u);
  EXPECT_EQ(pairs->front().image_id1, 1u);
  EXPECT_EQ(pairs->front().num_matches, 3);
  EXPECT_EQ(pairs->front().num_inliers, 2);
  EXPECT_EQ(pairs->front().config, 2);

  ASSERT_TRUE(database->DeleteImage(2).ok());
  EXPECT_EQ(reader->Images()->size(), 1u);
  EXPECT_TRUE(reader->ImagePairs()->empty());
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace viewsphere
