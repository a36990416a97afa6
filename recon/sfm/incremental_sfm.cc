#include "recon/sfm/incremental_sfm.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>

#include "capture/exif.h"
#include "capture/stats.h"
#include "recon/sfm/camera.h"

namespace viewsphere {

namespace fs = std::filesystem;

namespace {

// [v]x, the cross-product matrix: E = [t]x R.
Eigen::Matrix3d Skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  return m;
}

constexpr camera_id_t kCameraId = 1;
constexpr double kRadToDeg = 180.0 / M_PI;

// Adds the wall time of a scope to a counter.
class ScopedTimer {
 public:
  explicit ScopedTimer(double* total) : total_(total), start_(std::chrono::steady_clock::now()) {}
  ~ScopedTimer() { *total_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count(); }
  ScopedTimer(const ScopedTimer&) = delete;
  ScopedTimer& operator=(const ScopedTimer&) = delete;

 private:
  double* total_;
  std::chrono::steady_clock::time_point start_;
};

std::string Degrees(double deg) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.1f°", deg);
  return buffer;
}

std::pair<image_id_t, image_id_t> PairKey(image_id_t a, image_id_t b) {
  return a < b ? std::pair(a, b) : std::pair(b, a);
}

Eigen::Matrix3d KMatrix(const CameraIntrinsics& camera) {
  Eigen::Matrix3d K;
  const cv::Matx33d k = camera.K();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) K(r, c) = k(r, c);
  return K;
}

bool SameIntrinsics(const CameraIntrinsics& a, const CameraIntrinsics& b) {
  return a.model == b.model && a.width == b.width && a.height == b.height && a.params == b.params;
}

// A pair verified by the cameras' known relative pose instead of RANSAC: the
// matches within `max_error` (normalized) of each other's epipolar lines
// (Sampson distance) whose point lies in front of both cameras.
TwoViewResult VerifyByKnownPose(const std::vector<Eigen::Vector2d>& normalized1,
                                const std::vector<Eigen::Vector2d>& normalized2,
                                const std::vector<FeatureMatch>& matches, const Rigid3d& cam2_from_cam1,
                                double max_error, int min_num_inliers) {
  TwoViewResult result;
  if (cam2_from_cam1.translation.norm() <= 1e-12) return result;  // one centre: no epipolar geometry
  const Rigid3d unit(cam2_from_cam1.rotation, cam2_from_cam1.translation.normalized());
  const Eigen::Matrix3d E = Skew(unit.translation) * unit.rotation.toRotationMatrix();
  const Rigid3d identity;
  for (const FeatureMatch& m : matches) {
    const Eigen::Vector3d x1 = normalized1[m.idx1].homogeneous();
    const Eigen::Vector3d x2 = normalized2[m.idx2].homogeneous();
    const Eigen::Vector3d Ex1 = E * x1;
    const Eigen::Vector3d Etx2 = E.transpose() * x2;
    const double c = x2.dot(Ex1);
    const double denominator = Ex1.head<2>().squaredNorm() + Etx2.head<2>().squaredNorm();
    if (!(denominator > 0.0) || c * c > max_error * max_error * denominator) continue;
    const std::optional<Eigen::Vector3d> X = TriangulatePoint(identity, unit, normalized1[m.idx1], normalized2[m.idx2]);
    if (!X || X->z() <= 0.0 || (unit * *X).z() <= 0.0) continue;
    result.inliers.push_back(m);
  }
  result.E = E;
  result.cam2_from_cam1 = unit;
  result.num_pose_inliers = static_cast<int>(result.inliers.size());
  result.verified = static_cast<int>(result.inliers.size()) >= min_num_inliers;
  return result;
}

}  // namespace

struct IncrementalSfm::Shot {
  image_id_t image_id = 0;
  std::string name;
  std::string path;
  SiftFeatures features;
  std::vector<Eigen::Vector2d> normalized;  // per keypoint, undistorted
  std::vector<image_id_t> partners;         // in match order
  camera_id_t camera_id = kCameraId;
  const KnownPose* known = nullptr;         // its known camera (in options_.known_poses), or none
  bool registered = false;
  int last_correspondences = 0;
  int last_pose_inliers = 0;
};

// A two-view point of an initial pair candidate (idx1 in the lower id).
struct InitPoint {
  Eigen::Vector3d xyz;
  uint32_t idx1 = 0, idx2 = 0;
};

struct IncrementalSfm::InitStats {
  std::vector<InitPoint> points;  // in front of both cameras, within the reprojection limit
  double median_angle_deg = 0.0;
  double homography_ratio = 0.0;
};

struct IncrementalSfm::Pair {
  image_id_t image_id1 = 0;  // smaller id; inliers' idx1 refers to it
  image_id_t image_id2 = 0;
  int num_matches = 0;
  TwoViewResult geometry;
  // Initial-pair statistics, computed once (the pair's geometry never changes).
  std::optional<InitStats> init;
};

namespace {

// The pair's inliers triangulated with `reference` (image_id1) at the origin
// and the other shot at the verified relative pose; `angles` get their
// triangulation angles (radians).
std::vector<InitPoint> TriangulateInitPoints(const std::vector<Eigen::Vector2d>& reference,
                                             const std::vector<Eigen::Vector2d>& other, const TwoViewResult& geometry,
                                             double max_error, std::vector<double>* angles) {
  const Rigid3d identity;
  const Rigid3d& other_from_reference = geometry.cam2_from_cam1;
  const Eigen::Vector3d center_other = CameraCenter(other_from_reference);
  std::vector<InitPoint> points;
  for (const FeatureMatch& m : geometry.inliers) {
    const Eigen::Vector2d& x1 = reference[m.idx1];
    const Eigen::Vector2d& x2 = other[m.idx2];
    const std::optional<Eigen::Vector3d> X = TriangulatePoint(identity, other_from_reference, x1, x2);
    if (!X) continue;
    const Eigen::Vector3d p2 = other_from_reference * *X;
    if (X->z() <= 0.0 || p2.z() <= 0.0) continue;
    if ((X->head<2>() / X->z() - x1).norm() > max_error || (p2.head<2>() / p2.z() - x2).norm() > max_error) continue;
    angles->push_back(TriangulationAngle(Eigen::Vector3d::Zero(), center_other, *X));
    points.push_back({*X, m.idx1, m.idx2});
  }
  return points;
}

}  // namespace

const char* RegisterOutcomeName(RegisterOutcome outcome) {
  switch (outcome) {
    case RegisterOutcome::kRegistered:
      return "registered";
    case RegisterOutcome::kInitialized:
      return "initialized";
    case RegisterOutcome::kWaitingForBaseline:
      return "waiting for baseline";
    case RegisterOutcome::kNotRegistered:
      return "not registered";
  }
  return "unknown";
}

Status SelfCalibrationOptions::Check() const {
  if (model != "SIMPLE_RADIAL" && model != "RADIAL")
    return Status(StatusCode::kInvalidArgument,
                  "self-calibration model " + model + " is not supported; use SIMPLE_RADIAL or RADIAL");
  if (min_registered < 2) return Status(StatusCode::kInvalidArgument, "self_calibration.min_registered must be >= 2");
  if (!(min_view_spread_deg >= 0.0 && min_view_spread_deg < 180.0))
    return Status(StatusCode::kInvalidArgument, "self_calibration.min_view_spread_deg must be in [0, 180)");
  return Status::Ok();
}

Status IncrementalSfmOptions::Check() const {
  if (workspace_dir.empty())
    return Status(StatusCode::kInvalidArgument, "the SfM engine needs a workspace folder (workspace_dir)");
  VS_RETURN_IF_ERROR(colmap.Check());
  if (known_intrinsics) {
    Status check = CheckSfmCamera(*known_intrinsics);
    if (!check.ok()) return Status(check.code(), "known intrinsics: " + check.message());
  }
  for (const auto& [name, pose] : known_poses) {
    Status check = CheckSfmCamera(pose.intrinsics);
    if (!check.ok()) return Status(check.code(), "known camera of " + name + ": " + check.message());
    if (!pose.cam_from_world.rotation.coeffs().allFinite() || !pose.cam_from_world.translation.allFinite())
      return Status(StatusCode::kInvalidArgument, "known pose of " + name + " is not finite");
  }
  if (global_ba_every < 0) return Status(StatusCode::kInvalidArgument, "global_ba_every must be >= 0");
  VS_RETURN_IF_ERROR(self_calibration.Check());
  VS_RETURN_IF_ERROR(sift.Check());
  VS_RETURN_IF_ERROR(matching.Check());
  VS_RETURN_IF_ERROR(two_view.Check());
  VS_RETURN_IF_ERROR(absolute_pose.Check());
  VS_RETURN_IF_ERROR(local_ba.Check());
  VS_RETURN_IF_ERROR(global_ba.Check());
  if (init_min_num_inliers < 8) return Status(StatusCode::kInvalidArgument, "init_min_num_inliers must be >= 8");
  if (init_min_tri_angle_deg <= 0.0 || init_min_tri_angle_deg >= 90.0)
    return Status(StatusCode::kInvalidArgument, "init_min_tri_angle_deg must be in (0, 90)");
  if (init_max_homography_ratio <= 0.0 || init_max_homography_ratio > 1.0)
    return Status(StatusCode::kInvalidArgument, "init_max_homography_ratio must be in (0, 1]");
  if (min_correspondences < 4) return Status(StatusCode::kInvalidArgument, "min_correspondences must be >= 4");
  if (min_inliers_to_register < 4) return Status(StatusCode::kInvalidArgument, "min_inliers_to_register must be >= 4");
  if (min_inlier_ratio < 0.0 || min_inlier_ratio > 1.0)
    return Status(StatusCode::kInvalidArgument, "min_inlier_ratio must be in [0, 1]");
  if (min_tri_angle_deg < 0.0) return Status(StatusCode::kInvalidArgument, "min_tri_angle_deg must be >= 0");
  if (max_reprojection_error_px <= 0.0)
    return Status(StatusCode::kInvalidArgument, "max_reprojection_error_px must be > 0");
  if (local_ba_num_images < 0) return Status(StatusCode::kInvalidArgument, "local_ba_num_images must be >= 0");
  if (pair_extension_min_inliers < 0 || pair_extension_min_points < 1 || !(pair_extension_max_rotation_deg > 0.0))
    return Status(StatusCode::kInvalidArgument,
                  "pair_extension_min_inliers must be >= 0, pair_extension_min_points >= 1, "
                  "pair_extension_max_rotation_deg > 0");
  if (!(guided_max_epipolar_error_px > 0.0))
    return Status(StatusCode::kInvalidArgument, "guided_max_epipolar_error_px must be > 0");
  if (init_relaxations < 0 || init_relax_min_shots < 2)
    return Status(StatusCode::kInvalidArgument, "init_relaxations must be >= 0 and init_relax_min_shots >= 2");
  VS_RETURN_IF_ERROR(retrieval.Check());
  return Status::Ok();
}

