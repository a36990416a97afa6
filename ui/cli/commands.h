// The viewsphere subcommands. Each Add*Command adds one subcommand to `app`,
// binding an Options struct of a lower layer, and stores its exit code in
// `context` when it runs.
#pragma once

#include <cstdio>
#include <functional>
#include <string>
#include <utility>

#include <CLI/CLI.hpp>

#include "capture/durable_file.h"
#include "capture/source_registry.h"
#include "ui/gui/live_app.h"
#include "ui/session/live_capture.h"
#include "ui/session/session_loop.h"

namespace viewsphere {

struct CommandContext {
  SourceRegistry registry;  // every frame-source backend built in
  int exit_code = 0;
};

void AddCamerasCommand(CLI::App* app, CommandContext* context);
void AddRecordCommand(CLI::App* app, CommandContext* context);
void AddSessionCommand(CLI::App* app, CommandContext* context);
void AddCalibrateCommand(CLI::App* app, CommandContext* context);
void AddBenchCommand(CLI::App* app, CommandContext* context);
// `bench poses-from-middlebury` under the `bench` subcommand (ui/cli/bench/poses_bench.cc).
void AddPosesFromMiddleburyCommand(CLI::App* bench, CommandContext* context);
void AddReplayCommand(CLI::App* app, CommandContext* context);
void AddCaptureCommand(CLI::App* app, CommandContext* context);
void AddResumeCommand(CLI::App* app, CommandContext* context);
void AddDemoCommand(CLI::App* app, CommandContext* context);
void AddDenseCommand(CLI::App* app, CommandContext* context);
void AddCleanCommand(CLI::App* app, CommandContext* context);
void AddMeshCommand(CLI::App* app, CommandContext* context);
void AddSegmentCommand(CLI::App* app, CommandContext* context);
void AddHullCommand(CLI::App* app, CommandContext* context);
void AddMeasureCommand(CLI::App* app, CommandContext* context);
void AddExportCommand(CLI::App* app, CommandContext* context);
void AddReportCommand(CLI::App* app, CommandContext* context);
void AddGuiCommand(CLI::App* app, CommandContext* context);

// The capture screen over the live loop (`capture --gui` / `--screenshots`,
// `gui --camera`; cmd_loop.cc): in a window, or offscreen with a script.
int RunCaptureScreens(CommandContext* context, const LiveCaptureOptions& run, LiveScreensOptions screens, bool window,
                      const std::string& script);

// `viewsphere resume` of a demo session (cmd_demo.cc).
int ResumeDemo(CommandContext* context, const std::string& session_dir, const SessionLoopOptions& session);

// Takes SESSION/.lock for a command that writes into a session after the SfM
// (segment, dense, clean, mesh, hull, measure, export), for as long as the result is held:
// kBusy naming the session and the holder while another viewsphere process
// writes it (the command then touches nothing); a null lock when `dir` is not
// a folder, so that the command reports that in its own words.
StatusOr<std::unique_ptr<SessionLock>> LockSessionForWriting(const std::string& dir);

// Prints "viewsphere: <message>" to stderr and returns the exit code for it.
int ReportError(const Status& status);

// The body of a step command on a session after the SfM (segment, clean,
// mesh, hull): refuses bad options (`check`), takes the session's write lock,
// runs `step(progress)` with its progress lines on stderr as "<name>: <line>",
// then `print(report)` on success; sets the exit code either way.
//   step:  StatusOr<Report>(const std::function<void(const std::string&)>& progress)
//   print: void(const Report&)
template <typename Step, typename Print>
void RunSessionStep(CommandContext* context, const std::string& session, const std::string& name, const Status& check,
                    Step&& step, Print&& print) {
  if (!check.ok()) {
    context->exit_code = ReportError(check);
    return;
  }
  auto lock = LockSessionForWriting(session);
  if (!lock.ok()) {
    context->exit_code = ReportError(lock.status());
    return;
  }
  const std::function<void(const std::string&)> progress = [&name](const std::string& line) {
    std::fprintf(stderr, "%s: %s\n", name.c_str(), line.c_str());
  };
  auto report = std::forward<Step>(step)(progress);
  if (!report.ok()) {
    context->exit_code = ReportError(report.status());
    return;
  }
  std::forward<Print>(print)(*report);
  context->exit_code = 0;
}

}  // namespace viewsphere
