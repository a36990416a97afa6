#include "capture/frame_queue.h"

namespace viewsphere {

std::shared_ptr<BufferPool> BufferPool::Create(int count) {
  return std::shared_ptr<BufferPool>(new BufferPool(count));
}

bool BufferPool::Acquire(int rows, int cols, int type, cv::Mat* buffer, std::shared_ptr<void>* lease) {
  std::lock_guard<std::mutex> lock(mutex_);
  for (size_t i = 0; i < slots_.size(); ++i) {
    if (busy_[i]) continue;
    cv::Mat& slot = slots_[i];
    if (slot.rows != rows || slot.cols != cols || slot.type() != type) slot.create(rows, cols, type);
    busy_[i] = true;
    *buffer = slot;  // shares the data; no copy
    std::weak_ptr<BufferPool> weak = weak_from_this();
    int index = static_cast<int>(i);
    *lease = std::shared_ptr<void>(nullptr, [weak, index](void*) {
      if (auto pool = weak.lock()) pool->Release(index);
    });
    return true;
  }
  return false;
}

int BufferPool::in_use() const {
  std::lock_guard<std::mutex> lock(mutex_);
  int n = 0;
  for (bool b : busy_) n += b;
  return n;
}

void BufferPool::Release(int index) {
  std::lock_guard<std::mutex> lock(mutex_);
  busy_[index] = false;
}

bool FrameQueue::Push(Frame frame) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (frames_.size() >= capacity_) return false;
    frames_.push_back(std::move(frame));
  }
  cv_.notify_one();
  return true;
}

void FrameQueue::Fail(const Status& status) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    failure_ = status;
  }
  cv_.notify_all();
}

void FrameQueue::Reset() {
  std::lock_guard<std::mutex> lock(mutex_);
  frames_.clear();
  failure_ = Status::Ok();
}

Status FrameQueue::Pop(Frame* frame, std::chrono::milliseconds timeout) {
  std::unique_lock<std::mutex> lock(mutex_);
  cv_.wait_for(lock, timeout, [this] { return !frames_.empty() || !failure_.ok(); });
  if (!frames_.empty()) {
    *frame = std::move(frames_.front());
    frames_.pop_front();
    return Status::Ok();
  }
  if (!failure_.ok()) return failure_;
  return Status(StatusCode::kTimeout, "no frame within " + std::to_string(timeout.count()) + " ms");
}

}  // namespace viewsphere