IncrementalSfm::IncrementalSfm(IncrementalSfmOptions options) : options_(std::move(options)) {
  VS_CHECK_MSG(options_.Check().ok(), options_.Check().message());
  if (options_.colmap.log_dir.empty())
    options_.colmap.log_dir = (fs::path(options_.workspace_dir) / "colmap" / "logs").string();
  retrieval_ = std::make_unique<ImageRetrieval>(options_.retrieval);
}

IncrementalSfm::~IncrementalSfm() = default;

void IncrementalSfm::Progress(const std::string& line) const {
  if (options_.on_progress) options_.on_progress(line);
}

std::string IncrementalSfm::DatabasePath() const { return (fs::path(options_.workspace_dir) / "database.db").string(); }

Status IncrementalSfm::Begin() {
  if (begun_) return Status(StatusCode::kFailedPrecondition, "IncrementalSfm::Begin was already called");
  std::error_code ec;
  fs::create_directories(options_.workspace_dir, ec);
  if (ec)
    return Status(StatusCode::kIoError, "cannot create the workspace " + options_.workspace_dir + ": " + ec.message() +
                                            "; choose a writable folder");
  StatusOr<SfmDatabase> database = SfmDatabase::Create(DatabasePath());
  if (!database.ok()) return database.status();
  database_ = std::make_unique<SfmDatabase>(std::move(database).value());
  begun_ = true;
  Progress("workspace " + options_.workspace_dir + ": database " + DatabasePath());
  return Status::Ok();
}

IncrementalSfm::Shot* IncrementalSfm::FindShot(const std::string& name) {
  auto it = ids_by_name_.find(name);
  return it == ids_by_name_.end() ? nullptr : shots_.at(it->second).get();
}

const IncrementalSfm::Shot* IncrementalSfm::FindShot(const std::string& name) const {
  auto it = ids_by_name_.find(name);
  return it == ids_by_name_.end() ? nullptr : shots_.at(it->second).get();
}

IncrementalSfm::Pair* IncrementalSfm::FindPair(image_id_t a, image_id_t b) {
  auto it = pairs_.find(PairKey(a, b));
  return it == pairs_.end() ? nullptr : it->second.get();
}

const IncrementalSfm::Pair* IncrementalSfm::FindPair(image_id_t a, image_id_t b) const {
  auto it = pairs_.find(PairKey(a, b));
  return it == pairs_.end() ? nullptr : it->second.get();
}

std::vector<FeatureMatch> IncrementalSfm::OrientedInliers(const Pair& pair, image_id_t from) const {
  if (from == pair.image_id1) return pair.geometry.inliers;
  std::vector<FeatureMatch> out;
  out.reserve(pair.geometry.inliers.size());
  for (const FeatureMatch& m : pair.geometry.inliers) out.push_back({m.idx2, m.idx1});
  return out;
}

Status IncrementalSfm::SetCamera(int width, int height, const std::string& image_path) {
  CameraIntrinsics camera;
  bool prior = true;
  if (options_.known_intrinsics) {
    camera = *options_.known_intrinsics;
    if (camera.width != width || camera.height != height) {
      // Same aspect ratio within a pixel: the shots are a resized version.
      if (std::abs(static_cast<double>(camera.width) * height - static_cast<double>(camera.height) * width) >
          std::max(camera.width, camera.height))
        return Status(StatusCode::kInvalidArgument,
                      image_path + " is " + std::to_string(width) + "x" + std::to_string(height) +
                          " but the known intrinsics are for " + std::to_string(camera.width) + "x" +
                          std::to_string(camera.height) + " (another aspect ratio); calibrate this camera mode");
      camera = camera.Scaled(width, height);
    }
  } else {
    std::optional<CameraIntrinsics> from_exif;
    StatusOr<ExifInfo> exif = ReadExif(image_path);
    if (exif.ok()) from_exif = IntrinsicsFromExif(*exif, width, height);
    // Self-calibration's model (COLMAP's for unknown cameras): one focal,
    // radial distortion starting at zero, the principal point at the centre.
    double focal = 1.2 * std::max(width, height);  // COLMAP's guess
    camera.source = "guess";
    if (from_exif && CheckSfmCamera(*from_exif).ok()) {
      focal = SfmMeanFocal(*from_exif);
      camera.source = from_exif->source;
    } else {
      prior = false;
    }
    camera.model = options_.self_calibration.model;
    camera.width = width;
    camera.height = height;
    camera.params = {focal, width / 2.0, height / 2.0, 0.0};
    if (camera.model == "RADIAL") camera.params.push_back(0.0);
  }
  VS_RETURN_IF_ERROR(CheckSfmCamera(camera));
  VS_RETURN_IF_ERROR(database_->WriteCamera(kCameraId, camera, prior));
  camera_ = camera;
  prior_camera_ = camera;
  camera_known_ = true;
  model_.cameras[kCameraId] = ModelCamera{kCameraId, camera_};
  Progress("camera " + camera_.model + " " + camera_.ParamsString() + " (" +
           (camera_.source.empty() ? std::string("given") : camera_.source) + ")" +
           (options_.known_intrinsics ? ", kept fixed" : ""));
  return Status::Ok();
}

StatusOr<camera_id_t> IncrementalSfm::KnownCamera(const CameraIntrinsics& intrinsics) {
  for (camera_id_t id : fixed_cameras_)
    if (SameIntrinsics(model_.cameras.at(id).intrinsics, intrinsics)) return id;
  const camera_id_t id = camera_known_ ? next_camera_id_++ : kCameraId;
  VS_RETURN_IF_ERROR(database_->WriteCamera(id, intrinsics, true));
  model_.cameras[id] = ModelCamera{id, intrinsics};
  fixed_cameras_.insert(id);
  if (id == kCameraId) {
    camera_ = intrinsics;
    prior_camera_ = intrinsics;
    camera_known_ = true;
  }
  Progress("camera " + std::to_string(id) + " " + intrinsics.model + " " + intrinsics.ParamsString() +
           " (known pose), kept fixed");
  return id;
}

const CameraIntrinsics& IncrementalSfm::CameraOf(const Shot& shot) const {
  return model_.cameras.at(shot.camera_id).intrinsics;
}

std::optional<Rigid3d> IncrementalSfm::PoseOf(const Shot& shot) const {
  if (shot.registered) return model_.images.at(shot.image_id).cam_from_world;
  if (shot.known) return shot.known->cam_from_world;
  return std::nullopt;
}

int IncrementalSfm::NumKnownRegistered() const {
  int count = 0;
  for (const auto& [id, image] : model_.images) count += shots_.at(id)->known ? 1 : 0;
  return count;
}

void IncrementalSfm::UpdateNormalized(Shot* shot) const {
  const CameraIntrinsics& camera = CameraOf(*shot);
  const SfmCameraModel model = *SfmCameraModelFromName(camera.model);
  shot->normalized.resize(shot->features.keypoints.size());
  for (size_t i = 0; i < shot->features.keypoints.size(); ++i) {
    const SiftKeypoint& kp = shot->features.keypoints[i];
    shot->normalized[i] = SfmPixelToNormalized(model, camera.params, Eigen::Vector2d(kp.x, kp.y));
  }
}

