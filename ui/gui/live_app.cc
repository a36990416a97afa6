#include "ui/gui/live_app.h"

#include <atomic>
#include <chrono>
#include <filesystem>
#include <map>
#include <mutex>
#include <thread>
#include <utility>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "guidance/auto_shoot.h"
#include "ui/gui/gui_context.h"

namespace viewsphere {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// What the recording thread tells the screen, and what the screen asks of it.
struct Mailbox {
  std::mutex mutex;
  cv::Mat preview;
  Clock::time_point preview_at{};
  LiveView live;
  std::optional<LoopSnapshot> after;  // the loop after the last completed shot
  std::shared_ptr<const CaptureModelView> model;  // rebuilt once per outcome, never per frame
  std::map<int, ShotTile> tiles;      // by shot id
  int outcomes = 0;
  std::optional<ShotStatus> last_status;
  std::string last_message;
  bool shoot = false;   // asked for, not yet taken
  bool finish = false;
  std::optional<int> remove;  // a shot to take back out (kUndoLastShot: the newest), not yet taken
  int removals = 0;           // removal requests the loop has answered
};

// The model view from the loop's snapshot: its preview of the sparse points
// and the registered images' poses, copied on the worker thread after the shot.
std::shared_ptr<const CaptureModelView> ModelViewOfSnapshot(const LoopSnapshot& after) {
  if (!after.model) return nullptr;
  auto view = std::make_shared<CaptureModelView>();
  view->points = after.model->points;
  view->colors = after.model->colors;
  const Eigen::Vector3i c = ModelViewCameraColor();
  for (const Rigid3d& cam_from_world : after.model->cam_from_world) {
    FigureCamera camera;
    camera.cam_from_world = cam_from_world;
    if (after.camera.height > 0) {
      camera.width_over_height = static_cast<double>(after.camera.width) / after.camera.height;
      camera.focal_over_height = after.camera.fy() / after.camera.height;
    }
    camera.color = c.cast<float>() / 255.0f;
    view->cameras.push_back(camera);
  }
  return view;
}

}  // namespace

Status LiveScreensOptions::Check() const {
  if (width < 640 || height < 480) return Status(StatusCode::kInvalidArgument, "the capture screen needs 640x480");
  if (!(fps > 0.0 && fps <= 240.0)) return Status(StatusCode::kInvalidArgument, "screen fps must be in (0, 240]");
  if (!(wait_timeout_s > 0.0)) return Status(StatusCode::kInvalidArgument, "script wait timeout must be > 0");
  for (const GuiScriptStep& step : script)
    if (step.kind == GuiScriptStep::Kind::kScreenshot && screenshot_dir.empty())
      return Status(StatusCode::kInvalidArgument, "the GUI script takes screenshots: give --screenshots DIR");
  return Status::Ok();
}

