#include "recon/sfm/live_localizer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <opencv2/flann.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "recon/sfm/camera.h"

namespace viewsphere {

namespace {

constexpr double kRadToDeg = 180.0 / M_PI;
// Descriptors are L1-root SIFT scaled by 512 (unit L2 norm times 512).
constexpr float kDotScale = 1.0f / (512.0f * 512.0f);

double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

std::string Degrees(double deg) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.0f°", deg);
  return buffer;
}

int Dot(const uint8_t* a, const uint8_t* b) {
  int sum = 0;
  for (int c = 0; c < 128; ++c) sum += static_cast<int>(a[c]) * static_cast<int>(b[c]);
  return sum;
}

double DescriptorAngle(int dot) { return std::acos(std::min(1.0f, std::max(0.0f, dot * kDotScale))); }

// Same aspect ratio within a pixel of the larger side (the engine's test).
bool SameAspect(int width, int height, const CameraIntrinsics& camera) {
  return std::abs(static_cast<double>(camera.width) * height - static_cast<double>(camera.height) * width) <=
         std::max(camera.width, camera.height);
}

}  // namespace

Status LiveLocalizerOptions::Check() const {
  if (max_image_size < 64) return Status(StatusCode::kInvalidArgument, "live max_image_size must be >= 64 pixels");
  VS_RETURN_IF_ERROR(sift.Check());
  VS_RETURN_IF_ERROR(matching.Check());
  VS_RETURN_IF_ERROR(absolute_pose.Check());
  if (max_brute_force_points < 0)
    return Status(StatusCode::kInvalidArgument, "live max_brute_force_points must be >= 0");
  if (flann_trees < 1 || flann_checks < 1)
    return Status(StatusCode::kInvalidArgument, "live flann_trees and flann_checks must be >= 1");
  if (min_inliers_to_localize < 4)
    return Status(StatusCode::kInvalidArgument, "live min_inliers_to_localize must be >= 4");
  if (min_inlier_ratio_to_localize < 0.0 || min_inlier_ratio_to_localize > 1.0)
    return Status(StatusCode::kInvalidArgument, "live min_inlier_ratio_to_localize must be in [0, 1]");
  if (min_inliers_to_predict && *min_inliers_to_predict < 4)
    return Status(StatusCode::kInvalidArgument, "live min_inliers_to_predict must be >= 4");
  if (min_inlier_ratio_to_predict && (*min_inlier_ratio_to_predict < 0.0 || *min_inlier_ratio_to_predict > 1.0))
    return Status(StatusCode::kInvalidArgument, "live min_inlier_ratio_to_predict must be in [0, 1]");
  return Status::Ok();
}

// Everything Localize needs, copied out of the engine; immutable once built
// (the FLANN search structure is not const-callable, hence its own mutex).
struct LiveLocalizer::Index {
  struct Shot {
    std::string name;
    Eigen::Vector3d viewing_direction;
  };

  uint64_t version = 0;
  CameraIntrinsics camera;
  SfmCameraModel camera_model = SfmCameraModel::kPinhole;
  std::vector<Eigen::Vector3d> xyz;  // per indexed point
  SiftDescriptors descriptors;       // one row per indexed point
  std::vector<Shot> shots;
  std::string last_shot_name;  // the newest registered shot
  int min_inliers_to_predict = 0;
  double min_inlier_ratio_to_predict = 0.0;

  cv::Mat flann_data;  // CV_32F copy of the descriptors (FLANN keeps a reference)
  std::unique_ptr<cv::flann::Index> flann;
  mutable std::mutex flann_mutex;