StatusOr<ImageAddResult> IncrementalSfm::AddImage(const std::string& image_path, const std::string& image_name) {
  if (!begun_) return Status(StatusCode::kFailedPrecondition, "call IncrementalSfm::Begin before AddImage");
  std::error_code ec;
  if (!fs::is_regular_file(image_path, ec))
    return Status(StatusCode::kNotFound, "shot " + image_path + " does not exist; check the capture folder");
  // A caller-given name wins (a replay keeps the input file names).
  std::string name = image_name;
  if (name.empty() && options_.image_root.empty()) {
    name = fs::path(image_path).filename().string();
  } else if (name.empty()) {
    const fs::path relative =
        fs::path(image_path).lexically_normal().lexically_relative(fs::path(options_.image_root).lexically_normal());
    if (relative.empty() || *relative.begin() == "..")
      return Status(StatusCode::kInvalidArgument, "shot " + image_path + " is not inside the image root " +
                                                      options_.image_root +
                                                      "; put the shots under it or leave image_root empty");
    name = relative.string();
  }
  if (ids_by_name_.count(name))
    return Status(StatusCode::kInvalidArgument,
                  "a shot named " + name + " was already added; give every shot its own file name");

  auto known = options_.known_poses.find(name);
  const KnownPose* known_pose = known == options_.known_poses.end() ? nullptr : &known->second;

  const cv::Mat image = cv::imread(image_path, cv::IMREAD_COLOR);
  if (image.empty())
    return Status(StatusCode::kCorrupt, "cannot decode shot " + image_path + "; re-take it or remove the file");
  camera_id_t camera_id = kCameraId;
  if (known_pose) {
    const CameraIntrinsics& camera = known_pose->intrinsics;
    if (image.cols != camera.width || image.rows != camera.height)
      return Status(StatusCode::kInvalidArgument,
                    "shot " + image_path + " is " + std::to_string(image.cols) + "x" + std::to_string(image.rows) +
                        " but its known camera is " + std::to_string(camera.width) + "x" +
                        std::to_string(camera.height) + "; give the poses of the images as they are");
    StatusOr<camera_id_t> id = KnownCamera(camera);
    if (!id.ok()) return id.status();
    camera_id = *id;
  } else if (!camera_known_) {
    VS_RETURN_IF_ERROR(SetCamera(image.cols, image.rows, image_path));
  } else if (image.cols != camera_.width || image.rows != camera_.height) {
    return Status(StatusCode::kInvalidArgument,
                  "shot " + image_path + " is " + std::to_string(image.cols) + "x" + std::to_string(image.rows) +
                      " but the session's shots are " + std::to_string(camera_.width) + "x" +
                      std::to_string(camera_.height) + "; keep one camera mode for a session");
  }

  auto shot = std::make_unique<Shot>();
  shot->image_id = next_image_id_;
  shot->name = name;
  shot->path = image_path;
  shot->camera_id = camera_id;
  shot->known = known_pose;
  double extraction_s = 0.0;
  {
    ScopedTimer timer(&extraction_s);
    shot->features = ExtractSiftFeatures(image, options_.sift);
  }
  timings_.extraction_s += extraction_s;
  UpdateNormalized(shot.get());
  {
    ScopedTimer timer(&timings_.database_s);
    VS_RETURN_IF_ERROR(database_->BeginTransaction());
    Status status = database_->WriteImage(shot->image_id, name, camera_id);
    if (status.ok()) status = database_->WriteFeatures(shot->image_id, shot->features);
    if (status.ok()) status = database_->Commit();
    if (!status.ok()) {
      database_->Rollback();
      return status;
    }
  }
  ImageAddResult result;
  result.name = name;
  result.image_id = shot->image_id;
  result.width = image.cols;
  result.height = image.rows;
  result.num_keypoints = static_cast<int>(shot->features.keypoints.size());
  result.extraction_s = extraction_s;
  ids_by_name_[name] = shot->image_id;
  retrieval_->Add(shot->image_id, &shot->features.descriptors);
  shots_[shot->image_id] = std::move(shot);
  ++next_image_id_;
  Progress("added " + name + ": " + std::to_string(result.num_keypoints) + " keypoints");
  return result;
}

Status IncrementalSfm::Match(const std::string& name, const std::vector<std::string>& partner_names,
                             Matching matching) {
  if (!begun_) return Status(StatusCode::kFailedPrecondition, "call IncrementalSfm::Begin before Match");
  Shot* shot = FindShot(name);
  if (!shot) return Status(StatusCode::kNotFound, "no shot named " + name + " was added; call AddImage first");
  std::vector<Shot*> partners;
  for (const std::string& partner_name : partner_names) {
    Shot* partner = FindShot(partner_name);
    if (!partner)
      return Status(StatusCode::kNotFound,
                    "match partner " + partner_name + " of " + name + " was never added; call AddImage first");
    if (partner == shot || FindPair(shot->image_id, partner->image_id)) continue;
    if (std::find(partners.begin(), partners.end(), partner) == partners.end()) partners.push_back(partner);
  }
  if (partners.empty()) return Status::Ok();

  std::vector<std::unique_ptr<Pair>> new_pairs(partners.size());
  std::vector<std::vector<FeatureMatch>> raw_matches(partners.size());
  std::vector<double> matching_s(partners.size(), 0.0), verification_s(partners.size(), 0.0);
  // Pairs are independent: match them on all cores (each is one matrix product).
  cv::parallel_for_(cv::Range(0, static_cast<int>(partners.size())), [&](const cv::Range& range) {
    for (int i = range.start; i < range.end; ++i) {
      const Shot* first = shot->image_id < partners[i]->image_id ? shot : partners[i];
      const Shot* second = first == shot ? partners[i] : shot;
      auto pair = std::make_unique<Pair>();
      pair->image_id1 = first->image_id;
      pair->image_id2 = second->image_id;
      // Pixel thresholds in normalized units: the pair's mean focal (one camera in most sessions).
      const double focal = 0.5 * (SfmMeanFocal(CameraOf(*first)) + SfmMeanFocal(CameraOf(*second)));
      // Both poses given: verified by their epipolar geometry (matched guided
      // by them only with known_pose_pairs_guided).
      const bool known_pair = first->known && second->known;
      const std::optional<Rigid3d> first_pose = PoseOf(*first);
      const std::optional<Rigid3d> second_pose = PoseOf(*second);
      const bool guided = (known_pair && options_.known_pose_pairs_guided) ||
                          (matching == Matching::kGuidedByPoses && first->registered && second->registered);
      const Rigid3d second_from_first =
          first_pose && second_pose ? *second_pose * first_pose->Inverse() : Rigid3d();
      {
        ScopedTimer timer(&matching_s[i]);
        if (guided && first_pose && second_pose) {
          const Eigen::Matrix3d E = Skew(second_from_first.translation) * second_from_first.rotation.toRotationMatrix();
          raw_matches[i] = MatchSiftFeaturesGuided(first->features.descriptors, second->features.descriptors,
                                                   first->normalized, second->normalized, E,
                                                   options_.guided_max_epipolar_error_px / focal, options_.matching);
        } else {
          raw_matches[i] =
              MatchSiftFeatures(first->features.descriptors, second->features.descriptors, options_.matching);
        }
      }
      pair->num_matches = static_cast<int>(raw_matches[i].size());
      {
        ScopedTimer timer(&verification_s[i]);
        if (known_pair) {
          pair->geometry = VerifyByKnownPose(first->normalized, second->normalized, raw_matches[i], second_from_first,
                                             options_.two_view.max_error_px / focal, options_.two_view.min_num_inliers);
        } else {
          // RANSAC draws from the thread's generator: seed it per pair so that
          // results do not depend on which thread ran the pair.
          cv::setRNGSeed(static_cast<int>(pair->image_id1 * 7919 + pair->image_id2));
          pair->geometry =
              VerifyCalibratedPair(first->normalized, second->normalized, raw_matches[i], focal, options_.two_view);
        }
      }
      new_pairs[i] = std::move(pair);
    }
  });
  for (size_t i = 0; i < partners.size(); ++i) {
    timings_.matching_s += matching_s[i];
    timings_.verification_s += verification_s[i];
  }
  {
    ScopedTimer timer(&timings_.database_s);
    VS_RETURN_IF_ERROR(database_->BeginTransaction());
    for (size_t i = 0; i < new_pairs.size(); ++i) {
      const std::unique_ptr<Pair>& pair = new_pairs[i];
      // The raw matches only go to the database.
      Status written = database_->WriteMatches(pair->image_id1, pair->image_id2, raw_matches[i]);
      if (!written.ok()) {
        database_->Rollback();
        return written;
      }
      DatabaseTwoViewGeometry geometry;
      geometry.config = pair->geometry.verified ? 2 : 1;  // calibrated / degenerate
      if (pair->geometry.verified) {
        geometry.inliers = pair->geometry.inliers;
        geometry.E = pair->geometry.E;
        const Eigen::Matrix3d K1_inv = KMatrix(CameraOf(*shots_.at(pair->image_id1))).inverse();
        const Eigen::Matrix3d K2_inv = KMatrix(CameraOf(*shots_.at(pair->image_id2))).inverse();
        geometry.F = K2_inv.transpose() * pair->geometry.E * K1_inv;
        geometry.cam2_from_cam1 = pair->geometry.cam2_from_cam1;
      }
      Status status = database_->WriteTwoViewGeometry(pair->image_id1, pair->image_id2, geometry);
      if (!status.ok()) {
        database_->Rollback();
        return status;
      }
    }
    Status status = database_->Commit();
    if (!status.ok()) {
      database_->Rollback();
      return status;
    }
  }
  for (std::unique_ptr<Pair>& pair : new_pairs) {
    Shot* a = shots_.at(pair->image_id1).get();
    Shot* b = shots_.at(pair->image_id2).get();
    a->partners.push_back(b->image_id);
    b->partners.push_back(a->image_id);
    if (a->registered && b->registered && pair->geometry.verified)
      pending_pairs_.insert(PairKey(a->image_id, b->image_id));
    Progress("matched " + a->name + " - " + b->name + ": " + std::to_string(pair->num_matches) + " matches, " +
             std::to_string(pair->geometry.inliers.size()) + " inliers" +
             (pair->geometry.verified ? "" : " (not verified)"));
    pairs_[PairKey(a->image_id, b->image_id)] = std::move(pair);
  }
  return Status::Ok();
}

