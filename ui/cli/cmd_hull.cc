// `viewsphere hull SESSION`: the octree visual hull of the registered shots
// from their object masks -> SESSION/hull/hull.ply (recon/hull/session.h).
#include <cstdio>

#include "recon/hull/session.h"
#include "ui/cli/commands.h"

namespace viewsphere {

void AddHullCommand(CLI::App* app, CommandContext* context) {
  CLI::App* cmd = app->add_subcommand(
      "hull",
      "Octree visual hull of the registered shots from their object masks (SESSION/masks/<shot>.png, 255 = object)\n"
      "inside the object volume -> SESSION/hull/hull.ply (watertight mesh) and hull.json");
  auto session = std::make_shared<std::string>();
  auto options = std::make_shared<HullSessionOptions>();
  cmd->add_option("session", *session, "Session folder")->required();
  cmd->add_option("--depth", options->hull.max_depth, "Octree depth: 2^depth cells per axis of the object box")
      ->capture_default_str();
  cmd->add_option("--min-views-inside", options->hull.min_views_inside,
                  "Views that must see a cell entirely as object before it counts as inside")
      ->capture_default_str();
  cmd->add_option("--box-margin", options->box_margin, "Grow the object box by this fraction per side")
      ->capture_default_str();
  cmd->add_flag("!--no-image-colors", options->color_from_images, "Leave the vertices grey (no colours from the shots)");
  cmd->callback([context, session, options] {
    if (Status check = options->Check(); !check.ok()) {
      context->exit_code = ReportError(check);
      return;
    }
    auto lock = LockSessionForWriting(*session);
    if (!lock.ok()) {
      context->exit_code = ReportError(lock.status());
      return;
    }
    StatusOr<HullSessionReport> report = HullSession(*session, *options, [](const std::string& line) {
      std::fprintf(stderr, "hull: %s\n", line.c_str());
    });
    if (!report.ok()) {
      context->exit_code = ReportError(report.status());
      return;
    }
    std::printf("%d views, depth %d (cell %.4g model units): volume %.6g model units^3, carved in %.2f s\n",
                report->views, options->hull.max_depth, report->cell_size, report->volume, report->stats.seconds);
    std::printf("mesh: %zu vertices (%zu coloured from the shots), %zu triangles, %s, %.2f s -> %s\n",
                report->vertices, report->colored_from_images, report->triangles,
                report->watertight ? "watertight" : "NOT watertight", report->mesh_seconds, report->mesh_path.c_str());
    context->exit_code = 0;
  });
}

}  // namespace viewsphere
