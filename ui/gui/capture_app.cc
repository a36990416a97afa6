#include "ui/gui/capture_app.h"

#include <filesystem>
#include <chrono>
#include <fstream>
#include <thread>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "capture/durable_file.h"
#include "ui/session/session_loop.h"

namespace viewsphere {
namespace {

namespace fs = std::filesystem;

nlohmann::json BoxJson(const Eigen::AlignedBox2d& box) {
  if (box.isEmpty()) return nullptr;
  return {box.min().x(), box.min().y(), box.max().x(), box.max().y()};
}
nlohmann::json VecJson(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

const char* MomentName(OperatorView::Moment moment) {
  return moment == OperatorView::Moment::kBeforeMove ? "before_move" : "after_shot";
}

}  // namespace

StatusOr<std::vector<GuiScriptStep>> ReadGuiScript(const std::string& path, GuiScriptScreen screen) {
  const bool model = screen == GuiScriptScreen::kModel;
  std::ifstream in(path);
  if (!in) return Status(StatusCode::kNotFound, path + ": cannot read the GUI script");
  nlohmann::json j;
  try {
    in >> j;
  } catch (const std::exception& e) {
    return Status(StatusCode::kCorrupt, path + ": not JSON (" + e.what() + ")");
  }
  if (!j.is_object() || !j.contains("steps") || !j["steps"].is_array())
    return Status(StatusCode::kCorrupt, path + ": expected {\"steps\": [...]}");
  std::vector<GuiScriptStep> steps;
  for (size_t i = 0; i < j["steps"].size(); ++i) {
    const nlohmann::json& s = j["steps"][i];
    const std::string where = path + ": step " + std::to_string(i + 1);
    if (!s.is_object() || s.size() == 0) return Status(StatusCode::kCorrupt, where + " must be an object");
    GuiScriptStep step;
    try {
      if (s.contains("wait")) {
        step.kind = GuiScriptStep::Kind::kWait;
        step.condition = s["wait"].get<std::string>();
        if (model && step.condition != "idle" && step.condition != "steps" && step.condition != "any")
          return Status(StatusCode::kCorrupt, where + ": the model screen waits for idle, steps or any, not '" +
                                                  step.condition + "'");
        if (!model && step.condition != "preview" && step.condition != "shots" && step.condition != "outcomes" &&
            step.condition != "registered" && step.condition != "removals" && step.condition != "model" &&
            step.condition != "complete" && step.condition != "any")
          return Status(StatusCode::kCorrupt, where +
                                                  ": wait must be preview, shots, outcomes, registered, removals, "
                                                  "model, complete or any, not '" + step.condition + "'");
        step.at_least = s.value("at_least", 0);
        step.moment = s.value("moment", std::string());
        if (!step.moment.empty() && step.moment != "before_move" && step.moment != "after_shot")
          return Status(StatusCode::kCorrupt, where + ": moment must be before_move or after_shot");
      } else if (s.contains("key")) {
        step.kind = GuiScriptStep::Kind::kKey;
        step.keys = s["key"].get<std::string>();
      } else if (s.contains("click")) {
        step.kind = GuiScriptStep::Kind::kClick;
        if (!s["click"].is_array() || s["click"].size() != 2)
          return Status(StatusCode::kCorrupt, where + ": click needs [x, y] in pixels");
        step.x = s["click"][0].get<double>();
        step.y = s["click"][1].get<double>();
      } else if (s.contains("screenshot")) {
        step.kind = GuiScriptStep::Kind::kScreenshot;
        step.file = s["screenshot"].get<std::string>();
        const fs::path file(step.file);
        if (step.file.empty() || file.is_absolute() || file.has_parent_path() ||
            (file.extension() != ".png" && file.extension() != ".jpg"))
          return Status(StatusCode::kCorrupt, where + ": screenshot needs a plain file name ending in .png or .jpg");
      } else if (s.contains("close")) {
        step.kind = GuiScriptStep::Kind::kClose;
      } else if (model && s.contains("drag")) {
        step.kind = GuiScriptStep::Kind::kDrag;
        const nlohmann::json& path_px = s["drag"];
        if (!path_px.is_array() || path_px.size() < 2)
          return Status(StatusCode::kCorrupt, where + ": drag needs at least two [x, y] points");
        for (const nlohmann::json& p : path_px) {
          if (!p.is_array() || p.size() != 2)
            return Status(StatusCode::kCorrupt, where + ": drag points are [x, y] pixels, not " + p.dump());
          step.path.emplace_back(p[0].get<double>(), p[1].get<double>());
        }
        const std::string button = s.value("button", std::string("left"));
        step.button = button == "left" ? 0 : button == "right" ? 1 : button == "middle" ? 2 : -1;
        if (step.button < 0) return Status(StatusCode::kCorrupt, where + ": button must be left, right or middle");
      } else if (model && s.contains("scroll")) {
        step.kind = GuiScriptStep::Kind::kScroll;
        step.wheel = s["scroll"].get<double>();
      } else {
        return Status(StatusCode::kCorrupt, where + (model ? ": expected one of wait, key, click, drag, scroll, screenshot, close"
                                                           : ": expected one of wait, key, click, screenshot, close"));
      }
    } catch (const std::exception& e) {
      return Status(StatusCode::kCorrupt, where + ": " + e.what());
    }
    steps.push_back(step);
  }
  return steps;
}

Status CaptureGuiOptions::Check() const {
  if (width < 640 || height < 480 || width > 8192 || height > 8192)
    return Status(StatusCode::kInvalidArgument, "the capture screen needs at least 640x480 pixels");
  if (every_moment && !script.empty())
    return Status(StatusCode::kInvalidArgument, "screenshots of every moment, or a script: not both");
  for (const GuiScriptStep& step : script)
    if (step.kind == GuiScriptStep::Kind::kScreenshot && screenshot_dir.empty())
      return Status(StatusCode::kInvalidArgument, "the GUI script takes screenshots: give --screenshots DIR");
  if (every_moment && screenshot_dir.empty())
    return Status(StatusCode::kInvalidArgument, "screenshots of every moment need a folder");
  return Status::Ok();
}

StatusOr<std::unique_ptr<CaptureGui>> CaptureGui::Create(std::unique_ptr<GlContext> context,
                                                         const CaptureGuiOptions& options) {
  VS_RETURN_IF_ERROR(options.Check());
  std::unique_ptr<CaptureGui> gui(new CaptureGui(options));
  StatusOr<std::unique_ptr<GuiContext>> drawing = MakeGuiContext(std::move(context));
  VS_RETURN_IF_ERROR(drawing.status());
  gui->drawing_ = std::move(*drawing);
  gui->screen_ = std::make_unique<CaptureScreen>(gui->drawing_->layer.get(), gui->drawing_->renderer.get());
  if (!options.screenshot_dir.empty()) {
    std::error_code ec;
    fs::create_directories(options.screenshot_dir, ec);
    if (ec) return Status(StatusCode::kIoError, options.screenshot_dir + ": " + ec.message());
  }
  return gui;
}

StatusOr<std::unique_ptr<CaptureGui>> CaptureGui::CreateInWindow(std::unique_ptr<GlfwWindow> window,
                                                                 const CaptureGuiOptions& options) {
  GlfwWindow* raw = window.get();
  StatusOr<std::unique_ptr<CaptureGui>> gui = Create(std::move(window), options);
  if (gui.ok()) (*gui)->window_ = raw;
  return gui;
}

CaptureGui::~CaptureGui() = default;

StatusOr<CaptureScreen::Frame> CaptureGui::DrawFrame(const CaptureScreenData& data, GuiInput input) {
  if (window_ && !window_->Poll(&input)) input.keys += 'f';  // closing the window finishes
  StatusOr<CaptureScreen::Frame> frame = screen_->Draw(data, input, options_.width, options_.height);
  VS_RETURN_IF_ERROR(frame.status());
  ++frames_drawn_;
  if (window_) {
    cv::Mat shown;
    VS_RETURN_IF_ERROR(window_->Present(frame->image, &shown));
    frame->image = shown;
  }
  return frame;
}

Status CaptureGui::Linger() {
  if (!window_ || !options_.script.empty() || !last_data_) return Status::Ok();
  for (;;) {
    StatusOr<CaptureScreen::Frame> frame = DrawFrame(*last_data_, GuiInput());
    VS_RETURN_IF_ERROR(frame.status());
    if (frame->actions.finish) return Status::Ok();
    std::this_thread::sleep_for(std::chrono::milliseconds(33));
  }
}

CaptureScreenData CaptureGui::DataOf(const OperatorView& view) {
  CaptureScreenData data;
  if (view.image) data.preview = *view.image;
  data.live = view.live;
  const GuidanceReport& report = view.loop->report();
  data.has_frame = report.has_frame;
  data.frame = report.frame;
  data.hint = report.hint;
  data.faces = report.faces;
  data.complete = view.loop->Complete();
  // The demo's loop runs on this thread between moments: its model is the one the shots so far made.
  if (view.loop->sfm().HasModel()) {
    data.model = std::make_shared<const CaptureModelView>(ModelViewOf(view.loop->sfm().model()));
    data.model_revision = static_cast<uint64_t>(view.loop->NumShots());
  }
  for (const ShotRecord& shot : view.store->shots()) {
    ShotTile tile;
    tile.id = shot.id;
    tile.status = shot.status;
    tile.reason = shot.reason;
    auto cached = thumbnails_.find(shot.id);
    if (cached == thumbnails_.end())
      cached = thumbnails_.emplace(shot.id, LoadShotThumbnail(view.store->dir(), shot)).first;
    tile.thumbnail = cached->second;
    data.shots.push_back(tile);
  }
  if (!view.store->shots().empty()) {
    const ShotRecord& last = view.store->shots().back();
    data.last_status = last.status;
    data.last_message = ShotOutcomeLine(last);
  }
  if (view.image) {
    // The engine has no camera before its first shot; without a model there is no pose to project anyway.
    const CameraIntrinsics camera =
        view.loop->sfm().HasModel() ? view.loop->sfm().Intrinsics().current : CameraIntrinsics();
    data.feedback = feedback_
                        .Evaluate(*view.image, data.live ? &*data.live : nullptr, data.has_frame ? &data.frame : nullptr,
                                  data.hint, &camera)
                        .items;
  }
  return data;
}

const GuiScriptStep* GuiScriptRunner::Next(const GuiScriptState& state) {
  while (next_ < steps_.size()) {
    const GuiScriptStep& step = steps_[next_];
    if (step.kind != GuiScriptStep::Kind::kWait) return &step;
    bool holds = step.moment.empty() || step.moment == state.moment;
    if (step.condition == "preview") holds = holds && state.preview;
    if (step.condition == "shots") holds = holds && state.shots >= step.at_least;
    if (step.condition == "outcomes") holds = holds && state.outcomes >= step.at_least;
    if (step.condition == "registered") holds = holds && state.registered >= step.at_least;
    if (step.condition == "removals") holds = holds && state.removals >= step.at_least;
    if (step.condition == "model") holds = holds && state.model;
    if (step.condition == "complete") holds = holds && state.complete;
    if (step.condition == "idle") holds = holds && state.idle;
    if (step.condition == "steps") holds = holds && state.steps_finished >= step.at_least;
    if (!holds) return nullptr;
    ++next_;
  }
  return nullptr;
}

Status GuiScriptRunner::Unfinished(const std::string& why) const {
  if (finished()) return Status::Ok();
  const GuiScriptStep& step = steps_[next_];
  std::string what = step.kind == GuiScriptStep::Kind::kWait ? "wait " + step.condition : "the step after it";
  if (step.kind == GuiScriptStep::Kind::kWait && step.at_least > 0) what += " >= " + std::to_string(step.at_least);
  return Status(StatusCode::kFailedPrecondition,
                "GUI script step " + std::to_string(next_ + 1) + " (" + what + ") never happened " + why);
}

Status CaptureGui::Observe(const OperatorView& view, bool* stop) {
  const CaptureScreenData data = DataOf(view);
  last_data_ = data;
  if (options_.every_moment || (window_ && options_.script.empty())) {
    StatusOr<CaptureScreen::Frame> frame = DrawFrame(data, GuiInput());
    VS_RETURN_IF_ERROR(frame.status());
    if (frame->actions.finish) *stop = true;
    if (!options_.every_moment) return Status::Ok();
    char name[64];
    std::snprintf(name, sizeof(name), "%04zu_%s.png", view.store->shots().size(), MomentName(view.moment));
    return WriteScreenshot(name, *frame, data, view);
  }
  bool drew = false;
  GuiScriptState state;
  state.preview = view.image != nullptr;
  state.shots = static_cast<int>(view.store->shots().size());
  state.outcomes = state.shots;  // the demo processes each shot before the next moment
  state.registered = view.loop->NumRegistered();
  state.model = view.loop->report().has_frame;
  state.complete = view.loop->Complete();
  state.moment = MomentName(view.moment);
  while (const GuiScriptStep* next = script_.Next(state)) {
    const GuiScriptStep& step = *next;
    GuiInput input;
    if (step.kind == GuiScriptStep::Kind::kKey) input.keys = step.keys;
    if (step.kind == GuiScriptStep::Kind::kClose) {
      if (window_) window_->RequestClose();
      else *stop = true;
    }
    if (step.kind == GuiScriptStep::Kind::kClick) {
      input.mouse_x = static_cast<float>(step.x);
      input.mouse_y = static_cast<float>(step.y);
      input.mouse_down[0] = true;
      StatusOr<CaptureScreen::Frame> pressed = DrawFrame(data, input);
      VS_RETURN_IF_ERROR(pressed.status());
      input.mouse_down[0] = false;
    }
    StatusOr<CaptureScreen::Frame> frame = DrawFrame(data, input);
    VS_RETURN_IF_ERROR(frame.status());
    drew = true;
    if (step.kind == GuiScriptStep::Kind::kScreenshot) VS_RETURN_IF_ERROR(WriteScreenshot(step.file, *frame, data, view));
    // The simulated person shoots by themselves; Finish ends their walk.
    if (frame->actions.finish) *stop = true;
    script_.Advance();
  }
  // A window shows every moment, whether or not the script drew it.
  if (window_ && !drew) {
    StatusOr<CaptureScreen::Frame> frame = DrawFrame(data, GuiInput());
    VS_RETURN_IF_ERROR(frame.status());
    if (frame->actions.finish) *stop = true;
  }
  return Status::Ok();
}

Status CaptureGui::Done() const { return script_.Unfinished("before the walk ended"); }

Status WriteCaptureScreenshot(const std::string& path, const cv::Mat& image, const CaptureScreenLayout& layout,
                              const CaptureScreenData& data, const std::string& moment, bool in_window) {
  const fs::path png(path);
  VS_RETURN_IF_ERROR(WriteImageDurably(path, image, 85));
  nlohmann::json j;
  j["moment"] = moment;
  j["drawn_in"] = in_window ? "window" : "offscreen";
  j["width"] = image.cols;
  j["height"] = image.rows;
  j["hint"] = HintJson(data.hint);
  j["hint"]["azimuth_step_deg"] = data.hint.azimuth_step_deg;
  j["complete"] = data.complete;
  j["live"] = data.live ? nlohmann::json{{"localized", data.live->localized},
                                         {"would_register", data.live->would_register},
                                         {"message", data.live->message}}
                        : nlohmann::json(nullptr);
  j["arrow"] = {{"valid", layout.arrow.valid},
                {"at_target", layout.arrow.at_target},
                {"direction", {layout.arrow.direction.x(), layout.arrow.direction.y()}},
                {"length_fraction", layout.arrow.length_fraction},
                {"tail", {layout.arrow_tail.x(), layout.arrow_tail.y()}},
                {"head", {layout.arrow_head.x(), layout.arrow_head.y()}},
                {"words", layout.arrow.words}};
  j["preview"] = BoxJson(layout.preview);
  j["banner"] = BoxJson(layout.banner);
  j["icosahedron"] = {{"box", BoxJson(layout.icosahedron)},
                      {"eye", VecJson(layout.icosahedron_view.eye)},
                      {"target", VecJson(layout.icosahedron_view.target)},
                      {"up", VecJson(layout.icosahedron_view.up)},
                      {"vertical_fov_deg", layout.icosahedron_view.vertical_fov_deg},
                      {"width", layout.icosahedron_view.width},
                      {"height", layout.icosahedron_view.height}};
  j["model_view"] = {{"box", BoxJson(layout.model_view)},
                     {"cameras", layout.model_view_cameras},
                     {"points", layout.model_view_points},
                     {"eye", VecJson(layout.model_view_camera.eye)},
                     {"target", VecJson(layout.model_view_camera.target)},
                     {"up", VecJson(layout.model_view_camera.up)},
                     {"vertical_fov_deg", layout.model_view_camera.vertical_fov_deg},
                     {"width", layout.model_view_camera.width},
                     {"height", layout.model_view_camera.height}};
  j["feedback"] = nlohmann::json::array();
  for (size_t i = 0; i < data.feedback.size(); ++i)
    j["feedback"].push_back({{"kind", LiveFeedbackKindName(data.feedback[i].kind)},
                             {"message", data.feedback[i].message},
                             {"line", i < layout.feedback_lines.size() ? BoxJson(layout.feedback_lines[i])
                                                                       : nlohmann::json(nullptr)}});
  j["faces"] = nlohmann::json::array();
  for (const FaceCertainty& face : data.faces)
    j["faces"].push_back({{"face", face.face}, {"certainty", face.certainty}, {"reachable", face.reachable}});
  j["last"] = {{"status", data.last_status ? nlohmann::json(ShotStatusName(*data.last_status)) : nlohmann::json(nullptr)},
               {"message", data.last_message}};
  j["can_remove_shots"] = data.can_remove_shots;
  j["shots"] = nlohmann::json::array();
  for (size_t i = 0; i < data.shots.size(); ++i)
    j["shots"].push_back({{"id", data.shots[i].id},
                          {"status", ShotStatusName(data.shots[i].status)},
                          {"reason", data.shots[i].reason},
                          {"tile", BoxJson(layout.tiles[i])}});
  const fs::path json_path = fs::path(png).replace_extension(".json");
  return WriteFileDurably(json_path.string(), std::string_view(j.dump(2) + "\n"));
}

Status CaptureGui::WriteScreenshot(const std::string& file, const CaptureScreen::Frame& frame,
                                   const CaptureScreenData& data, const OperatorView& view) {
  VS_RETURN_IF_ERROR(WriteCaptureScreenshot((fs::path(options_.screenshot_dir) / file).string(), frame.image,
                                            screen_->layout(), data, MomentName(view.moment), window_ != nullptr));
  ++screenshots_written_;
  return Status::Ok();
}

}  // namespace viewsphere