ShotMatchStatistics IncrementalSfm::ComputeStats(const Shot& shot) const {
  ShotMatchStatistics stats;
  stats.name = shot.name;
  stats.image_id = shot.image_id;
  stats.num_keypoints = static_cast<int>(shot.features.keypoints.size());
  stats.registered = shot.registered;
  stats.correspondences_2d3d = shot.last_correspondences;
  stats.pose_inliers = shot.last_pose_inliers;
  const bool has_model = HasModel();
  for (image_id_t partner_id : shot.partners) {
    const Shot& partner = *shots_.at(partner_id);
    const Pair* pair = FindPair(shot.image_id, partner_id);
    if (!pair) continue;
    ShotMatchStatistics::Partner p;
    p.name = partner.name;
    p.image_id = partner_id;
    p.num_matches = pair->num_matches;
    p.num_inliers = static_cast<int>(pair->geometry.inliers.size());
    p.registered = partner.registered;
    if ((!has_model || partner.registered) && p.num_inliers > stats.best_inlier_matches) {
      stats.best_inlier_matches = p.num_inliers;
      stats.best_match_name = p.name;
      stats.best_match_image_id = partner_id;
    }
    stats.partners.push_back(std::move(p));
  }
  if (shot.registered) {
    for (const ModelPoint2D& point : model_.images.at(shot.image_id).points2D)
      stats.num_points3D += point.point3D_id != kInvalidPoint3DId ? 1 : 0;
  }
  return stats;
}

const SiftFeatures* IncrementalSfm::FeaturesOf(image_id_t image_id) const {
  auto it = shots_.find(image_id);
  return it == shots_.end() ? nullptr : &it->second->features;
}

ShotMatchStatistics IncrementalSfm::StatsFor(const std::string& name) const {
  const Shot* shot = FindShot(name);
  if (!shot) return ShotMatchStatistics{};
  return ComputeStats(*shot);
}

std::vector<std::string> IncrementalSfm::UnregisteredImages() const {
  std::vector<std::string> names;
  for (const auto& [id, shot] : shots_)
    if (!shot->registered) names.push_back(shot->name);
  return names;
}

std::vector<std::string> IncrementalSfm::RegisteredImages() const {
  std::vector<std::string> names;
  for (const auto& [id, shot] : shots_)
    if (shot->registered) names.push_back(shot->name);
  return names;
}

std::vector<std::string> IncrementalSfm::Retrieve(const std::string& name, int max_results,
                                                  bool registered_only) const {
  std::vector<std::string> names;
  const Shot* shot = FindShot(name);
  if (!shot || max_results <= 0) return names;
  for (const auto& [id, score] : retrieval_->Query(shot->image_id, -1)) {
    const Shot& other = *shots_.at(id);
    if ((registered_only && !other.registered) || FindPair(shot->image_id, id)) continue;
    names.push_back(other.name);
    if (static_cast<int>(names.size()) >= max_results) break;
  }
  return names;
}

bool IncrementalSfm::SelfCalibrationDue() {
  if (self_calibration_due_) return true;
  const SelfCalibrationOptions& rule = options_.self_calibration;
  if (static_cast<int>(model_.images.size()) < rule.min_registered) return false;
  std::vector<Eigen::Vector3d> directions;
  for (const auto& [id, image] : model_.images) directions.push_back(ViewingDirection(image.cam_from_world));
  const double min_cos = std::cos(rule.min_view_spread_deg * M_PI / 180.0);
  for (size_t a = 0; a < directions.size() && !self_calibration_due_; ++a)
    for (size_t b = a + 1; b < directions.size() && !self_calibration_due_; ++b)
      self_calibration_due_ = directions[a].dot(directions[b]) <= min_cos;
  return self_calibration_due_;
}

IntrinsicsReport IncrementalSfm::Intrinsics() const {
  const CameraIntrinsics& current = model_.cameras.count(kCameraId) ? model_.cameras.at(kCameraId).intrinsics : camera_;
  return MakeIntrinsicsReport(prior_camera_, current,
                              options_.known_intrinsics.has_value() || fixed_cameras_.count(kCameraId) > 0,
                              intrinsics_refined_);
}

ModelQuality IncrementalSfm::Quality(const ModelQualityOptions& options) const {
  return AssessModel(model_, Intrinsics(), options);
}

bool IncrementalSfm::GlobalAdjustDue() const {
  return options_.global_ba_every > 0 && registrations_since_global_ >= options_.global_ba_every;
}

StatusOr<RegisterResult> IncrementalSfm::RegisterNext(const std::string& name) {
  if (!begun_) return Status(StatusCode::kFailedPrecondition, "call IncrementalSfm::Begin before RegisterNext");
  Shot* shot = FindShot(name);
  if (!shot) return Status(StatusCode::kNotFound, "no shot named " + name + " was added; call AddImage first");
  StatusOr<RegisterResult> result = [&]() -> StatusOr<RegisterResult> {
    if (shot->registered) {
      RegisterResult already;
      already.outcome = RegisterOutcome::kRegistered;
      already.message = name + " is already in the model";
      return already;
    }
    ScopedTimer timer(&timings_.registration_s);
    if (shot->known) {
      // Its camera is given: no initial pair, no PnP; the pose is taken as it is.
      AddToModel(shot, shot->known->cam_from_world);
      RegisterResult placed;
      placed.outcome = RegisterOutcome::kRegistered;
      placed.message = shot->name + " placed at its known pose";
      return placed;
    }
    return HasModel() ? TryRegister(shot) : TryInitialize(shot);
  }();
  if (!result.ok()) return result;
  result->name = shot->name;
  result->image_id = shot->image_id;
  result->stats = ComputeStats(*shot);
  result->global_adjust_due = GlobalAdjustDue();
  Progress(std::string(RegisterOutcomeName(result->outcome)) + ": " + result->message);
  return result;
}

void IncrementalSfm::AddToModel(Shot* shot, const Rigid3d& cam_from_world) {
  ModelImage image;
  image.image_id = shot->image_id;
  image.camera_id = shot->camera_id;
  image.name = shot->name;
  image.cam_from_world = cam_from_world;
  image.points2D.resize(shot->features.keypoints.size());
  for (size_t i = 0; i < shot->features.keypoints.size(); ++i)
    image.points2D[i].xy = Eigen::Vector2d(shot->features.keypoints[i].x, shot->features.keypoints[i].y);
  model_.images[shot->image_id] = std::move(image);
  shot->registered = true;
  last_registered_ = shot->image_id;
  ++registrations_since_global_;
  for (image_id_t partner_id : shot->partners) {
    const Pair* pair = FindPair(shot->image_id, partner_id);
    if (pair && pair->geometry.verified && shots_.at(partner_id)->registered)
      pending_pairs_.insert(PairKey(shot->image_id, partner_id));
  }
}

double IncrementalSfm::ObservationError(image_id_t image_id, uint32_t point2D_idx, const Eigen::Vector3d& xyz) const {
  const ModelImage& image = model_.images.at(image_id);
  return ReprojectionErrorPx(model_.cameras.at(image.camera_id), image, xyz, image.points2D[point2D_idx].xy);
}

point3D_id_t IncrementalSfm::AddPoint(const Eigen::Vector3d& xyz, const std::vector<TrackElement>& track) {
  const point3D_id_t id = next_point3D_id_++;
  ModelPoint3D point;
  point.point3D_id = id;
  point.xyz = xyz;
  int rgb[3] = {0, 0, 0};
  for (const TrackElement& element : track) {
    const std::array<uint8_t, 3>& color = shots_.at(element.image_id)->features.colors[element.point2D_idx];
    for (int c = 0; c < 3; ++c) rgb[c] += color[c];
    model_.images.at(element.image_id).points2D[element.point2D_idx].point3D_id = id;
  }
  for (int c = 0; c < 3; ++c) point.rgb[c] = static_cast<uint8_t>(rgb[c] / static_cast<int>(track.size()));
  point.track = track;
  model_.points3D[id] = std::move(point);
  UpdatePointError(id);
  return id;
}

void IncrementalSfm::AddObservation(point3D_id_t point_id, image_id_t image_id, uint32_t point2D_idx) {
  ModelPoint3D& point = model_.points3D.at(point_id);
  point.track.push_back({image_id, point2D_idx});
  model_.images.at(image_id).points2D[point2D_idx].point3D_id = point_id;
}

void IncrementalSfm::DeletePoint(point3D_id_t point_id) {
  auto it = model_.points3D.find(point_id);
  if (it == model_.points3D.end()) return;
  for (const TrackElement& element : it->second.track) {
    auto image = model_.images.find(element.image_id);
    if (image != model_.images.end()) image->second.points2D[element.point2D_idx].point3D_id = kInvalidPoint3DId;
  }
  model_.points3D.erase(it);
}

void IncrementalSfm::DeleteObservation(image_id_t image_id, uint32_t point2D_idx) {
  ModelPoint2D& point2D = model_.images.at(image_id).points2D[point2D_idx];
  const point3D_id_t point_id = point2D.point3D_id;
  if (point_id == kInvalidPoint3DId) return;
  point2D.point3D_id = kInvalidPoint3DId;
  ModelPoint3D& point = model_.points3D.at(point_id);
  auto& track = point.track;
  track.erase(
      std::remove_if(track.begin(), track.end(),
                     [&](const TrackElement& e) { return e.image_id == image_id && e.point2D_idx == point2D_idx; }),
      track.end());
  if (track.size() < 2) DeletePoint(point_id);
}

