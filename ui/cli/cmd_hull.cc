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
      "inside the object volume -> SESSION/hull/hull.ply (watertight mesh) and hull.json;\n"
      "--photo carves the photo hull (voxel colouring) into hull.ply and keeps the visual hull as visual_hull.ply;\n"
      "--fill fills the dense cloud's holes with plausible points -> SESSION/dense/filled.ply");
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
  cmd->add_flag("!--no-support-cut", options->cut_at_support,
                "Do not cut the hull at the support plane (the table under the object): carve below it too");
  cmd->add_flag("!--no-image-colors", options->color_from_images, "Leave the vertices grey (no colours from the shots)");
  cmd->add_flag("!--keep-inconsistent-masks", options->drop_inconsistent_masks,
                "Carve with every mask, even one the other views contradict (it is still named)");
  cmd->add_flag("!--no-mask-check", options->check_masks,
                "Do not compare each mask with the hull of the other views before carving");
  cmd->add_flag("--photo", options->photo,
                "Carve the photo hull: surface cells whose colours disagree across the views that see them");
  cmd->add_option("--photo-threshold", options->photo_hull.max_color_stddev,
                  "Photo hull: colour standard deviation (8-bit, per channel) above which a cell is carved")
      ->capture_default_str();
  cmd->add_flag("--fill", options->fill,
                "Fill the holes of the dense cloud (dense/cleaned.ply, else fused.ply) with plausible points in the "
                "hull's shell -> SESSION/dense/filled.ply");
  cmd->callback([context, session, options] {
    RunSessionStep(
        context, *session, "hull", options->Check(),
        [&](const auto& progress) { return HullSession(*session, *options, progress); },
        [&](const HullSessionReport& report) {
          for (const InconsistentMask& m : report.inconsistent_masks)
            std::printf("inconsistent mask: %s calls %.0f %% of the other views' hull background (%s)\n",
                        m.check.name.c_str(), 100.0 * m.check.cut_fraction, m.left_out ? "left out" : "kept");
          std::printf("%d views, depth %d (cell %.4g model units): volume %.6g model units^3, carved in %.2f s\n",
                      report.views, options->hull.max_depth, report.cell_size, report.volume, report.stats.seconds);
          if (!report.support_source.empty())
            std::printf(
                "cut at the support plane (from %s), %.4g model units from the object centre along its normal\n",
                report.support_source.c_str(), report.support_z);
          if (report.photo)
            std::printf("photo hull: %lld cells carved in %d sweeps (%.2f s): volume %.6g -> %.6g; visual hull -> %s\n",
                        static_cast<long long>(report.photo_stats.carved), report.photo_stats.sweeps,
                        report.photo_stats.seconds, report.photo_stats.volume_before, report.photo_stats.volume_after,
                        report.visual_hull_path.c_str());
          std::printf("mesh: %zu vertices (%zu coloured from the shots), %zu triangles, %s, %.2f s -> %s\n",
                      report.vertices, report.colored_from_images, report.triangles,
                      report.watertight ? "watertight" : "NOT watertight", report.mesh_seconds,
                      report.mesh_path.c_str());
          if (report.fill)
            std::printf(
                "fill: %lld plausible points of %lld candidates added to %lld dense points (%.2f s) -> %s (%lld "
                "points)\n",
                static_cast<long long>(report.fill_stats.plausible),
                static_cast<long long>(report.fill_stats.candidates),
                static_cast<long long>(report.fill_stats.dense_points), report.fill_stats.seconds,
                report.filled_path.c_str(), static_cast<long long>(report.fill_stats.merged_points));
        });
  });
}

}  // namespace viewsphere
