#include "ui/gui/model_app.h"

#include <chrono>
#include <deque>
#include <filesystem>
#include <thread>

#include <nlohmann/json.hpp>

#include "capture/durable_file.h"
#include "ui/gui/gui_context.h"

namespace viewsphere {
namespace {
namespace fs = std::filesystem;
using json = nlohmann::json;

json BoxJson(const Eigen::AlignedBox2d& box) {
  return json{box.min().x(), box.min().y(), box.max().x(), box.max().y()};
}

json VecJson(const Eigen::Vector3d& v) { return json{v.x(), v.y(), v.z()}; }

// The frames a script step becomes: a click is a press and a release, a drag
// a press, the moves and a release; the mouse stays where it was left.
void QueueInputs(const GuiScriptStep& step, Eigen::Vector2d* mouse, std::deque<GuiInput>* frames) {
  auto at = [&](const Eigen::Vector2d& p, int button, bool down) {
    GuiInput input;
    input.mouse_x = static_cast<float>(p.x());
    input.mouse_y = static_cast<float>(p.y());
    if (button >= 0) input.mouse_down[button] = down;
    return input;
  };
  switch (step.kind) {
    case GuiScriptStep::Kind::kKey: {
      GuiInput input = at(*mouse, -1, false);
      input.keys = step.keys;
      frames->push_back(input);
      break;
    }
    case GuiScriptStep::Kind::kClick:
      *mouse = Eigen::Vector2d(step.x, step.y);
      frames->push_back(at(*mouse, -1, false));  // hover first, as a person's mouse arrives
      frames->push_back(at(*mouse, 0, true));
      frames->push_back(at(*mouse, 0, false));
      break;
    case GuiScriptStep::Kind::kDrag:
      frames->push_back(at(step.path.front(), -1, false));
      for (const Eigen::Vector2d& p : step.path) frames->push_back(at(p, step.button, true));
      *mouse = step.path.back();
      frames->push_back(at(*mouse, step.button, false));
      break;
    case GuiScriptStep::Kind::kScroll: {
      GuiInput input = at(*mouse, -1, false);
      input.wheel = static_cast<float>(step.wheel);
      frames->push_back(input);
      break;
    }
    case GuiScriptStep::Kind::kClose:  // handled by the app (the window, or quit)
    case GuiScriptStep::Kind::kWait:
    case GuiScriptStep::Kind::kScreenshot: break;
  }
}

}  // namespace

Status ModelAppOptions::Check() const {
  if (width < 640 || height < 480 || width > 8192 || height > 8192)
    return Status(StatusCode::kInvalidArgument, "the model screen needs at least 640x480 pixels");
  if (!(fps > 0.0)) return Status(StatusCode::kInvalidArgument, "fps must be > 0");
  if (!(wait_timeout_s > 0.0)) return Status(StatusCode::kInvalidArgument, "the script's wait timeout must be > 0");
  for (const GuiScriptStep& step : script)
    if (step.kind == GuiScriptStep::Kind::kScreenshot && screenshot_dir.empty())
      return Status(StatusCode::kInvalidArgument, "the GUI script takes screenshots: give --screenshots DIR");
  return screen.Check();
}

Status WriteModelScreenshot(const std::string& path, const cv::Mat& image, const ModelScreen& screen, bool in_window) {
  VS_RETURN_IF_ERROR(WriteImageDurably(path, image));
  const ModelScreenLayout& layout = screen.layout();
  const ViewCamera& view = layout.view;
  json buttons = json::object();
  for (const auto& [label, box] : layout.buttons) buttons[label] = BoxJson(box);
  json j{{"image", fs::path(path).filename().string()},
         {"drawn_in", in_window ? "window" : "offscreen"},
         {"viewport", BoxJson(layout.viewport)},
         {"view", {{"eye", VecJson(view.eye)},
                   {"target", VecJson(view.target)},
                   {"up", VecJson(view.up)},
                   {"vertical_fov_deg", view.vertical_fov_deg},
                   {"width", view.width},
                   {"height", view.height}}},
         {"buttons", buttons},
         {"layer", ModelLayerName(screen.layer())},
         {"mode", screen.shots_view() ? "shots" : "model"},
         {"tool", ModelToolName(screen.tool())},
         {"points_drawn", screen.points_drawn()},
         {"message", screen.message()}};
  if (const CloudEditor* editor = screen.editor()) {
    json edits = json::array();
    for (const CloudEdit& edit : editor->Edits()) edits.push_back(EditName(edit));
    j["cloud"] = {{"points", editor->num_points()}, {"input_points", editor->num_input_points()}, {"edits", edits}};
  }
  const Measurement& m = screen.measurement();
  if (!m.picks.empty()) {
    json picks = json::array();
    for (const Eigen::Vector3d& p : m.picks) picks.push_back(VecJson(p));
    j["measurement"] = {{"picks", picks}, {"distance_units", m.distance_units}};
    if (m.distance_mm) {
      j["measurement"]["distance_mm"] = *m.distance_mm;
      j["measurement"]["sigma_mm"] = m.sigma_mm;
    }
  }
  if (screen.shots_view()) {
    // The shots view: which shot, where its image lies in this picture, the strokes.
    const std::string shot = screen.shot_name();
    int on_shot = 0;
    for (const Stroke& stroke : screen.strokes()) on_shot += stroke.image == shot;
    j["shots"] = {{"shot", shot},
                  {"index", screen.shot_index()},
                  {"count", screen.shot_count()},
                  {"strokes", screen.strokes().size()},
                  {"strokes_on_shot", on_shot},
                  {"mask_shown", !screen.shot_mask().empty()},
                  {"pen", {{"label", StrokeLabelName(screen.pen_label())}, {"width_px", screen.pen_width_px()}}}};
    if (!layout.shot_rect.isEmpty()) {
      j["shots"]["image_rect"] = BoxJson(layout.shot_rect);
      j["shots"]["image_size"] = {screen.shot_image().cols, screen.shot_image().rows};
    }
  }
  const StepProgress progress = screen.steps().progress();
  j["step"] = {{"name", progress.step}, {"running", progress.running}, {"finished", progress.finished},
               {"last_line", progress.last_line}};
  if (progress.outcome) j["step"]["outcome"] = progress.outcome->ok() ? "ok" : progress.outcome->ToString();
  const std::string json_path = (fs::path(path).parent_path() / (fs::path(path).stem().string() + ".json")).string();
  return WriteFileDurably(json_path, j.dump(2) + "\n");
}

StatusOr<ModelAppResult> RunModelApp(const std::string& session_dir, const ModelAppOptions& options,
                                     std::unique_ptr<GlfwWindow> window, std::unique_ptr<GlContext> headless) {
  VS_RETURN_IF_ERROR(options.Check());
  VS_CHECK((window != nullptr) != (headless != nullptr));
  GlfwWindow* shown = window.get();
  StatusOr<std::unique_ptr<GuiContext>> drawing =
      window ? MakeGuiContext(std::unique_ptr<GlContext>(std::move(window))) : MakeGuiContext(std::move(headless));
  VS_RETURN_IF_ERROR(drawing.status());
  StatusOr<std::unique_ptr<ModelScreen>> screen =
      ModelScreen::Open(session_dir, options.screen, (*drawing)->layer.get(), (*drawing)->renderer.get());
  VS_RETURN_IF_ERROR(screen.status());
  if (!options.screenshot_dir.empty()) {
    std::error_code ec;
    fs::create_directories(options.screenshot_dir, ec);
    if (ec) return Status(StatusCode::kIoError, options.screenshot_dir + ": " + ec.message());
  }

  ModelAppResult result;
  GuiScriptRunner script(options.script);
  std::deque<GuiInput> frames;
  Eigen::Vector2d mouse(-1.0, -1.0);
  std::string pending_screenshot;
  bool close_requested = false;  // offscreen: a script's close
  auto waiting_since = std::chrono::steady_clock::now();
  const auto frame_period = std::chrono::duration<double>(1.0 / options.fps);
  while (true) {
    const auto frame_start = std::chrono::steady_clock::now();
    // Script steps that are due become frames of input.
    if (frames.empty() && pending_screenshot.empty()) {
      GuiScriptState state;
      const StepProgress progress = (*screen)->steps().progress();
      state.idle = !progress.running;
      state.steps_finished = progress.finished;
      while (const GuiScriptStep* step = script.Next(state)) {
        waiting_since = std::chrono::steady_clock::now();
        if (step->kind == GuiScriptStep::Kind::kClose) {
          if (shown) shown->RequestClose();
          else close_requested = true;
          script.Advance();
          break;
        }
        if (step->kind == GuiScriptStep::Kind::kScreenshot) {
          pending_screenshot = step->file;
          script.Advance();
          break;
        }
        QueueInputs(*step, &mouse, &frames);
        script.Advance();
        if (!frames.empty()) break;
      }
    }
    GuiInput input;
    if (!frames.empty()) {
      input = frames.front();
      frames.pop_front();
    } else {
      input.mouse_x = static_cast<float>(mouse.x());
      input.mouse_y = static_cast<float>(mouse.y());
    }
    if (shown) {
      GuiInput polled;
      if (!shown->Poll(&polled)) break;  // closed
      if (options.script.empty()) input = polled;
    }
    input.dt_s = frame_period.count();
    StatusOr<ModelScreen::Frame> frame = (*screen)->Draw(input, options.width, options.height);
    VS_RETURN_IF_ERROR(frame.status());
    ++result.frames_drawn;
    cv::Mat image = frame->image;
    if (shown) VS_RETURN_IF_ERROR(shown->Present(frame->image, pending_screenshot.empty() ? nullptr : &image));
    if (!pending_screenshot.empty()) {
      VS_RETURN_IF_ERROR(WriteModelScreenshot((fs::path(options.screenshot_dir) / pending_screenshot).string(), image,
                                              **screen, shown != nullptr));
      ++result.screenshots_written;
      pending_screenshot.clear();
    }
    if (frame->quit || close_requested) break;
    const bool script_done = script.finished() && frames.empty();
    if (!shown && (options.script.empty() || script_done)) {
      if (options.script.empty() && !options.screenshot_dir.empty() && result.screenshots_written == 0) {
        pending_screenshot = "model.png";
        continue;
      }
      break;
    }
    if (!script.finished() && frames.empty() &&
        std::chrono::steady_clock::now() - waiting_since > std::chrono::duration<double>(options.wait_timeout_s))
      return script.Unfinished("within " + std::to_string(static_cast<int>(options.wait_timeout_s)) +
                               " s (--script-timeout)");
    // Offscreen a script runs as fast as it can, but a wait gives the step's thread the CPU.
    const auto spent = std::chrono::steady_clock::now() - frame_start;
    if (shown && spent < frame_period) std::this_thread::sleep_for(frame_period - spent);
    else if (!shown && frames.empty() && !script.finished()) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  if (const CloudEditor* editor = (*screen)->editor()) result.cloud_points = editor->num_points();
  result.message = (*screen)->message();
  return result;
}

}  // namespace viewsphere
