#include "guidance/capture_loop.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <set>

#include "capture/stats.h"

namespace viewsphere {
namespace {

MatchStatistics ToMatchStatistics(const ShotMatchStatistics& stats) {
  MatchStatistics out;
  out.best_inlier_matches = stats.best_inlier_matches;
  out.best_match_image_id = stats.best_match_image_id == 0 ? kInvalidImageId : stats.best_match_image_id;
  out.correspondences_2d3d = stats.correspondences_2d3d;
  return out;
}

}  // namespace

const char* ShotStateName(ShotState state) {
  switch (state) {
    case ShotState::kRegistered: return "registered";
    case ShotState::kRejected: return "rejected";
    case ShotState::kFailed: return "failed";
    case ShotState::kWaiting: return "waiting";
  }
  return "unknown";
}

Status CaptureLoopOptions::Check() const {
  VS_RETURN_IF_ERROR(guidance.Check());
  VS_RETURN_IF_ERROR(sfm.Check());
  if (max_match_partners < 1 || max_unknown_pose_partners < 1 || max_rematch_partners < 0 || max_retrieved_partners < 0)
    return Status(StatusCode::kInvalidArgument,
                  "match partners: max_match_partners and max_unknown_pose_partners >= 1, max_rematch_partners and "
                  "max_retrieved_partners >= 0");
  if (!(volume_gate_radii > 0.0) || !(volume_quantile >= 0.0 && volume_quantile < 0.5) || !(volume_padding >= 0.0))
    return Status(StatusCode::kInvalidArgument,
                  "object volume: gate > 0 radii, quantile in [0, 0.5), padding >= 0");
  return Status::Ok();
}

ReconstructionView MakeReconstructionView(const SparseModel& model, const std::vector<image_id_t>& capture_order) {
  ReconstructionView view;
  for (image_id_t id : capture_order) {
    auto it = model.images.find(id);
    CameraPose camera;
    camera.image_id = id;
    camera.registered = it != model.images.end();
    if (camera.registered) camera.cam_from_world = it->second.cam_from_world;
    view.cameras.push_back(camera);
  }
  view.points.reserve(model.points3D.size());
  std::map<image_id_t, Eigen::Vector3d> centers;
  for (const auto& [id, image] : model.images) centers[id] = CameraCenter(image.cam_from_world);
  for (const auto& [id, point] : model.points3D) {
    ScenePoint p;
    p.xyz = point.xyz;
    p.reprojection_error_px = std::max(0.0, point.error);
    std::vector<Eigen::Vector3d> rays;
    for (const TrackElement& el : point.track) {
      p.track.push_back(el.image_id);
      // The largest angle among the first few rays is enough for guidance's
      // certainty (it saturates at a few degrees).
      if (rays.size() < 8) rays.push_back((centers.at(el.image_id) - point.xyz).normalized());
    }
    double best_cos = 1.0;
    for (size_t a = 0; a < rays.size(); ++a)
      for (size_t b = a + 1; b < rays.size(); ++b) best_cos = std::min(best_cos, rays[a].dot(rays[b]));
    p.triangulation_angle_deg = std::acos(std::clamp(best_cos, -1.0, 1.0)) * 180.0 / 3.14159265358979323846;
    view.points.push_back(std::move(p));
  }
  return view;
}

CaptureLoop::CaptureLoop(CaptureLoopOptions options) : options_(std::move(options)), sfm_(options_.sfm) {}

Status CaptureLoop::Begin() {
  VS_RETURN_IF_ERROR(options_.Check());
  VS_RETURN_IF_ERROR(sfm_.Begin());
  report_ = Analyze(View(), options_.guidance, &state_);
  return Status::Ok();
}

ShotState CaptureLoop::StateOf(const std::string& name) const {
  for (const Shot& shot : shots_)
    if (shot.name == name) return shot.state;
  return ShotState::kFailed;
}

ReconstructionView CaptureLoop::View() const {
  std::vector<image_id_t> order;
  for (const Shot& shot : shots_)
    if (shot.state != ShotState::kRejected) order.push_back(shot.image_id);
  return MakeReconstructionView(sfm_.model(), order);
}

std::vector<std::string> CaptureLoop::ChoosePartners(image_id_t image_id, const Hint& hint) const {
  std::vector<image_id_t> earlier;
  for (const Shot& shot : shots_)
    if (shot.image_id != image_id && shot.state != ShotState::kRejected) earlier.push_back(shot.image_id);
  std::vector<image_id_t> chosen;
  if (options_.hints_followed) {
    for (const auto& pair : SelectPairsForShot(image_id, earlier, report_, state_, options_.guidance))
      chosen.push_back(pair.second);
  } else {
    // No expected pose: the previous shots, then the most similar by
    // retrieval, then registered ones, most recent first.
    const int keep_previous = std::min<int>(options_.guidance.pairs.previous_shots, static_cast<int>(earlier.size()));
    chosen.assign(earlier.end() - keep_previous, earlier.end());
    const std::string& name = shots_[shot_index_.at(image_id)].name;
    for (const std::string& similar : sfm_.Retrieve(name, options_.max_unknown_pose_partners, false)) {
      const image_id_t id = sfm_.StatsFor(similar).image_id;
      if (static_cast<int>(chosen.size()) < options_.max_unknown_pose_partners && shot_index_.count(id) &&
          shots_[shot_index_.at(id)].state != ShotState::kRejected &&
          std::find(chosen.begin(), chosen.end(), id) == chosen.end())
        chosen.push_back(id);
    }
    for (auto it = earlier.rbegin(); it != earlier.rend(); ++it)
      if (std::find(chosen.begin(), chosen.end(), *it) == chosen.end() &&
          sfm_.model().images.count(*it) && static_cast<int>(chosen.size()) < options_.max_unknown_pose_partners)
        chosen.push_back(*it);
  }
  if (static_cast<int>(chosen.size()) > options_.max_match_partners) {
    // Keep the previous shots (the person walked from there), then the
    // registered ones nearest the expected azimuth, then the most recent.
    const int keep_previous = std::min(options_.guidance.pairs.previous_shots, options_.max_match_partners);
    std::vector<image_id_t> previous(earlier.end() - std::min<std::ptrdiff_t>(keep_previous, earlier.size()), earlier.end());
    std::map<image_id_t, double> azimuth;
    for (const RegisteredShot& shot : report_.shots) azimuth[shot.image_id] = shot.pose.azimuth_deg;
    const double expected = hint.has_target ? hint.target.azimuth_deg : 0.0;
    auto cost = [&](image_id_t id) {
      auto it = azimuth.find(id);
      if (!hint.has_target || it == azimuth.end()) return 1000.0 - static_cast<double>(id) * 1e-6;  // recency
      return std::abs(WrapDegrees(it->second - expected));
    };
    std::vector<image_id_t> rest;
    for (image_id_t id : chosen)
      if (std::find(previous.begin(), previous.end(), id) == previous.end()) rest.push_back(id);
    std::stable_sort(rest.begin(), rest.end(), [&](image_id_t a, image_id_t b) { return cost(a) < cost(b); });
    chosen.clear();
    for (image_id_t id : previous)
      if (std::find(earlier.begin(), earlier.end(), id) != earlier.end()) chosen.push_back(id);
    for (image_id_t id : rest)
      if (static_cast<int>(chosen.size()) < options_.max_match_partners) chosen.push_back(id);
  }
  std::vector<std::string> names;
  for (image_id_t id : chosen) names.push_back(shots_[shot_index_.at(id)].name);
  return names;
}

Status CaptureLoop::Rematch(const std::string& name) {
  const ModelImage* image = sfm_.model().FindImageByName(name);
  if (image == nullptr) return Status::Ok();
  const ShotMatchStatistics stats = sfm_.StatsFor(name);
  std::set<std::string> matched;
  for (const ShotMatchStatistics::Partner& partner : stats.partners) matched.insert(partner.name);
  // With an object frame: the pair selection's azimuth window. Before it (the
  // first ring): the angle the two cameras make at the centroid of the points
  // the new shot sees, against the same window.
  Eigen::Vector3d seen_center = Eigen::Vector3d::Zero();
  int num_seen = 0;
  for (const ModelPoint2D& point2D : image->points2D)
    if (point2D.point3D_id != kInvalidPoint3DId) {
      seen_center += sfm_.model().points3D.at(point2D.point3D_id).xyz;
      ++num_seen;
    }
  if (!report_.has_frame && num_seen == 0) return Status::Ok();
  if (num_seen > 0) seen_center /= num_seen;
  const Eigen::Vector3d ray = (CameraCenter(image->cam_from_world) - seen_center).normalized();
  const SphericalPose pose = report_.has_frame ? report_.frame.CameraSpherical(image->cam_from_world) : SphericalPose{};
  std::vector<std::pair<double, std::string>> near;
  for (const auto& [id, other] : sfm_.model().images) {
    if (other.name == name || matched.count(other.name)) continue;
    double difference = 0.0;
    bool pole = false;
    if (report_.has_frame) {
      const SphericalPose other_pose = report_.frame.CameraSpherical(other.cam_from_world);
      difference = std::abs(WrapDegrees(other_pose.azimuth_deg - pose.azimuth_deg));
      pole = std::max(pose.elevation_deg, other_pose.elevation_deg) > options_.guidance.pairs.pole_elevation_deg;
    } else {
      const Eigen::Vector3d other_ray = (CameraCenter(other.cam_from_world) - seen_center).normalized();
      difference = std::acos(std::clamp(ray.dot(other_ray), -1.0, 1.0)) * 180.0 / 3.14159265358979323846;
    }
    if (difference <= options_.guidance.pairs.max_azimuth_difference_deg || pole) near.push_back({difference, other.name});
  }
  std::sort(near.begin(), near.end());
  std::vector<std::string> partners;
  for (const auto& [difference, other] : near)
    if (static_cast<int>(partners.size()) < options_.max_rematch_partners) partners.push_back(other);
  if (partners.empty()) return Status::Ok();
  return sfm_.Match(name, partners, IncrementalSfm::Matching::kGuidedByPoses);
}

Status CaptureLoop::UpdateModel() {
  VS_RETURN_IF_ERROR(sfm_.Triangulate());
  VS_RETURN_IF_ERROR(sfm_.Adjust(AdjustScope::kLocal));
  if (sfm_.GlobalAdjustDue()) VS_RETURN_IF_ERROR(sfm_.Adjust(AdjustScope::kGlobal));
  return Status::Ok();
}

void CaptureLoop::Examine(ShotOutcome* outcome) {
  // The initial pair is not examined: two views give no trustworthy frame.
  if (sfm_.NumRegistered() < 3) return;
  outcome->examination = OnShotRegistered(View(), outcome->image_id, options_.guidance, &state_);
  if (outcome->examination.accepted) return;
  outcome->state = ShotState::kRejected;
  for (const ExaminationResult::Finding& finding : outcome->examination.findings)
    outcome->reason += (outcome->reason.empty() ? "" : "; ") + finding.message;
}

StatusOr<ShotOutcome> CaptureLoop::ProcessShot(const std::string& image_path, const std::string& image_name) {
  const auto start = std::chrono::steady_clock::now();
  StatusOr<ImageAddResult> added = sfm_.AddImage(image_path, image_name);
  if (!added.ok()) return added.status();
  ShotOutcome outcome;
  outcome.shot = static_cast<int>(shots_.size()) + 1;
  outcome.image_id = added->image_id;
  outcome.name = added->name;
  outcome.file = image_path;
  outcome.hint = report_.hint;
  shot_index_[outcome.image_id] = shots_.size();
  shots_.push_back({outcome.image_id, outcome.name, ShotState::kWaiting});

  NoteShotTaken(outcome.image_id, outcome.hint, &state_);
  const ReconstructionView view_before = View();
  const GuidanceReport report_before = report_;
  outcome.partners = ChoosePartners(outcome.image_id, outcome.hint);
  if (!outcome.partners.empty()) VS_RETURN_IF_ERROR(sfm_.Match(outcome.name, outcome.partners));
  StatusOr<RegisterResult> registered = sfm_.RegisterNext(outcome.name);
  if (!registered.ok()) return registered.status();
  auto placed = [](RegisterOutcome o) { return o == RegisterOutcome::kRegistered || o == RegisterOutcome::kInitialized; };
  if (!placed(registered->outcome) && options_.max_retrieved_partners > 0 && shots_.size() > 1) {
    // Its chosen partners did not place it: the shots retrieval ranks highest.
    const std::vector<std::string> more = sfm_.Retrieve(outcome.name, options_.max_retrieved_partners, sfm_.HasModel());
    if (!more.empty()) {
      VS_RETURN_IF_ERROR(sfm_.Match(outcome.name, more));
      outcome.partners.insert(outcome.partners.end(), more.begin(), more.end());
      registered = sfm_.RegisterNext(outcome.name);
      if (!registered.ok()) return registered.status();
    }
  }
  outcome.stats = registered->stats;
  // An initial pair (this shot's partner, or two waiting shots) entered the model.
  for (const std::string& name : registered->also_registered) {
    outcome.also_registered.push_back(name);
    for (Shot& shot : shots_)
      if (shot.name == name) shot.state = ShotState::kRegistered;
  }

  switch (registered->outcome) {
    case RegisterOutcome::kRegistered:
    case RegisterOutcome::kInitialized:
      if (registered->outcome == RegisterOutcome::kRegistered && options_.max_rematch_partners > 0)
        VS_RETURN_IF_ERROR(Rematch(outcome.name));
      VS_RETURN_IF_ERROR(UpdateModel());
      outcome.state = ShotState::kRegistered;
      Examine(&outcome);
      if (outcome.state == ShotState::kRejected) VS_RETURN_IF_ERROR(sfm_.Remove(outcome.name));
      break;
    case RegisterOutcome::kWaitingForBaseline:
    case RegisterOutcome::kNotRegistered: {
      if (!registered->also_registered.empty()) VS_RETURN_IF_ERROR(UpdateModel());
      if (shots_.size() == 1) {
        outcome.state = ShotState::kWaiting;
        outcome.reason = registered->message;
        break;
      }
      const TriageResult triage = OnShotFailed(view_before, report_before, outcome.image_id,
                                               ToMatchStatistics(registered->stats), options_.guidance, &state_);
      outcome.state = ShotState::kFailed;
      outcome.triage = triage.reason;
      outcome.reason = registered->message + " " + triage.message;
      break;
    }
  }
  shots_.back().state = outcome.state;
  if (options_.retry_failed_after_registration && sfm_.HasModel() &&
      (outcome.state == ShotState::kRegistered || !outcome.also_registered.empty()))
    VS_RETURN_IF_ERROR(RetryUnregistered(&outcome.also_registered));
  report_ = Analyze(View(), options_.guidance, &state_);
  outcome.next_hint = report_.hint;
  outcome.num_registered = sfm_.NumRegistered();
  outcome.complete = Complete();
  outcome.has_frame = report_.has_frame;
  outcome.frame = report_.frame;
  outcome.latency_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  return outcome;
}

StatusOr<ObjectVolume> CaptureLoop::Volume() const {
  if (!report_.has_frame)
    return Status(StatusCode::kFailedPrecondition, "no object frame yet: " + report_.frame_status.message());
  const ObjectFrame& frame = report_.frame;
  ObjectVolume volume;
  volume.center = frame.center;
  volume.model_from_object = frame.sfm_from_object;
  volume.radius = frame.radius;
  volume.source = "guidance";
  std::vector<double> coords[3];
  for (const auto& [id, point] : sfm_.model().points3D) {
    const Eigen::Vector3d x = frame.sfm_from_object.transpose() * (point.xyz - frame.center);
    if (x.norm() > options_.volume_gate_radii * frame.radius) continue;
    for (int axis = 0; axis < 3; ++axis) coords[axis].push_back(x[axis]);
  }
  for (int axis = 0; axis < 3; ++axis) {
    double lo = -frame.radius, hi = frame.radius;
    if (coords[axis].size() >= 10) {
      lo = QuantileInPlace(&coords[axis], options_.volume_quantile);
      hi = QuantileInPlace(&coords[axis], 1.0 - options_.volume_quantile);
    }
    const double pad = options_.volume_padding * std::max(hi - lo, 0.1 * frame.radius);
    volume.box_min[axis] = lo - pad;
    volume.box_max[axis] = hi + pad;
    if (options_.guidance.UsesSilhouettes()) {
      const double reach = options_.silhouette_volume_radii * frame.radius;
      volume.box_max[axis] = reach;
      volume.box_min[axis] = axis == 2 ? std::clamp(lo - pad, -reach, 0.5 * reach) : -reach;
    }
  }
  if (options_.guidance.UsesSilhouettes()) volume.source = "guidance (silhouettes: sides and top from the radius)";
  return volume;
}

StatusOr<RegisterResult> CaptureLoop::RegisterAgain(Shot* shot) {
  StatusOr<RegisterResult> registered = sfm_.RegisterNext(shot->name);
  if (!registered.ok() || registered->outcome != RegisterOutcome::kRegistered) return registered;
  if (options_.max_rematch_partners > 0) VS_RETURN_IF_ERROR(Rematch(shot->name));
  VS_RETURN_IF_ERROR(UpdateModel());
  shot->state = ShotState::kRegistered;
  return registered;
}

Status CaptureLoop::RetryUnregistered(std::vector<std::string>* registered_names) {
  for (bool progress = true; progress;) {
    progress = false;
    for (Shot& shot : shots_) {
      if (shot.state != ShotState::kFailed && shot.state != ShotState::kWaiting) continue;
      StatusOr<RegisterResult> registered = RegisterAgain(&shot);
      if (!registered.ok()) return registered.status();
      if (registered->outcome != RegisterOutcome::kRegistered) continue;
      registered_names->push_back(shot.name);
      progress = true;
    }
  }
  return Status::Ok();
}

Status CaptureLoop::RetryFailed() {
  for (bool progress = true; progress;) {
    progress = false;
    for (Shot& shot : shots_) {
      if (shot.state != ShotState::kFailed && shot.state != ShotState::kWaiting) continue;
      const auto start = std::chrono::steady_clock::now();
      // Registered shots it was not matched with yet, nearest in capture order
      // first (the walk is continuous in time: its neighbours in time are its
      // likeliest neighbours in space), within the cap.
      std::set<std::string> matched;
      for (const ShotMatchStatistics::Partner& partner : sfm_.StatsFor(shot.name).partners) matched.insert(partner.name);
      const std::ptrdiff_t index = static_cast<std::ptrdiff_t>(shot_index_.at(shot.image_id));
      std::vector<std::pair<std::ptrdiff_t, std::string>> candidates;
      for (size_t k = 0; k < shots_.size(); ++k)
        if (shots_[k].state == ShotState::kRegistered && !matched.count(shots_[k].name))
          candidates.push_back({std::abs(static_cast<std::ptrdiff_t>(k) - index), shots_[k].name});
      std::sort(candidates.begin(), candidates.end());
      // The registered shots retrieval ranks highest come first (a folder's
      // order may say nothing about where its shots are).
      std::vector<std::string> partners = sfm_.Retrieve(shot.name, options_.max_retrieved_partners, true);
      for (const auto& [distance, name] : candidates)
        if (static_cast<int>(partners.size()) < options_.max_match_partners &&
            std::find(partners.begin(), partners.end(), name) == partners.end())
          partners.push_back(name);
      if (!partners.empty()) VS_RETURN_IF_ERROR(sfm_.Match(shot.name, partners));
      StatusOr<RegisterResult> registered = RegisterAgain(&shot);
      if (!registered.ok()) return registered.status();
      if (registered->outcome != RegisterOutcome::kRegistered) continue;
      progress = true;
      report_ = Analyze(View(), options_.guidance, &state_);
      ShotOutcome outcome;
      outcome.shot = static_cast<int>(shot_index_.at(shot.image_id)) + 1;
      outcome.image_id = shot.image_id;
      outcome.name = shot.name;
      outcome.state = ShotState::kRegistered;
      outcome.partners = partners;
      outcome.stats = registered->stats;
      outcome.next_hint = report_.hint;
      outcome.num_registered = sfm_.NumRegistered();
      outcome.complete = Complete();
      outcome.latency_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
      retried_.push_back(outcome);
    }
  }
  return Status::Ok();
}

Status CaptureLoop::Finish(const std::string& model_dir) {
  if (!sfm_.HasModel())
    return Status(StatusCode::kFailedPrecondition,
                  "no model: fewer than two shots registered; take more overlapping shots and resume the session");
  if (options_.retry_failed_at_finish) VS_RETURN_IF_ERROR(RetryFailed());
  VS_RETURN_IF_ERROR(sfm_.Adjust(AdjustScope::kGlobal));
  VS_RETURN_IF_ERROR(sfm_.WriteModel(model_dir, ModelFormat::kBinary));
  report_ = Analyze(View(), options_.guidance, &state_);
  StatusOr<ObjectVolume> volume = Volume();
  if (volume.ok())
    VS_RETURN_IF_ERROR(WriteObjectVolume((std::filesystem::path(model_dir) / "object.json").string(), *volume));
  if (!options_.final_colmap_adjust) return Status::Ok();
  Status colmap = sfm_.Adjust(AdjustScope::kColmap);
  if (!colmap.ok())
    return Status(colmap.code(), colmap.message() + "; the model from the in-process adjustment is saved in " +
                                     model_dir);
  VS_RETURN_IF_ERROR(sfm_.WriteModel(model_dir, ModelFormat::kBinary));
  report_ = Analyze(View(), options_.guidance, &state_);
  volume = Volume();
  if (volume.ok())
    VS_RETURN_IF_ERROR(WriteObjectVolume((std::filesystem::path(model_dir) / "object.json").string(), *volume));
  return Status::Ok();
}

LoopSnapshot CaptureLoop::Snapshot() const {
  LoopSnapshot snapshot;
  snapshot.report = report_;
  snapshot.num_registered = NumRegistered();
  snapshot.complete = Complete();
  snapshot.finished = Finished();
  // The engine has no camera before its first shot (and no model without it).
  if (!sfm_.HasModel()) return snapshot;
  snapshot.camera = sfm_.Intrinsics().current;
  auto preview = std::make_shared<ModelPreview>();
  const SparseModel& model = sfm_.model();
  const size_t n = model.points3D.size();
  const size_t stride = std::max<size_t>(1, (n + LoopSnapshot::kMaxPreviewPoints - 1) / LoopSnapshot::kMaxPreviewPoints);
  preview->points.reserve(n / stride + 1);
  preview->colors.reserve(n / stride + 1);
  size_t i = 0;
  for (const auto& [id, point] : model.points3D) {
    if (i++ % stride != 0) continue;
    preview->points.push_back(point.xyz);
    preview->colors.emplace_back(point.rgb[0] / 255.0f, point.rgb[1] / 255.0f, point.rgb[2] / 255.0f);
  }
  for (const auto& [id, image] : model.images) preview->cam_from_world.push_back(image.cam_from_world);
  snapshot.model = std::move(preview);
  return snapshot;
}

}  // namespace viewsphere
