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
  // Shots that may wait for the worker (the one in progress not counted).
  // SfM per shot is slower than saving one, so a long fast capture would
  // otherwise queue without bound.
  static constexpr int kDefaultMaxQueued = 64;
  // `after_shot` (may be empty) runs on the worker thread after each shot,
  // while the loop is not changing (e.g. to refresh a live localizer).
  // `max_queued` >= 1 bounds the queue (see Submit).
  ShotWorker(CaptureLoop* loop, std::function<void(const CaptureLoop&, const Completion&)> after_shot = {},
             int max_queued = kDefaultMaxQueued);
  // Processes what was submitted, then joins.
  ~ShotWorker();
  ShotWorker(const ShotWorker&) = delete;
  ShotWorker& operator=(const ShotWorker&) = delete;

  // Queues a saved shot. When `max_queued` shots already wait, blocks until
  // the worker takes one: a saved shot is on disk and is to be reconstructed,
  // so it is neither dropped nor queued without bound; the caller (the
  // recording thread) pauses instead, and FullWaits() counts those pauses.
  void Submit(int shot_id, const std::string& path, const std::string& name);
  // Completions since the last call, in submission order; never blocks.
  std::vector<Completion> Poll();
  // Blocks until every submitted shot is processed.
  void Drain();
  // Shots submitted and not yet completed.
  int Pending() const;
  // Submits that found the queue full and waited.
  int FullWaits() const;

 private:
  struct Job {
    int shot_id;
    std::string path, name;
  };
  void Run();

  CaptureLoop* loop_;
  std::function<void(const CaptureLoop&, const Completion&)> after_shot_;
  mutable std::mutex mutex_;
  std::condition_variable wake_, idle_, room_;
  int max_queued_;
  int full_waits_ = 0;
  std::deque<Job> jobs_;
  std::vector<Completion> done_;
  int pending_ = 0;
  bool stopping_ = false;
  std::thread thread_;
};

}  // namespace viewsphere
