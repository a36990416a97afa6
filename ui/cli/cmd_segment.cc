// `viewsphere segment SESSION`: an object mask of every registered shot
// (SESSION/masks/<shot>.png, the masks `hull` and `dense` read) from the
// object volume and, with --scribbles, the user's strokes (recon/segment/session.h).
#include <cstdio>

#include "recon/segment/session.h"
#include "ui/cli/commands.h"

namespace viewsphere {

void AddSegmentCommand(CLI::App* app, CommandContext* context) {
  CLI::App* cmd = app->add_subcommand(
      "segment",
      "Object masks of the registered shots -> SESSION/masks/<shot>.png (255 = object) and masks/segment.json:\n"
      "an automatic guess from the object volume (GrabCut), or with --scribbles the interactive co-segmentation\n"
      "(strokes on some shots, one colour model for all, one graph cut per shot; docs/segment.md)");
  auto session = std::make_shared<std::string>();
  auto options = std::make_shared<SegmentSessionOptions>();
  cmd->add_option("session", *session, "Session folder")->required();
  cmd->add_option("--scribbles", options->strokes_path,
                  "Strokes file: {\"strokes\":[{\"image\":\"0003.jpg\",\"label\":\"object\"|\"background\","
                  "\"width_px\":9,\"points\":[[x,y],...]}]}");
  cmd->add_option("--superpixel-size", options->co_segment.superpixel_size, "SLIC superpixel size in pixels")
      ->capture_default_str();
  cmd->add_option("--smoothness", options->co_segment.smoothness,
                  "Weight of the contrast-sensitive Potts term between adjacent superpixels")
      ->capture_default_str();
  cmd->add_option("--prior-weight", options->co_segment.prior_weight,
                  "Weight of the automatic guess where no stroke is (0 = colour model only)")
      ->capture_default_str();
  cmd->add_option("--components", options->co_segment.gmm_components, "Gaussians per class in the colour model")
      ->capture_default_str();
  cmd->add_option("--grabcut-iterations", options->automatic.iterations, "GrabCut iterations of the automatic guess")
      ->capture_default_str();
  cmd->add_option("--box-margin", options->automatic.box_margin,
                  "Grow the object box by this fraction per side before projecting it")
      ->capture_default_str();
  cmd->callback([context, session, options] {
    RunSessionStep(
        context, *session, "segment", options->Check(),
        [&](const auto& progress) { return SegmentSession(*session, *options, progress); },
        [&](const SegmentSessionReport& report) {
          double mean_fraction = 0.0;
          for (const SegmentShotReport& shot : report.shots) mean_fraction += shot.object_fraction;
          mean_fraction /= static_cast<double>(report.shots.size());
          std::printf("%zu masks (%s", report.shots.size(), report.method.c_str());
          if (report.method != "automatic")
            std::printf(", %d strokes on %d shots", report.strokes, report.stroked_shots);
          std::printf("): %.1f %% object on average, %.2f s -> %s\n", 100.0 * mean_fraction, report.total_seconds,
                      report.report_path.c_str());
        });
  });
}

}  // namespace viewsphere