bool IncrementalSfm::ImageObserves(image_id_t image_id, point3D_id_t point_id) const {
  for (const TrackElement& element : model_.points3D.at(point_id).track)
    if (element.image_id == image_id) return true;
  return false;
}

void IncrementalSfm::UpdatePointError(point3D_id_t point_id) {
  ModelPoint3D& point = model_.points3D.at(point_id);
  double sum = 0.0;
  for (const TrackElement& element : point.track)
    sum += ObservationError(element.image_id, element.point2D_idx, point.xyz);
  point.error = point.track.empty() ? -1.0 : sum / point.track.size();
}

bool IncrementalSfm::TryMergePoints(point3D_id_t keep, point3D_id_t merge) {
  const ModelPoint3D& a = model_.points3D.at(keep);
  const ModelPoint3D& b = model_.points3D.at(merge);
  for (const TrackElement& element : b.track)
    if (ImageObserves(element.image_id, keep)) return false;
  const double wa = static_cast<double>(a.track.size());
  const double wb = static_cast<double>(b.track.size());
  const Eigen::Vector3d merged = (wa * a.xyz + wb * b.xyz) / (wa + wb);
  for (const ModelPoint3D* point : {&a, &b})
    for (const TrackElement& element : point->track)
      if (ObservationError(element.image_id, element.point2D_idx, merged) > options_.max_reprojection_error_px)
        return false;
  const std::vector<TrackElement> moved = b.track;
  model_.points3D.erase(merge);
  ModelPoint3D& kept = model_.points3D.at(keep);
  kept.xyz = merged;
  for (const TrackElement& element : moved) {
    kept.track.push_back(element);
    model_.images.at(element.image_id).points2D[element.point2D_idx].point3D_id = keep;
  }
  UpdatePointError(keep);
  return true;
}

const IncrementalSfm::InitStats& IncrementalSfm::InitStatsOf(Pair* pair) const {
  if (pair->init) return *pair->init;
  const Shot& reference = *shots_.at(pair->image_id1);
  const Shot& other = *shots_.at(pair->image_id2);
  const double focal = SfmMeanFocal(camera_);
  InitStats stats;
  std::vector<double> angles;
  stats.points = TriangulateInitPoints(reference.normalized, other.normalized, pair->geometry,
                                       options_.max_reprojection_error_px / focal, &angles);
  // 0 without points (not NaN): a rejection reports 0°.
  stats.median_angle_deg = angles.empty() ? 0.0 : Median(std::move(angles)) * kRadToDeg;
  stats.homography_ratio = HomographyInlierRatio(reference.normalized, other.normalized, pair->geometry.inliers,
                                                 focal, options_.two_view.max_error_px);
  pair->init = std::move(stats);
  return *pair->init;
}

bool IncrementalSfm::InitQualifies(const InitStats& stats, int min_inliers, double min_angle_deg) const {
  return static_cast<int>(stats.points.size()) >= min_inliers / 2 && stats.median_angle_deg >= min_angle_deg &&
         stats.homography_ratio <= options_.init_max_homography_ratio;
}

