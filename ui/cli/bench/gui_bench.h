// `viewsphere bench gui`: frame times of the capture screen (1280x720 with a
// camera-rate preview, headless or in a window) idle and while the demo's SfM
// runs on another thread, and of the model screen over a dense cloud of N
// points while it orbits (level of detail) and when still (every point); and
// the latency from the Shoot key typed into the live capture screen to the
// shot saved in the session. Figures only: the goals are in the issue, not asserted here.
#pragma once

#include <string>
#include <vector>

#include "capture/status.h"

namespace viewsphere {

struct GuiBenchOptions {
  int width = 1280;
  int height = 720;
  double seconds = 5.0;                        // per capture-screen measurement
  bool window = false;                         // draw in a GLFW window (needs a display)
  bool with_sfm = true;                        // also measure while the demo's walk runs
  std::vector<int> cloud_points = {1000000};   // model view sizes
  int cloud_frames = 20;                       // frames per model view size, orbiting and still
  int moving_points = 60000;                   // the model screen's level of detail while moving
  // Key to shot saved: shots typed into the live screen over this camera (0 = skip), one every
  // `shot_spacing_s` once the previous one is saved.
  int latency_shots = 10;
  double shot_spacing_s = 1.2;
  std::string latency_camera = "synthetic:textured?width=1280&height=720&fps=30";
  Status Check() const;
};

struct GuiBenchRow {
  std::string what;
  int frames = 0;  // the latency row: shots saved (its fps is 0)
  double fps = 0.0, median_ms = 0.0, p95_ms = 0.0, max_ms = 0.0;
};

StatusOr<std::vector<GuiBenchRow>> RunGuiBench(const GuiBenchOptions& options);

}  // namespace viewsphere
