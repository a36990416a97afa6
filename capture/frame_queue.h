// Bounded buffer pool and completion queue: backend threads fill pooled
// buffers and push completions; the app thread pops them in Next().
// When every buffer is in use the backend drops the frame (counted) instead of
// allocating, so memory stays bounded whatever the app does.
#pragma once

#include <chrono>
#include <condition_variable>
#include <deque>
#include <memory>
#include <mutex>
#include <vector>

#include <opencv2/core.hpp>

#include "capture/frame.h"
#include "capture/status.h"

namespace viewsphere {

class BufferPool : public std::enable_shared_from_this<BufferPool> {
 public:
  // `count` buffers, each allocated lazily at the first Acquire of a size/type.
  static std::shared_ptr<BufferPool> Create(int count);

  // A free buffer of the given geometry, or an empty Mat when all are in use.
  // `lease` returns the buffer to the pool when released.
  bool Acquire(int rows, int cols, int type, cv::Mat* buffer, std::shared_ptr<void>* lease);
  int capacity() const { return static_cast<int>(slots_.size()); }
  int in_use() const;

 private:
  explicit BufferPool(int count) : slots_(count), busy_(count, false) {}
  void Release(int index);

  mutable std::mutex mutex_;
  std::vector<cv::Mat> slots_;
  std::vector<bool> busy_;
};

class FrameQueue {
 public:
  explicit FrameQueue(size_t capacity) : capacity_(capacity) {}

  // Producer side. Returns false (frame dropped) when the queue is full.
  bool Push(Frame frame);
  // Marks the stream as failed: Pop returns `status` once the queue drains.
  void Fail(const Status& status);
  void Reset();

  // Consumer side (app thread).
  Status Pop(Frame* frame, std::chrono::milliseconds timeout);

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<Frame> frames_;
  size_t capacity_;
  Status failure_;
};

}  // namespace viewsphere
