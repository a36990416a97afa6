// `viewsphere record`: saves quality-checked shots from a camera or replay
// into a crash-safe session folder.

#include <cstdio>
#include <memory>

#include "capture/session_recorder.h"
#include "ui/cli/commands.h"
#include "ui/cli/terminal.h"

namespace viewsphere {

namespace {

void PrintLine(FILE* stream, const std::string& line) {
  std::fprintf(stream, "%s\n", line.c_str());
  std::fflush(stream);  // a killed recorder has printed exactly what it saved
}

void PrintSummary(const RecordSummary& summary) {
  std::string line = "recorded " + std::to_string(summary.shots_saved) + " shot" +
                     (summary.shots_saved == 1 ? "" : "s") + " into " + summary.session_dir + " (" +
                     std::to_string(summary.session_shots) + " in the session)";
  if (summary.frames_rejected > 0) {
    line += "; " + std::to_string(summary.frames_rejected) + " frames rejected (";
    bool first = true;
    for (const auto& [verdict, n] : summary.rejected_by_verdict) {
      line += (first ? "" : ", ") + verdict + " " + std::to_string(n);
      first = false;
    }
    line += ")";
  }
  if (summary.bad_input_count > 0)
    line += "; " + std::to_string(summary.bad_input_count) + " unreadable input file" +
            (summary.bad_input_count == 1 ? "" : "s");
  if (summary.interrupted) line += "; stopped early, the session is saved";
  PrintLine(stdout, line);
}

}  // namespace

void AddRecordCommand(CLI::App* app, CommandContext* context) {
  auto options = std::make_shared<RecordOptions>();
  CLI::App* cmd = app->add_subcommand(
      "record",
      "Save quality-checked shots from a camera or a replay into a session folder.\n"
      "Every frame goes through the quality gate (sharpness, exposure, motion); frames it rejects while a shot\n"
      "is due are reported with the reason and not saved. Shots are JPEG files with EXIF (an exact focal prior\n"
      "for COLMAP when intrinsics are known) in DIR/shots/; an existing session is continued. Ctrl-C finishes the\n"
      "current save and stops; nothing saved is ever lost.\n"
      "Intrinsics: --camera-params, else --calibration, else the camera's pixel pitch with --lens-focal-mm,\n"
      "else the replayed files' EXIF, else none (COLMAP then guesses the focal length).");
  cmd->add_option("--camera", options->camera_uri,
                  "frame source URI: aravis:<device>, v4l2:/dev/videoN, libcamera:<id>, folder:<dir>, video:<file>")
      ->required();
  cmd->add_option("--session", options->session_dir, "session folder (created if missing, continued if it exists)")
      ->required();
  cmd->add_option("--count", options->count, "shots to add in this run; 0 = until the stream ends or q/Ctrl-C")
      ->capture_default_str();
  cmd->add_option("--interval", options->interval_s,
                  "seconds between shots (default: every frame for folder:/video: replays, counted on their frame "
                  "timestamps; 1 s for live cameras)");
  cmd->add_option("--camera-params", options->camera_params,
                  "known intrinsics, COLMAP model and parameters, e.g. \"PINHOLE 520,520,320,240\"");
  cmd->add_option("--calibration", options->calibration_file, "calibration JSON from 'viewsphere calibrate'");
  cmd->add_option("--lens-focal-mm", options->lens_focal_length_mm,
                  "lens focal length in mm; with the pixel pitch a GenICam camera reports it gives intrinsics");
  cmd->add_option("--width", options->width, "requested image width (default: the camera's)");
  cmd->add_option("--height", options->height, "requested image height (default: the camera's)");
  cmd->add_option("--pixel-format", options->pixel_format, "requested wire format, e.g. Mono8, RGB8, BayerRG8, YUYV");
  cmd->add_option("--fps", options->frame_rate, "requested frame rate (default: the camera's)");
  cmd->add_flag("--no-lock{false}", options->lock_controls,
                "leave exposure, gain, focus and white balance on auto (default: locked for the session)");
  cmd->add_option("--jpeg-quality", options->jpeg_quality, "JPEG quality of the shots, 1..100")
      ->capture_default_str();
  cmd->add_flag("--keys", options->keys,
                "shoot when space or enter is pressed in the terminal; q quits (from a pipe: the same "
                "characters, and its end quits)");
  CLI::Option* max_motion =
      cmd->add_option("--max-motion", options->quality.max_motion_px,
                      "quality gate: largest shift between consecutive frames, pixels at 640 px width (checked for "
                      "live cameras and videos; for folder: replays only when given)")
          ->capture_default_str();
  auto no_motion = std::make_shared<bool>(false);
  cmd->add_flag("--no-motion-check", *no_motion, "do not reject frames for camera motion")->excludes(max_motion);
  cmd->add_option("--min-sharpness", options->quality.min_relative_sharpness,
                  "quality gate: least sharpness relative to the recent frames' median, 0..1")
      ->capture_default_str();
  cmd->callback([context, options, max_motion, no_motion] {
    if (max_motion->count() > 0) options->check_motion = true;
    if (*no_motion) options->check_motion = false;
    StopSignals signals;
    std::unique_ptr<KeyReader> keys;
    RecordEvents events;
    events.info = [](const std::string& line) { PrintLine(stdout, line); };
    events.warning = [](const std::string& line) { PrintLine(stderr, line); };
    events.stop_requested = [] { return StopSignals::Requested(); };
    if (options->keys) {
      keys = std::make_unique<KeyReader>();
      events.poll_key = [&keys] { return keys->Poll(); };
      PrintLine(stdout, "press space or enter to take a shot, q to quit");
    }
    RecordSummary summary = RecordShots(*options, context->registry, events);
    keys.reset();
    if (summary.frames_seen > 0 || summary.resumed) PrintSummary(summary);
    context->exit_code = summary.status.ok() ? 0 : ReportError(summary.status);
  });
}

}  // namespace viewsphere