  // Matches (point index, keypoint index) of the frame's descriptors.
  std::vector<FeatureMatch> Match(const SiftDescriptors& frame, const LiveLocalizerOptions& options) const {
    if (!flann) return MatchSiftFeatures(descriptors, frame, options.matching);
    std::vector<FeatureMatch> matches;
    if (frame.rows() < 1 || descriptors.rows() < 2) return matches;
    cv::Mat query(static_cast<int>(frame.rows()), 128, CV_32F);
    for (int i = 0; i < query.rows; ++i)
      for (int c = 0; c < 128; ++c) query.at<float>(i, c) = frame(i, c);
    cv::Mat indices, distances;
    {
      std::lock_guard<std::mutex> lock(flann_mutex);
      flann->knnSearch(query, indices, distances, 2, cv::flann::SearchParams(options.flann_checks));
    }
    // The engine's angle tests on the exact descriptors of the two candidates;
    // a point keeps only its closest keypoint (the cross check's role).
    std::map<uint32_t, std::pair<double, uint32_t>> best_for_point;
    for (int i = 0; i < query.rows; ++i) {
      int first = indices.at<int>(i, 0);
      int second = indices.at<int>(i, 1);
      if (first < 0) continue;
      double best = DescriptorAngle(Dot(frame.row(i).data(), descriptors.row(first).data()));
      double next = second < 0 ? M_PI / 2 : DescriptorAngle(Dot(frame.row(i).data(), descriptors.row(second).data()));
      // The kd-tree's distances are approximate: order the two by the exact angle.
      if (next < best) {
        std::swap(best, next);
        std::swap(first, second);
      }
      if (best > options.matching.max_distance || best >= options.matching.max_ratio * next) continue;
      auto it = best_for_point.find(first);
      if (it == best_for_point.end() || best < it->second.first)
        best_for_point[first] = {best, static_cast<uint32_t>(i)};
    }
    matches.reserve(best_for_point.size());
    for (const auto& [point, candidate] : best_for_point) matches.push_back({point, candidate.second});
    return matches;
  }
};

LiveLocalizer::LiveLocalizer(LiveLocalizerOptions options) : options_(std::move(options)) {
  VS_CHECK_MSG(options_.Check().ok(), options_.Check().message());
}

LiveLocalizer::~LiveLocalizer() = default;

std::shared_ptr<const LiveLocalizer::Index> LiveLocalizer::Snapshot() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return index_;
}

bool LiveLocalizer::HasIndex() const { return Snapshot() != nullptr; }

void LiveLocalizer::Clear() {
  std::lock_guard<std::mutex> lock(mutex_);
  index_.reset();
}

uint64_t LiveLocalizer::IndexVersion() const {
  const std::shared_ptr<const Index> index = Snapshot();
  return index ? index->version : 0;
}

int LiveLocalizer::NumIndexedPoints() const {
  const std::shared_ptr<const Index> index = Snapshot();
  return index ? static_cast<int>(index->xyz.size()) : 0;
}

double LiveLocalizer::LastUpdateSeconds() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return last_update_s_;
}