StatusOr<LiveScreensResult> RunLiveScreens(const LiveCaptureOptions& capture, const SourceRegistry& registry,
                                           const LiveScreensOptions& options, std::unique_ptr<GlfwWindow> window,
                                           std::unique_ptr<GlContext> headless,
                                           const std::function<bool()>& stop_requested) {
  VS_RETURN_IF_ERROR(options.Check());
  GlfwWindow* shown = window.get();
  StatusOr<std::unique_ptr<GuiContext>> gui =
      window ? MakeGuiContext(std::unique_ptr<GlContext>(std::move(window))) : MakeGuiContext(std::move(headless));
  VS_RETURN_IF_ERROR(gui.status());
  if (!options.screenshot_dir.empty()) {
    std::error_code ec;
    fs::create_directories(options.screenshot_dir, ec);
    if (ec) return Status(StatusCode::kIoError, options.screenshot_dir + ": " + ec.message());
  }
  CaptureScreen screen((*gui)->layer.get(), (*gui)->renderer.get());

  // The loop on its own thread; shots only when the screen asks.
  Mailbox box;
  LiveCaptureOptions run = capture;
  run.record.keys = true;
  run.auto_trigger = false;  // auto-shoot is the screen's (it can be toggled)
  run.session.quiet = true;  // the screen shows the outcomes
  LiveCaptureHooks hooks;
  hooks.stop_requested = [&] {
    std::lock_guard<std::mutex> lock(box.mutex);
    return box.finish || (stop_requested && stop_requested());
  };
  hooks.poll_key = [&] {
    std::lock_guard<std::mutex> lock(box.mutex);
    if (box.finish) return RecordKey::kQuit;
    if (!box.shoot) return RecordKey::kNone;
    box.shoot = false;
    return RecordKey::kShoot;
  };
  hooks.on_preview = [&](const Frame& frame, const LiveView& live) {
    std::lock_guard<std::mutex> lock(box.mutex);
    frame.image.copyTo(box.preview);
    box.preview_at = Clock::now();
    box.live = live;
  };
  const std::string session_dir = capture.record.session_dir;
  hooks.on_saved = [&](const ShotRecord& shot) {
    if (options.on_saved) options.on_saved(shot);
    ShotTile tile;
    tile.id = shot.id;
    tile.status = shot.status;
    tile.thumbnail = LoadShotThumbnail(session_dir, shot);
    tile.file_name = std::filesystem::path(shot.file).filename().string();
    tile.source_name = shot.source_name;
    std::lock_guard<std::mutex> lock(box.mutex);
    box.tiles[shot.id] = tile;
  };
  hooks.on_outcome = [&](const ShotRecord& shot, const StatusOr<ShotOutcome>& outcome, const LoopSnapshot& after) {
    std::shared_ptr<const CaptureModelView> model = ModelViewOfSnapshot(after);
    std::lock_guard<std::mutex> lock(box.mutex);
    ShotTile& tile = box.tiles[shot.id];
    tile.id = shot.id;
    tile.status = shot.status;
    tile.reason = shot.reason;
    // Earlier shots that registered through this one (the first shot, once its partner came).
    if (outcome.ok())
      for (const std::string& name : outcome->also_registered)
        for (auto& [id, other] : box.tiles)
          if (other.file_name == name || (!other.source_name.empty() && other.source_name == name)) {
            other.status = ShotStatus::kRegistered;
            other.reason.clear();
          }
    box.after = after;
    box.model = std::move(model);
    ++box.outcomes;
    box.last_status = shot.status;
    box.last_message = ShotOutcomeLine(shot);
    if (!outcome.ok()) box.last_message += " (" + outcome.status().message() + ")";
    if (outcome.ok()) {
      // The next preview brings these too; the screen should not show the old hint meanwhile.
      box.live.hint = outcome->next_hint;
      box.live.has_frame = outcome->has_frame;
      box.live.frame = outcome->frame;
    }
  };
  hooks.poll_removal = [&] {
    std::lock_guard<std::mutex> lock(box.mutex);
    return std::exchange(box.remove, std::nullopt);
  };
  hooks.on_removed = [&](const StatusOr<ShotRemoval>& removal, const std::vector<ShotRecord>& shots,
                         const LoopSnapshot& after) {
    std::shared_ptr<const CaptureModelView> model = ModelViewOfSnapshot(after);
    std::lock_guard<std::mutex> lock(box.mutex);
    box.model = std::move(model);
    // The rebuild may have changed any shot's status, not only the removed one's.
    for (const ShotRecord& shot : shots) {
      ShotTile& tile = box.tiles[shot.id];
      tile.id = shot.id;
      tile.status = shot.status;
      tile.reason = shot.reason;
    }
    box.after = after;
    ++box.removals;
    box.last_status = removal.ok() ? std::optional<ShotStatus>(ShotStatus::kRemoved) : std::nullopt;
    box.last_message = removal.ok() ? removal->message : "cannot remove: " + removal.status().message();
    box.live.hint = after.report.hint;
    box.live.has_frame = after.report.has_frame;
    box.live.frame = after.report.frame;
    box.live.pose.reset();
  };
  std::atomic<bool> capture_done{false};
  LiveCaptureResult captured;
  std::thread loop_thread([&] {
    captured = RunLiveCapture(run, registry, hooks);
    capture_done = true;
  });

  LiveScreensResult result;
  GuiScriptRunner script(options.script);
  bool auto_shoot = options.auto_shoot;
  Clock::time_point last_shot_request{}, wait_started = Clock::now();
  // Judged once per camera frame, not per screen frame: a frame shown twice
  // must not count twice in the recent sharpness.
  LiveFeedbackOptions feedback_options;
  feedback_options.examination = capture.session.loop.guidance.examination;
  LiveFeedback feedback(feedback_options);
  std::vector<LiveFeedbackItem> feedback_items;
  Clock::time_point feedback_preview_at{};
  const auto period = std::chrono::duration<double>(1.0 / options.fps);
  Status status = Status::Ok();
  while (!capture_done) {
    const auto frame_start = Clock::now();
    CaptureScreenData data;
    GuiScriptState state;
    Clock::time_point preview_at{};
    CameraIntrinsics camera;
    {
      std::lock_guard<std::mutex> lock(box.mutex);
      data.preview = box.preview.clone();
      preview_at = box.preview_at;
      data.live = box.live.pose;
      data.hint = box.live.hint;
      data.has_frame = box.live.has_frame;
      data.frame = box.live.frame;
      if (box.after) {
        data.faces = box.after->report.faces;
        camera = box.after->camera;
        data.complete = box.after->complete;
        data.model = box.model;
        data.model_revision = static_cast<uint64_t>(box.outcomes + box.removals);  // a removal rebuilds it too
        if (!data.has_frame && box.after->report.has_frame) {
          data.has_frame = true;
          data.frame = box.after->report.frame;
        }
      }
      for (const auto& [id, tile] : box.tiles) data.shots.push_back(tile);
      data.last_status = box.last_status;
      data.last_message = box.last_message;
      state.preview = !box.preview.empty();
      state.shots = static_cast<int>(box.tiles.size());
      state.outcomes = box.outcomes;
      state.registered = box.after ? box.after->num_registered : 0;
      state.removals = box.removals;
      state.model = data.has_frame;
      state.complete = data.complete;
    }
    data.auto_shoot = auto_shoot;
    data.can_remove_shots = true;
    if (!data.preview.empty() && preview_at != feedback_preview_at) {
      feedback_items = feedback
                           .Evaluate(data.preview, data.live ? &*data.live : nullptr,
                                     data.has_frame ? &data.frame : nullptr, data.hint, &camera)
                           .items;
      feedback_preview_at = preview_at;
    }
    data.feedback = feedback_items;

    // The script's next step, or the person's input.
    GuiInput input;
    const GuiScriptStep* step = script.Next(state);
    bool screenshot = false;
    std::string screenshot_file;
    if (step) {
      wait_started = Clock::now();
      if (step->kind == GuiScriptStep::Kind::kKey) input.keys = step->keys;
      if (step->kind == GuiScriptStep::Kind::kClick) {
        input.mouse_x = static_cast<float>(step->x);
        input.mouse_y = static_cast<float>(step->y);
        input.mouse_down[0] = true;
        StatusOr<CaptureScreen::Frame> pressed = screen.Draw(data, input, options.width, options.height);
        if (!pressed.ok()) {
          status = pressed.status();
          break;
        }
        input.mouse_down[0] = false;
      }
      if (step->kind == GuiScriptStep::Kind::kClose) {
        if (shown) shown->RequestClose();
        else input.keys += 'f';
      }
      screenshot = step->kind == GuiScriptStep::Kind::kScreenshot;
      screenshot_file = step->file;
      script.Advance();
    } else if (!script.finished() && Clock::now() - wait_started > std::chrono::duration<double>(options.wait_timeout_s)) {
      result.script = script.Unfinished("within " + std::to_string(static_cast<int>(options.wait_timeout_s)) + " s");
      std::lock_guard<std::mutex> lock(box.mutex);
      box.finish = true;
    }
    if (shown && !shown->Poll(&input)) input.keys += 'f';  // closing the window finishes
    if (options.before_frame) options.before_frame(data, &input);
    StatusOr<CaptureScreen::Frame> frame = screen.Draw(data, input, options.width, options.height);
    if (!frame.ok()) {
      status = frame.status();
      break;
    }
    ++result.frames_drawn;
    cv::Mat picture = frame->image;
    if (shown) {
      if (Status presented = shown->Present(frame->image, screenshot ? &picture : nullptr); !presented.ok()) {
        status = presented;
        break;
      }
    }
    if (screenshot) {
      if (Status written = WriteCaptureScreenshot((fs::path(options.screenshot_dir) / screenshot_file).string(),
                                                  picture, screen.layout(), data, "", shown != nullptr);
          !written.ok()) {
        status = written;
        break;
      }
      ++result.screenshots_written;
    }
    // What the person asked for.
    if (frame->actions.toggle_auto) auto_shoot = !auto_shoot;
    bool shoot = frame->actions.shoot;
    if (auto_shoot && data.live && data.has_frame && Clock::now() - last_shot_request > std::chrono::seconds(1)) {
      const AutoShootDecision decision = DecideAutoShoot(&*data.live, &data.frame, data.hint, capture.auto_shoot);
      shoot = shoot || decision.shoot;
    }
    {
      std::lock_guard<std::mutex> lock(box.mutex);
      if (shoot) {
        box.shoot = true;
        last_shot_request = Clock::now();
      }
      if (frame->actions.finish) box.finish = true;
      if (frame->actions.undo || frame->actions.remove_shot > 0) {
        // The loop rebuilds the model on its own thread; the screen says so and keeps drawing meanwhile.
        box.remove = frame->actions.undo ? kUndoLastShot : frame->actions.remove_shot;
        box.last_status.reset();
        box.last_message = frame->actions.undo ? "undoing the last shot: rebuilding the model ..."
                                               : "removing shot " + std::to_string(frame->actions.remove_shot) +
                                                     ": rebuilding the model ...";
      }
    }
    std::this_thread::sleep_until(frame_start + std::chrono::duration_cast<Clock::duration>(period));
  }
  if (!status.ok()) {
    {
      std::lock_guard<std::mutex> lock(box.mutex);
      box.finish = true;
    }
    loop_thread.join();
    return status;
  }
  loop_thread.join();
  result.capture = captured;
  if (result.script.ok()) result.script = script.Unfinished("before the capture ended");
  return result;
}

}  // namespace viewsphere
