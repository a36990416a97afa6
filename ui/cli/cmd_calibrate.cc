// `viewsphere calibrate`: intrinsics from views of a printed board.
#include <cstdio>
#include <filesystem>

#include "capture/calibration.h"
#include "ui/cli/commands.h"

namespace viewsphere {

namespace {

struct CalibrateArgs {
  std::string camera;       // camera URI
  std::string board;        // board spec
  std::string output;       // calibration JSON to write
  int views = 20;           // board views to collect
  int min_views = 6;        // fewer is an error
  std::string model = "OPENCV";
  double timeout_s = 300;   // give up waiting for views (live cameras)
};

Status RunCalibrate(const CalibrateArgs& args, const SourceRegistry& registry) {
  StatusOr<BoardSpec> board = ParseBoardSpec(args.board);
  if (!board.ok()) return board.status();
  CalibrationOptions options;
  options.model = args.model;
  options.min_views = args.min_views;
  VS_RETURN_IF_ERROR(options.Check());
  CollectOptions collect;
  collect.max_views = args.views;
  collect.timeout = std::chrono::milliseconds(static_cast<int64_t>(args.timeout_s * 1000));
  VS_RETURN_IF_ERROR(collect.Check());
  if (args.views < args.min_views)
    return Status(StatusCode::kInvalidArgument, "--views " + std::to_string(args.views) + " is below --min-views " +
                                                    std::to_string(args.min_views));
  const std::filesystem::path output_dir = std::filesystem::absolute(args.output).parent_path();
  std::error_code ec;
  if (!std::filesystem::is_directory(output_dir, ec))
    return Status(StatusCode::kNotFound, "--output folder " + output_dir.string() + " does not exist; create it first");

  StatusOr<std::unique_ptr<FrameSource>> created = registry.Create(args.camera);
  if (!created.ok()) return created.status();
  FrameSource& source = **created;
  VS_RETURN_IF_ERROR(source.Open());
  StreamConfig config;
  std::string message;
  if (source.Configure(&config, &message) == ConfigStatus::kInvalid) {
    source.Close();
    return Status(StatusCode::kInvalidArgument, "cannot configure " + args.camera + ": " + message);
  }
  Status status = source.Start();
  if (!status.ok()) {
    source.Close();
    return status;
  }
  std::printf("calibrating %s with board %s: collecting up to %d views\n", args.camera.c_str(),
              board->ToString().c_str(), args.views);
  std::fflush(stdout);
  BoardCalibrator calibrator(*board, options);
  status = CollectBoardViews(&source, collect, &calibrator, [](const ViewReport& report) {
    std::printf("%s\n", report.message.c_str());
    std::fflush(stdout);
  });
  Status stop = source.Stop();
  source.Close();
  VS_RETURN_IF_ERROR(status);
  VS_RETURN_IF_ERROR(stop);

  std::printf("fitting %s to %d views...\n", args.model.c_str(), calibrator.num_views());
  std::fflush(stdout);
  StatusOr<Calibration> calibration = calibrator.Calibrate();
  if (!calibration.ok()) return calibration.status();
  calibration->camera_uri = args.camera;
  VS_RETURN_IF_ERROR(SaveCalibration(args.output, *calibration));
  const CameraIntrinsics& k = calibration->intrinsics;
  std::printf("focal length:    fx %.3f px, fy %.3f px\n", k.fx(), k.fy());
  std::printf("principal point: cx %.3f px, cy %.3f px (%dx%d image)\n", k.cx(), k.cy(), k.width, k.height);
  if (k.model == "OPENCV")
    std::printf("distortion:      k1 %.5f, k2 %.5f, p1 %.5f, p2 %.5f\n", k.params[4], k.params[5], k.params[6],
                k.params[7]);
  std::printf("RMS reprojection error: %.4f px over %d views\n", calibration->rms_reprojection_px,
              calibration->num_views);
  std::printf("wrote %s (%s %s)\n", args.output.c_str(), k.model.c_str(), k.ParamsString().c_str());
  return Status::Ok();
}

}  // namespace

void AddCalibrateCommand(CLI::App* app, CommandContext* context) {
  auto args = std::make_shared<CalibrateArgs>();
  CLI::App* cmd = app->add_subcommand("calibrate", "Calibrate a camera from views of a printed chessboard or ChArUco board");
  cmd->add_option("--camera", args->camera, "camera URI, e.g. aravis:Fake_1 or folder:DIR")->required();
  cmd->add_option("--board", args->board,
                  "board: chessboard:COLSxROWS:SIZE_MM (inner corners) or "
                  "charuco:COLSxROWS:SQUARE_MM:MARKER_MM[:DICT] (squares)")
      ->required();
  cmd->add_option("--output", args->output, "calibration file to write (JSON)")->required();
  cmd->add_option("--views", args->views, "board views to collect")->capture_default_str();
  cmd->add_option("--min-views", args->min_views, "fewer views with a board is an error")->capture_default_str();
  cmd->add_option("--model", args->model, "camera model to fit")
      ->check(CLI::IsMember({"OPENCV", "PINHOLE"}))
      ->capture_default_str();
  cmd->add_option("--timeout", args->timeout_s, "seconds to wait for views from a live camera")->capture_default_str();
  cmd->callback([args, context] {
    Status status = RunCalibrate(*args, context->registry);
    context->exit_code = status.ok() ? 0 : ReportError(status);
  });
}

}  // namespace viewsphere
