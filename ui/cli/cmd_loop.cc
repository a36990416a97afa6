// `viewsphere capture`, `replay` and `resume`: the guided capture loop on a
// camera, on a recorded folder, or continuing an interrupted session.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <set>

#include "capture/folder_source.h"
#include "capture/session_recorder.h"
#include "recon/sfm/known_poses.h"
#include "ui/cli/commands.h"
#include "ui/session/operator_run.h"
#include "ui/gui/live_app.h"
#include "ui/session/live_capture.h"
#include "ui/session/session_loop.h"
#include "ui/cli/terminal.h"

namespace viewsphere {
namespace {
namespace fs = std::filesystem;

void PrintErr(const std::string& line) {
  std::fprintf(stderr, "%s\n", line.c_str());
  std::fflush(stderr);
}

int RunLoop(CommandContext* context, const LiveCaptureOptions& run) {
  StopSignals signals;
  std::unique_ptr<KeyReader> keys;
  LiveCaptureHooks hooks;
  hooks.info = [](const std::string& line) { PrintErr(line); };
  hooks.warning = [](const std::string& line) { PrintErr(line); };
  hooks.stop_requested = [] { return StopSignals::Requested(); };
  if (run.record.keys) {
    keys = std::make_unique<KeyReader>();
    hooks.poll_key = [&keys] { return keys->Poll(); };
  }
  // Once a second, where the live pose says the camera is.
  std::chrono::steady_clock::time_point printed_at{};
  hooks.on_preview = [&](const Frame&, const LiveView& live) {
    const auto now = std::chrono::steady_clock::now();
    if (!live.pose || run.session.json || run.session.quiet || now - printed_at < std::chrono::seconds(1)) return;
    std::printf("  %s\n", DescribeLive(live, run.session.loop.guidance.hints).c_str());
    std::fflush(stdout);
    printed_at = now;
  };
  const LiveCaptureResult result = RunLiveCapture(run, context->registry, hooks);
  const RecordSummary& summary = result.summary;
  if (!result.started) {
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
  cmd->add_flag_callback(
      "--silhouettes", [options] { options->loop.guidance.UseSilhouettes(); },
      "textureless object: count a face as covered when the shots see it even where SfM finds no points\n"
      "(its shape then comes from `segment` and `hull`); the faces covered only this way are named");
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

// The image files a folder replay reads (its listing without a manifest), in name order.
std::vector<std::string> FolderImages(const std::string& folder) {
  std::vector<std::string> files;
  std::error_code ec;
  for (fs::directory_iterator it(folder, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    std::error_code file_ec;
    if (name.empty() || name[0] == '.' || !it->is_regular_file(file_ec) || !HasImageExtension(name)) continue;
    files.push_back(it->path().string());
  }
  std::sort(files.begin(), files.end(), [](const std::string& a, const std::string& b) {
    return NaturalLess(fs::path(a).filename().string(), fs::path(b).filename().string());
  });
  return files;
}

// --poses: the known cameras, checked against every file of the folder
// before anything is written (a file without a pose, another size, a bad model
// is an error naming the file).
StatusOr<KnownPoses> LoadReplayPoses(const std::string& poses_dir, const std::string& unit, const std::string& folder) {
  VS_RETURN_IF_ERROR(CheckPosesUnit(unit));
  StatusOr<KnownPoses> poses = ReadKnownPoses(fs::absolute(poses_dir).lexically_normal().string());
  if (!poses.ok()) return poses.status();
  StatusOr<KnownPosesMatch> match = MatchKnownPoses(*poses, FolderImages(folder));
  if (!match.ok()) return match.status();
  PrintErr("known poses: " + std::to_string(match->matched) + " files matched by name in " + poses->source_dir +
           (match->unused_names.empty()
                ? std::string()
                : "; " + std::to_string(match->unused_names.size()) + " of its images are not in the folder (ignored)") +
           (unit.empty() ? "; unit unknown (give --poses-unit m|mm for a metric scale)" : "; 1 unit = 1 " + unit));
  return poses;
}

}  // namespace

void AddReplayCommand(CLI::App* app, CommandContext* context) {
  auto run = std::make_shared<LiveCaptureOptions>();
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
  auto poses = std::make_shared<std::string>();
  auto poses_unit = std::make_shared<std::string>();
  cmd->add_option("--poses", *poses,
                  "known cameras: a COLMAP model folder (cameras.txt + images.txt, or .bin; points3D optional) whose\n"
                  "images are named as the files; every file is placed at its pose with its intrinsics, both kept\n"
                  "fixed (only the points are triangulated and adjusted); the model's other images are ignored");
  cmd->add_option("--poses-unit", *poses_unit,
                  "what one unit of --poses is: m or mm (then `measure` takes its scale from the poses)");
  auto gate = std::make_shared<bool>(false);
  cmd->add_flag("--quality-gate", *gate,
                "apply the shot quality gate (sharpness, clipping) to the files; off by default: a recorded folder's "
                "files are its shots, and curated sets often have black backgrounds");
  AddLoopOptions(cmd, &run->session);
  cmd->callback([context, run, folder, strict, gate, poses, poses_unit] {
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
    LiveCaptureOptions replay = *run;
    const std::string absolute = fs::absolute(*folder).lexically_normal().string();
    nlohmann::json poses_record;
    if (!poses_unit->empty() && poses->empty()) {
      context->exit_code = ReportError(Status(StatusCode::kInvalidArgument, "--poses-unit needs --poses MODEL"));
      return;
    }
    if (!poses->empty()) {
      if (!run->record.camera_params.empty()) {
        context->exit_code = ReportError(Status(StatusCode::kInvalidArgument,
                                                "--camera-params and --poses both give the intrinsics; the poses' "
                                                "cameras are used: leave out --camera-params"));
        return;
      }
      StatusOr<KnownPoses> known = LoadReplayPoses(*poses, *poses_unit, absolute);
      if (!known.ok()) {
        context->exit_code = ReportError(known.status());
        return;
      }
      // One camera for every file: the session's intrinsics are that camera (trusted, kept fixed).
      const SparseModel cameras = KnownPosesModel(*known);
      if (cameras.cameras.size() == 1) {
        const CameraIntrinsics& camera = cameras.cameras.begin()->second.intrinsics;
        replay.record.camera_params = camera.model + " " + camera.ParamsString();
      }
      poses_record = {{"source", EscapeNonUtf8(known->source_dir)}, {"unit", *poses_unit}};
      replay.session.known_poses = std::move(*known);
      replay.session.poses_unit = *poses_unit;
    }
    replay.record.camera_uri = "folder:" + absolute;
    replay.record.interval_s = 0.0;
    replay.record.app_options = {{"command", "replay"}, {"folder", absolute}, {"strict", *strict}, {"quality_gate", *gate},
                                 {"silhouettes", replay.session.loop.guidance.UsesSilhouettes()}};
    if (!poses_record.is_null()) replay.record.app_options["poses"] = poses_record;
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
  auto run = std::make_shared<LiveCaptureOptions>();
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
  auto screens = std::make_shared<LiveScreensOptions>();
  auto window = std::make_shared<bool>(false);
  auto script = std::make_shared<std::string>();
  cmd->add_flag("--gui", *window,
                "the capture screen in a window: the camera image with the hint arrow, would/would not register,\n"
                "the icosahedron, the strip of shots; space shoots, a toggles auto, f finishes (needs a display)");
  cmd->add_option("--screenshots", screens->screenshot_dir,
                  "draw the capture screen offscreen (or, with --gui, read it back from the window) into this folder\n"
                  "when --script asks");
  cmd->add_option("--script", *script, "GUI script (JSON {\"steps\": [...]}, see docs/gui.md); waits time out");
  cmd->add_option("--script-timeout", screens->wait_timeout_s, "seconds a script's wait may take")->capture_default_str();
  AddLoopOptions(cmd, &run->session);
  cmd->callback([context, run, screens, window, script] {
    if (Status check = run->session.Check(); !check.ok()) {
      context->exit_code = ReportError(check);
      return;
    }
    if (Status check = run->auto_shoot.Check(); !check.ok()) {
      context->exit_code = ReportError(check);
      return;
    }
    LiveCaptureOptions capture = *run;
    capture.record.app_options = {{"command", "capture"},
                                  {"silhouettes", capture.session.loop.guidance.UsesSilhouettes()}};
    if (!*window && script->empty() && screens->screenshot_dir.empty()) {
      context->exit_code = RunLoop(context, capture);
      return;
    }
    context->exit_code = RunCaptureScreens(context, capture, *screens, *window, *script);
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
    LiveCaptureOptions run;
    run.session = *options;
    run.catch_up = true;
    run.record.session_dir = *dir;
    run.record.camera_uri = snapshot.header.camera.uri;
    run.record.app_options = origin.app;
    if (origin.app.is_object() && origin.app.value("silhouettes", false)) run.session.loop.guidance.UseSilhouettes();
    if (origin.record.is_object()) run.record.camera_params = origin.record.value("camera_params", std::string());
    if (origin.app.is_object() && origin.app.contains("poses")) {
      // The session's own copy of the known poses (SESSION/poses/), not the folder they came from.
      StatusOr<KnownPoses> known = ReadSessionPoses(*dir);
      StatusOr<std::optional<SessionPosesInfo>> info = ReadSessionPosesInfo(*dir);
      if (!known.ok() || !info.ok()) {
        context->exit_code = ReportError(!known.ok() ? known.status() : info.status());
        return;
      }
      run.session.known_poses = std::move(*known);
      if (*info) run.session.poses_unit = (*info)->unit;
    }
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

int RunCaptureScreens(CommandContext* context, const LiveCaptureOptions& run, LiveScreensOptions screens, bool window,
                      const std::string& script) {
  if (!script.empty()) {
    StatusOr<std::vector<GuiScriptStep>> steps = ReadGuiScript(script);
    if (!steps.ok()) return ReportError(steps.status());
    screens.script = std::move(*steps);
  }
  screens.auto_shoot = run.auto_trigger;
  if (Status check = screens.Check(); !check.ok()) return ReportError(check);
  std::unique_ptr<GlfwWindow> opened;
  std::unique_ptr<GlContext> headless;
  if (window) {
    StatusOr<std::unique_ptr<GlfwWindow>> made =
        GlfwWindow::Open(screens.width, screens.height, "viewsphere capture: " + run.record.session_dir);
    if (!made.ok()) return ReportError(made.status());
    opened = std::move(*made);
  } else {
    StatusOr<std::unique_ptr<GlContext>> made = CreateHeadlessGlContext();
    if (!made.ok()) return ReportError(made.status());
    headless = std::move(*made);
  }
  StopSignals signals;
  StatusOr<LiveScreensResult> result = RunLiveScreens(run, context->registry, screens, std::move(opened),
                                                      std::move(headless), [] { return StopSignals::Requested(); });
  if (!result.ok()) return ReportError(result.status());
  const RecordSummary& summary = result->capture.summary;
  std::printf("screens: %d drawn, %d screenshots; %d shots saved in %s\n", result->frames_drawn,
              result->screenshots_written, summary.session_shots, run.record.session_dir.c_str());
  if (!result->capture.started) {
    if (!summary.status.ok()) return ReportError(summary.status);
    return ReportError(Status(StatusCode::kNotFound, run.record.camera_uri + " gave no shot; nothing to reconstruct"));
  }
  if (!summary.status.ok()) return ReportError(summary.status);
  if (!result->script.ok()) return ReportError(result->script);
  return 0;
}

}  // namespace viewsphere
