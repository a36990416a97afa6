#include <cmath>
#include <filesystem>
#include <fstream>
#include <memory>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "capture/session_store.h"
#include "recon/sfm/live_localizer.h"
#include "ui/session/operator_run.h"

namespace viewsphere {
namespace fs = std::filesystem;
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

// The person's sense of where a hint is: the SfM gauge aligned to the world
// by the shots already taken (the person knows where they stood). x_world =
// scale * rotation * x_sfm + translation.
struct GaugeToWorld {
  double scale = 1.0;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  Eigen::Vector3d Apply(const Eigen::Vector3d& x) const { return scale * (rotation * x) + translation; }
};

StatusOr<GaugeToWorld> AlignGauge(const SparseModel& model, const std::map<std::string, Rigid3d>& truth) {
  std::vector<Eigen::Vector3d> sfm, world;
  const ModelImage* first = nullptr;
  for (const auto& [id, image] : model.images) {
    auto it = truth.find(image.name);
    if (it == truth.end()) continue;
    if (first == nullptr) first = &image;
    sfm.push_back(CameraCenter(image.cam_from_world));
    world.push_back(CameraCenter(it->second));
  }
  if (sfm.size() < 2) return Status(StatusCode::kFailedPrecondition, "fewer than two registered shots");
  GaugeToWorld out;
  if (sfm.size() >= 3) {
    Eigen::Matrix3Xd a(3, sfm.size()), b(3, sfm.size());
    for (size_t i = 0; i < sfm.size(); ++i) {
      a.col(static_cast<Eigen::Index>(i)) = sfm[i];
      b.col(static_cast<Eigen::Index>(i)) = world[i];
    }
    const Eigen::Matrix4d t = Eigen::umeyama(a, b, true);
    out.scale = t.block<3, 1>(0, 0).norm();
    out.rotation = t.block<3, 3>(0, 0) / out.scale;
    out.translation = t.block<3, 1>(0, 3);
    if (out.rotation.allFinite() && out.scale > 0.0) return out;
  }
  // Two shots (or collinear ones): the first camera's orientation and the baseline's length.
  const double sfm_baseline = (sfm[1] - sfm[0]).norm();
  if (!(sfm_baseline > 0.0)) return Status(StatusCode::kFailedPrecondition, "no baseline");
  out.scale = (world[1] - world[0]).norm() / sfm_baseline;
  out.rotation = (truth.at(first->name).rotation.conjugate() * first->cam_from_world.rotation).toRotationMatrix();
  out.translation = world[0] - out.scale * (out.rotation * sfm[0]);
  return out;
}


}  // namespace

Status OperatorRunOptions::Check() const {
  VS_RETURN_IF_ERROR(scene.Check());
  VS_RETURN_IF_ERROR(person.Check());
  VS_RETURN_IF_ERROR(render.Check());
  if (width < 64 || height < 64 || !(focal_px > 0.0))
    return Status(StatusCode::kInvalidArgument, "demo: image at least 64x64 pixels and a focal length > 0");
  if (live_pose_retries < 0) return Status(StatusCode::kInvalidArgument, "demo: live_pose_retries must be >= 0");
  if (max_shots < 2 || !(start_distance > 1.0) || !(ring_step_deg > 0.0))
    return Status(StatusCode::kInvalidArgument, "demo: at least 2 shots, start distance > 1 radius, ring step > 0");
  return Status::Ok();
}

