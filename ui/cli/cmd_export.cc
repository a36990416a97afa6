// `viewsphere export SESSION --format colmap|ply|obj|gltf|nerfstudio [--out DIR]`:
// the reconstruction for other tools, in SESSION/export/<format>/ by default,
// in metres when SESSION/measure.json has a scale (recon/measure/export.h).
#include <cstdio>

#include "recon/measure/export.h"
#include "ui/cli/commands.h"

namespace viewsphere {
namespace {

struct ExportCommandOptions {
  std::string session_dir;
  std::string format;
  bool model_units = false;  // ignore measure.json's scale
  ExportOptions export_options;
};

int Run(ExportCommandOptions& o) {
  auto lock = LockSessionForWriting(o.session_dir);
  if (!lock.ok()) return ReportError(lock.status());
  StatusOr<ExportFormat> format = ParseExportFormat(o.format);
  if (!format.ok()) return ReportError(format.status());
  ExportOptions options = o.export_options;
  options.format = *format;
  options.metric = !o.model_units;
  options.on_progress = [](const std::string& line) { std::fprintf(stderr, "export: %s\n", line.c_str()); };
  StatusOr<ExportResult> result = ExportSession(o.session_dir, options);
  if (!result.ok()) return ReportError(result.status());
  std::printf("exported %s as %s to %s (%s)\n", o.session_dir.c_str(), o.format.c_str(), result->out_dir.c_str(),
              result->metric ? ("metres, scale from " + result->scale_source).c_str() : "model units");
  for (const std::string& f : result->files) std::printf("  %s\n", f.c_str());
  for (const std::string& n : result->notes) std::printf("  note: %s\n", n.c_str());
  return 0;
}

}  // namespace

void AddExportCommand(CLI::App* app, CommandContext* context) {
  auto o = std::make_shared<ExportCommandOptions>();
  CLI::App* cmd = app->add_subcommand("export", "Export the model: COLMAP, PLY, OBJ, glTF or a nerfstudio/3DGS folder");
  cmd->add_option("session", o->session_dir, "Session folder")->required();
  cmd->add_option("--format", o->format, "colmap, ply, obj, gltf or nerfstudio")
      ->required()
      ->check(CLI::IsMember({"colmap", "ply", "obj", "gltf", "nerfstudio"}));
  cmd->add_option("--out", o->export_options.out_dir, "Output folder (default SESSION/export/<format>)");
  cmd->add_flag("--model-units", o->model_units, "Keep model units even when measure.json has a scale");
  cmd->add_flag("--object-frame", o->export_options.object_frame,
                "Express the export in the object frame (origin at the object, z up)");
  cmd->add_flag("--link-images", o->export_options.link_images, "nerfstudio: link the shots instead of copying them");
  cmd->add_flag("--verify", o->export_options.verify_with_colmap,
                "colmap: check the export with `colmap model_analyzer`");
  cmd->callback([o, context] { context->exit_code = Run(*o); });
}

}  // namespace viewsphere
