// The model screen as an app (`viewsphere gui --session DIR`, and after a
// capture's Finish): in a window, or offscreen with a script of keys, clicks,
// drags, scrolls, waits for the steps and screenshots (capture_app.h's script
// format). Each screenshot has a JSON of what it shows: the view camera (so a
// test can find a 3D point's pixel), the buttons, the tool, the cloud's point
// count, the measurement, the step's progress; in the shots view the shown
// shot, its image's rectangle in the picture and the strokes.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "capture/gl_context.h"
#include "capture/status.h"
#include "ui/gui/capture_app.h"
#include "ui/gui/model_screen.h"
#include "ui/gui/window.h"

namespace viewsphere {

struct ModelAppOptions {
  int width = 1280;
  int height = 720;
  double fps = 30.0;  // frames drawn per second at most in a window
  ModelScreenOptions screen;
  std::vector<GuiScriptStep> script;
  double wait_timeout_s = 600.0;  // a script's wait fails after this
  std::string screenshot_dir;     // needed for screenshots
  Status Check() const;
};

struct ModelAppResult {
  int frames_drawn = 0;
  int screenshots_written = 0;
  size_t cloud_points = 0;  // the editor's cloud at the end (0 without a dense cloud)
  std::string message;      // the screen's last words
};

// Runs the model screen of `session_dir` in `window` (null: offscreen in
// `headless`) until the script ends (offscreen), or the person quits (q) or
// closes the window. Offscreen without a script it draws one frame (a
// screenshot "model.png" when a folder is given).
StatusOr<ModelAppResult> RunModelApp(const std::string& session_dir, const ModelAppOptions& options,
                                     std::unique_ptr<GlfwWindow> window, std::unique_ptr<GlContext> headless);

// Writes a model-screen picture and its JSON (see above) beside it.
Status WriteModelScreenshot(const std::string& path, const cv::Mat& image, const ModelScreen& screen, bool in_window);

}  // namespace viewsphere
