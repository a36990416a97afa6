// `viewsphere measure SESSION`: the model's metric scale and the object's
// height, width and depth, written to SESSION/measure.json (recon/measure/measure.h).
// Without any scale source the dimensions are printed in model units with a
// note on how to give a scale, and the exit code is 0; --require-scale makes
// that an error (exit 1).
#include <cstdio>

#include "recon/measure/measure.h"
#include "ui/cli/commands.h"

namespace viewsphere {
namespace {

struct MeasureCommandOptions {
  std::string session_dir;
  bool json = false;                   // print measure.json instead of text
  std::vector<std::string> points;     // two model points for a distance
  double reference_mm = 0.0;           // known distance between --between A B
  double reference_sigma_mm = 1.0;     // its uncertainty
  std::vector<std::string> between;    // the two points of the reference
  double marker_mm = 0.0;              // ArUco marker side
  std::string marker_dictionary = "DICT_4X4_50";
  bool no_exif = false;
  std::string exif_subject = "auto";   // auto | center | central
  std::string footprint = "min-area";  // min-area | axes
  MeasureOptions measure;
};

std::string Fixed(double value, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, value);
  return buf;
}

int Run(MeasureCommandOptions& o) {
  auto lock = LockSessionForWriting(o.session_dir);
  if (!lock.ok()) return ReportError(lock.status());
  MeasureOptions& options = o.measure;
  options.use_exif = !o.no_exif;
  if (o.exif_subject == "center")
    options.exif.subject = ExifScaleOptions::Subject::kObjectCenter;
  else if (o.exif_subject == "central")
    options.exif.subject = ExifScaleOptions::Subject::kCentralPoints;
  options.footprint =
      o.footprint == "axes" ? MeasureOptions::Footprint::kObjectAxes : MeasureOptions::Footprint::kMinAreaRectangle;
  if (o.marker_mm > 0.0) {
    MarkerScaleOptions marker;
    marker.marker_side_mm = o.marker_mm;
    marker.dictionary = o.marker_dictionary;
    options.marker = marker;
  }
  if (o.reference_mm > 0.0 || !o.between.empty()) {
    if (o.between.size() != 2 || !(o.reference_mm > 0.0))
      return ReportError(Status(StatusCode::kInvalidArgument,
                                "--reference-mm D needs --between A B (two \"X,Y,Z\" points or image names), and "
                                "--between needs --reference-mm"));
    options.reference = ReferenceLength{o.between[0], o.between[1], o.reference_mm, o.reference_sigma_mm};
  }
  if (!o.points.empty()) options.points = std::make_pair(o.points[0], o.points[1]);
  options.on_progress = [](const std::string& line) { std::fprintf(stderr, "measure: %s\n", line.c_str()); };

  StatusOr<MeasureResult> result = MeasureSession(o.session_dir, options);
  if (!result.ok()) return ReportError(result.status());
  Status saved = WriteMeasureJson(o.session_dir, *result);
  if (!saved.ok()) return ReportError(saved);
  if (o.json) {
    std::printf("%s\n", MeasureResultToJson(*result).dump(2).c_str());
    return 0;
  }
  const MeasureResult& r = *result;
  std::printf("measure %s\n", o.session_dir.c_str());
  for (const ScaleEstimate& e : r.estimates)
    std::printf("  scale %-9s %.6g m/unit +- %.2f %%  (%s)\n", e.source.c_str(), e.m_per_unit,
                100.0 * e.relative_sigma, e.detail.c_str());
  const std::optional<Eigen::Vector3d> mm = r.DimensionsMm();
  if (r.scale) {
    std::printf("  scale     %.6g m/unit from %s, +- %.2f %%\n", r.scale->m_per_unit, r.scale->source.c_str(),
                100.0 * r.scale->relative_sigma);
    std::printf("  height    %s mm\n  width     %s mm\n  depth     %s mm\n", Fixed(mm->z(), 1).c_str(),
                Fixed(mm->x(), 1).c_str(), Fixed(mm->y(), 1).c_str());
  } else {
    std::printf("  scale     none\n");
    std::printf("  height    %.6g units\n  width     %.6g units\n  depth     %.6g units\n", r.dimensions_units.z(),
                r.dimensions_units.x(), r.dimensions_units.y());
  }
  std::printf("  points    %d from %s; frame from %s\n", r.num_points, r.points_source.c_str(),
              r.volume_source.c_str());
  if (r.distance_units) {
    if (r.scale)
      std::printf("  distance  %s mm (%.6g units)\n", Fixed(*r.distance_units * r.scale->m_per_unit * 1000.0, 2).c_str(),
                  *r.distance_units);
    else
      std::printf("  distance  %.6g units (no scale)\n", *r.distance_units);
  }
  for (const std::string& note : r.notes) std::printf("  note      %s\n", note.c_str());
  std::printf("  wrote     %s/measure.json\n", o.session_dir.c_str());
  return 0;
}

}  // namespace

void AddMeasureCommand(CLI::App* app, CommandContext* context) {
  auto o = std::make_shared<MeasureCommandOptions>();
  CLI::App* cmd = app->add_subcommand("measure", "Metric scale and the object's height, width and depth");
  cmd->add_option("session", o->session_dir, "Session folder")->required();
  cmd->add_flag("--json", o->json, "Print measure.json instead of text");
  cmd->add_option("--points", o->points, "Two model points \"X,Y,Z\" (or image names) whose distance to report")
      ->expected(2);
  cmd->add_option("--reference-mm", o->reference_mm, "Known distance between the two --between points, mm");
  cmd->add_option("--reference-sigma-mm", o->reference_sigma_mm, "Uncertainty of --reference-mm, mm")
      ->capture_default_str();
  cmd->add_option("--between", o->between, "The reference's two points: \"X,Y,Z\" or image names (camera centres)")
      ->expected(2);
  cmd->add_option("--marker-mm", o->marker_mm, "Side of the ArUco markers in the shots, mm (enables the marker source)");
  cmd->add_option("--marker-dictionary", o->marker_dictionary, "ArUco dictionary")->capture_default_str();
  cmd->add_flag("--no-exif", o->no_exif, "Do not use EXIF SubjectDistance");
  cmd->add_option("--exif-subject", o->exif_subject,
                  "What SubjectDistance is measured to: auto, center (object centre), central (points at the image "
                  "centre)")
      ->check(CLI::IsMember({"auto", "center", "central"}))
      ->capture_default_str();
  cmd->add_option("--footprint", o->footprint, "Width/depth: min-area rectangle or the object axes")
      ->check(CLI::IsMember({"min-area", "axes"}))
      ->capture_default_str();
  cmd->add_option("--low-quantile", o->measure.low_quantile, "Robust extent: low quantile")->capture_default_str();
  cmd->add_option("--high-quantile", o->measure.high_quantile, "Robust extent: high quantile")->capture_default_str();
  cmd->add_option("--exif-floor", o->measure.exif.systematic_relative_sigma,
                  "Systematic relative uncertainty of the EXIF scale")
      ->capture_default_str();
  cmd->add_flag("--require-scale", o->measure.require_scale, "Fail (exit 1) when no source gives a metric scale");
  cmd->callback([o, context] { context->exit_code = Run(*o); });
}

}  // namespace viewsphere