IncrementalSfm::Pair* IncrementalSfm::FindInitialPair(int min_inliers, double min_angle_deg) {
  // COLMAP's FindFirstInitialImage: shots by their inlier matches to the
  // other waiting shots, most first; FindSecondInitialImage: the first
  // shot's partners by the pair's inliers; the first pair whose two-view
  // geometry qualifies starts the model.
  std::map<image_id_t, int> correspondences;
  for (const auto& [key, pair] : pairs_) {
    if (!pair->geometry.verified || shots_.at(key.first)->registered || shots_.at(key.second)->registered) continue;
    const int inliers = static_cast<int>(pair->geometry.inliers.size());
    correspondences[key.first] += inliers;
    correspondences[key.second] += inliers;
  }
  std::vector<std::pair<int, image_id_t>> first;
  for (const auto& [id, count] : correspondences) first.push_back({count, id});
  std::stable_sort(first.begin(), first.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  for (const auto& [count, first_id] : first) {
    std::vector<std::pair<int, Pair*>> second;
    for (image_id_t partner_id : shots_.at(first_id)->partners) {
      Pair* pair = FindPair(first_id, partner_id);
      const int inliers = static_cast<int>(pair->geometry.inliers.size());
      if (pair->geometry.verified && !shots_.at(partner_id)->registered && inliers >= min_inliers)
        second.push_back({inliers, pair});
    }
    std::stable_sort(second.begin(), second.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
    for (const auto& [inliers, pair] : second)
      if (InitQualifies(InitStatsOf(pair), min_inliers, min_angle_deg)) return pair;
  }
  return nullptr;
}

Status IncrementalSfm::StartModel(Pair* pair) {
  // The earlier shot (lower id) defines the world frame; the other is at unit baseline.
  Shot* reference = shots_.at(pair->image_id1).get();
  Shot* other = shots_.at(pair->image_id2).get();
  const InitStats& stats = InitStatsOf(pair);
  const Rigid3d identity;
  const Rigid3d& other_from_reference = pair->geometry.cam2_from_cam1;
  const Eigen::Vector3d center_other = CameraCenter(other_from_reference);
  AddToModel(reference, identity);
  AddToModel(other, other_from_reference);
  for (const InitPoint& p : stats.points) {
    if (TriangulationAngle(Eigen::Vector3d::Zero(), center_other, p.xyz) < options_.min_tri_angle_deg / kRadToDeg)
      continue;
    AddPoint(p.xyz, {{reference->image_id, p.idx1}, {other->image_id, p.idx2}});
  }
  pending_pairs_.erase(PairKey(reference->image_id, other->image_id));
  gauge_pose_image_ = reference->image_id;
  gauge_scale_image_ = other->image_id;
  registrations_since_global_ = 0;
  return AdjustInProcess(AdjustScope::kGlobal);
}

StatusOr<RegisterResult> IncrementalSfm::TryInitialize(Shot* shot) {
  RegisterResult result;
  result.outcome = RegisterOutcome::kWaitingForBaseline;

  // Candidates: verified pairs with earlier (unregistered) shots, most inliers first.
  std::vector<std::pair<int, image_id_t>> candidates;
  int best_inliers = 0;
  std::string best_name;
  // The partner with the most raw descriptor matches: many matches that no
  // camera motion explains are a shot from the same spot (no baseline).
  int most_matches = 0;
  std::string most_matches_name;
  for (image_id_t partner_id : shot->partners) {
    const Pair* pair = FindPair(shot->image_id, partner_id);
    const int inliers = static_cast<int>(pair->geometry.inliers.size());
    if (inliers > best_inliers) {
      best_inliers = inliers;
      best_name = shots_.at(partner_id)->name;
    }
    if (pair->num_matches > most_matches) {
      most_matches = pair->num_matches;
      most_matches_name = shots_.at(partner_id)->name;
    }
    if (pair->geometry.verified && inliers >= options_.init_min_num_inliers)
      candidates.push_back({inliers, partner_id});
  }
  std::sort(candidates.begin(), candidates.end(), std::greater<>());

  struct Rejection {
    std::string partner;
    double angle_deg = 0.0;
    double homography_ratio = 0.0;
    int good_points = 0;
  };
  std::optional<Rejection> first_rejection;
  Pair* chosen = nullptr;
  for (const auto& [inliers, partner_id] : candidates) {
    Pair* pair = FindPair(shot->image_id, partner_id);
    const InitStats& stats = InitStatsOf(pair);
    if (InitQualifies(stats, options_.init_min_num_inliers, options_.init_min_tri_angle_deg)) {
      chosen = pair;
      break;
    }
    if (!first_rejection)
      first_rejection = Rejection{shots_.at(partner_id)->name, stats.median_angle_deg, stats.homography_ratio,
                                  static_cast<int>(stats.points.size())};
  }
  // None of its own pairs: the best pair among all waiting shots, with the
  // thresholds relaxed step by step once enough shots wait.
  int relaxation = 0;
  if (!chosen) {
    const int waiting = static_cast<int>(shots_.size());
    const int relaxations = waiting >= options_.init_relax_min_shots ? options_.init_relaxations : 0;
    for (; relaxation <= relaxations && !chosen; ++relaxation) {
      const double scale = std::ldexp(1.0, -relaxation);
      const double inlier_scale = options_.init_relax_inliers ? scale : 1.0;
      chosen = FindInitialPair(std::max(8, static_cast<int>(options_.init_min_num_inliers * inlier_scale)),
                               options_.init_min_tri_angle_deg * scale);
      if (chosen) break;
    }
  }

  if (chosen) {
    const InitStats stats = InitStatsOf(chosen);
    VS_RETURN_IF_ERROR(StartModel(chosen));
    Shot* a = shots_.at(chosen->image_id1).get();
    Shot* b = shots_.at(chosen->image_id2).get();
    std::string started = "model started from " + a->name + " and " + b->name + ": " +
                          std::to_string(model_.points3D.size()) + " points, triangulation angle " +
                          Degrees(stats.median_angle_deg);
    if (relaxation > 0)
      started += std::string(options_.init_relax_inliers ? " (thresholds halved " : " (angle threshold halved ") +
                 std::to_string(relaxation) + "x: no pair had " +
                 std::to_string(options_.init_min_num_inliers) + " inliers at " +
                 Degrees(options_.init_min_tri_angle_deg) + ")";
    if (shot->registered) {
      result.outcome = RegisterOutcome::kInitialized;
      result.partner_name = a == shot ? b->name : a->name;
      result.also_registered = {result.partner_name};
      result.num_inliers = static_cast<int>(chosen->geometry.inliers.size());
      result.triangulation_angle_deg = stats.median_angle_deg;
      result.message = started;
      return result;
    }
    // A pair of other waiting shots started the model: place this one in it.
    StatusOr<RegisterResult> registered = TryRegister(shot);
    if (!registered.ok()) return registered;
    registered->also_registered = {a->name, b->name};
    registered->message = started + "; " + registered->message;
    return registered;
  }

  if (first_rejection) {
    result.triangulation_angle_deg = first_rejection->angle_deg;
    if (first_rejection->angle_deg < options_.init_min_tri_angle_deg) {
      result.message = shot->name + " is too close to " + first_rejection->partner + " (triangulation angle " +
                       Degrees(first_rejection->angle_deg) + ", need " + Degrees(options_.init_min_tri_angle_deg) +
                       "); move sideways ~15° around the object for the second shot";
    } else if (first_rejection->homography_ratio > options_.init_max_homography_ratio) {
      result.message = shot->name + " and " + first_rejection->partner +
                       " see only a flat part of the object or were taken from one spot; move sideways ~15° around "
                       "the object for the second shot";
    } else {
      result.message = shot->name + " and " + first_rejection->partner + " share too few well-placed points (" +
                       std::to_string(first_rejection->good_points) +
                       "); move sideways ~15° around the object for the second shot, keeping it in view";
    }
  } else if (shot->partners.empty()) {
    result.message = shot->name +
                     " is the first shot; move sideways ~15° around the object for the second shot, keeping the "
                     "object in view";
  } else if (best_inliers < options_.init_min_num_inliers && most_matches >= options_.init_min_num_inliers) {
    result.message = shot->name + " and " + most_matches_name + " share " + std::to_string(most_matches) +
                     " matched features that no camera motion explains (" + std::to_string(best_inliers) +
                     " verified): they were taken from the same spot; move sideways ~15° around the object for the "
                     "second shot, keeping it in view";
  } else {
    result.message = shot->name + " overlaps no earlier shot enough to start the model (best " +
                     std::to_string(best_inliers) + " inlier matches" +
                     (best_name.empty() ? std::string() : " with " + best_name) + ", need " +
                     std::to_string(options_.init_min_num_inliers) +
                     "); take the second shot ~15° around the object from the first, with the object filling the "
                     "frame";
  }
  return result;
}

StatusOr<RegisterResult> IncrementalSfm::TryRegister(Shot* shot) {
  RegisterResult result;
  result.outcome = RegisterOutcome::kNotRegistered;
  const double focal = SfmMeanFocal(camera_);

  // 2D-3D correspondences through the matches to registered partners.
  std::set<std::pair<uint32_t, point3D_id_t>> correspondences;
  int best_inliers = 0;
  std::string best_name;
  for (image_id_t partner_id : shot->partners) {
    const Shot& partner = *shots_.at(partner_id);
    if (!partner.registered) continue;
    const Pair& pair = *FindPair(shot->image_id, partner_id);
    const int inliers = static_cast<int>(pair.geometry.inliers.size());
    if (inliers > best_inliers) {
      best_inliers = inliers;
      best_name = partner.name;
    }
    if (!pair.geometry.verified) continue;
    const ModelImage& image = model_.images.at(partner_id);
    for (const FeatureMatch& m : OrientedInliers(pair, shot->image_id)) {
      const point3D_id_t point_id = image.points2D[m.idx2].point3D_id;
      if (point_id != kInvalidPoint3DId) correspondences.insert({m.idx1, point_id});
    }
  }
  std::set<uint32_t> features;
  for (const auto& [feature, point] : correspondences) features.insert(feature);
  shot->last_correspondences = static_cast<int>(features.size());
  shot->last_pose_inliers = 0;
  std::vector<std::pair<uint32_t, point3D_id_t>> list(correspondences.begin(), correspondences.end());
  if (shot->last_correspondences < options_.min_correspondences) {
    std::vector<int> agreeing;
    std::string partner_name;
    if (const std::optional<Rigid3d> pose = PoseFromPair(*shot, list, &agreeing, &partner_name)) {
      AddWithObservations(shot, *pose, list, agreeing);
      shot->last_pose_inliers = static_cast<int>(agreeing.size());
      result.outcome = RegisterOutcome::kRegistered;
      result.num_inliers = shot->last_pose_inliers;
      result.message = shot->name + " registered from its two-view geometry with " + partner_name + ": " +
                       std::to_string(agreeing.size()) + " of " + std::to_string(shot->last_correspondences) +
                       " matches to model points agree on the baseline";
      return result;
    }
    if (best_inliers < options_.min_inliers_to_register) {
      result.message = shot->name + " matches no shot of the model well (best " + std::to_string(best_inliers) +
                       " inlier matches" + (best_name.empty() ? std::string() : " with " + best_name) + ", need " +
                       std::to_string(options_.min_inliers_to_register) + "); take it closer to the earlier shots";
    } else {
      result.message = shot->name + " matches " + best_name + " (" + std::to_string(best_inliers) +
                       " inlier matches) but sees only " + std::to_string(shot->last_correspondences) +
                       " points of the model (need " + std::to_string(options_.min_correspondences) +
                       "); step back so that it overlaps more of the reconstructed part";
    }
    return result;
  }

  std::vector<Eigen::Vector2d> normalized;
  std::vector<Eigen::Vector3d> xyz;
  normalized.reserve(list.size());
  xyz.reserve(list.size());
  for (const auto& [feature, point] : list) {
    normalized.push_back(shot->normalized[feature]);
    xyz.push_back(model_.points3D.at(point).xyz);
  }
  const AbsolutePoseResult pose = EstimateAbsolutePose(normalized, xyz, focal, options_.absolute_pose);
  std::set<uint32_t> inlier_features;
  for (int i : pose.inliers) inlier_features.insert(list[i].first);
  shot->last_pose_inliers = static_cast<int>(inlier_features.size());
  const int needed = std::max(options_.min_inliers_to_register,
                              static_cast<int>(std::ceil(options_.min_inlier_ratio * shot->last_correspondences)));
  if (!pose.found || shot->last_pose_inliers < needed) {
    result.message = shot->name + ": no camera pose agrees with its " + std::to_string(shot->last_correspondences) +
                     " matches to model points (" + std::to_string(shot->last_pose_inliers) + " agree, need " +
                     std::to_string(needed) + "); re-take it closer to the earlier shots, sharp and well lit";
    return result;
  }

  AddWithObservations(shot, pose.cam_from_world, list, pose.inliers);
  result.outcome = RegisterOutcome::kRegistered;
  result.num_inliers = shot->last_pose_inliers;
  result.message = shot->name + " registered: " + std::to_string(shot->last_pose_inliers) + " of " +
                   std::to_string(shot->last_correspondences) + " matches to model points agree";
  return result;
}

void IncrementalSfm::AddWithObservations(Shot* shot, const Rigid3d& cam_from_world,
                                         const std::vector<std::pair<uint32_t, point3D_id_t>>& correspondences,
                                         const std::vector<int>& inliers) {
  AddToModel(shot, cam_from_world);
  // One observation per feature and per point: the candidate with the smallest error.
  std::map<uint32_t, std::pair<double, point3D_id_t>> best_for_feature;
  for (int i : inliers) {
    const auto& [feature, point] = correspondences[i];
    const double error = ObservationError(shot->image_id, feature, model_.points3D.at(point).xyz);
    if (error > options_.absolute_pose.max_error_px) continue;
    auto it = best_for_feature.find(feature);
    if (it == best_for_feature.end() || error < it->second.first) best_for_feature[feature] = {error, point};
  }
  for (const auto& [feature, candidate] : best_for_feature) {
    const point3D_id_t point = candidate.second;
    if (model_.points3D.count(point) && !ImageObserves(shot->image_id, point))
      AddObservation(point, shot->image_id, feature);
  }
}

std::optional<Rigid3d> IncrementalSfm::PoseFromPair(
    const Shot& shot, const std::vector<std::pair<uint32_t, point3D_id_t>>& correspondences,
    std::vector<int>* agreeing, std::string* partner_name) const {
  if (options_.pair_extension_min_inliers <= 0 ||
      static_cast<int>(correspondences.size()) < options_.pair_extension_min_points)
    return std::nullopt;
  const double focal = SfmMeanFocal(camera_);
  const double max_error = options_.absolute_pose.max_error_px / focal;
  // Registered partners with a verified pair, most inliers first.
  std::vector<std::pair<int, image_id_t>> candidates;
  for (image_id_t partner_id : shot.partners) {
    if (!model_.images.count(partner_id)) continue;
    const Pair& pair = *FindPair(shot.image_id, partner_id);
    const int inliers = static_cast<int>(pair.geometry.inliers.size());
    if (pair.geometry.verified && inliers >= options_.pair_extension_min_inliers)
      candidates.push_back({inliers, partner_id});
  }
  std::sort(candidates.begin(), candidates.end(), std::greater<>());
  for (const auto& [inliers, partner_id] : candidates) {
    const Pair& pair = *FindPair(shot.image_id, partner_id);
    const Rigid3d shot_from_partner =
        pair.image_id1 == partner_id ? pair.geometry.cam2_from_cam1 : pair.geometry.cam2_from_cam1.Inverse();
    if (Eigen::AngleAxisd(shot_from_partner.rotation).angle() * kRadToDeg > options_.pair_extension_max_rotation_deg)
      continue;
    const Rigid3d& partner_from_world = model_.images.at(partner_id).cam_from_world;
    // shot_from_world(X) = a(X) + s * t with a(X) = R (partner_from_world X)
    // and t the unit baseline: each correspondence's projection is linear in s.
    const Eigen::Vector3d t = shot_from_partner.translation.normalized();
    auto project = [&](double s, const Eigen::Vector3d& xyz) -> std::optional<Eigen::Vector2d> {
      const Eigen::Vector3d p = shot_from_partner.rotation * (partner_from_world * xyz) + s * t;
      if (p.z() <= 1e-12) return std::nullopt;
      return Eigen::Vector2d(p.head<2>() / p.z());
    };
    std::vector<double> scales;
    for (const auto& [feature, point] : correspondences) {
      const Eigen::Vector3d a = shot_from_partner.rotation * (partner_from_world * model_.points3D.at(point).xyz);
      const Eigen::Vector2d& x = shot.normalized[feature];
      // s (t_xy - x t_z) = x a_z - a_xy, least squares over both rows.
      const Eigen::Vector2d c = t.head<2>() - x * t.z();
      const Eigen::Vector2d b = x * a.z() - a.head<2>();
      if (c.squaredNorm() > 1e-18) scales.push_back(c.dot(b) / c.squaredNorm());
    }
    // The length most correspondences agree with (each one proposes one).
    double best_scale = 0.0;
    std::vector<int> best;
    for (double s : scales) {
      if (!(s > 0.0)) continue;  // the baseline points the way the essential matrix says
      std::vector<int> agree;
      for (size_t i = 0; i < correspondences.size(); ++i) {
        const std::optional<Eigen::Vector2d> x = project(s, model_.points3D.at(correspondences[i].second).xyz);
        if (x && (*x - shot.normalized[correspondences[i].first]).norm() <= max_error) agree.push_back(static_cast<int>(i));
      }
      if (agree.size() > best.size()) {
        best = std::move(agree);
        best_scale = s;
      }
    }
    std::set<uint32_t> agreeing_features;  // a feature may have several candidate points
    for (int i : best) agreeing_features.insert(correspondences[i].first);
    if (static_cast<int>(agreeing_features.size()) < options_.pair_extension_min_points) continue;
    // Refine the length on the agreeing correspondences.
    double numerator = 0.0, denominator = 0.0;
    for (int i : best) {
      const Eigen::Vector3d a =
          shot_from_partner.rotation * (partner_from_world * model_.points3D.at(correspondences[i].second).xyz);
      const Eigen::Vector2d& x = shot.normalized[correspondences[i].first];
      const Eigen::Vector2d c = t.head<2>() - x * t.z();
      numerator += c.dot(x * a.z() - a.head<2>());
      denominator += c.squaredNorm();
    }
    if (denominator > 1e-18 && numerator / denominator > 0.0) best_scale = numerator / denominator;
    *agreeing = std::move(best);
    *partner_name = shots_.at(partner_id)->name;
    return Rigid3d(shot_from_partner.rotation * partner_from_world.rotation,
                   shot_from_partner.rotation * partner_from_world.translation + best_scale * t);
  }
  return std::nullopt;
}

void IncrementalSfm::TriangulatePair(image_id_t image_id1, image_id_t image_id2) {
  const Pair* pair = FindPair(image_id1, image_id2);
  if (!pair || !pair->geometry.verified) return;
  const image_id_t a = pair->image_id1;
  const image_id_t b = pair->image_id2;
  const Shot& shot_a = *shots_.at(a);
  const Shot& shot_b = *shots_.at(b);
  const Rigid3d pose_a = model_.images.at(a).cam_from_world;
  const Rigid3d pose_b = model_.images.at(b).cam_from_world;
  const Eigen::Vector3d center_a = CameraCenter(pose_a);
  const Eigen::Vector3d center_b = CameraCenter(pose_b);
  const double min_angle = options_.min_tri_angle_deg / kRadToDeg;
  const double max_error = options_.max_reprojection_error_px;
  for (const FeatureMatch& m : pair->geometry.inliers) {
    const point3D_id_t pa = model_.images.at(a).points2D[m.idx1].point3D_id;
    const point3D_id_t pb = model_.images.at(b).points2D[m.idx2].point3D_id;
    if (pa == kInvalidPoint3DId && pb == kInvalidPoint3DId) {
      const std::optional<Eigen::Vector3d> X =
          TriangulatePoint(pose_a, pose_b, shot_a.normalized[m.idx1], shot_b.normalized[m.idx2]);
      if (!X) continue;
      if (TriangulationAngle(center_a, center_b, *X) < min_angle) continue;
      if (ObservationError(a, m.idx1, *X) > max_error || ObservationError(b, m.idx2, *X) > max_error) continue;
      AddPoint(*X, {{a, m.idx1}, {b, m.idx2}});
    } else if (pa != kInvalidPoint3DId && pb == kInvalidPoint3DId) {
      if (!ImageObserves(b, pa) && ObservationError(b, m.idx2, model_.points3D.at(pa).xyz) <= max_error)
        AddObservation(pa, b, m.idx2);
    } else if (pa == kInvalidPoint3DId && pb != kInvalidPoint3DId) {
      if (!ImageObserves(a, pb) && ObservationError(a, m.idx1, model_.points3D.at(pb).xyz) <= max_error)
        AddObservation(pb, a, m.idx1);
    } else if (pa != pb) {
      TryMergePoints(pa, pb);
    }
  }
}

Status IncrementalSfm::Triangulate() {
  if (!begun_) return Status(StatusCode::kFailedPrecondition, "call IncrementalSfm::Begin before Triangulate");
  ScopedTimer timer(&timings_.triangulation_s);
  const size_t before = model_.points3D.size();
  const std::set<std::pair<image_id_t, image_id_t>> pending = std::move(pending_pairs_);
  pending_pairs_.clear();
  for (const auto& [a, b] : pending) {
    if (model_.images.count(a) && model_.images.count(b)) TriangulatePair(a, b);
  }
  if (!pending.empty())
    Progress("triangulated " + std::to_string(pending.size()) +
             " pairs: " + std::to_string(static_cast<long>(model_.points3D.size()) - static_cast<long>(before)) +
             " new points, " + std::to_string(model_.points3D.size()) + " in all");
  return Status::Ok();
}

int IncrementalSfm::FilterPoints(const std::set<point3D_id_t>& points, bool all) {
  std::vector<point3D_id_t> ids;
  if (all) {
    ids.reserve(model_.points3D.size());
    for (const auto& [id, point] : model_.points3D) ids.push_back(id);
  } else {
    ids.assign(points.begin(), points.end());
  }
  const double min_angle = options_.min_tri_angle_deg / kRadToDeg;
  int removed = 0;
  for (point3D_id_t id : ids) {
    auto it = model_.points3D.find(id);
    if (it == model_.points3D.end()) continue;
    std::vector<TrackElement> bad;
    for (const TrackElement& element : it->second.track)
      if (ObservationError(element.image_id, element.point2D_idx, it->second.xyz) > options_.max_reprojection_error_px)
        bad.push_back(element);
    for (const TrackElement& element : bad) {
      DeleteObservation(element.image_id, element.point2D_idx);
      ++removed;
    }
    it = model_.points3D.find(id);
    if (it == model_.points3D.end()) continue;
    // The largest angle between two of its rays.
    const std::vector<TrackElement>& track = it->second.track;
    double max_angle = 0.0;
    for (size_t i = 0; i < track.size() && max_angle < min_angle; ++i) {
      const Eigen::Vector3d ci = CameraCenter(model_.images.at(track[i].image_id).cam_from_world);
      for (size_t j = i + 1; j < track.size(); ++j)
        max_angle = std::max(
            max_angle,
            TriangulationAngle(ci, CameraCenter(model_.images.at(track[j].image_id).cam_from_world), it->second.xyz));
    }
    if (max_angle < min_angle) {
      removed += static_cast<int>(track.size());
      DeletePoint(id);
      continue;
    }
    UpdatePointError(id);
  }
  return removed;
}

void IncrementalSfm::ChooseGauge() {
  gauge_pose_image_ = 0;
  gauge_scale_image_ = 0;
  for (const auto& [id, image] : model_.images) {
    if (gauge_pose_image_ == 0) {
      gauge_pose_image_ = id;
    } else if (gauge_scale_image_ == 0) {
      gauge_scale_image_ = id;
    }
  }
}

Status IncrementalSfm::AdjustInProcess(AdjustScope scope) {
  BundleAdjustmentConfig config;
  // Two known poses fix the gauge themselves (they never move).
  const bool known_gauge = NumKnownRegistered() >= 2;
  config.has_fixed_pose_image = !known_gauge && model_.images.count(gauge_pose_image_) > 0;
  config.fixed_pose_image = gauge_pose_image_;
  config.has_fixed_scale_image = !known_gauge && model_.images.count(gauge_scale_image_) > 0;
  config.fixed_scale_image = gauge_scale_image_;
  for (const auto& [id, image] : model_.images)
    if (shots_.at(id)->known) config.constant_poses.insert(id);
  config.constant_cameras = fixed_cameras_;
  BundleAdjustmentOptions ba_options;
  if (scope == AdjustScope::kGlobal) {
    for (const auto& [id, image] : model_.images) config.variable_images.insert(id);
    config.all_points = true;
    ba_options = options_.global_ba;
    ba_options.refine_intrinsics = !options_.known_intrinsics && !fixed_cameras_.count(kCameraId) &&
                                   options_.refine_unknown_intrinsics && SelfCalibrationDue();
  } else {
    if (!model_.images.count(last_registered_)) return Status::Ok();
    // The newest shot and the shots sharing the most points with it.
    std::map<image_id_t, int> shared;
    const ModelImage& center = model_.images.at(last_registered_);
    for (const ModelPoint2D& point2D : center.points2D) {
      if (point2D.point3D_id == kInvalidPoint3DId) continue;
      for (const TrackElement& element : model_.points3D.at(point2D.point3D_id).track)
        if (element.image_id != last_registered_) ++shared[element.image_id];
    }
    std::vector<std::pair<int, image_id_t>> ranked;
    for (const auto& [id, count] : shared) ranked.push_back({count, id});
    std::sort(ranked.begin(), ranked.end(), std::greater<>());
    config.variable_images.insert(last_registered_);
    for (size_t i = 0; i < ranked.size() && static_cast<int>(i) < options_.local_ba_num_images; ++i)
      config.variable_images.insert(ranked[i].second);
    for (image_id_t id : config.variable_images) {
      if (!options_.local_ba_all_points && id != last_registered_) continue;
      for (const ModelPoint2D& point2D : model_.images.at(id).points2D)
        if (point2D.point3D_id != kInvalidPoint3DId) config.variable_points.insert(point2D.point3D_id);
    }
    ba_options = options_.local_ba;
  }
  StatusOr<BundleAdjustmentSummary> summary = AdjustBundle(&model_, config, ba_options);
  if (!summary.ok()) return summary.status();
  const int removed = FilterPoints(config.variable_points, config.all_points);
  if (scope == AdjustScope::kGlobal) {
    registrations_since_global_ = 0;
    if (ba_options.refine_intrinsics) {
      intrinsics_refined_ = true;
      camera_.params = model_.cameras.at(kCameraId).intrinsics.params;
      for (auto& [id, shot] : shots_) UpdateNormalized(shot.get());
    }
  }
  char line[256];
  std::snprintf(line, sizeof(line),
                "%s bundle adjustment: %d images, %d points, %d observations, %d iterations, %.0f ms, rms %.2f -> "
                "%.2f px, %d observations filtered",
                scope == AdjustScope::kGlobal ? "global" : "local", summary->num_variable_images,
                summary->num_variable_points, summary->num_residuals, summary->iterations, 1000.0 * summary->seconds,
                summary->initial_rms_px, summary->final_rms_px, removed);
  Progress(line);
  return Status::Ok();
}

Status IncrementalSfm::AdjustWithColmap() {
  const fs::path dir = fs::path(options_.workspace_dir) / "colmap";
  const fs::path input = dir / "ba_input";
  const fs::path output = dir / "ba_output";
  std::error_code ec;
  fs::remove_all(input, ec);
  fs::remove_all(output, ec);
  fs::create_directories(output, ec);
  if (ec)
    return Status(StatusCode::kIoError,
                  "cannot create " + output.string() + ": " + ec.message() + "; check the workspace is writable");
  VS_RETURN_IF_ERROR(WriteSparseModel(model_, input.string(), ModelFormat::kBinary));
  const bool refine = !options_.known_intrinsics && !fixed_cameras_.count(kCameraId) &&
                      options_.refine_unknown_intrinsics && SelfCalibrationDue();
  // COLMAP cannot hold single poses: with known poses in the model, every pose stays (only points move).
  const bool known = NumKnownRegistered() > 0;
  ColmapRunner runner(options_.colmap);
  std::vector<std::string> args = {"bundle_adjuster", "--input_path", input.string(), "--output_path",
                                   output.string(), "--BundleAdjustment.refine_focal_length", refine ? "1" : "0",
                                   "--BundleAdjustment.refine_principal_point", "0",
                                   "--BundleAdjustment.refine_extra_params", refine ? "1" : "0"};
  if (known) args.insert(args.end(), {"--BundleAdjustment.refine_extrinsics", "0"});
  StatusOr<ColmapRunResult> run = runner.Run(args);
  if (!run.ok())
    return Status(run.status().code(),
                  "COLMAP bundle adjustment failed, the model is unchanged: " + run.status().message());
  StatusOr<SparseModel> adjusted = ReadSparseModel(output.string());
  if (!adjusted.ok())
    return Status(adjusted.status().code(),
                  "COLMAP bundle adjustment wrote no readable model, the model is "
                  "unchanged: " +
                      adjusted.status().message());
  // Take poses, points and intrinsics; the tracks stay ours.
  if (adjusted->images.size() != model_.images.size() || adjusted->points3D.size() != model_.points3D.size())
    return Status(StatusCode::kCorrupt, "COLMAP bundle adjustment returned " + std::to_string(adjusted->images.size()) +
                                            " images and " + std::to_string(adjusted->points3D.size()) +
                                            " points for " + std::to_string(model_.images.size()) + " and " +
                                            std::to_string(model_.points3D.size()) + "; the model is unchanged");
  for (const auto& [id, image] : model_.images)
    if (!adjusted->images.count(id))
      return Status(StatusCode::kCorrupt,
                    "COLMAP bundle adjustment lost image " + image.name + "; the model is unchanged");
  for (const auto& [id, point] : model_.points3D)
    if (!adjusted->points3D.count(id))
      return Status(StatusCode::kCorrupt,
                    "COLMAP bundle adjustment lost point " + std::to_string(id) + "; the model is unchanged");
  for (auto& [id, image] : model_.images)
    if (!known) image.cam_from_world = adjusted->images.at(id).cam_from_world;
  for (auto& [id, point] : model_.points3D) point.xyz = adjusted->points3D.at(id).xyz;
  if (refine) {
    intrinsics_refined_ = true;
    model_.cameras.at(kCameraId).intrinsics.params = adjusted->cameras.at(kCameraId).intrinsics.params;
    camera_.params = model_.cameras.at(kCameraId).intrinsics.params;
    for (auto& [id, shot] : shots_) UpdateNormalized(shot.get());
  }
  const int removed = FilterPoints({}, true);
  registrations_since_global_ = 0;
  char line[160];
  std::snprintf(line, sizeof(line), "COLMAP bundle adjustment: %zu images in %.1f s, %d observations filtered",
                model_.images.size(), run->wall_s, removed);
  Progress(line);
  return Status::Ok();
}

Status IncrementalSfm::Adjust(AdjustScope scope) {
  if (!begun_) return Status(StatusCode::kFailedPrecondition, "call IncrementalSfm::Begin before Adjust");
  if (!HasModel()) return Status::Ok();
  if (scope == AdjustScope::kColmap) {
    ScopedTimer timer(&timings_.global_ba_s);
    return AdjustWithColmap();
  }
  ScopedTimer timer(scope == AdjustScope::kGlobal ? &timings_.global_ba_s : &timings_.local_ba_s);
  // In-process adjustment changes the model in place; keep it to restore on failure.
  const SparseModel before = scope == AdjustScope::kGlobal ? model_ : SparseModel{};
  Status status = AdjustInProcess(scope);
  if (!status.ok() && scope == AdjustScope::kGlobal) model_ = before;
  return status;
}

Status IncrementalSfm::Remove(const std::string& name) {
  if (!begun_) return Status(StatusCode::kFailedPrecondition, "call IncrementalSfm::Begin before Remove");
  Shot* shot = FindShot(name);
  if (!shot) return Status(StatusCode::kNotFound, "no shot named " + name + " was added; nothing to remove");
  const image_id_t id = shot->image_id;
  {
    ScopedTimer timer(&timings_.database_s);
    VS_RETURN_IF_ERROR(database_->BeginTransaction());
    Status status = database_->DeleteImage(id);
    if (status.ok()) status = database_->Commit();
    if (!status.ok()) {
      database_->Rollback();
      return status;
    }
  }
  if (shot->registered) {
    ModelImage& image = model_.images.at(id);
    for (uint32_t idx = 0; idx < image.points2D.size(); ++idx) DeleteObservation(id, idx);
    model_.images.erase(id);
    shot->registered = false;
    if (model_.images.size() < 2 && NumKnownRegistered() == 0) {
      // One shot is no model: back to waiting for a pair (a known pose needs none).
      while (!model_.points3D.empty()) DeletePoint(model_.points3D.begin()->first);
      for (auto& [other_id, other] : shots_) other->registered = false;
      model_.images.clear();
      pending_pairs_.clear();
      registrations_since_global_ = 0;
    }
    if (!model_.images.count(gauge_pose_image_) || !model_.images.count(gauge_scale_image_)) ChooseGauge();
    if (last_registered_ == id) last_registered_ = 0;
  }
  for (image_id_t partner_id : shot->partners) {
    std::vector<image_id_t>& partners = shots_.at(partner_id)->partners;
    partners.erase(std::remove(partners.begin(), partners.end(), id), partners.end());
    pairs_.erase(PairKey(id, partner_id));
    pending_pairs_.erase(PairKey(id, partner_id));
  }
  ids_by_name_.erase(name);
  retrieval_->Remove(id);
  shots_.erase(id);
  Progress("removed " + name);
  return Status::Ok();
}

Status IncrementalSfm::WriteModel(const std::string& dir, ModelFormat format) const {
  if (!HasModel())
    return Status(StatusCode::kFailedPrecondition,
                  "no model to write to " + dir + " yet: register two shots with enough baseline first");
  return WriteSparseModel(model_, dir, format);
}

}  // namespace viewsphere
