#include "ui/session/session_loop.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>

namespace viewsphere {
namespace fs = std::filesystem;
namespace {

std::string Fixed(double value, int digits) {
  char text[64];
  std::snprintf(text, sizeof(text), "%.*f", digits, value);
  return text;
}

ShotStatus ToShotStatus(ShotState state) {
  switch (state) {
    case ShotState::kRegistered: return ShotStatus::kRegistered;
    case ShotState::kRejected: return ShotStatus::kRejected;
    case ShotState::kFailed: return ShotStatus::kFailed;
    case ShotState::kWaiting: return ShotStatus::kCaptured;
  }
  return ShotStatus::kCaptured;
}

// Intrinsics from a calibration, the user or the device are trusted and kept
// fixed; EXIF and guesses are priors the engine refines.
bool Trusted(const CameraIntrinsics& intrinsics) {
  return intrinsics.source == "user" || intrinsics.source == "calibration" || intrinsics.source == "genicam" ||
         intrinsics.source == "synthetic";
}

}  // namespace

nlohmann::json HintJson(const Hint& hint) {
  nlohmann::json j = {{"kind", HintKindName(hint.kind)}, {"message", hint.message}};
  if (hint.has_target) {
    j["azimuth_deg"] = std::round(hint.target.azimuth_deg * 10.0) / 10.0;
    j["elevation_deg"] = std::round(hint.target.elevation_deg * 10.0) / 10.0;
    j["distance"] = std::round(hint.target.distance * 1000.0) / 1000.0;
  } else {
    j["azimuth_deg"] = nullptr;
    j["elevation_deg"] = nullptr;
    j["distance"] = nullptr;
    if (hint.kind == HintKind::kStart) j["azimuth_step_deg"] = hint.azimuth_step_deg;
  }
  return j;
}

nlohmann::json ShotOutcomeJson(const ShotOutcome& outcome) {
  const char* status = ShotStateName(outcome.state);
  nlohmann::json j = {{"shot", outcome.shot},
                      {"file", outcome.name},
                      {"status", status},
                      {"reason", outcome.reason.empty() ? nlohmann::json(nullptr) : nlohmann::json(outcome.reason)},
                      {"triage", nullptr},
                      {"hint", HintJson(outcome.next_hint)},
                      {"latency_ms", std::round(outcome.latency_ms * 10.0) / 10.0}};
  if (outcome.triage == FailureReason::kFarDistance) j["triage"] = "far";
  if (outcome.triage == FailureReason::kLackOfGeometry) j["triage"] = "geometry";
  j["taken_for"] = HintJson(outcome.hint);
  j["registered_total"] = outcome.num_registered;
  j["partners"] = outcome.partners.size();
  j["inliers"] = outcome.stats.best_inlier_matches;
  j["correspondences_2d3d"] = outcome.stats.correspondences_2d3d;
  j["pose_inliers"] = outcome.stats.pose_inliers;
  if (!outcome.also_registered.empty()) j["also_registered"] = outcome.also_registered;
  nlohmann::json findings = nlohmann::json::array();
  for (const ExaminationResult::Finding& finding : outcome.examination.findings)
    findings.push_back(ExaminationFindingName(finding.kind));
  if (!findings.empty()) j["findings"] = findings;
  return j;
}

std::string DescribeHint(const Hint& hint) {
  std::string line = std::string("next: ") + HintKindName(hint.kind);
  if (hint.has_target)
    line += " (azimuth " + Fixed(hint.target.azimuth_deg, 0) + "°, elevation " + Fixed(hint.target.elevation_deg, 0) +
            "°, distance " + Fixed(hint.target.distance, 1) + " object radii)";
  return line + ": " + hint.message;
}

std::string DescribeCoverage(const GuidanceReport& report, const HintOptions& options) {
  if (!report.has_frame) return "coverage: no object frame yet (" + report.frame_status.message() + ")";
  int reachable = 0, covered = 0, silhouette_only = 0;
  std::string bars;
  for (const FaceCertainty& face : report.faces) {
    if (!face.reachable) {
      bars += ' ';
      continue;
    }
    ++reachable;
    covered += face.certainty >= options.certain_threshold ? 1 : 0;
    // One glyph per face: . under a third, o under the threshold, # covered,
    // s covered by the silhouettes only (SfM has too few points there).
    const bool is_covered = face.certainty >= options.certain_threshold;
    const bool by_silhouettes = CoveredBySilhouettesOnly(face, options.certain_threshold);
    silhouette_only += by_silhouettes ? 1 : 0;
    bars += by_silhouettes ? 's' : is_covered ? '#' : (face.certainty >= options.certain_threshold / 3 ? 'o' : '.');
  }
  return "coverage: " + std::to_string(covered) + "/" + std::to_string(reachable) + " reachable faces covered" +
         (silhouette_only > 0 ? " (" + std::to_string(silhouette_only) + " by the silhouettes only)" : std::string()) +
         " [" + bars + "], ring " + (report.ring.complete ? "closed" : "open (widest gap " + Fixed(report.ring.max_gap_deg, 0) + "°)");
}

Status SessionLoopOptions::Check() const {
  // The values a command line sets are named by their flags; the rest of the
  // loop's options are checked with the workspace in place (SessionLoop::Start).
  if (!(colmap_timeout_s >= kMinColmapTimeoutS) || !std::isfinite(colmap_timeout_s))
    return Status(StatusCode::kInvalidArgument, "--colmap-timeout must be a number of seconds >= " +
                                                    Fixed(kMinColmapTimeoutS, 3) + " (default 600)");
  if (loop.sfm.global_ba_every < 0)
    return Status(StatusCode::kInvalidArgument,
                  "--global-ba-every must be >= 0 (registrations between global bundle adjustments; 0 = never)");
  if (loop.max_match_partners < 1)
    return Status(StatusCode::kInvalidArgument, "--max-partners must be >= 1 (shots each new shot is matched with)");
  VS_RETURN_IF_ERROR(CheckPosesUnit(poses_unit));
  return loop.guidance.Check();
}

CaptureLoopOptions SessionLoop::LoopOptions(const SessionHeader& header) const {
  CaptureLoopOptions loop_options = options_.loop;
  loop_options.sfm.workspace_dir = (fs::path(session_dir_) / "sfm").string();
  loop_options.sfm.colmap.timeout = std::chrono::milliseconds(static_cast<int64_t>(options_.colmap_timeout_s * 1000.0));
  if (!loop_options.sfm.known_intrinsics && header.intrinsics && Trusted(*header.intrinsics))
    loop_options.sfm.known_intrinsics = header.intrinsics;
  if (options_.known_poses) loop_options.sfm.known_poses = options_.known_poses->by_name;
  return loop_options;
}

SessionLoop::SessionLoop(std::string session_dir, SessionLoopOptions options)
    : session_dir_(std::move(session_dir)), options_(std::move(options)) {}

void SessionLoop::Print(const std::string& line) const {
  if (options_.quiet) return;
  std::fprintf(stdout, "%s\n", line.c_str());
  std::fflush(stdout);
}

Status SessionLoop::Start(const SessionHeader& header) {
  VS_RETURN_IF_ERROR(options_.Check());
  const CaptureLoopOptions loop_options = LoopOptions(header);
  // Options that reach the loop (e.g. a session's saved intrinsics) are
  // refused here with a message, never by the loop's invariant checks.
  if (Status check = loop_options.Check(); !check.ok())
    return Status(check.code(), session_dir_ + ": the capture loop cannot start: " + check.message());
  std::error_code ec;
  if (options_.known_poses && !fs::exists(fs::path(session_dir_) / "poses" / "poses.json", ec)) {
    // The session keeps its own copy: resume needs nothing outside it.
    Status copied = WriteSessionPoses(session_dir_, *options_.known_poses, options_.poses_unit);
    if (!copied.ok())
      return Status(copied.code(), session_dir_ + ": cannot keep the known poses in the session: " + copied.message());
    if (!options_.json)
      Print("known poses: " + std::to_string(options_.known_poses->by_name.size()) + " cameras from " +
            options_.known_poses->source_dir + " kept in " + (fs::path(session_dir_) / "poses").string() +
            (options_.poses_unit.empty() ? " (unit unknown)" : " (1 unit = 1 " + options_.poses_unit + ")"));
  }
  fs::remove_all(loop_options.sfm.workspace_dir, ec);
  if (ec)
    return Status(StatusCode::kIoError, loop_options.sfm.workspace_dir + ": cannot clear the old SfM workspace: " +
                                            ec.message());
  loop_ = std::make_unique<CaptureLoop>(loop_options);
  VS_RETURN_IF_ERROR(loop_->Begin());
  if (!options_.json) Print(DescribeHint(loop_->hint()));
  return Status::Ok();
}

std::string SessionLoop::NameOf(const ShotRecord& shot) const {
  return shot.source_name.empty() ? fs::path(shot.file).filename().string() : shot.source_name;
}

std::string SessionLoop::PathOf(const ShotRecord& shot) const {
  std::error_code ec;
  if (!options_.originals_dir.empty() && !shot.source_name.empty()) {
    const fs::path original = fs::path(options_.originals_dir) / shot.source_name;
    if (fs::is_regular_file(original, ec)) return original.string();
  }
  return (fs::path(session_dir_) / shot.file).string();
}

Status SessionLoop::Process(SessionStore* store, const ShotRecord& shot) {
  VS_CHECK(loop_ != nullptr);
  const std::string path = PathOf(shot);
  StatusOr<ShotOutcome> outcome = loop_->ProcessShot(path, NameOf(shot));
  const std::string copy = (fs::path(session_dir_) / shot.file).string();
  const StatusCode code = outcome.status().code();
  if (!outcome.ok() && path != copy && (code == StatusCode::kCorrupt || code == StatusCode::kNotFound)) {
    // The replayed original went bad after it was saved: the session's own
    // (verified) copy is the shot, so damage outside the session costs no
    // saved shot.
    std::fprintf(stderr, "warning: %s; using the session's copy %s of it\n", outcome.status().message().c_str(),
                 shot.file.c_str());
    std::fflush(stderr);
    outcome = loop_->ProcessShot(copy, NameOf(shot));
  }
  return Record(store, shot, outcome, loop_->Snapshot());
}

Status SessionLoop::Record(SessionStore* store, const ShotRecord& shot, const StatusOr<ShotOutcome>& result,
                           const LoopSnapshot& after) {
  ++shots_processed_;
  ShotOutcome outcome;
  if (result.ok()) {
    outcome = *result;
    // The loop never saw the unreadable or removed shots: number as the session does.
    outcome.shot = shot.id;
  } else {
    // A shot the engine cannot read is a failed shot, not the end of the session.
    const StatusCode code = result.status().code();
    if (code != StatusCode::kCorrupt && code != StatusCode::kInvalidArgument && code != StatusCode::kNotFound)
      return result.status();
    ++unreadable_;
    outcome.shot = shot.id;
    outcome.name = NameOf(shot);
    outcome.file = PathOf(shot);
    outcome.state = ShotState::kFailed;
    outcome.reason = result.status().message();
    outcome.hint = outcome.next_hint = after.report.hint;
    outcome.num_registered = after.num_registered;
  }
  shot_numbers_[outcome.name] = outcome.shot;
  latencies_ms_.push_back(outcome.latency_ms);
  if (outcome.state == ShotState::kFailed)
    ++failed_by_triage_[outcome.triage ? FailureReasonName(*outcome.triage) : "unreadable"];
  if (outcome.state == ShotState::kRejected)
    for (const ExaminationResult::Finding& finding : outcome.examination.findings)
      ++rejected_by_finding_[ExaminationFindingName(finding.kind)];
  if (store != nullptr) {
    const ShotStatus status = ToShotStatus(outcome.state);
    if (status != shot.status || outcome.reason != shot.reason)
      VS_RETURN_IF_ERROR(store->UpdateShotStatus(shot.id, status, outcome.reason));
    for (const std::string& name : outcome.also_registered)
      for (const ShotRecord& earlier : store->shots())
        if (NameOf(earlier) == name && earlier.status != ShotStatus::kRegistered)
          VS_RETURN_IF_ERROR(store->UpdateShotStatus(earlier.id, ShotStatus::kRegistered, ""));
  }
  if (options_.json) {
    Print(ShotOutcomeJson(outcome).dump());
    return Status::Ok();
  }
  std::string line = "shot " + std::to_string(outcome.shot) + " " + outcome.name + ": " + ShotStateName(outcome.state);
  if (outcome.state == ShotState::kRegistered)
    line += " (" + std::to_string(outcome.stats.pose_inliers > 0 ? outcome.stats.pose_inliers : outcome.stats.best_inlier_matches) +
            " inliers, " + std::to_string(outcome.num_registered) + " in the model)";
  if (outcome.triage) line += std::string(" [") + FailureReasonName(*outcome.triage) + "]";
  if (!outcome.reason.empty()) line += " — " + outcome.reason;
  line += " (" + Fixed(outcome.latency_ms / 1000.0, 2) + " s)";
  Print(line);
  Print("  " + DescribeHint(outcome.next_hint));
  Print("  " + DescribeCoverage(after.report, options_.loop.guidance.hints));
  return Status::Ok();
}

Status SessionLoop::Reprocess(SessionStore* store, const std::string& what) {
  std::vector<ShotRecord> shots;  // a copy: Record() updates the store
  for (const ShotRecord& shot : store->shots())
    if (shot.status != ShotStatus::kRemoved) shots.push_back(shot);
  const size_t removed = store->shots().size() - shots.size();
  if (!shots.empty() && !options_.json)
    Print(what + ": re-running the SfM over the " + std::to_string(shots.size()) + " saved shots" +
          (removed > 0 ? " (" + std::to_string(removed) + " removed left out)" : ""));
  for (const ShotRecord& shot : shots) VS_RETURN_IF_ERROR(Process(store, shot));
  return Status::Ok();
}

Status SessionLoop::CatchUp(SessionStore* store) { return Reprocess(store, "resuming"); }

StatusOr<int> SessionLoop::ShotToRemove(const SessionStore& store, int id) const {
  const std::vector<ShotRecord>& shots = store.shots();
  if (id == kUndoLastShot) {
    auto newest = std::find_if(shots.rbegin(), shots.rend(),
                               [](const ShotRecord& shot) { return shot.status != ShotStatus::kRemoved; });
    if (newest == shots.rend())
      return Status(StatusCode::kNotFound, shots.empty() ? "no shot to undo yet" : "every shot is removed already");
    id = newest->id;
  }
  auto shot = std::find_if(shots.begin(), shots.end(), [id](const ShotRecord& s) { return s.id == id; });
  if (shot == shots.end())
    return Status(StatusCode::kNotFound, "there is no shot " + std::to_string(id) + " in " + session_dir_ +
                                             " to remove (shots 1 to " + std::to_string(shots.size()) + ")");
  if (shot->status == ShotStatus::kRemoved)
    return Status(StatusCode::kFailedPrecondition, "shot " + std::to_string(id) + " is removed already");
  return id;
}

StatusOr<ShotRemoval> SessionLoop::RemoveShot(SessionStore* store, int id) {
  StatusOr<int> chosen = ShotToRemove(*store, id);
  VS_RETURN_IF_ERROR(chosen.status());
  id = *chosen;
  const auto start = std::chrono::steady_clock::now();
  // The removal is on disk before the model changes: if the rebuild fails, a resume still leaves it out.
  VS_RETURN_IF_ERROR(store->UpdateShotStatus(id, ShotStatus::kRemoved, kRemovedByPersonReason));
  // The old engine closes its database before Start clears the workspace it lives in.
  loop_.reset();
  shots_processed_ = unreadable_ = 0;
  shot_numbers_.clear();
  failed_by_triage_.clear();
  rejected_by_finding_.clear();
  latencies_ms_.clear();
  ShotRemoval removal;
  removal.shot_id = id;
  for (const ShotRecord& kept : store->shots()) removal.shots_reprocessed += kept.status != ShotStatus::kRemoved;
  if (Status started = Start(store->header()); !started.ok()) return started;
  VS_RETURN_IF_ERROR(Reprocess(store, "shot " + std::to_string(id) + " removed"));
  removal.num_registered = loop_->NumRegistered();
  removal.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  removal.message = "shot " + std::to_string(id) + " removed; " +
                    (loop_->sfm().HasModel() ? "model has " + std::to_string(removal.num_registered) + " images"
                                             : "no model (fewer than two shots registered)");
  Print(removal.message + " (rebuilt in " + Fixed(removal.seconds, 1) + " s)");
  return removal;
}

Status SessionLoop::Finish(SessionStore* store) {
  if (!loop_) return Status(StatusCode::kFailedPrecondition, session_dir_ + ": no shot was processed; nothing to write");
  const std::string model_dir = (fs::path(session_dir_) / "model").string();
  if (!options_.json) Print("final adjustment and model ...");
  Status finished = loop_->Finish(model_dir);
  for (ShotOutcome outcome : loop_->retried()) {
    if (auto number = shot_numbers_.find(outcome.name); number != shot_numbers_.end()) outcome.shot = number->second;
    if (store != nullptr)
      for (const ShotRecord& shot : store->shots())
        if (NameOf(shot) == outcome.name) VS_RETURN_IF_ERROR(store->UpdateShotStatus(shot.id, ShotStatus::kRegistered, ""));
    if (options_.json) {
      nlohmann::json j = ShotOutcomeJson(outcome);
      j["retry"] = true;
      Print(j.dump());
    } else {
      Print("retry: shot " + std::to_string(outcome.shot) + " " + outcome.name + " registered against the final model");
    }
  }
  const GuidanceReport& report = loop_->report();
  if (options_.json) {
    nlohmann::json summary = {{"shots", loop_->NumShots() + unreadable_},
                              {"registered", loop_->NumRegistered()},
                              {"complete", loop_->Complete()},
                              {"silhouette_only_faces", report.verdict.silhouette_only_faces},
                              {"model", loop_->NumRegistered() >= 2 ? nlohmann::json(EscapeNonUtf8(model_dir)) : nlohmann::json(nullptr)}};
    if (!finished.ok()) summary["error"] = finished.ToString();
    if (loop_->NumRegistered() >= 2) {
      const ModelQuality quality = loop_->sfm().Quality();
      const IntrinsicsReport& k = quality.intrinsics;
      summary["intrinsics"] = {{"model", k.current.model},          {"params", k.current.params},
                               {"prior_params", k.prior.params},     {"prior_source", k.prior.source},
                               {"fixed", k.fixed},                   {"refined", k.refined},
                               {"focal_change", k.focal_change}};
      summary["quality"] = {{"mean_track_length", quality.mean_track_length},
                            {"median_tri_angle_deg", quality.median_tri_angle_deg},
                            {"small_angle_fraction", quality.small_angle_fraction},
                            {"rms_reprojection_px", quality.rms_reprojection_px},
                            {"suspicious", quality.suspicious},
                            {"warnings", quality.warnings}};
    }
    Print(nlohmann::json({{"summary", summary}}).dump());
  } else {
    Print(DescribeCoverage(report, options_.loop.guidance.hints));
    Print(std::to_string(loop_->NumRegistered()) + " of " + std::to_string(loop_->NumShots() + unreadable_) +
          " shots registered; " +
          (loop_->Complete() ? "the object is completely covered" : report.verdict.message));
    if (loop_->Complete() && !report.verdict.silhouette_only_faces.empty()) Print(report.verdict.message);
    if (finished.ok()) Print("model: " + model_dir);
    if (loop_->NumRegistered() >= 2) {
      // What the model rests on: a low reprojection error alone does not show a wrong model.
      const ModelQuality quality = loop_->sfm().Quality();
      Print("intrinsics: " + quality.intrinsics.Describe());
      Print(quality.Describe());
    }
  }
  return finished;
}

}  // namespace viewsphere
