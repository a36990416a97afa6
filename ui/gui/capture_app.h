// The capture screen watching a walk (`viewsphere demo --gui`): builds the
// screen's data from what the loop and the session store say at each moment,
// draws it (headless, or in a window when one is given), and runs a script
// of waits, keys, clicks and screenshots, for tests and for the README's
// pictures. Each screenshot is written with a JSON of what it shows (hint,
// arrow, faces, shots and where each was drawn), so a test can check the
// pixels against the data the loop reported.
#pragma once

#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "capture/status.h"
#include "ui/gui/capture_screen.h"
#include "ui/gui/gui_context.h"
#include "ui/gui/window.h"
#include "ui/session/operator_run.h"

namespace viewsphere {

// One step of a script (JSON: {"steps": [ ... ]}):
//   {"wait": "preview"|"shots"|"outcomes"|"registered"|"removals"|"model"|"complete"|"any", "at_least": N,
//    "moment": "before_move"|"after_shot"}
//       blocks until the session reaches that state (at_least for shots/outcomes/registered/removals;
//       the demo's moment optional);
//   {"key": " "}           types the characters in the next frame (space shoot, a auto, f finish);
//   {"click": [x, y]}      presses and releases the left button there (pixels of the screen);
//   {"screenshot": "name.png"}  writes the next frame to SCREENSHOTS/name.png (or .jpg) and name.json;
//   {"close": true}        closes the window as its close button does (offscreen: as Finish / quit).
// The model screen also has:
//   {"wait": "idle"}       until no step (dense, clean, ...) runs;
//   {"wait": "steps", "at_least": N}  until N steps have finished;
//   {"drag": [[x, y], [x, y], ...], "button": "left"|"right"|"middle"}
//                          presses at the first point, moves through the others (a frame each), releases;
//   {"scroll": N}          turns the mouse wheel N notches (positive zooms in) at the last mouse position.
struct GuiScriptStep {
  enum class Kind { kWait, kKey, kClick, kScreenshot, kDrag, kScroll, kClose };
  Kind kind = Kind::kWait;
  std::string condition = "any";
  int at_least = 0;
  std::string moment;  // empty: any moment
  std::string keys;
  double x = 0.0, y = 0.0;
  std::string file;
  std::vector<Eigen::Vector2d> path;  // kDrag, pixels
  int button = 0;                     // kDrag: 0 left, 1 right, 2 middle
  double wheel = 0.0;                 // kScroll
};

// Which screen a script drives: drags, scrolls and the step waits are the model screen's.
enum class GuiScriptScreen { kCapture, kModel };
// kNotFound / kCorrupt naming the file and the step at fault.
StatusOr<std::vector<GuiScriptStep>> ReadGuiScript(const std::string& path,
                                                   GuiScriptScreen screen = GuiScriptScreen::kCapture);

// What a script's waits look at.
struct GuiScriptState {
  bool idle = true;       // no step runs (model screen)
  int steps_finished = 0; // steps finished (model screen)
  bool preview = false;   // a camera frame has arrived
  int shots = 0;          // saved in the session
  int outcomes = 0;       // shots the loop has finished with
  int registered = 0;
  int removals = 0;       // removal requests (undo, a tile's remove) the live loop has answered
  bool model = false;     // an object frame exists
  bool complete = false;
  std::string moment;     // the demo's moment ("before_move", "after_shot"); empty live
};

// Runs a script's steps in order against the states it is shown.
class GuiScriptRunner {
 public:
  explicit GuiScriptRunner(std::vector<GuiScriptStep> steps) : steps_(std::move(steps)) {}
  // Passes the waits that `state` satisfies; the step to run now (key, click,
  // screenshot), or nullptr when the script waits or has ended.
  const GuiScriptStep* Next(const GuiScriptState& state);
  // The step Next returned has run.
  void Advance() { ++next_; }
  bool empty() const { return steps_.empty(); }
  bool finished() const { return next_ >= steps_.size(); }
  // kFailedPrecondition naming the first step that never ran (OK when finished).
  Status Unfinished(const std::string& why) const;

 private:
  std::vector<GuiScriptStep> steps_;
  size_t next_ = 0;
};

// Writes a capture-screen picture to `path` (.png or .jpg, durably) and beside
// it a JSON of what it shows: the hint, the arrow, the feedback lines, the
// faces, the shots and where each was drawn (the icosahedron's view camera
// included).
Status WriteCaptureScreenshot(const std::string& path, const cv::Mat& image, const CaptureScreenLayout& layout,
                              const CaptureScreenData& data, const std::string& moment, bool in_window);

struct CaptureGuiOptions {
  int width = 1280;
  int height = 720;
  std::vector<GuiScriptStep> script;
  // Without a script: a screenshot of every moment, NNNN_before_move.png and
  // NNNN_after_shot.png (NNNN = shots so far).
  bool every_moment = false;
  std::string screenshot_dir;  // needed for screenshots
  Status Check() const;
};

class CaptureGui {
 public:
  // Draws offscreen in `context` (the headless one); takes ownership.
  static StatusOr<std::unique_ptr<CaptureGui>> Create(std::unique_ptr<GlContext> context,
                                                      const CaptureGuiOptions& options);
  // Draws in `window` and shows every frame there; screenshots are the
  // window's own pixels. Takes ownership.
  static StatusOr<std::unique_ptr<CaptureGui>> CreateInWindow(std::unique_ptr<GlfwWindow> window,
                                                              const CaptureGuiOptions& options);
  ~CaptureGui();

  // OperatorObserver: one moment of the walk; runs every script step that is
  // due, draws the screen, and sets `*stop` when the person pressed Finish.
  Status Observe(const OperatorView& view, bool* stop);
  // After the run: kFailedPrecondition naming the first step that never ran.
  Status Done() const;
  // In a window without a script: keeps showing the last screen until the
  // person presses Finish (f) or closes the window. Nothing otherwise.
  Status Linger();
  int frames_drawn() const { return frames_drawn_; }
  int screenshots_written() const { return screenshots_written_; }

 private:
  explicit CaptureGui(CaptureGuiOptions options) : options_(std::move(options)), script_(options_.script) {}
  CaptureScreenData DataOf(const OperatorView& view);
  Status WriteScreenshot(const std::string& file, const CaptureScreen::Frame& frame, const CaptureScreenData& data,
                         const OperatorView& view);

  CaptureGuiOptions options_;
  // Draws one frame of `data` with `input`; in a window also shows it (and
  // returns the window's pixels as the frame's image).
  StatusOr<CaptureScreen::Frame> DrawFrame(const CaptureScreenData& data, GuiInput input);

  std::unique_ptr<GuiContext> drawing_;
  GlfwWindow* window_ = nullptr;  // drawing_->gl when drawing in a window
  std::optional<CaptureScreenData> last_data_;
  std::unique_ptr<CaptureScreen> screen_;  // declared after drawing_: destroyed first
  GuiScriptRunner script_;
  int frames_drawn_ = 0;
  int screenshots_written_ = 0;
  std::map<int, cv::Mat> thumbnails_;  // by shot id
  LiveFeedback feedback_;              // across the walk's moments: blur is judged against the recent views
};

}  // namespace viewsphere
