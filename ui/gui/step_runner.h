// Runs the steps after capture (`viewsphere dense|clean|mesh|measure|export
// SESSION ...`) as child processes on a thread of their own, so the window
// stays responsive, a step can be cancelled (the child's process group is
// stopped: its outputs are written atomically, so what was saved before
// stays), and its progress lines reach the screen. The child is the same
// executable the CLI runs: a GUI step and the CLI give the same files.
#pragma once

#include <atomic>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "capture/status.h"

namespace viewsphere {

// What a step has said so far: its last line and, when a line carried one
// ("12/40", "35%"), the fraction done.
struct StepProgress {
  std::string step;          // "dense", ...
  bool running = false;
  std::string last_line;
  std::optional<double> fraction;  // [0, 1]
  double elapsed_s = 0.0;
  int finished = 0;          // steps finished so far (any outcome)
  std::optional<Status> outcome;   // of the last finished step
};

// The fraction a progress line reports: the last "k/n" (n > 0, k <= n) or
// "NN%" in it; nullopt when it has none.
std::optional<double> ProgressFraction(const std::string& line);

class StepRunner {
 public:
  // `viewsphere_binary`: the executable ("" = /proc/self/exe).
  explicit StepRunner(std::string viewsphere_binary);
  ~StepRunner();  // cancels and joins a running step
  StepRunner(const StepRunner&) = delete;
  StepRunner& operator=(const StepRunner&) = delete;

  // Starts `viewsphere <args...>` (args[0] = the step); kFailedPrecondition
  // while another step runs.
  Status Start(const std::vector<std::string>& args);
  void Cancel();
  bool running() const;
  StepProgress progress() const;
  // Blocks until the running step ends (tests, scripts); its outcome.
  Status Wait();

 private:
  std::string binary_;
  mutable std::mutex mutex_;
  StepProgress progress_;
  double started_at_s_ = 0.0;
  std::atomic<bool> cancel_{false};
  std::thread worker_;
};

}  // namespace viewsphere
