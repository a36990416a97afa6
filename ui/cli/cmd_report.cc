// `viewsphere report SESSION`: SESSION/report.html with pictures drawn
// offscreen (ui/gui/report.h), for looking at a session without a display.
#include <cstdio>

#include "capture/gl_context.h"
#include "ui/cli/commands.h"
#include "ui/gui/report.h"

namespace viewsphere {

void AddReportCommand(CLI::App* app, CommandContext* context) {
  CLI::App* cmd = app->add_subcommand(
      "report",
      "SESSION/report.html: coverage icosahedron, cameras around the object, the model, the rejected and failed\n"
      "shots with their reasons, and the size; pictures drawn offscreen (no display needed)");
  auto session = std::make_shared<std::string>();
  auto options = std::make_shared<ReportOptions>();
  cmd->add_option("session", *session, "Session folder")->required();
  cmd->add_option("--width", options->image_width, "Width of each picture, pixels")->capture_default_str();
  cmd->add_option("--height", options->image_height, "Height of each picture, pixels")->capture_default_str();
  cmd->callback([context, session, options] {
    if (Status check = options->Check(); !check.ok()) {
      context->exit_code = ReportError(check);
      return;
    }
    StatusOr<std::unique_ptr<GlContext>> gl = CreateHeadlessGlContext();
    if (!gl.ok()) {
      context->exit_code = ReportError(gl.status());
      return;
    }
    StatusOr<ReportResult> report = WriteSessionReport(*session, *options, gl->get(), [](const std::string& line) {
      std::fprintf(stderr, "report: %s\n", line.c_str());
    });
    if (!report.ok()) {
      context->exit_code = ReportError(report.status());
      return;
    }
    std::printf("%d shots (%d registered, %d rejected, %d failed), %zu pictures, model drawn from %s\n", report->shots,
                report->registered, report->rejected, report->failed, report->figures.size(),
                report->model_surface.empty() ? "nothing (no model yet)" : report->model_surface.c_str());
    std::printf("report: %s\n", report->html_path.c_str());
    context->exit_code = 0;
  });
}

}  // namespace viewsphere
