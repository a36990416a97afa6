#include "recon/sfm/bundle.h"

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>

#include "recon/sfm/camera.h"

namespace viewsphere {

namespace {

// Pixel residual of one observation: q = (w, x, y, z) and t map the world
// point into the camera, `camera` holds the model's parameters.
struct ReprojectionCost {
  ReprojectionCost(SfmCameraModel model, const Eigen::Vector2d& observed) : model_(model), observed_(observed) {}

  template <typename T>
  bool operator()(const T* q, const T* t, const T* xyz, const T* camera, T* residuals) const {
    T p[3];
    ceres::QuaternionRotatePoint(q, xyz, p);
    p[0] += t[0];
    p[1] += t[1];
    p[2] += t[2];
    T u, v;
    SfmNormalizedToPixel(model_, camera, T(p[0] / p[2]), T(p[1] / p[2]), &u, &v);
    residuals[0] = u - T(observed_.x());
    residuals[1] = v - T(observed_.y());
    return true;
  }

 private:
  SfmCameraModel model_;
  Eigen::Vector2d observed_;
};

// The same residual with the camera's parameters held fixed (known
// intrinsics, or not refined in this adjustment): 10-dimensional Jets instead
// of 10 + the camera's.
struct FixedCameraCost {
  static constexpr size_t kMaxParams = 12;
  FixedCameraCost(SfmCameraModel model, const std::vector<double>& camera, const Eigen::Vector2d& observed)
      : cost_(model, observed), num_params_(camera.size()) {
    VS_CHECK(num_params_ <= kMaxParams);
    std::copy(camera.begin(), camera.end(), camera_.begin());
  }
  template <typename T>
  bool operator()(const T* q, const T* t, const T* xyz, T* residuals) const {
    T camera[kMaxParams];
    for (size_t k = 0; k < num_params_; ++k) camera[k] = T(camera_[k]);
    return cost_(q, t, xyz, camera, residuals);
  }
  ReprojectionCost cost_;
  std::array<double, kMaxParams> camera_{};  // in place: one residual each, no allocation
  size_t num_params_;
};

// ... and with the pose held fixed too (an image outside a local adjustment,
// or the gauge image): only the point varies, 3-dimensional Jets (COLMAP's
// constant-pose cost).
struct FixedPoseCost {
  FixedPoseCost(SfmCameraModel model, const std::vector<double>& camera, const Rigid3d& cam_from_world,
                const Eigen::Vector2d& observed)
      : cost_(model, camera, observed),
        q_{cam_from_world.rotation.w(), cam_from_world.rotation.x(), cam_from_world.rotation.y(),
           cam_from_world.rotation.z()},
        t_{cam_from_world.translation.x(), cam_from_world.translation.y(), cam_from_world.translation.z()} {}
  template <typename T>
  bool operator()(const T* xyz, T* residuals) const {
    const T q[4] = {T(q_[0]), T(q_[1]), T(q_[2]), T(q_[3])};
    const T t[3] = {T(t_[0]), T(t_[1]), T(t_[2])};
    return cost_(q, t, xyz, residuals);
  }
  FixedCameraCost cost_;
  double q_[4];
  double t_[3];
};

template <int kNumParams>
ceres::CostFunction* MakeCost(SfmCameraModel model, const Eigen::Vector2d& observed) {
  return new ceres::AutoDiffCostFunction<ReprojectionCost, 2, 4, 3, 3, kNumParams>(
      new ReprojectionCost(model, observed));
}

ceres::CostFunction* MakeCost(SfmCameraModel model, const Eigen::Vector2d& observed) {
  switch (model) {
    case SfmCameraModel::kSimplePinhole:
      return MakeCost<3>(model, observed);
    case SfmCameraModel::kPinhole:
      return MakeCost<4>(model, observed);
    case SfmCameraModel::kSimpleRadial:
      return MakeCost<4>(model, observed);
    case SfmCameraModel::kRadial:
      return MakeCost<5>(model, observed);
    case SfmCameraModel::kOpenCv:
      return MakeCost<8>(model, observed);
  }
  return nullptr;
}

// Indices of the principal point in a model's parameters (kept fixed when
// intrinsics are refined, as COLMAP does by default).
std::vector<int> PrincipalPointIndices(SfmCameraModel model) {
  if (model == SfmCameraModel::kPinhole || model == SfmCameraModel::kOpenCv) return {2, 3};
  return {1, 2};
}

struct PoseBlock {
  double q[4];  // w, x, y, z
  double t[3];
};

// Root mean square reprojection error of the observations of `points`.
double RmsError(const SparseModel& model, const std::set<point3D_id_t>& points, bool all_points) {
  double sum = 0.0;
  int count = 0;
  auto add_point = [&](const ModelPoint3D& point) {
    for (const TrackElement& element : point.track) {
      const ModelImage& image = model.images.at(element.image_id);
      const double error = ReprojectionErrorPx(model.cameras.at(image.camera_id), image, point.xyz,
                                               image.points2D[element.point2D_idx].xy);
      if (std::isfinite(error)) {
        sum += error * error;
        ++count;
      }
    }
  };
  if (all_points) {
    for (const auto& [id, point] : model.points3D) add_point(point);
  } else {
    for (point3D_id_t id : points) add_point(model.points3D.at(id));
  }
  return count > 0 ? std::sqrt(sum / count) : 0.0;
}

}  // namespace

Status BundleAdjustmentOptions::Check() const {
  if (max_iterations < 1) return Status(StatusCode::kInvalidArgument, "bundle adjustment max_iterations must be >= 1");
  if (num_threads < 1) return Status(StatusCode::kInvalidArgument, "bundle adjustment num_threads must be >= 1");
  if (function_tolerance <= 0.0)
    return Status(StatusCode::kInvalidArgument, "bundle adjustment function_tolerance must be > 0");
  return Status::Ok();
}

double ReprojectionErrorPx(const ModelCamera& camera, const ModelImage& image, const Eigen::Vector3d& xyz,
                           const Eigen::Vector2d& observed) {
  const Eigen::Vector3d p = image.cam_from_world * xyz;
  if (p.z() <= std::numeric_limits<double>::epsilon()) return std::numeric_limits<double>::infinity();
  const std::optional<SfmCameraModel> model = SfmCameraModelFromName(camera.intrinsics.model);
  VS_CHECK_MSG(model.has_value(), "unsupported camera model " + camera.intrinsics.model);
  const Eigen::Vector2d pixel = SfmProject(*model, camera.intrinsics.params, p.head<2>() / p.z());
  return (pixel - observed).norm();
}

StatusOr<BundleAdjustmentSummary> AdjustBundle(SparseModel* model, const BundleAdjustmentConfig& config,
                                               const BundleAdjustmentOptions& options) {
  VS_CHECK(model != nullptr);
  VS_CHECK_MSG(options.Check().ok(), options.Check().message());
  const auto start = std::chrono::steady_clock::now();
  BundleAdjustmentSummary summary;

  std::map<image_id_t, PoseBlock> poses;
  std::map<camera_id_t, std::vector<double>> cameras;
  for (const auto& [id, camera] : model->cameras) {
    VS_RETURN_IF_ERROR(CheckSfmCamera(camera.intrinsics));
    cameras[id] = camera.intrinsics.params;
  }

  ceres::Problem problem;
  ceres::LossFunction* loss = options.loss_scale_px > 0.0 ? new ceres::SoftLOneLoss(options.loss_scale_px) : nullptr;
  std::set<point3D_id_t> used_points;
  auto pose_of = [&](image_id_t image_id) -> PoseBlock& {
    auto [it, inserted] = poses.try_emplace(image_id);
    if (inserted) {
      const Rigid3d& pose = model->images.at(image_id).cam_from_world;
      it->second.q[0] = pose.rotation.w();
      it->second.q[1] = pose.rotation.x();
      it->second.q[2] = pose.rotation.y();
      it->second.q[3] = pose.rotation.z();
      for (int k = 0; k < 3; ++k) it->second.t[k] = pose.translation[k];
    }
    return it->second;
  };
  auto pose_variable = [&](image_id_t image_id) {
    return config.variable_images.count(image_id) > 0 && config.constant_poses.count(image_id) == 0 &&
           !(config.has_fixed_pose_image && config.fixed_pose_image == image_id);
  };
  auto add_point = [&](point3D_id_t point_id, ModelPoint3D& point) {
    bool observed_by_variable = false;
    for (const TrackElement& element : point.track)
      observed_by_variable = observed_by_variable || config.variable_images.count(element.image_id) > 0;
    if (!observed_by_variable && !config.all_points) return;
    for (const TrackElement& element : point.track) {
      const ModelImage& image = model->images.at(element.image_id);
      const ModelCamera& camera = model->cameras.at(image.camera_id);
      const SfmCameraModel camera_model = *SfmCameraModelFromName(camera.intrinsics.model);
      const Eigen::Vector2d& observed = image.points2D[element.point2D_idx].xy;
      // Blocks that stay fixed are folded into the residual: Ceres then
      // differentiates only what varies.
      if (options.refine_intrinsics && config.constant_cameras.count(image.camera_id) == 0) {
        PoseBlock& pose = pose_of(element.image_id);
        problem.AddResidualBlock(MakeCost(camera_model, observed), loss, pose.q, pose.t, point.xyz.data(),
                                 cameras[image.camera_id].data());
      } else if (pose_variable(element.image_id)) {
        PoseBlock& pose = pose_of(element.image_id);
        problem.AddResidualBlock(new ceres::AutoDiffCostFunction<FixedCameraCost, 2, 4, 3, 3>(
                                     new FixedCameraCost(camera_model, cameras[image.camera_id], observed)),
                                 loss, pose.q, pose.t, point.xyz.data());
      } else {
        problem.AddResidualBlock(
            new ceres::AutoDiffCostFunction<FixedPoseCost, 2, 3>(
                new FixedPoseCost(camera_model, cameras[image.camera_id], image.cam_from_world, observed)),
            loss, point.xyz.data());
      }
      ++summary.num_residuals;
    }
    used_points.insert(point_id);
  };
  if (config.all_points) {
    for (auto& [id, point] : model->points3D) add_point(id, point);
  } else {
    for (point3D_id_t id : config.variable_points) {
      auto it = model->points3D.find(id);
      if (it != model->points3D.end()) add_point(id, it->second);
    }
  }
  if (summary.num_residuals == 0) {
    if (loss) delete loss;
    summary.usable = true;
    return summary;
  }

  for (auto& [image_id, pose] : poses) {
    problem.SetManifold(pose.q, new ceres::QuaternionManifold());
    if (!pose_variable(image_id)) {
      problem.SetParameterBlockConstant(pose.q);
      problem.SetParameterBlockConstant(pose.t);
      continue;
    }
    ++summary.num_variable_images;
    if (config.has_fixed_scale_image && config.fixed_scale_image == image_id) {
      int largest = 0;
      for (int k = 1; k < 3; ++k)
        if (std::abs(pose.t[k]) > std::abs(pose.t[largest])) largest = k;
      problem.SetManifold(pose.t, new ceres::SubsetManifold(3, {largest}));
    }
  }
  for (auto& [camera_id, params] : cameras) {
    if (!problem.HasParameterBlock(params.data())) continue;
    if (!options.refine_intrinsics || config.constant_cameras.count(camera_id) > 0) {
      problem.SetParameterBlockConstant(params.data());
    } else {
      const SfmCameraModel camera_model = *SfmCameraModelFromName(model->cameras.at(camera_id).intrinsics.model);
      problem.SetManifold(params.data(), new ceres::SubsetManifold(static_cast<int>(params.size()),
                                                                   PrincipalPointIndices(camera_model)));
    }
  }
  summary.num_variable_points = static_cast<int>(used_points.size());
  summary.initial_rms_px = RmsError(*model, used_points, false);

  ceres::Solver::Options solver_options;
  solver_options.max_num_iterations = options.max_iterations;
  solver_options.function_tolerance = options.function_tolerance;
  solver_options.gradient_tolerance = 1e-10;
  solver_options.parameter_tolerance = 1e-8;
  solver_options.num_threads = options.num_threads;
  solver_options.linear_solver_type = summary.num_variable_images <= 40 ? ceres::DENSE_SCHUR : ceres::SPARSE_SCHUR;
  // Only points vary (every pose known): Ceres replaces a Schur solver without
  // cameras by its sparse alternative (independent 3x3 blocks); the dense one
  // would factor a matrix of all points.
  if (summary.num_variable_images == 0) solver_options.linear_solver_type = ceres::SPARSE_SCHUR;
  solver_options.minimizer_progress_to_stdout = false;
  solver_options.logging_type = ceres::SILENT;
  ceres::Solver::Summary ceres_summary;
  // Ceres writes into the point blocks in place; keep a copy to restore on failure.
  std::map<point3D_id_t, Eigen::Vector3d> before;
  for (point3D_id_t id : used_points) before[id] = model->points3D.at(id).xyz;
  ceres::Solve(solver_options, &problem, &ceres_summary);
  summary.iterations = static_cast<int>(ceres_summary.iterations.size());
  summary.usable = ceres_summary.IsSolutionUsable();
  if (!summary.usable) {
    for (const auto& [id, xyz] : before) model->points3D.at(id).xyz = xyz;
    return Status(StatusCode::kInternal,
                  "bundle adjustment failed (" + ceres_summary.message + "); the model keeps its previous values");
  }
  for (const auto& [image_id, pose] : poses) {
    // Poses held constant keep their exact values (a quaternion round trip may move the last bit).
    if (!pose_variable(image_id)) continue;
    Rigid3d& cam_from_world = model->images.at(image_id).cam_from_world;
    cam_from_world = Rigid3d(Eigen::Quaterniond(pose.q[0], pose.q[1], pose.q[2], pose.q[3]),
                             Eigen::Vector3d(pose.t[0], pose.t[1], pose.t[2]));
  }
  if (options.refine_intrinsics)
    for (const auto& [camera_id, params] : cameras)
      if (config.constant_cameras.count(camera_id) == 0) model->cameras.at(camera_id).intrinsics.params = params;
  summary.final_rms_px = RmsError(*model, used_points, false);
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace viewsphere