Status LiveLocalizer::Update(const IncrementalSfm& sfm) {
  const auto start = std::chrono::steady_clock::now();
  if (!sfm.HasModel())
    return Status(StatusCode::kFailedPrecondition,
                  "no model to localize against yet: register two shots with enough baseline first");
  const SparseModel& model = sfm.model();
  if (model.cameras.empty())
    return Status(StatusCode::kFailedPrecondition, "the engine's model has no camera yet; add a shot first");
  auto index = std::make_shared<Index>();
  index->camera = model.cameras.begin()->second.intrinsics;
  VS_RETURN_IF_ERROR(CheckSfmCamera(index->camera));
  index->camera_model = *SfmCameraModelFromName(index->camera.model);
  index->min_inliers_to_predict = options_.min_inliers_to_predict.value_or(sfm.options().min_inliers_to_register);
  index->min_inlier_ratio_to_predict = options_.min_inlier_ratio_to_predict.value_or(sfm.options().min_inlier_ratio);

  for (const auto& [image_id, image] : model.images)
    index->shots.push_back({image.name, ViewingDirection(image.cam_from_world)});
  const std::vector<std::string> registered = sfm.RegisteredImages();
  if (!registered.empty()) index->last_shot_name = registered.back();

  // One descriptor per point: the medoid of its observations' descriptors
  // (the one with the largest summed dot product, i.e. the smallest summed
  // angle, to the others), as COLMAP's representative descriptor. One per
  // point keeps the ratio test meaningful (two observations of the same
  // point would be best and second best) and the index as small as the model.
  index->xyz.reserve(model.points3D.size());
  index->descriptors.resize(static_cast<Eigen::Index>(model.points3D.size()), 128);
  std::vector<const uint8_t*> rows;
  int count = 0;
  for (const auto& [point_id, point] : model.points3D) {
    rows.clear();
    for (const TrackElement& element : point.track) {
      const SiftFeatures* features = sfm.FeaturesOf(element.image_id);
      if (!features || element.point2D_idx >= features->descriptors.rows()) continue;
      rows.push_back(features->descriptors.row(element.point2D_idx).data());
    }
    if (rows.empty()) continue;
    size_t medoid = 0;
    int64_t best_sum = -1;
    for (size_t a = 0; a < rows.size(); ++a) {
      int64_t sum = 0;
      for (size_t b = 0; b < rows.size(); ++b)
        if (a != b) sum += Dot(rows[a], rows[b]);
      if (sum > best_sum) {
        best_sum = sum;
        medoid = a;
      }
    }
    std::copy(rows[medoid], rows[medoid] + 128, index->descriptors.row(count).data());
    index->xyz.push_back(point.xyz);
    ++count;
  }
  index->descriptors.conservativeResize(count, 128);

  const bool use_flann = options_.matcher == LiveMatcher::kFlann ||
                         (options_.matcher == LiveMatcher::kAuto && count > options_.max_brute_force_points);
  if (use_flann && count >= 2) {
    index->flann_data.create(count, 128, CV_32F);
    for (int i = 0; i < count; ++i)
      for (int c = 0; c < 128; ++c) index->flann_data.at<float>(i, c) = index->descriptors(i, c);
    index->flann = std::make_unique<cv::flann::Index>(index->flann_data, cv::flann::KDTreeIndexParams(options_.flann_trees));
  }

  const double seconds = SecondsSince(start);
  std::lock_guard<std::mutex> lock(mutex_);
  index->version = ++last_version_;
  index_ = std::move(index);
  last_update_s_ = seconds;
  return Status::Ok();
}

