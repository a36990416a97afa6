// The capture screen over a live camera (`viewsphere capture --gui`, or
// `--screenshots` offscreen): the live loop (ui/session/live_capture.h) runs on
// its own thread with shots taken on Shoot (space) or by auto-shoot at the
// hint; the screen runs on the calling thread at its own rate and never waits
// for the SfM. A script (capture_app.h) can drive it.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "capture/source_registry.h"
#include "capture/status.h"
#include "ui/gui/capture_app.h"
#include "ui/gui/window.h"
#include "ui/session/live_capture.h"

namespace viewsphere {

struct LiveScreensOptions {
  int width = 1280;
  int height = 720;
  double fps = 30.0;                  // frames drawn per second at most
  bool auto_shoot = false;            // start with auto-shoot on (toggled by Auto / 'a')
  std::vector<GuiScriptStep> script;  // waits here time out after wait_timeout_s
  double wait_timeout_s = 120.0;
  std::string screenshot_dir;
  // For benchmarks: called on the screen thread with each frame's data and
  // input just before the frame is drawn (it may type keys there, as a person
  // would) ...
  std::function<void(const CaptureScreenData& data, GuiInput* input)> before_frame;
  // ... and on the loop's thread as each shot is saved in the session (the
  // store has its file and record), before the SfM sees it.
  std::function<void(const ShotRecord& shot)> on_saved;
  Status Check() const;
};

struct LiveScreensResult {
  LiveCaptureResult capture;
  Status script;  // OK, or the step that never happened
  int frames_drawn = 0;
  int screenshots_written = 0;
};

// Runs the live loop with the capture screen in `window` (null: offscreen in
// `headless`). `stop_requested` (signals) ends it like Finish.
StatusOr<LiveScreensResult> RunLiveScreens(const LiveCaptureOptions& capture, const SourceRegistry& registry,
                                           const LiveScreensOptions& options, std::unique_ptr<GlfwWindow> window,
                                           std::unique_ptr<GlContext> headless,
                                           const std::function<bool()>& stop_requested);

}  // namespace viewsphere
