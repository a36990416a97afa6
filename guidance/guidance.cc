#include "guidance/guidance.h"

#include <cmath>

namespace viewsphere {
namespace {

const Icosahedron& TheIcosahedron() {
  static const Icosahedron icosahedron;
  return icosahedron;
}

}  // namespace

Status GuidanceOptions::Check() const {
  VS_RETURN_IF_ERROR(frame.Check());
  VS_RETURN_IF_ERROR(certainty.Check());
  VS_RETURN_IF_ERROR(hints.Check());
  VS_RETURN_IF_ERROR(examination.Check());
  VS_RETURN_IF_ERROR(triage.Check());
  VS_RETURN_IF_ERROR(pairs.Check());
  if (!(hints.azimuth_step_deg < pairs.max_azimuth_difference_deg))
    return Status(StatusCode::kInvalidArgument,
                  "guidance: the azimuth step must stay below the matching window (max_azimuth_difference_deg), or "
                  "consecutive shots are never matched");
  if (!(hints.max_step_deg < pairs.max_azimuth_difference_deg))
    return Status(StatusCode::kInvalidArgument, "guidance: max_step_deg must stay below the matching window");
  return Status::Ok();
}

GuidanceReport Analyze(const ReconstructionView& view, const GuidanceOptions& options, GuidanceState* state) {
  VS_CHECK(state != nullptr);
  VS_CHECK(options.Check().ok());
  const Icosahedron& icosahedron = TheIcosahedron();
  GuidanceReport report;
  StatusOr<ObjectFrame> frame = EstimateObjectFrame(view, options.frame);
  if (!frame.ok()) {
    report.frame_status = frame.status();
    report.hint = state->pending_hint ? *state->pending_hint
                                      : StartHint(state->shots_taken, state->travel_direction, 1.0, options.hints);
    report.verdict.message = "Not started: " + frame.status().message();
    return report;
  }
  report.has_frame = true;
  report.frame = *frame;
  for (const CameraPose& camera : view.cameras) {
    if (!camera.registered) continue;
    report.shots.push_back({camera.image_id, report.frame.CameraSpherical(camera.cam_from_world)});
  }
  report.current = static_cast<int>(report.shots.size()) - 1;
  if (state->travel_direction == 0) {
    // The first shot that moved sets the direction of travel (default right).
    state->travel_direction = 1;
    for (size_t i = 1; i < report.shots.size(); ++i) {
      if (std::abs(report.shots[i].pose.azimuth_deg) >= options.hints.words_azimuth_deg) {
        state->travel_direction = report.shots[i].pose.azimuth_deg > 0 ? 1 : -1;
        break;
      }
    }
  }
  report.faces = ComputeFaceCertainty(view, report.frame, icosahedron, options.certainty);
  report.ring = ComputeRingCoverage(report.shots, report.current, state->travel_direction, options.hints);
  report.verdict = JudgeCompleteness(report.faces, state->face_attempts, icosahedron, options.hints);
  if (state->pending_hint && !report.verdict.complete) {
    report.hint = *state->pending_hint;
  } else {
    report.hint = ComputeNextHint(report.frame, report.shots, report.current, report.faces, state->face_attempts,
                                  icosahedron, state->travel_direction, options.hints);
  }
  return report;
}

void NoteShotTaken(image_id_t image_id, const Hint& hint, GuidanceState* state) {
  VS_CHECK(state != nullptr);
  ++state->shots_taken;
  state->hint_for_shot[image_id] = hint;
}

std::vector<std::pair<image_id_t, image_id_t>> SelectPairsForShot(image_id_t image_id,
                                                                  const std::vector<image_id_t>& earlier_shots,
                                                                  const GuidanceReport& report,
                                                                  const GuidanceState& state,
                                                                  const GuidanceOptions& options) {
  auto azimuth_of = [&](image_id_t id) {
    ShotAzimuth shot;
    shot.image_id = id;
    for (const RegisteredShot& registered : report.shots) {
      if (registered.image_id != id) continue;
      shot.azimuth_deg = registered.pose.azimuth_deg;
      shot.elevation_deg = registered.pose.elevation_deg;
      return shot;
    }
    auto it = state.hint_for_shot.find(id);
    if (report.has_frame && it != state.hint_for_shot.end() && it->second.has_target) {
      shot.azimuth_deg = it->second.target.azimuth_deg;
      shot.elevation_deg = it->second.target.elevation_deg;
      return shot;
    }
    shot.known = false;
    return shot;
  };
  std::vector<ShotAzimuth> earlier;
  for (image_id_t id : earlier_shots)
    if (id != image_id) earlier.push_back(azimuth_of(id));
  return SelectPairs(earlier, azimuth_of(image_id), options.pairs);
}

ExaminationResult OnShotRegistered(const ReconstructionView& view, image_id_t image_id, const GuidanceOptions& options,
                                   GuidanceState* state) {
  VS_CHECK(state != nullptr);
  ExaminationResult result;
  const CameraPose* camera = view.FindCamera(image_id);
  StatusOr<ObjectFrame> frame = EstimateObjectFrame(view, options.frame);
  auto it = state->hint_for_shot.find(image_id);
  const Hint* hint = it == state->hint_for_shot.end() ? nullptr : &it->second;
  if (camera != nullptr && camera->registered && frame.ok()) result = ExamineShot(*frame, *camera, hint, options.examination);
  if (result.accepted) {
    state->consecutive_failures = 0;
    state->pending_hint.reset();
    if (hint != nullptr && hint->target_face >= 0 && hint->target_face < Icosahedron::kNumFaces)
      ++state->face_attempts[static_cast<size_t>(hint->target_face)];
    return result;
  }
  // Rejected: the same hint again, with the reason first.
  Hint again = hint != nullptr ? *hint : StartHint(state->shots_taken, state->travel_direction, 1.0, options.hints);
  std::string reasons;
  for (const ExaminationResult::Finding& finding : result.findings) reasons += (reasons.empty() ? "" : "; ") + finding.message;
  if (again.move_message.empty()) again.move_message = again.message;
  again.message = "Shot rejected: " + reasons + ". " + again.move_message;
  state->pending_hint = again;
  return result;
}

TriageResult OnShotFailed(const ReconstructionView& view, const GuidanceReport& report, image_id_t image_id,
                          const MatchStatistics& stats, const GuidanceOptions& options, GuidanceState* state) {
  VS_CHECK(state != nullptr);
  ++state->consecutive_failures;
  auto it = state->hint_for_shot.find(image_id);
  const Hint& failed = it == state->hint_for_shot.end() ? report.hint : it->second;
  TriageResult result = TriageFailure(report.has_frame ? &report.frame : nullptr, view, report.shots, report.current,
                                      failed, stats, state->consecutive_failures,
                                      state->travel_direction == 0 ? 1 : state->travel_direction, options.hints,
                                      options.triage);
  state->pending_hint = result.hint;
  return result;
}

}  // namespace viewsphere
