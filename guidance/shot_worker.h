// Runs the capture loop's SfM updates on a worker thread so the preview never
// waits: the app thread submits saved shots and polls completions (as
// libcamera hands request completions to the application's thread).
#pragma once

#include <condition_variable>
#include <deque>
#include <functional>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "guidance/capture_loop.h"

namespace viewsphere {

class ShotWorker {
 public:
  struct Completion {
    int shot_id = 0;  // as submitted (the session's shot id)
    StatusOr<ShotOutcome> outcome = Status(StatusCode::kCancelled, "not processed");
    // The loop right after this shot, copied on the worker thread: what the
    // app thread shows instead of reading the loop while it changes.
    LoopSnapshot after;
  };
  // `after_shot` (may be empty) runs on the worker thread after each shot,
  // while the loop is not changing (e.g. to refresh a live localizer).
  ShotWorker(CaptureLoop* loop, std::function<void(const CaptureLoop&, const Completion&)> after_shot = {});
  // Processes what was submitted, then joins.
  ~ShotWorker();
  ShotWorker(const ShotWorker&) = delete;
  ShotWorker& operator=(const ShotWorker&) = delete;

  void Submit(int shot_id, const std::string& path, const std::string& name);
  // Completions since the last call, in submission order; never blocks.
  std::vector<Completion> Poll();
  // Blocks until every submitted shot is processed.
  void Drain();
  // Shots submitted and not yet completed.
  int Pending() const;

 private:
  struct Job {
    int shot_id;
    std::string path, name;
  };
  void Run();

  CaptureLoop* loop_;
  std::function<void(const CaptureLoop&, const Completion&)> after_shot_;
  mutable std::mutex mutex_;
  std::condition_variable wake_, idle_;
  std::deque<Job> jobs_;
  std::vector<Completion> done_;
  int pending_ = 0;
  bool stopping_ = false;
  std::thread thread_;
};

}  // namespace viewsphere
