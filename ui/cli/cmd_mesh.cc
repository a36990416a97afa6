// `viewsphere mesh SESSION`: screened Poisson surface of SESSION/dense/cleaned.ply
// (else fused.ply), density-trimmed, cropped to the object volume, coloured
// from the images -> SESSION/mesh/mesh.ply (recon/cloud/surface_mesh.h).
#include <cstdio>

#include "recon/cloud/surface_mesh.h"
#include "ui/cli/commands.h"

namespace viewsphere {

void AddMeshCommand(CLI::App* app, CommandContext* context) {
  CLI::App* cmd = app->add_subcommand("mesh", "Poisson surface of the cleaned cloud, coloured from the images");
  auto session = std::make_shared<std::string>();
  auto options = std::make_shared<MeshOptions>();
  cmd->add_option("session", *session, "Session folder (reads dense/filled.ply, cleaned.ply or fused.ply, else hull/hull.ply; writes mesh/mesh.ply)")
      ->required();
  cmd->add_option("--depth", options->poisson_depth, "Poisson octree depth (resolution 2^depth)")->capture_default_str();
  cmd->add_option("--trim-quantile", options->density_trim_quantile,
                  "Remove vertices below this quantile of the Poisson density (0 keeps the closed surface)")
      ->capture_default_str();
  cmd->add_option("--crop-margin", options->crop_margin, "Grow the object box by this fraction per side")
      ->capture_default_str();
  cmd->add_flag("!--no-crop", options->crop_to_volume, "Do not crop to the object volume");
  cmd->add_option("--color-views", options->color_views, "Views blended per vertex colour")->capture_default_str();
  cmd->add_flag("!--no-image-colors", options->color_from_images, "Colour vertices from the cloud only");
  cmd->add_option("--threads", options->threads, "Threads (0 = all cores)")->capture_default_str();
  cmd->callback([context, session, options] {
    RunSessionStep(
        context, *session, "mesh", options->Check(),
        [&](const auto& progress) { return MeshSession(*session, *options, progress); },
        [&](const MeshSessionReport& report) {
          const MeshReport& m = report.mesh;
          if (report.from_hull) {
            std::printf("no dense cloud: the hull's surface (%zu triangles, %s) -> %s\n", m.triangles,
                        report.input_path.c_str(), report.output_path.c_str());
            return;
          }
          std::printf("from %s\n", report.input_path.c_str());
          std::printf("%zu points%s -> %zu vertices, %zu triangles (poisson %zu, trimmed %zu, cropped %zu) in %.1f s\n",
                      m.input_points, m.normals_estimated ? " (normals estimated)" : "", m.vertices, m.triangles,
                      m.poisson_vertices, m.trimmed_vertices, m.cropped_vertices, m.poisson_seconds);
          std::printf("colours: %zu vertices from the images, %zu from the cloud -> %s\n", m.colored_from_images,
                      m.colored_from_cloud, report.output_path.c_str());
        });
  });
}

}  // namespace viewsphere