StatusOr<LivePose> LiveLocalizer::Localize(const cv::Mat& frame) const {
  const auto start = std::chrono::steady_clock::now();
  if (frame.empty())
    return Status(StatusCode::kInvalidArgument, "the preview frame is empty; check the camera stream");
  if (frame.depth() != CV_8U || (frame.channels() != 1 && frame.channels() != 3))
    return Status(StatusCode::kInvalidArgument,
                  "the preview frame must be 8-bit gray or BGR (got type " + std::to_string(frame.type()) +
                      "); convert it before localizing");
  const std::shared_ptr<const Index> index = Snapshot();
  if (!index)
    return Status(StatusCode::kFailedPrecondition,
                  "no model to localize against yet: the live pose starts once two shots have made a model");
  if (!SameAspect(frame.cols, frame.rows, index->camera))
    return Status(StatusCode::kInvalidArgument,
                  "the preview frame is " + std::to_string(frame.cols) + "x" + std::to_string(frame.rows) +
                      " but the shots are " + std::to_string(index->camera.width) + "x" +
                      std::to_string(index->camera.height) + " (another aspect ratio); use a preview mode with the "
                      "shots' aspect ratio");

  cv::Mat image = frame;
  const int longest = std::max(frame.cols, frame.rows);
  if (longest > options_.max_image_size) {
    const double scale = static_cast<double>(options_.max_image_size) / longest;
    cv::resize(frame, image,
               cv::Size(std::max(1, static_cast<int>(std::lround(frame.cols * scale))),
                        std::max(1, static_cast<int>(std::lround(frame.rows * scale)))),
               0, 0, cv::INTER_AREA);
  }
  const CameraIntrinsics camera = index->camera.Scaled(image.cols, image.rows);

  LivePose pose;
  pose.index_version = index->version;
  pose.num_candidates = static_cast<int>(index->xyz.size());
  const std::string toward_last =
      index->last_shot_name.empty() ? std::string() : " (" + index->last_shot_name + ")";
  const auto finish = [&](std::string message) {
    pose.message = std::move(message);
    pose.seconds = SecondsSince(start);
    return pose;
  };

  const SiftFeatures features = ExtractSiftFeatures(image, options_.sift);
  pose.num_keypoints = static_cast<int>(features.keypoints.size());
  if (pose.num_keypoints < options_.min_inliers_to_localize)
    return finish("almost nothing to recognise in view (" + std::to_string(pose.num_keypoints) +
                  " features) — aim at the object, check focus and light");

  const std::vector<FeatureMatch> matches = index->Match(features.descriptors, options_);
  pose.num_matches = static_cast<int>(matches.size());
  if (pose.num_matches < options_.min_inliers_to_localize)
    return finish("too few model points in view (" + std::to_string(pose.num_matches) +
                  " matches) — move back toward the last shot" + toward_last);

  std::vector<Eigen::Vector2d> normalized;
  std::vector<Eigen::Vector3d> xyz;
  normalized.reserve(matches.size());
  xyz.reserve(matches.size());
  for (const FeatureMatch& m : matches) {
    const SiftKeypoint& kp = features.keypoints[m.idx2];
    normalized.push_back(SfmPixelToNormalized(index->camera_model, camera.params, Eigen::Vector2d(kp.x, kp.y)));
    xyz.push_back(index->xyz[m.idx1]);
  }
  const AbsolutePoseResult result = EstimateAbsolutePose(normalized, xyz, SfmMeanFocal(camera), options_.absolute_pose);
  pose.num_inliers = result.found ? static_cast<int>(result.inliers.size()) : 0;
  pose.inlier_ratio = static_cast<double>(pose.num_inliers) / pose.num_matches;
  pose.localized = result.found && pose.num_inliers >= options_.min_inliers_to_localize &&
                   pose.inlier_ratio >= options_.min_inlier_ratio_to_localize &&
                   result.cam_from_world.translation.allFinite();
  if (!pose.localized)
    return finish("the view does not fit the model (" + std::to_string(pose.num_inliers) + " of " +
                  std::to_string(pose.num_matches) + " matches agree) — move back toward the last shot" +
                  toward_last);

  pose.cam_from_world = result.cam_from_world;
  const Eigen::Vector3d direction = ViewingDirection(pose.cam_from_world);
  double best_cos = -2.0;
  for (const Index::Shot& shot : index->shots) {
    const double c = direction.dot(shot.viewing_direction);
    if (c > best_cos) {
      best_cos = c;
      pose.nearest_image_name = shot.name;
    }
  }
  pose.angle_to_nearest_deg = std::acos(std::clamp(best_cos, -1.0, 1.0)) * kRadToDeg;
  const std::string nearest =
      pose.nearest_image_name + ", " + Degrees(pose.angle_to_nearest_deg) + " away";
  pose.would_register =
      pose.num_inliers >= index->min_inliers_to_predict && pose.inlier_ratio >= index->min_inlier_ratio_to_predict;
  if (pose.would_register)
    return finish("a shot here would register: " + std::to_string(pose.num_inliers) +
                  " model points agree (nearest shot " + nearest + ")");
  return finish("placed, but a shot here may not register: only " + std::to_string(pose.num_inliers) +
                " model points agree (need " + std::to_string(index->min_inliers_to_predict) +
                ") — move toward the nearest shot (" + nearest + ")");
}

}  // namespace viewsphere
