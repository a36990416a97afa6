#include "guidance/shot_worker.h"

namespace viewsphere {

ShotWorker::ShotWorker(CaptureLoop* loop, std::function<void(const CaptureLoop&, const Completion&)> after_shot,
                       int max_queued)
    : loop_(loop), after_shot_(std::move(after_shot)), max_queued_(max_queued) {
  VS_CHECK(loop_ != nullptr);
  VS_CHECK(max_queued_ >= 1);
  thread_ = std::thread([this] { Run(); });
}

ShotWorker::~ShotWorker() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  wake_.notify_all();
  thread_.join();
}

void ShotWorker::Submit(int shot_id, const std::string& path, const std::string& name) {
  {
    std::unique_lock<std::mutex> lock(mutex_);
    if (static_cast<int>(jobs_.size()) >= max_queued_) {
      ++full_waits_;
      room_.wait(lock, [this] { return static_cast<int>(jobs_.size()) < max_queued_; });
    }
    jobs_.push_back({shot_id, path, name});
    ++pending_;
  }
  wake_.notify_all();
}

std::vector<ShotWorker::Completion> ShotWorker::Poll() {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<Completion> out;
  out.swap(done_);
  return out;
}

void ShotWorker::Drain() {
  std::unique_lock<std::mutex> lock(mutex_);
  idle_.wait(lock, [this] { return pending_ == 0; });
}

int ShotWorker::Pending() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return pending_;
}

int ShotWorker::FullWaits() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return full_waits_;
}

void ShotWorker::Run() {
  for (;;) {
    Job job;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      wake_.wait(lock, [this] { return stopping_ || !jobs_.empty(); });
      if (jobs_.empty()) return;  // stopping, nothing left
      job = std::move(jobs_.front());
      jobs_.pop_front();
    }
    room_.notify_all();
    Completion completion;
    completion.shot_id = job.shot_id;
    completion.outcome = loop_->ProcessShot(job.path, job.name);
    completion.after = loop_->Snapshot();
    if (after_shot_) after_shot_(*loop_, completion);
    {
      std::lock_guard<std::mutex> lock(mutex_);
      done_.push_back(std::move(completion));
      --pending_;
    }
    idle_.notify_all();
  }
}

}  // namespace viewsphere
