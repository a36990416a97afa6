// viewsphere: guided capture assistant for image-based 3D modeling.
#include <cstdio>
#include <filesystem>

#include <CLI/CLI.hpp>

#include "fixtures/synthetic_source.h"
#include "capture/memory.h"
#include "ui/cli/commands.h"
#include "ui/cli/guard.h"

namespace viewsphere {

int ReportError(const Status& status) {
  std::fprintf(stderr, "viewsphere: %s\n", status.ToString().c_str());
  switch (status.code()) {
    case StatusCode::kOk: return 0;
    case StatusCode::kInvalidArgument: return 2;
    case StatusCode::kNotFound:
    case StatusCode::kUnavailable: return 3;
    case StatusCode::kCorrupt: return 4;
    case StatusCode::kNoSpace:
    case StatusCode::kIoError: return 5;
    default: return 1;
  }
}

StatusOr<std::unique_ptr<SessionLock>> LockSessionForWriting(const std::string& dir) {
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) return std::unique_ptr<SessionLock>();
  return SessionLock::Acquire(dir);
}

}  // namespace viewsphere

int main(int argc, char** argv) {
  using namespace viewsphere;
  RetainFreedMemory();
  return RunGuarded([argc, argv] {
    CommandContext context{MakeBuiltinRegistry(), 0};
    // The synthetic world is a frame source too (demo, tests, benchmarks).
    context.registry.Register(MakeSyntheticBackend());
    CLI::App app{"viewsphere: guided capture for image-based 3D modeling"};
    app.require_subcommand(1);
    AddDemoCommand(&app, &context);
    AddCaptureCommand(&app, &context);
    AddReplayCommand(&app, &context);
    AddResumeCommand(&app, &context);
    AddCamerasCommand(&app, &context);
    AddRecordCommand(&app, &context);
    AddSessionCommand(&app, &context);
    AddCalibrateCommand(&app, &context);
    AddBenchCommand(&app, &context);
    AddPosesFromMiddleburyCommand(app.get_subcommand("bench"), &context);
    AddDenseCommand(&app, &context);
    AddCleanCommand(&app, &context);
    AddMeshCommand(&app, &context);
    AddSegmentCommand(&app, &context);
    AddHullCommand(&app, &context);
    AddMeasureCommand(&app, &context);
    AddExportCommand(&app, &context);
    AddReportCommand(&app, &context);
    AddGuiCommand(&app, &context);
    CLI11_PARSE(app, argc, argv);
    return context.exit_code;
  });
}
