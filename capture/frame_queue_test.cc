#include "capture/frame_queue.h"

#include <thread>

#include <gtest/gtest.h>

namespace viewsphere {
namespace {

TEST(BufferPoolTest, BoundedAndReturnsBuffersOnRelease) {
  auto pool = BufferPool::Create(2);
  cv::Mat a, b, c;
  std::shared_ptr<void> la, lb, lc;
  ASSERT_TRUE(pool->Acquire(4, 4, CV_8UC3, &a, &la));
  ASSERT_TRUE(pool->Acquire(4, 4, CV_8UC3, &b, &lb));
  EXPECT_FALSE(pool->Acquire(4, 4, CV_8UC3, &c, &lc));
  EXPECT_EQ(pool->in_use(), 2);
  uchar* data = a.data;
  la.reset();
  EXPECT_EQ(pool->in_use(), 1);
  ASSERT_TRUE(pool->Acquire(4, 4, CV_8UC3, &c, &lc));
  EXPECT_EQ(c.data, data);  // the same memory came back, nothing reallocated
}

TEST(BufferPoolTest, LeaseOutlivingPoolIsSafe) {
  cv::Mat m;
  std::shared_ptr<void> lease;
  {
    auto pool = BufferPool::Create(1);
    ASSERT_TRUE(pool->Acquire(2, 2, CV_8UC1, &m, &lease));
  }
  lease.reset();  // must not touch the destroyed pool
  SUCCEED();
}

TEST(FrameQueueTest, HandsFramesAcrossThreadsInOrder) {
  FrameQueue queue(8);
  std::thread producer([&queue] {
    for (uint64_t i = 0; i < 5; ++i) {
      Frame f;
      f.sequence = i;
      while (!queue.Push(f)) std::this_thread::yield();
    }
  });
  for (uint64_t i = 0; i < 5; ++i) {
    Frame f;
    ASSERT_TRUE(queue.Pop(&f, std::chrono::milliseconds(2000)).ok());
    EXPECT_EQ(f.sequence, i);
  }
  producer.join();
}

TEST(FrameQueueTest, FullQueueDropsAndFailureSurfacesAfterDrain) {
  FrameQueue queue(1);
  EXPECT_TRUE(queue.Push(Frame{}));
  EXPECT_FALSE(queue.Push(Frame{}));
  queue.Fail(Status(StatusCode::kDeviceLost, "camera gone"));
  Frame f;
  EXPECT_TRUE(queue.Pop(&f, std::chrono::milliseconds(10)).ok());
  EXPECT_EQ(queue.Pop(&f, std::chrono::milliseconds(10)).code(), StatusCode::kDeviceLost);
  queue.Reset();
  EXPECT_EQ(queue.Pop(&f, std::chrono::milliseconds(10)).code(), StatusCode::kTimeout);
}

}  // namespace
}  // namespace viewsphere
