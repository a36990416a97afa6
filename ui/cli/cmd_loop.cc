// `viewsphere capture`, `replay` and `resume`: the guided capture loop on a
// camera, on a recorded folder, or continuing an interrupted session.
#include <chrono>
#include <cmath>
#include <optional>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <set>

#include "capture/session_recorder.h"
#include "guidance/auto_shoot.h"
#include "guidance/shot_worker.h"
#include "recon/sfm/live_localizer.h"
#include "ui/cli/commands.h"
#include "ui/session/operator_run.h"
#include "ui/session/session_loop.h"
#include "ui/cli/terminal.h"

namespace viewsphere {
namespace {
namespace fs = std::filesystem;

void PrintErr(const std::string& line) {
  std::fprintf(stderr, "%s\n", line.c_str());
  std::fflush(stderr);
}

// How a loop over a frame source runs.
struct LoopRun {
  RecordOptions record;
  SessionLoopOptions session;
  // Replays: every shot is processed before the next frame is read (JSON lines
  // in order, latency per shot). Live cameras: SfM on a worker thread.
  bool synchronous = false;
  // Resume: re-run the SfM over the saved shots before new frames.
  bool catch_up = false;
  // Resumed replays skip the input files the session already holds.
  std::set<std::string> skip_sources;
  // Live cameras: shoot automatically when the live pose is at the hint and
  // predicts the shot would register (instead of the interval).
  bool auto_trigger = false;
  // ... within these tolerances of the hint's target.
  AutoShootOptions auto_shoot;
};

// What the preview shows between shots: the live pose against the hint.
struct LiveView {
  std::optional<LivePose> pose;
  std::chrono::steady_clock::time_point localized_at{}, printed_at{}, shot_at{};
  Hint hint;
  bool has_frame = false;
  ObjectFrame frame;
};

// "live: azimuth 35°, elevation 20°, 3.1 radii; move right 12° ...; a shot now would register"
std::string DescribeLive(const LiveView& view, const HintOptions& options) {
  if (!view.pose) return "live: no model to localize against yet";
  const LivePose& pose = *view.pose;
  if (!pose.localized) return "live: not localized (" + pose.message + ")";
  std::string line = "live:";
  if (view.has_frame) {
    const SphericalPose here = view.frame.CameraSpherical(pose.cam_from_world);
    char text[160];
    std::snprintf(text, sizeof(text), " azimuth %.0f°, elevation %.0f°, %.1f radii", here.azimuth_deg,
                  here.elevation_deg, here.distance);
    line += text;
    if (view.hint.has_target) line += "; to the hint: " + DescribeMove(here, view.hint.target, options);
  }
  return line + (pose.would_register ? "; a shot now would register" : "; a shot now would NOT register: " + pose.message);
}

bool AtHint(const LiveView& view, const LoopRun& run) {
  return DecideAutoShoot(view.pose ? &*view.pose : nullptr, view.has_frame ? &view.frame : nullptr, view.hint,
                         run.auto_shoot)
      .shoot;
}

int RunLoop(CommandContext* context, const LoopRun& run) {
  StopSignals signals;
  std::unique_ptr<KeyReader> keys;
  SessionLoop session(run.record.session_dir, run.session);
  std::unique_ptr<ShotWorker> worker;
  std::map<int, ShotRecord> submitted;  // shot id -> record, for the worker's completions
  // Live pose: the index is rebuilt on the worker thread after each shot and
  // read by the recording thread for every preview frame (LiveLocalizer is
  // made for exactly these two threads).
  LiveLocalizer localizer;
  LiveView live;
  // Guidance has nothing left to hint (from the worker's last completion; the
  // loop itself belongs to the worker thread while it runs).
  bool finished = false;
  const auto live_period = std::chrono::milliseconds(200);  // 5 Hz

  auto apply_completions = [&](SessionStore* store) -> Status {
    if (!worker) return Status::Ok();
    for (ShotWorker::Completion& done : worker->Poll()) {
      VS_RETURN_IF_ERROR(session.Record(store, submitted.at(done.shot_id), done.outcome, done.after));
      finished = done.after.finished;
      submitted.erase(done.shot_id);
      if (done.outcome.ok()) {
        live.hint = done.outcome->next_hint;
        live.has_frame = done.outcome->has_frame;
        live.frame = done.outcome->frame;
      }
    }
    return Status::Ok();
  };

  RecordEvents events;
  events.info = [](const std::string& line) { PrintErr(line); };
  events.warning = [](const std::string& line) { PrintErr(line); };
  events.stop_requested = [&] {
    if (StopSignals::Requested()) return true;
    // A live session ends when guidance has nothing left to hint.
    return !run.synchronous && session.started() && finished && (!worker || worker->Pending() == 0);
  };
  if (run.record.keys) {
    keys = std::make_unique<KeyReader>();
    events.poll_key = [&keys] { return keys->Poll(); };
  }
  if (!run.skip_sources.empty())
    events.shot_due = [&run](const Frame& frame) { return run.skip_sources.count(frame.source_name) == 0; };
  if (!run.synchronous) {
    events.on_frame = [&](const Frame& frame) {
      const auto now = std::chrono::steady_clock::now();
      if (!localizer.HasIndex() || now - live.localized_at < live_period) return;
      StatusOr<LivePose> pose = localizer.Localize(frame.image);
      live.localized_at = now;
      if (pose.ok()) live.pose = *pose;
      if (now - live.printed_at >= std::chrono::seconds(1) && !run.session.json && !run.session.quiet) {
        std::printf("  %s\n", DescribeLive(live, run.session.loop.guidance.hints).c_str());
        std::fflush(stdout);
        live.printed_at = now;
      }
    };
  }
  if (run.auto_trigger) {
    events.shot_due = [&](const Frame&) {
      const auto now = std::chrono::steady_clock::now();
      // Until a model exists there is nothing to localize against: shoot on the interval.
      const bool no_model = !localizer.HasIndex();
      const double interval = run.record.interval_s > 0 ? run.record.interval_s : 1.0;
      const bool due = (no_model && now - live.shot_at >= std::chrono::duration<double>(interval)) ||
                       (!no_model && worker && worker->Pending() == 0 && AtHint(live, run) &&
                        now - live.shot_at >= std::chrono::seconds(1));
      if (due) live.shot_at = now;
      return due;
    };
  }
  events.on_store = [&](SessionStore* store, const ShotRecord* saved, bool final) -> Status {
    if (!session.started()) {
      VS_RETURN_IF_ERROR(session.Start(store->header()));
      if (run.catch_up) VS_RETURN_IF_ERROR(session.CatchUp(store));
      finished = session.loop()->Finished();  // no worker yet: the loop is this thread's
      if (!run.synchronous)
        worker = std::make_unique<ShotWorker>(session.loop(), [&localizer](const CaptureLoop& loop, const ShotWorker::Completion&) {
          if (loop.sfm().HasModel()) (void)localizer.Update(loop.sfm());
        });
    }
    if (saved != nullptr) {
      if (run.synchronous) {
        VS_RETURN_IF_ERROR(session.Process(store, *saved));
      } else {
        submitted[saved->id] = *saved;
        worker->Submit(saved->id, session.PathOf(*saved), session.NameOf(*saved));
      }
    }
    if (final && worker) worker->Drain();
    VS_RETURN_IF_ERROR(apply_completions(store));
    if (final) return session.Finish(store);
    return Status::Ok();
  };

  const RecordSummary summary = RecordShots(run.record, context->registry, events);
  if (!session.started()) {
    // Nothing was recorded (bad camera, busy session, ...).
    if (!summary.status.ok()) return ReportError(summary.status);
    return ReportError(Status(StatusCode::kNotFound, run.record.camera_uri + " gave no shot; nothing to reconstruct"));
  }
  if (summary.interrupted) PrintErr("stopped early; the session is saved, continue it with `viewsphere resume " +
                                    run.record.session_dir + "`");
  // The model was written before the session closed (RecordEvents::on_store, final).
  if (!summary.status.ok()) return ReportError(summary.status);
  return 0;
}

// A replay without the gate: every file is a shot.
void DisableQualityGate(QualityGateOptions* quality) {
  quality->min_relative_sharpness = 0.0;
  quality->max_clipped_high = 1.0;
  quality->max_clipped_low = 1.0;
}

// Options every loop command shares.
void AddLoopOptions(CLI::App* cmd, SessionLoopOptions* options) {
  cmd->add_flag("--json", options->json, "one JSON object per shot and a summary line on stdout");
  cmd->add_option("--max-partners", options->loop.max_match_partners, "match each shot with at most this many shots")
      ->capture_default_str();
  cmd->add_option("--global-ba-every", options->loop.sfm.global_ba_every,
                  "global bundle adjustment after this many registrations")
      ->capture_default_str();
  cmd->add_flag("--no-colmap{false}", options->loop.final_colmap_adjust,
                "skip COLMAP's bundle_adjuster at the end (the in-process adjustment stays)");
  cmd->add_option("--colmap-timeout", options->colmap_timeout_s, "seconds colmap may run at the end")
      ->capture_default_str();
}

// Reads `viewsphere resume`'s view of a session: the command that made it.
struct SessionOrigin {
  std::string command;  // "replay", "capture", "demo", or "record"/"" for plain recordings
  nlohmann::json app;   // the app options it recorded
  nlohmann::json record;  // the recorder's options (camera, intrinsics inputs, ...)
};

SessionOrigin OriginOf(const SessionSnapshot& snapshot) {
  SessionOrigin origin;
  origin.record = snapshot.header.options;
  if (origin.record.is_object() && origin.record.contains("app") && origin.record["app"].is_object()) {
    origin.app = origin.record["app"];
    origin.command = origin.app.value("command", std::string());
  }
  return origin;
}

}  // namespace

void AddReplayCommand(CLI::App* app, CommandContext* context) {
  auto run = std::make_shared<LoopRun>();
  auto folder = std::make_shared<std::string>();
  auto strict = std::make_shared<bool>(false);
  CLI::App* cmd = app->add_subcommand(
      "replay",
      "Feed a recorded folder of images as shots, in name order, through the guided loop (SfM per shot,\n"
      "examinations, failure triage, hints); writes the model to DIR/model (COLMAP binary, images named as the\n"
      "input files). The shots were not taken with our hints: \"far from the hint\" is reported but rejects only\n"
      "with --strict; facing away and upside down reject.");
  cmd->add_option("folder", *folder, "folder of images (png, jpg, ...)")->required();
  cmd->add_option("--session", run->record.session_dir, "new session folder")->required();
  cmd->add_option("--camera-params", run->record.camera_params,
                  "known intrinsics, COLMAP model and parameters, e.g. \"PINHOLE 520,520,320,240\" (kept fixed)");
  cmd->add_flag("--strict", *strict, "reject shots far from the hint too");
  auto gate = std::make_shared<bool>(false);
  cmd->add_flag("--quality-gate", *gate,
                "apply the shot quality gate (sharpness, clipping) to the files; off by default: a recorded folder's "
                "files are its shots, and curated sets often have black backgrounds");
  AddLoopOptions(cmd, &run->session);
  cmd->callback([context, run, folder, strict, gate] {
    if (Status check = run->session.Check(); !check.ok()) {
      context->exit_code = ReportError(check);
      return;
    }
    std::error_code ec;
    if (!fs::is_directory(*folder, ec)) {
      context->exit_code = ReportError(Status(StatusCode::kNotFound, *folder + " is not a folder of images"));
      return;
    }
    if (SessionStore::Exists(run->record.session_dir)) {
      context->exit_code = ReportError(
          Status(StatusCode::kFailedPrecondition, run->record.session_dir +
                                                      " already holds a session; continue it with `viewsphere resume " +
                                                      run->record.session_dir + "` or choose a new folder"));
      return;
    }
    LoopRun replay = *run;
    const std::string absolute = fs::absolute(*folder).lexically_normal().string();
    replay.record.camera_uri = "folder:" + absolute;
    replay.record.interval_s = 0.0;
    replay.record.app_options = {{"command", "replay"}, {"folder", absolute}, {"strict", *strict}, {"quality_gate", *gate}};
    if (!*gate) DisableQualityGate(&replay.record.quality);
    replay.session.originals_dir = absolute;
    replay.session.loop.guidance.examination.reject_off_hint = *strict;
    replay.session.loop.hints_followed = false;
    replay.session.loop.retry_failed_at_finish = true;
    replay.session.loop.retry_failed_after_registration = true;
    replay.synchronous = true;
    context->exit_code = RunLoop(context, replay);
  });
}

void AddCaptureCommand(CLI::App* app, CommandContext* context) {
  auto run = std::make_shared<LoopRun>();
  CLI::App* cmd = app->add_subcommand(
      "capture",
      "Guided capture from a camera: every shot is saved to the session and added to the SfM model on a worker\n"
      "thread while the preview runs; the terminal shows the next target (azimuth, elevation, distance), the\n"
      "move in words, each rejection's reason and the per-face coverage. Shoots on space/enter with --keys,\n"
      "else every --interval seconds. Ends when the object is covered, on q or Ctrl-C (the session is saved;\n"
      "`viewsphere resume DIR` continues it). The model goes to DIR/model.");
  cmd->add_option("--camera", run->record.camera_uri,
                  "frame source URI: aravis:<device>, v4l2:/dev/videoN, libcamera:<id>, synthetic:<scene>, ...")
      ->required();
  cmd->add_option("--session", run->record.session_dir, "session folder (created if missing)")->required();
  cmd->add_option("--count", run->record.count, "stop after this many shots; 0 = until covered or q/Ctrl-C")
      ->capture_default_str();
  cmd->add_option("--interval", run->record.interval_s, "seconds between automatic shots (default 1)");
  cmd->add_flag("--keys", run->record.keys, "shoot on space or enter; q quits");
  cmd->add_flag("--auto", run->auto_trigger,
                "shoot automatically when the live pose is at the hint and predicts the shot would register");
  cmd->add_option("--auto-tolerance", run->auto_shoot.tolerance_deg,
                  "--auto: degrees of azimuth/elevation from the hint")
      ->capture_default_str();
  cmd->add_option("--camera-params", run->record.camera_params,
                  "known intrinsics, e.g. \"PINHOLE 520,520,320,240\" (kept fixed)");
  cmd->add_option("--calibration", run->record.calibration_file, "calibration JSON from 'viewsphere calibrate'");
  cmd->add_option("--width", run->record.width, "requested image width");
  cmd->add_option("--height", run->record.height, "requested image height");
  cmd->add_flag("--no-motion-check{false}", run->record.check_motion, "do not reject frames for camera motion");
  AddLoopOptions(cmd, &run->session);
  cmd->callback([context, run] {
    if (Status check = run->session.Check(); !check.ok()) {
      context->exit_code = ReportError(check);
      return;
    }
    if (Status check = run->auto_shoot.Check(); !check.ok()) {
      context->exit_code = ReportError(check);
      return;
    }
    LoopRun capture = *run;
    capture.record.app_options = {{"command", "capture"}};
    context->exit_code = RunLoop(context, capture);
  });
}

void AddResumeCommand(CLI::App* app, CommandContext* context) {
  auto dir = std::make_shared<std::string>();
  auto options = std::make_shared<SessionLoopOptions>();
  CLI::App* cmd = app->add_subcommand(
      "resume",
      "Continue an interrupted session: the SfM is re-run over every saved shot (the model is derived from\n"
      "them), then the session goes on the way it was started: a replay with the input files it has not saved\n"
      "yet, a capture with its camera, a demo with the simulated operator. A plain `record` session is\n"
      "reconstructed. The model goes to DIR/model.");
  cmd->add_option("session", *dir, "session folder")->required();
  AddLoopOptions(cmd, options.get());
  cmd->callback([context, dir, options] {
    if (Status check = (*options).Check(); !check.ok()) {
      context->exit_code = ReportError(check);
      return;
    }
    const SessionSnapshot snapshot = VerifySession(*dir);
    if (!snapshot.status().ok()) {
      context->exit_code = ReportError(snapshot.status());
      return;
    }
    const SessionOrigin origin = OriginOf(snapshot);
    if (origin.command == "demo") {
      context->exit_code = ResumeDemo(context, *dir, *options);
      return;
    }
    LoopRun run;
    run.session = *options;
    run.catch_up = true;
    run.record.session_dir = *dir;
    run.record.camera_uri = snapshot.header.camera.uri;
    run.record.app_options = origin.app;
    if (origin.record.is_object()) run.record.camera_params = origin.record.value("camera_params", std::string());
    std::error_code ec;
    if (origin.command == "replay") {
      const std::string folder = origin.app.value("folder", std::string());
      run.session.originals_dir = folder;
      run.session.loop.guidance.examination.reject_off_hint = origin.app.value("strict", false);
      run.session.loop.hints_followed = false;
      run.session.loop.retry_failed_at_finish = true;
      run.session.loop.retry_failed_after_registration = true;
      run.synchronous = true;
      run.record.interval_s = 0.0;
      if (!origin.app.value("quality_gate", false)) DisableQualityGate(&run.record.quality);
      for (const ShotRecord& shot : snapshot.shots) run.skip_sources.insert(shot.source_name);
      if (fs::is_directory(folder, ec)) {
        context->exit_code = RunLoop(context, run);
        return;
      }
      PrintErr("warning: the replayed folder " + folder + " is gone; reconstructing the saved shots only");
    } else if (origin.command == "capture") {
      context->exit_code = RunLoop(context, run);
      return;
    }
    // A recording (or a replay whose folder is gone): reconstruct the saved shots.
    auto store = SessionStore::Open(*dir, SessionStoreOptions());
    if (!store.ok()) {
      context->exit_code = ReportError(store.status());
      return;
    }
    run.session.loop.hints_followed = false;  // a recording was not taken for our hints
    run.session.loop.retry_failed_at_finish = true;
    run.session.loop.retry_failed_after_registration = true;
    SessionLoop session(*dir, run.session);
    Status status = session.Start((*store)->header());
    if (status.ok()) status = session.CatchUp(store->get());
    if (status.ok()) status = session.Finish(store->get());
    Status closed = (*store)->Close();
    if (status.ok()) status = closed;
    context->exit_code = status.ok() ? 0 : ReportError(status);
  });
}

}  // namespace viewsphere
