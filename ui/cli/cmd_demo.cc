// `viewsphere demo`: the synthetic world and a simulated person following the
// hints, end to end on the real SfM and session store: the README's first
// command, needing no camera and no data.
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>

#include "capture/gl_context.h"
#include "ui/cli/commands.h"
#include "ui/gui/capture_app.h"
#include "ui/session/operator_run.h"

namespace viewsphere {
namespace {
namespace fs = std::filesystem;

// ./viewsphere-demo, or the first of -2, -3, ... that does not exist yet.
std::string FreshDemoDir() {
  std::error_code ec;
  std::string dir = "viewsphere-demo";
  for (int n = 2; fs::exists(dir, ec); ++n) dir = "viewsphere-demo-" + std::to_string(n);
  return dir;
}

int Report(const StatusOr<OperatorRunResult>& result, const std::string& dir, bool json) {
  if (!result.ok()) return ReportError(result.status());
  if (!json)
    std::printf("demo: %d shots, %d registered, %s; session in %s (next: viewsphere dense %s)\n", result->shots,
                result->registered, result->complete ? "complete" : "not complete", dir.c_str(), dir.c_str());
  return result->complete ? 0 : 1;
}

}  // namespace

void AddDemoCommand(CLI::App* app, CommandContext* context) {
  auto options = std::make_shared<OperatorRunOptions>();
  auto session = std::make_shared<SessionLoopOptions>();
  auto dir = std::make_shared<std::string>();
  auto object = std::make_shared<std::string>("textured");
  auto ring = std::make_shared<bool>(false);
  auto screenshots = std::make_shared<std::string>();
  auto script = std::make_shared<std::string>();
  auto window = std::make_shared<bool>(false);
  CLI::App* cmd = app->add_subcommand(
      "demo",
      "The whole guided capture without a camera: a synthetic object on a table is rendered where a simulated\n"
      "person stands; the person follows each hint (with realistic aim errors and the odd slip), every shot is\n"
      "saved to the session and goes through the real SfM, examinations and triage. Prints the hint per shot and\n"
      "the final coverage; the model goes to DIR/model. Exit 0 when the object is completely covered.");
  cmd->add_option("--session", *dir, "session folder (default: ./viewsphere-demo, or -2, -3 ... if taken)");
  cmd->add_option("--object", *object, "synthetic object: textured, weak-top (weakly textured top) or plain (no texture at all)")->capture_default_str();
  cmd->add_option("--seed", options->scene.seed, "world seed")->capture_default_str();
  cmd->add_option("--person-seed", options->person.seed, "seed of the person's aim errors and slips")->capture_default_str();
  cmd->add_option("--max-shots", options->max_shots, "shot budget")->capture_default_str();
  cmd->add_option("--width", options->width, "image width")->capture_default_str();
  cmd->add_option("--height", options->height, "image height")->capture_default_str();
  cmd->add_option("--focal", options->focal_px, "focal length, pixels")->capture_default_str();
  cmd->add_flag("--ring", *ring, "baseline: walk a 10° ring at one elevation and ignore the hints");
  cmd->add_flag("--json", session->json, "one JSON object per shot and a summary line on stdout");
  cmd->add_flag("--no-colmap{false}", session->loop.final_colmap_adjust, "skip COLMAP's bundle_adjuster at the end");
  cmd->add_flag_callback(
      "--silhouettes", [session] { session->loop.guidance.UseSilhouettes(); },
      "count faces the shots see as covered even without SfM points (always on for --object plain)");
  cmd->add_option("--screenshots", *screenshots,
                  "draw the capture screen offscreen (no display needed) into this folder: every moment of the walk,\n"
                  "or what --script asks for; each PNG with a JSON of what it shows");
  cmd->add_flag("--gui", *window,
                "show the capture screen in a window while the person walks (needs a display; f or closing it\n"
                "finishes the walk)");
  cmd->add_option("--script", *script,
                  "GUI script (JSON {\"steps\": [...]}: wait for shots/registered/model/complete, key, click, screenshot)");
  cmd->callback([context, options, session, dir, object, ring, screenshots, script, window] {
    std::optional<SyntheticSceneOptions::Object> kind = ParseSyntheticObject(*object);
    if (!kind) {
      context->exit_code = ReportError(Status(StatusCode::kInvalidArgument,
                                              "--object '" + *object + "' is not a synthetic object: use textured, weak-top or plain"));
      return;
    }
    options->scene.object = *kind;
    // The plain object has no texture: its coverage comes from the silhouettes.
    if (*kind == SyntheticSceneOptions::Object::kPlain) session->loop.guidance.UseSilhouettes();
    options->guided = !*ring;
    const std::string session_dir = dir->empty() ? FreshDemoDir() : *dir;
    if (SessionStore::Exists(session_dir)) {
      context->exit_code = ReportError(Status(StatusCode::kFailedPrecondition,
                                              session_dir + " already holds a session; continue it with `viewsphere "
                                                            "resume " + session_dir + "` or choose a new folder"));
      return;
    }
    std::unique_ptr<CaptureGui> gui;
    if (*window || !script->empty() || !screenshots->empty()) {
      CaptureGuiOptions gui_options;
      gui_options.screenshot_dir = *screenshots;
      if (!script->empty()) {
        StatusOr<std::vector<GuiScriptStep>> steps = ReadGuiScript(*script);
        if (!steps.ok()) {
          context->exit_code = ReportError(steps.status());
          return;
        }
        gui_options.script = std::move(*steps);
      } else {
        gui_options.every_moment = !screenshots->empty();
      }
      StatusOr<std::unique_ptr<CaptureGui>> made = Status(StatusCode::kInternal, "no screen");
      if (*window) {
        StatusOr<std::unique_ptr<GlfwWindow>> opened = GlfwWindow::Open(gui_options.width, gui_options.height,
                                                                        "viewsphere demo: " + session_dir);
        made = opened.ok() ? CaptureGui::CreateInWindow(std::move(*opened), gui_options)
                           : StatusOr<std::unique_ptr<CaptureGui>>(opened.status());
      } else {
        StatusOr<std::unique_ptr<GlContext>> gl = CreateHeadlessGlContext();
        made = gl.ok() ? CaptureGui::Create(std::move(*gl), gui_options)
                       : StatusOr<std::unique_ptr<CaptureGui>>(gl.status());
      }
      if (!made.ok()) {
        context->exit_code = ReportError(made.status());
        return;
      }
      gui = std::move(*made);
    }
    if (!session->json) std::printf("demo session: %s\n", session_dir.c_str());
    OperatorObserver observer;
    if (gui) observer = [&gui](const OperatorView& view, bool* stop) { return gui->Observe(view, stop); };
    const StatusOr<OperatorRunResult> result = RunSimulatedOperator(session_dir, *options, *session, false, observer);
    context->exit_code = Report(result, session_dir, session->json);
    if (gui && result.ok()) {
      if (Status done = gui->Done(); !done.ok()) {
        context->exit_code = ReportError(done);
        return;
      }
      if (Status lingered = gui->Linger(); !lingered.ok()) {
        context->exit_code = ReportError(lingered);
        return;
      }
      if (!session->json)
        std::printf("screens: %d drawn, %d screenshots in %s\n", gui->frames_drawn(), gui->screenshots_written(),
                    screenshots->empty() ? "(none)" : screenshots->c_str());
    }
  });
}

int ResumeDemo(CommandContext* context, const std::string& session_dir, const SessionLoopOptions& session) {
  (void)context;
  const SessionSnapshot snapshot = VerifySession(session_dir);
  const nlohmann::json app = snapshot.header.options.value("app", nlohmann::json::object());
  OperatorRunOptions options;
  options.scene.seed = app.value("seed", options.scene.seed);
  options.person.seed = app.value("person_seed", options.person.seed);
  options.scene.object =
      ParseSyntheticObject(app.value("object", std::string("textured"))).value_or(SyntheticSceneOptions::Object::kTextured);
  options.guided = app.value("guided", true);
  options.max_shots = app.value("max_shots", options.max_shots);
  options.width = app.value("width", options.width);
  options.height = app.value("height", options.height);
  options.focal_px = app.value("focal_px", options.focal_px);
  SessionLoopOptions loop = session;
  if (options.scene.object == SyntheticSceneOptions::Object::kPlain || app.value("silhouettes", false))
    loop.loop.guidance.UseSilhouettes();
  return Report(RunSimulatedOperator(session_dir, options, loop, true), session_dir, session.json);
}

}  // namespace viewsphere
