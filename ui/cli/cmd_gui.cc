// `viewsphere gui --session DIR [--camera URI]`: with a camera, the capture
// screen in a window (as `capture --gui`), then, after Finish, the model
// screen of the session; without one, the model screen of a finished
// session. --offscreen draws headless (no display needed), --script drives
// it and --screenshots says where its screenshots go (docs/gui.md).
#include <cstdio>
#include <filesystem>

#include "capture/gl_context.h"
#include "ui/cli/commands.h"
#include "ui/gui/model_app.h"

namespace viewsphere {

void AddGuiCommand(CLI::App* app, CommandContext* context) {
  CLI::App* cmd = app->add_subcommand(
      "gui",
      "The window: with --camera, the capture screen (hint arrow on the camera image, would/would not register,\n"
      "icosahedron, strip of shots; space shoots, a auto, f finishes) and then the model screen; with --session\n"
      "alone, the model screen of that session: sparse/dense/cleaned cloud and mesh with the cameras, orbit\n"
      "(left drag), pan (right drag), zoom (wheel), the cleanup tools (delete plane p, lasso l/k, box b; undo z,\n"
      "redo y) written to SESSION/dense/edits.json, the two-point measure (m) and the steps with progress and\n"
      "Cancel. Needs a display; --offscreen draws headless.");
  auto session = std::make_shared<std::string>();
  auto camera = std::make_shared<std::string>();
  auto options = std::make_shared<ModelAppOptions>();
  auto script = std::make_shared<std::string>();
  auto capture_script = std::make_shared<std::string>();
  auto capture_timeout = std::make_shared<double>(LiveScreensOptions().wait_timeout_s);
  cmd->add_option("--session", *session, "session folder (the model screen shows it; with --camera, created)")
      ->required();
  cmd->add_option("--camera", *camera, "capture from this frame source first (URI as for `capture`)");
  auto offscreen_flag = std::make_shared<bool>(false);
  cmd->add_flag("--offscreen", *offscreen_flag,
                "draw headless, no window (no display needed): with --screenshots, model.png or what --script asks");
  cmd->add_option("--screenshots", options->screenshot_dir,
                  "folder for the screenshots a script asks for (read back from the window, or drawn offscreen)");
  cmd->add_option("--script", *script, "GUI script for the model screen (JSON {\"steps\": [...]}, see docs/gui.md)");
  cmd->add_option("--script-timeout", options->wait_timeout_s, "seconds a script's wait may take")
      ->capture_default_str();
  cmd->add_option("--capture-script", *capture_script,
                  "GUI script for the capture screen before it (with --camera; its screenshots go to --screenshots)");
  cmd->add_option("--capture-script-timeout", *capture_timeout, "seconds a capture script's wait may take")
      ->capture_default_str();
  cmd->add_option("--width", options->width, "window width, pixels")->capture_default_str();
  cmd->add_option("--height", options->height, "window height, pixels")->capture_default_str();
  cmd->add_option("--moving-points", options->screen.moving_points,
                  "points drawn while the view moves (full detail when still); 0 = all")
      ->capture_default_str();
  cmd->callback([context, session, camera, options, script, capture_script, capture_timeout, offscreen_flag] {
    if (!script->empty()) {
      StatusOr<std::vector<GuiScriptStep>> steps = ReadGuiScript(*script, GuiScriptScreen::kModel);
      if (!steps.ok()) {
        context->exit_code = ReportError(steps.status());
        return;
      }
      options->script = std::move(*steps);
    }
    if (Status check = options->Check(); !check.ok()) {
      context->exit_code = ReportError(check);
      return;
    }
    const bool offscreen = *offscreen_flag;
    if (!camera->empty()) {
      LiveCaptureOptions capture;
      capture.record.camera_uri = *camera;
      capture.record.session_dir = *session;
      capture.record.keys = true;
      capture.record.app_options = {{"command", "capture"}};
      LiveScreensOptions screens;
      screens.screenshot_dir = options->screenshot_dir;
      screens.wait_timeout_s = *capture_timeout;
      if (offscreen && capture_script->empty()) {
        context->exit_code = ReportError(Status(
            StatusCode::kInvalidArgument,
            "gui --camera --offscreen draws the capture screen offscreen: give --capture-script to drive it "
            "(it ends on the script's f), or leave out --offscreen for the window"));
        return;
      }
      const int code = RunCaptureScreens(context, capture, screens, /*window=*/!offscreen, *capture_script);
      if (code != 0) {
        std::fprintf(stderr, "viewsphere: the capture did not end with a model; the model screen is not opened (the "
                             "shots are kept in %s: `viewsphere resume` continues it)\n",
                     session->c_str());
        context->exit_code = code;
        return;
      }
    }
    std::unique_ptr<GlfwWindow> window;
    std::unique_ptr<GlContext> headless;
    if (offscreen) {
      StatusOr<std::unique_ptr<GlContext>> made = CreateHeadlessGlContext();
      if (!made.ok()) {
        context->exit_code = ReportError(made.status());
        return;
      }
      headless = std::move(*made);
    } else {
      StatusOr<std::unique_ptr<GlfwWindow>> made =
          GlfwWindow::Open(options->width, options->height, "viewsphere model: " + *session);
      if (!made.ok()) {
        context->exit_code = ReportError(made.status());
        return;
      }
      window = std::move(*made);
    }
    StatusOr<ModelAppResult> result = RunModelApp(*session, *options, std::move(window), std::move(headless));
    if (!result.ok()) {
      context->exit_code = ReportError(result.status());
      return;
    }
    std::printf("model screen: %d frames, %d screenshots; cloud %zu points; %s\n", result->frames_drawn,
                result->screenshots_written, result->cloud_points, result->message.c_str());
    context->exit_code = 0;
  });
}

}  // namespace viewsphere
