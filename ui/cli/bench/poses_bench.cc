// `viewsphere bench poses-from-middlebury PAR_FILE OUT_DIR`: the ground-truth
// cameras of a Middlebury multi-view set as a COLMAP text model, for
// `replay --poses OUT_DIR` (tests and benchmarks with known poses).
#include <cstdio>
#include <memory>
#include <string>

#include "recon/sfm/known_poses.h"
#include "ui/cli/commands.h"

namespace viewsphere {

void AddPosesFromMiddleburyCommand(CLI::App* bench, CommandContext* context) {
  auto par_file = std::make_shared<std::string>();
  auto out_dir = std::make_shared<std::string>();
  CLI::App* cmd = bench->add_subcommand(
      "poses-from-middlebury",
      "Write a Middlebury *_par.txt (K, R, t per image; x_cam = R X + t) as a COLMAP text model: cameras.txt with a\n"
      "PINHOLE camera per image from K (image sizes read from the images next to the file), images.txt with the\n"
      "poses, an empty points3D.txt; then `viewsphere replay FOLDER --session DIR --poses OUT_DIR`.");
  cmd->add_option("par_file", *par_file, "Middlebury camera file, e.g. dinoSR_par.txt")->required();
  cmd->add_option("out_dir", *out_dir, "folder for the COLMAP text model (created if missing)")->required();
  cmd->callback([context, par_file, out_dir] {
    StatusOr<KnownPoses> poses = KnownPosesFromMiddlebury(*par_file);
    if (!poses.ok()) {
      context->exit_code = ReportError(poses.status());
      return;
    }
    const SparseModel model = KnownPosesModel(*poses);
    if (Status written = WriteSparseModel(model, *out_dir, ModelFormat::kText); !written.ok()) {
      context->exit_code = ReportError(written);
      return;
    }
    std::printf("%zu images, %zu cameras from %s written to %s\n", model.images.size(), model.cameras.size(),
                par_file->c_str(), out_dir->c_str());
  });
}

}  // namespace viewsphere
