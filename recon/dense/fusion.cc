#include "recon/dense/fusion.h"

#include <algorithm>
#include <cmath>

#include <open3d/geometry/PointCloud.h>

#include "capture/stats.h"

namespace viewsphere {
namespace {

constexpr double kDegToRad = 3.14159265358979323846 / 180.0;

// A view's projection in float, COLMAP pixel convention.
struct Camera {
  Eigen::Matrix3f R;  // cam_from_world rotation
  Eigen::Vector3f t;
  float fx, fy, cx, cy;
  int width, height;

  explicit Camera(const DenseView& v)
      : R(v.cam_from_world.rotation.toRotationMatrix().cast<float>()),
        t(v.cam_from_world.translation.cast<float>()),
        fx(float(v.fx)), fy(float(v.fy)), cx(float(v.cx)), cy(float(v.cy)), width(v.width()), height(v.height()) {}

  // World point of pixel (col, row) at depth d.
  Eigen::Vector3f Unproject(int col, int row, float d) const {
    const Eigen::Vector3f x((col + 0.5f - cx) / fx * d, (row + 0.5f - cy) / fy * d, d);
    return R.transpose() * (x - t);
  }
  // Camera point and pixel coordinates of a world point.
  Eigen::Vector3f ToCamera(const Eigen::Vector3f& X) const { return R * X + t; }
  Eigen::Vector2f Pixel(const Eigen::Vector3f& x_cam) const {
    return {fx * x_cam.x() / x_cam.z() + cx, fy * x_cam.y() / x_cam.z() + cy};
  }
};

// Whether pixel `q` of view j (depth d_j) agrees with the world point X seen at
// pixel (col, row) of the reference view. Returns the neighbour's world point.
bool Agrees(const Camera& ref, int col, int row, const Eigen::Vector3f& X, const Camera& nb, const cv::Mat& nb_depth,
            const FusionOptions& options, int* q_col, int* q_row, Eigen::Vector3f* X_nb) {
  const Eigen::Vector3f x_nb = nb.ToCamera(X);
  if (!(x_nb.z() > 0.0f)) return false;
  const Eigen::Vector2f uv = nb.Pixel(x_nb);
  if (!(uv.x() >= 0.0f && uv.y() >= 0.0f && uv.x() < nb.width && uv.y() < nb.height)) return false;
  const int qc = static_cast<int>(uv.x()), qr = static_cast<int>(uv.y());
  const float d = nb_depth.at<float>(qr, qc);
  if (!(d > 0.0f)) return false;
  if (std::abs(x_nb.z() - d) > options.max_relative_depth_error * d) return false;
  const Eigen::Vector3f back = nb.Unproject(qc, qr, d);
  const Eigen::Vector3f x_ref = ref.ToCamera(back);
  if (!(x_ref.z() > 0.0f)) return false;
  const Eigen::Vector2f err = ref.Pixel(x_ref) - Eigen::Vector2f(col + 0.5f, row + 0.5f);
  if (err.norm() > options.max_reprojection_px) return false;
  *q_col = qc;
  *q_row = qr;
  *X_nb = back;
  return true;
}

Eigen::Vector3f WorldNormal(const Camera& cam, const cv::Mat& normals, int col, int row) {
  const cv::Vec3f n = normals.at<cv::Vec3f>(row, col);
  return cam.R.transpose() * Eigen::Vector3f(n[0], n[1], n[2]);
}

}  // namespace

Status FusionOptions::Check() const {
  if (min_consistent_views < 0) return Status(StatusCode::kInvalidArgument, "dense: --min-consistent must be >= 0");
  if (!(max_reprojection_px > 0.0) || !(max_relative_depth_error > 0.0) || !(max_normal_error_deg > 0.0))
    return Status(StatusCode::kInvalidArgument, "dense: fusion thresholds must be positive");
  return Status::Ok();
}

DepthNormalMap FilterGeometricConsistency(size_t ref, const std::vector<DenseView>& views,
                                          const std::vector<DepthNormalMap>& maps, const std::vector<size_t>& neighbors,
                                          const FusionOptions& options) {
  const Camera cam(views[ref]);
  std::vector<Camera> nb_cams;
  for (size_t j : neighbors) nb_cams.emplace_back(views[j]);
  DepthNormalMap out;
  out.depth = maps[ref].depth.clone();
  out.normal = maps[ref].normal.clone();
  out.cost = maps[ref].cost.clone();
  for (int row = 0; row < out.depth.rows; ++row)
    for (int col = 0; col < out.depth.cols; ++col) {
      float& d = out.depth.at<float>(row, col);
      if (!(d > 0.0f)) continue;
      const Eigen::Vector3f X = cam.Unproject(col, row, d);
      int agree = 0;
      for (size_t k = 0; k < neighbors.size() && agree < options.min_consistent_views; ++k) {
        int qc = 0, qr = 0;
        Eigen::Vector3f X_nb;
        if (Agrees(cam, col, row, X, nb_cams[k], maps[neighbors[k]].depth, options, &qc, &qr, &X_nb)) ++agree;
      }
      if (agree < options.min_consistent_views) {
        d = 0.0f;
        out.normal.at<cv::Vec3f>(row, col) = cv::Vec3f(0.0f, 0.0f, 0.0f);
      }
    }
  return out;
}

PointCloudData FuseDepthMaps(const std::vector<DenseView>& views, const std::vector<DepthNormalMap>& maps,
                             const std::vector<std::vector<size_t>>& neighbors, const FusionOptions& options) {
  VS_CHECK(views.size() == maps.size() && views.size() == neighbors.size());
  std::vector<Camera> cams;
  std::vector<cv::Mat> used;
  for (size_t k = 0; k < views.size(); ++k) {
    cams.emplace_back(views[k]);
    used.push_back(cv::Mat::zeros(maps[k].depth.size(), CV_8U));
  }
  const float min_cos = static_cast<float>(std::cos(options.max_normal_error_deg * kDegToRad));
  PointCloudData cloud;
  struct Member {
    size_t view;
    int col, row;
  };
  std::vector<Member> members;
  for (size_t i = 0; i < views.size(); ++i) {
    const cv::Mat& depth = maps[i].depth;
    for (int row = 0; row < depth.rows; ++row)
      for (int col = 0; col < depth.cols; ++col) {
        const float d = depth.at<float>(row, col);
        if (!(d > 0.0f) || used[i].at<uint8_t>(row, col)) continue;
        const Eigen::Vector3f X = cams[i].Unproject(col, row, d);
        const Eigen::Vector3f n = WorldNormal(cams[i], maps[i].normal, col, row);
        Eigen::Vector3f sum_X = X, sum_n = n, sum_rgb = Eigen::Vector3f::Zero();
        members.assign(1, Member{i, col, row});
        for (size_t j : neighbors[i]) {
          int qc = 0, qr = 0;
          Eigen::Vector3f X_nb;
          if (!Agrees(cams[i], col, row, X, cams[j], maps[j].depth, options, &qc, &qr, &X_nb)) continue;
          if (used[j].at<uint8_t>(qr, qc)) continue;
          const Eigen::Vector3f n_nb = WorldNormal(cams[j], maps[j].normal, qc, qr);
          if (n_nb.dot(n) < min_cos) continue;
          sum_X += X_nb;
          sum_n += n_nb;
          members.push_back(Member{j, qc, qr});
        }
        if (static_cast<int>(members.size()) < 1 + options.min_consistent_views) continue;
        for (const Member& m : members) {
          used[m.view].at<uint8_t>(m.row, m.col) = 1;
          const cv::Vec3b bgr = views[m.view].color.at<cv::Vec3b>(m.row, m.col);
          sum_rgb += Eigen::Vector3f(bgr[2], bgr[1], bgr[0]);
        }
        const float count = static_cast<float>(members.size());
        cloud.points.push_back(sum_X / count);
        cloud.normals.push_back(sum_n.normalized());
        const Eigen::Vector3f rgb = sum_rgb / count;
        cloud.colors.push_back({static_cast<uint8_t>(std::lround(rgb.x())), static_cast<uint8_t>(std::lround(rgb.y())),
                                static_cast<uint8_t>(std::lround(rgb.z()))});
      }
  }
  return cloud;
}

CloudAccuracy EvaluatePointCloud(const std::vector<Eigen::Vector3d>& cloud,
                                 const std::vector<Eigen::Vector3d>& reference, double tau) {
  CloudAccuracy out;
  out.tau = tau;
  if (cloud.empty() || reference.empty()) return out;
  open3d::geometry::PointCloud a(cloud), b(reference);  // Compute* is not const in 0.16
  std::vector<double> to_ref = a.ComputePointCloudDistance(b);
  const std::vector<double> to_cloud = b.ComputePointCloudDistance(a);
  auto fraction = [tau](const std::vector<double>& d) {
    return static_cast<double>(std::count_if(d.begin(), d.end(), [tau](double x) { return x <= tau; })) / d.size();
  };
  out.accuracy = fraction(to_ref);
  out.completeness = fraction(to_cloud);
  const double sum = out.accuracy + out.completeness;
  out.fscore = sum > 0.0 ? 2.0 * out.accuracy * out.completeness / sum : 0.0;
  out.median_error = Median(std::move(to_ref));
  return out;
}

}  // namespace viewsphere
