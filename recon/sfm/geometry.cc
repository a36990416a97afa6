#include "recon/sfm/geometry.h"

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

namespace viewsphere {

namespace {

void ToCvPoints(const std::vector<Eigen::Vector2d>& normalized1, const std::vector<Eigen::Vector2d>& normalized2,
                const std::vector<FeatureMatch>& matches, std::vector<cv::Point2d>* p1, std::vector<cv::Point2d>* p2) {
  p1->reserve(matches.size());
  p2->reserve(matches.size());
  for (const FeatureMatch& m : matches) {
    const Eigen::Vector2d& a = normalized1[m.idx1];
    const Eigen::Vector2d& b = normalized2[m.idx2];
    p1->emplace_back(a.x(), a.y());
    p2->emplace_back(b.x(), b.y());
  }
}

}  // namespace

Status TwoViewOptions::Check() const {
  if (max_error_px <= 0.0) return Status(StatusCode::kInvalidArgument, "two-view max_error_px must be > 0");
  if (min_num_inliers < 5) return Status(StatusCode::kInvalidArgument, "two-view min_num_inliers must be >= 5");
  if (confidence <= 0.0 || confidence >= 1.0)
    return Status(StatusCode::kInvalidArgument, "two-view confidence must be in (0, 1)");
  if (max_iterations < 1) return Status(StatusCode::kInvalidArgument, "two-view max_iterations must be >= 1");
  return Status::Ok();
}

Status AbsolutePoseOptions::Check() const {
  if (max_error_px <= 0.0) return Status(StatusCode::kInvalidArgument, "absolute pose max_error_px must be > 0");
  if (max_iterations < 1) return Status(StatusCode::kInvalidArgument, "absolute pose max_iterations must be >= 1");
  if (confidence <= 0.0 || confidence >= 1.0)
    return Status(StatusCode::kInvalidArgument, "absolute pose confidence must be in (0, 1)");
  return Status::Ok();
}

TwoViewResult VerifyCalibratedPair(const std::vector<Eigen::Vector2d>& normalized1,
                                   const std::vector<Eigen::Vector2d>& normalized2,
                                   const std::vector<FeatureMatch>& matches, double focal_px,
                                   const TwoViewOptions& options) {
  VS_CHECK_MSG(options.Check().ok(), options.Check().message());
  VS_CHECK(focal_px > 0.0);
  TwoViewResult result;
  if (static_cast<int>(matches.size()) < options.min_num_inliers) return result;
  std::vector<cv::Point2d> p1, p2;
  ToCvPoints(normalized1, normalized2, matches, &p1, &p2);
  cv::Mat mask;
  const double threshold = options.max_error_px / focal_px;
  cv::Mat E = cv::findEssentialMat(p1, p2, 1.0, cv::Point2d(0, 0), cv::USAC_ACCURATE, options.confidence, threshold,
                                   options.max_iterations, mask);
  if (E.rows != 3 || E.cols != 3 || mask.empty()) return result;  // several solutions or none
  cv::Mat R, t;
  cv::Mat pose_mask = mask.clone();
  result.num_pose_inliers = cv::recoverPose(E, p1, p2, R, t, 1.0, cv::Point2d(0, 0), pose_mask);
  for (size_t i = 0; i < matches.size(); ++i)
    if (mask.at<uint8_t>(static_cast<int>(i))) result.inliers.push_back(matches[i]);
  Eigen::Matrix3d e, r;
  Eigen::Vector3d tv;
  cv::cv2eigen(E, e);
  cv::cv2eigen(R, r);
  cv::cv2eigen(t, tv);
  result.E = e;
  result.cam2_from_cam1 = Rigid3d(Eigen::Quaterniond(r), tv);
  result.verified = static_cast<int>(result.inliers.size()) >= options.min_num_inliers;
  return result;
}

double HomographyInlierRatio(const std::vector<Eigen::Vector2d>& normalized1,
                             const std::vector<Eigen::Vector2d>& normalized2, const std::vector<FeatureMatch>& matches,
                             double focal_px, double max_error_px) {
  if (matches.size() < 4) return 0.0;
  std::vector<cv::Point2d> p1, p2;
  ToCvPoints(normalized1, normalized2, matches, &p1, &p2);
  cv::Mat mask;
  cv::Mat H = cv::findHomography(p1, p2, cv::RANSAC, max_error_px / focal_px, mask, 500, 0.999);
  if (H.empty() || mask.empty()) return 0.0;
  return static_cast<double>(cv::countNonZero(mask)) / static_cast<double>(matches.size());
}

std::optional<Eigen::Vector3d> TriangulatePoint(const Rigid3d& cam1_from_world, const Rigid3d& cam2_from_world,
                                                const Eigen::Vector2d& x1, const Eigen::Vector2d& x2) {
  const Eigen::Matrix<double, 3, 4> P1 = cam1_from_world.ToMatrix();
  const Eigen::Matrix<double, 3, 4> P2 = cam2_from_world.ToMatrix();
  Eigen::Matrix4d A;
  A.row(0) = x1.x() * P1.row(2) - P1.row(0);
  A.row(1) = x1.y() * P1.row(2) - P1.row(1);
  A.row(2) = x2.x() * P2.row(2) - P2.row(0);
  A.row(3) = x2.y() * P2.row(2) - P2.row(1);
  const Eigen::JacobiSVD<Eigen::Matrix4d> svd(A, Eigen::ComputeFullV);
  const Eigen::Vector4d X = svd.matrixV().col(3);
  if (std::abs(X(3)) < 1e-12) return std::nullopt;
  const Eigen::Vector3d point = X.head<3>() / X(3);
  if (!point.allFinite()) return std::nullopt;
  return point;
}

double TriangulationAngle(const Eigen::Vector3d& center1, const Eigen::Vector3d& center2,
                          const Eigen::Vector3d& point) {
  const Eigen::Vector3d ray1 = point - center1;
  const Eigen::Vector3d ray2 = point - center2;
  const double denominator = ray1.norm() * ray2.norm();
  if (denominator <= 0.0) return 0.0;
  return std::acos(std::clamp(ray1.dot(ray2) / denominator, -1.0, 1.0));
}

AbsolutePoseResult EstimateAbsolutePose(const std::vector<Eigen::Vector2d>& normalized,
                                        const std::vector<Eigen::Vector3d>& points, double focal_px,
                                        const AbsolutePoseOptions& options) {
  VS_CHECK_MSG(options.Check().ok(), options.Check().message());
  VS_CHECK(normalized.size() == points.size());
  AbsolutePoseResult result;
  if (points.size() < 4) return result;
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
  object.reserve(points.size());
  image.reserve(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    object.emplace_back(points[i].x(), points[i].y(), points[i].z());
    image.emplace_back(normalized[i].x(), normalized[i].y());
  }
  const cv::Matx33d identity = cv::Matx33d::eye();
  cv::Mat rvec, tvec;
  std::vector<int> inliers;
  const bool ok = cv::solvePnPRansac(object, image, identity, cv::noArray(), rvec, tvec, false, options.max_iterations,
                                     static_cast<float>(options.max_error_px / focal_px), options.confidence, inliers,
                                     cv::SOLVEPNP_AP3P);
  if (!ok || inliers.size() < 4) return result;
  std::vector<cv::Point3d> inlier_object;
  std::vector<cv::Point2d> inlier_image;
  for (int i : inliers) {
    inlier_object.push_back(object[i]);
    inlier_image.push_back(image[i]);
  }
  cv::solvePnPRefineLM(inlier_object, inlier_image, identity, cv::noArray(), rvec, tvec);
  cv::Mat R;
  cv::Rodrigues(rvec, R);
  Eigen::Matrix3d r;
  Eigen::Vector3d t;
  cv::cv2eigen(R, r);
  cv::cv2eigen(tvec, t);
  result.cam_from_world = Rigid3d(Eigen::Quaterniond(r), t);
  // Inliers again under the refined pose, in front of the camera.
  const double max_error = options.max_error_px / focal_px;
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d x = result.cam_from_world * points[i];
    if (x.z() <= 0.0) continue;
    if ((x.head<2>() / x.z() - normalized[i]).norm() <= max_error) result.inliers.push_back(static_cast<int>(i));
  }
  result.found = result.inliers.size() >= 4;
  return result;
}

}  // namespace viewsphere
