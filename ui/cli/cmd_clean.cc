// `viewsphere clean SESSION [--edits edits.json] [--no-masks]`: SESSION/dense/fused.ply ->
// SESSION/dense/cleaned.ply, by the automatic cleanup (after the object masks'
// background, when SESSION/masks/ has masks) or by replaying an edit list
// (recon/cloud/edits.h). Progress per stage and edit goes to stderr.
#include <cstdio>

#include "recon/cloud/session.h"
#include "ui/cli/commands.h"

namespace viewsphere {

void AddCleanCommand(CLI::App* app, CommandContext* context) {
  CLI::App* cmd = app->add_subcommand(
      "clean", "Clean the dense cloud: the points the object masks call background (when SESSION/masks/ has "
               "masks from `viewsphere segment`), then crop to the object volume, outliers, table plane, object "
               "component; or replay an edit list");
  auto session = std::make_shared<std::string>();
  auto options = std::make_shared<CleanSessionOptions>();
  CleanupOptions& a = options->automatic;
  cmd->add_option("session", *session, "Session folder (reads dense/fused.ply, writes dense/cleaned.ply)")->required();
  cmd->add_option("--edits", options->edits_path,
                  "Edit list JSON to replay instead of the automatic cleanup (the GUI writes it; "
                  "dense/clean_edits.json records the last run)");
  cmd->add_flag("!--no-masks", options->use_masks,
                "Do not use SESSION/masks/ (without --edits the masks remove the background first; an edit list "
                "is replayed as it is)");
  cmd->add_option("--crop-margin", a.crop_margin, "Grow the object box by this fraction per side before cropping")
      ->capture_default_str();
  cmd->add_flag("!--no-crop", a.crop_to_volume, "Do not crop to the object volume");
  cmd->add_option("--outlier-neighbors", a.outlier_neighbors, "Neighbours of the statistical outlier test")
      ->capture_default_str();
  cmd->add_option("--outlier-std", a.outlier_std_ratio, "Outlier threshold in standard deviations")
      ->capture_default_str();
  cmd->add_flag("!--no-outliers", a.remove_outliers, "Keep statistical outliers");
  cmd->add_option("--plane-distance", a.plane_distance_spacings, "RANSAC plane inlier distance, in point spacings")
      ->capture_default_str();
  cmd->add_option("--plane-iterations", a.plane_iterations, "RANSAC iterations")->capture_default_str();
  cmd->add_option("--plane-max-angle", a.plane_max_angle_deg,
                  "Largest angle (degrees) between the table normal and the object's z axis")
      ->capture_default_str();
  cmd->add_flag("!--no-plane", a.remove_plane, "Keep the support plane");
  cmd->add_option("--cluster-eps", a.cluster_eps_spacings, "DBSCAN radius, in point spacings")->capture_default_str();
  cmd->add_option("--cluster-min-points", a.cluster_min_points, "DBSCAN core-point neighbours")->capture_default_str();
  cmd->add_flag("!--no-components", a.keep_central_components, "Keep every connected component");
  cmd->add_option("--seed", a.seed, "RANSAC seed")->capture_default_str();
  cmd->callback([context, session, options] {
    RunSessionStep(
        context, *session, "clean", options->Check(),
        [&](const auto& progress) { return CleanSession(*session, *options, progress); },
        [&](const CleanSessionReport& report) {
          for (const auto& [name, count] : report.removed) std::printf("removed %-22s %zu\n", name.c_str(), count);
          std::printf("kept %zu of %zu points -> %s (edits: %s)\n", report.output_points, report.input_points,
                      report.output_path.c_str(), report.edits_path.c_str());
        });
  });
}

}  // namespace viewsphere
