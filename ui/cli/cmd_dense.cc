// `viewsphere dense SESSION`: multi-view stereo from SESSION/model into
// SESSION/dense/fused.ply (recon/dense/reconstruction.h, docs/dense.md).
#include <cstdio>
#include <map>

#include "recon/dense/reconstruction.h"
#include "ui/cli/commands.h"

namespace viewsphere {

namespace {

struct DenseCommandOptions {
  std::string session_dir;  // session folder
  DenseOptions dense;
};

}  // namespace

void AddDenseCommand(CLI::App* app, CommandContext* context) {
  auto options = std::make_shared<DenseCommandOptions>();
  CLI::App* cmd = app->add_subcommand(
      "dense", "Dense reconstruction: SESSION/model -> SESSION/dense/fused.ply (COLMAP CUDA MVS when available, else CPU PatchMatch)");
  DenseOptions& d = options->dense;
  cmd->add_option("session", options->session_dir, "session folder (with model/)")->required();
  cmd->add_option("--max-image-size", d.max_image_size, "working resolution: longer image side, pixels")
      ->capture_default_str();
  cmd->add_option("--threads", d.threads, "worker threads (0 = all cores)")->capture_default_str();
  cmd->add_option("--num-neighbors", d.view_selection.num_neighbors, "source views per view")->capture_default_str();
  cmd->add_option("--iterations", d.patch_match.num_iterations, "PatchMatch sweeps")->capture_default_str();
  cmd->add_option("--best-sources", d.patch_match.num_best_sources, "source costs averaged per hypothesis")
      ->capture_default_str();
  cmd->add_option("--window-radius", d.patch_match.window_radius, "NCC window radius, pixels")->capture_default_str();
  cmd->add_option("--window-step", d.patch_match.window_step, "NCC window sampling step, pixels")
      ->capture_default_str();
  cmd->add_option("--max-cost", d.patch_match.max_cost, "drop depths whose 1 - NCC is above this")
      ->capture_default_str();
  cmd->add_option("--min-consistent", d.fusion.min_consistent_views, "neighbour views that must agree with a depth")
      ->capture_default_str();
  cmd->add_option("--box-margin", d.box_margin, "object box growth per side, fraction of its size")
      ->capture_default_str();
  cmd->add_flag("!--no-masks", d.use_masks, "ignore SESSION/masks");
  cmd->add_flag("--write-photometric", d.write_photometric, "also write the unfiltered *.photometric.bin maps");
  const std::map<std::string, DenseBackend> backends = {
      {"auto", DenseBackend::kAuto}, {"cpu", DenseBackend::kCpu}, {"colmap", DenseBackend::kColmap}};
  cmd->add_option("--backend", d.backend, "auto (COLMAP with CUDA, else cpu), cpu or colmap")
      ->transform(CLI::CheckedTransformer(backends, CLI::ignore_case))
      ->option_text("auto|cpu|colmap (default auto)");
  cmd->callback([options, context] {
    auto lock = LockSessionForWriting(options->session_dir);
    if (!lock.ok()) {
      context->exit_code = ReportError(lock.status());
      return;
    }
    StatusOr<DenseSummary> summary = RunDenseReconstruction(
        options->session_dir, options->dense, [](const std::string& line) { std::fprintf(stderr, "%s\n", line.c_str()); });
    if (!summary.ok()) {
      context->exit_code = ReportError(summary.status());
      return;
    }
    std::printf("%s: %zu points (%s backend, %d/%d views with depth, %.1f s)\n", summary->fused_path.c_str(),
                summary->num_points, summary->backend.c_str(), summary->num_views_with_depth, summary->num_views,
                summary->total_s);
    context->exit_code = 0;
  });
}

}  // namespace viewsphere