StatusOr<OperatorRunResult> RunSimulatedOperator(const std::string& session_dir, const OperatorRunOptions& options,
                                                 const SessionLoopOptions& session_options, bool resume,
                                                 const OperatorObserver& observer) {
  VS_RETURN_IF_ERROR(options.Check());
  const SyntheticWorld world(options.scene);
  StatusOr<std::unique_ptr<Renderer>> renderer = Renderer::Create();
  if (!renderer.ok()) return renderer.status();
  CameraIntrinsics intrinsics;
  intrinsics.model = "PINHOLE";
  intrinsics.width = options.width;
  intrinsics.height = options.height;
  intrinsics.params = {options.focal_px, options.focal_px, 0.5 * options.width, 0.5 * options.height};
  intrinsics.source = "synthetic";

  const Eigen::AlignedBox3d bounds = world.ObjectBounds();
  const Eigen::Vector3d center = bounds.center();
  const double radius = 0.5 * bounds.diagonal().norm();
  auto position = [&](double azimuth_deg, double elevation_deg, double distance) {
    const double az = azimuth_deg * kDeg, el = elevation_deg * kDeg;
    return Eigen::Vector3d(center + distance * Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el)));
  };
  const Eigen::Vector3d start = position(0.0, options.start_elevation_deg, options.start_distance * radius);

  SessionStoreOptions store_options;
  std::unique_ptr<SessionStore> store;
  if (resume) {
    auto opened = SessionStore::Open(session_dir, store_options);
    if (!opened.ok()) return opened.status();
    store = std::move(*opened);
  } else {
    SessionHeader header;
    header.camera.uri = std::string("synthetic:") +
                        std::string(SyntheticObjectName(options.scene.object)) +
                        "?seed=" + std::to_string(options.scene.seed);
    header.camera.backend = "synthetic";
    header.camera.model = "simulated operator";
    header.intrinsics = intrinsics;
    header.options = {{"app",
                       {{"command", "demo"},
                        {"seed", options.scene.seed},
                        {"person_seed", options.person.seed},
                        {"object", SyntheticObjectName(options.scene.object)},
                        {"guided", options.guided},
                        {"max_shots", options.max_shots},
                        {"width", options.width},
                        {"height", options.height},
                        {"focal_px", options.focal_px},
                        {"silhouettes", session_options.loop.guidance.UsesSilhouettes()}}}};
    auto created = SessionStore::Create(session_dir, header, store_options);
    if (!created.ok()) return created.status();
    store = std::move(*created);
  }
  const std::string poses_path = (fs::path(session_dir) / "demo_poses.jsonl").string();
  std::map<int, Rigid3d> poses = ReadDemoPoses(poses_path);

  SessionLoopOptions loop_options = session_options;
  if (!options.guided) loop_options.loop.guidance.examination.reject_off_hint = false;  // the ring ignores hints
  SessionLoop session(session_dir, loop_options);
  VS_RETURN_IF_ERROR(session.Start(store->header()));
  std::map<std::string, Rigid3d> truth_by_name;
  Eigen::Vector3d here = start;
  if (resume) {
    for (const ShotRecord& shot : store->shots()) {
      auto it = poses.find(shot.id);
      if (it == poses.end())
        return Status(StatusCode::kCorrupt, poses_path + ": no true pose for shot " + std::to_string(shot.id) +
                                                "; this demo session cannot be continued (start a new one)");
      truth_by_name[session.NameOf(shot)] = it->second;
      here = CameraCenter(it->second);
    }
    VS_RETURN_IF_ERROR(session.CatchUp(store.get()));
  }

  OperatorRunResult result;
  OperatorOptions person_options = options.person;
  // A resumed walk draws new slips: the person's luck is not part of the session.
  person_options.seed = options.person.seed + static_cast<uint64_t>(store->shots().size()) * 7919;
  SimulatedOperator person(person_options);
  CaptureLoop& loop = *session.loop();
  LiveLocalizer localizer;
  if (loop.sfm().HasModel()) VS_RETURN_IF_ERROR(localizer.Update(loop.sfm()));
  Status status = Status::Ok();
  // What the person saw last (for the observer): the start view, then each shot.
  cv::Mat last_view;
  Rigid3d last_pose = LookAt(start, center, Eigen::Vector3d::UnitZ());
  bool stop = false;
  auto observe = [&](OperatorView::Moment moment, const ShotRecord* shot) -> Status {
    if (!observer) return Status::Ok();
    if (last_view.empty()) {
      StatusOr<RenderResult> view = (*renderer)->Render(world, intrinsics, last_pose, options.render);
      VS_RETURN_IF_ERROR(view.status());
      last_view = view->image;
    }
    OperatorView view;
    view.moment = moment;
    view.image = &last_view;
    if (localizer.HasIndex()) {
      StatusOr<LivePose> live = localizer.Localize(last_view);
      if (live.ok()) view.live = *live;
    }
    view.loop = &loop;
    view.store = store.get();
    view.shot = shot;
    return observer(view, &stop);
  };
  while (static_cast<int>(store->shots().size()) < options.max_shots) {
    if (options.guided && (loop.Complete() || loop.Finished())) break;
    if (!options.guided && loop.Complete()) break;
    if (status = observe(OperatorView::Moment::kBeforeMove, nullptr); !status.ok() || stop) break;
    const int shot_index = static_cast<int>(store->shots().size());
    const Hint hint = loop.hint();
    Eigen::Vector3d target = start, look_at = center;
    if (!options.guided) {
      target = position(shot_index * options.ring_step_deg, options.start_elevation_deg, options.start_distance * radius);
    } else if (hint.has_target) {
      StatusOr<GaugeToWorld> gauge = AlignGauge(loop.sfm().model(), truth_by_name);
      if (gauge.ok()) {
        target = gauge->Apply(hint.target_center_sfm);
        look_at = gauge->Apply(hint.look_at_sfm);
      }
    } else if (shot_index > 0) {
      // No frame yet: the person steps around the object they can see.
      target = center + Eigen::AngleAxisd(hint.azimuth_step_deg * kDeg, Eigen::Vector3d::UnitZ()) * (here - center);
    }
    OperatorShot shot = person.Shoot(here, target, look_at);
    StatusOr<RenderResult> render = (*renderer)->Render(world, intrinsics, shot.cam_from_world, options.render);
    if (!render.ok()) {
      status = render.status();
      break;
    }
    // The preview before the shot: would it register? If not, step back
    // toward the shot the hint was measured from and look again.
    std::optional<bool> predicted;
    for (int attempt = 0; localizer.HasIndex(); ++attempt) {
      StatusOr<LivePose> live = localizer.Localize(render->image);
      if (!live.ok()) break;
      result.live_pose_ms.push_back(1000.0 * live->seconds);
      predicted = live->would_register;
      if (live->would_register || !options.guided || attempt >= options.live_pose_retries) break;
      auto anchor = truth_by_name.end();
      for (const auto& [name, pose] : truth_by_name) {
        const ModelImage* image = loop.sfm().model().FindImageByName(name);
        if (image != nullptr && image->image_id == hint.anchor_image_id) anchor = truth_by_name.find(name);
      }
      if (anchor == truth_by_name.end()) break;
      target = 0.5 * (target + CameraCenter(anchor->second));
      ++result.live_pose_moves;
      shot = person.Shoot(here, target, look_at);
      render = (*renderer)->Render(world, intrinsics, shot.cam_from_world, options.render);
      if (!render.ok()) break;
    }
    if (!render.ok()) {
      status = render.status();
      break;
    }
    ShotInput input;
    input.image = render->image;
    input.timestamp_ns = static_cast<int64_t>(shot_index) * 1000000000LL;
    input.subject_distance_m = (CameraCenter(shot.cam_from_world) - center).norm();
    ShotRecord saved;
    if (status = store->AddShot(input, &saved); !status.ok()) break;
    if (status = AppendDemoPose(poses_path, saved.id, shot.cam_from_world); !status.ok()) break;
    truth_by_name[session.NameOf(saved)] = shot.cam_from_world;
    here = CameraCenter(shot.cam_from_world);
    const int registered_before = loop.NumRegistered();
    if (status = session.Process(store.get(), saved); !status.ok()) break;
    // What SfM did, before the examinations (a rejected shot had registered).
    const ShotState state = loop.StateOf(session.NameOf(saved));
    const bool registered = state == ShotState::kRegistered || state == ShotState::kRejected;
    if (predicted) {
      if (*predicted) ++(registered ? result.predicted_and_registered : result.predicted_not_registered);
      else ++(registered ? result.unpredicted_registered : result.unpredicted_not_registered);
    }
    if (loop.NumRegistered() != registered_before && loop.sfm().HasModel()) {
      if (status = localizer.Update(loop.sfm()); !status.ok()) break;
    }
    if (loop.Complete() && result.shots_to_complete == 0) result.shots_to_complete = static_cast<int>(store->shots().size());
    last_view = input.image;
    last_pose = shot.cam_from_world;
    const ShotRecord* recorded = nullptr;
    for (const ShotRecord& record : store->shots())
      if (record.id == saved.id) recorded = &record;
    if (status = observe(OperatorView::Moment::kAfterShot, recorded); !status.ok() || stop) break;
  }
  // The end, as the person sees it (complete or not).
  if (status.ok() && !stop) status = observe(OperatorView::Moment::kBeforeMove, nullptr);
  result.failed = session.failed_by_triage();
  result.rejected = session.rejected_by_finding();
  result.latencies_ms = session.latencies_ms();
  Status finished = status.ok() ? session.Finish(store.get()) : Status::Ok();
  Status closed = store->Close();
  if (status.ok()) status = finished.ok() ? closed : finished;
  if (!status.ok()) return status;
  result.shots = loop.NumShots();
  result.registered = loop.NumRegistered();
  result.complete = loop.Complete();
  return result;
}

}  // namespace viewsphere
