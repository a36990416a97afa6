// RetainFreedMemory: a freed shot-sized buffer stays in the heap, ready for
// the next shot, instead of going back to the kernel.
#include "capture/memory.h"

#include <gtest/gtest.h>
#include <malloc.h>

#include <cstdlib>
#include <cstring>

namespace viewsphere {
namespace {

constexpr size_t kShotBuffer = 16 * 1024 * 1024;

struct BigBlock {
  size_t mapped_while_held = 0;  // bytes in blocks mapped on their own
  size_t free_in_heap_after = 0;
};

BigBlock AllocateAndFree() {
  BigBlock out;
  char* buffer = static_cast<char*>(std::malloc(kShotBuffer));
  std::memset(buffer, 1, kShotBuffer);
  // Keep the compiler from eliding the allocation.
  asm volatile("" : : "r"(buffer) : "memory");
  out.mapped_while_held = mallinfo2().hblkhd;
  std::free(buffer);
  out.free_in_heap_after = mallinfo2().fordblks;
  return out;
}

TEST(MemoryTest, FreedShotBuffersStayInTheHeap) {
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
  // The sanitizers replace glibc's malloc (mallinfo2 reads zeros): what this
  // measures does not exist in their builds. Only there; CI's check_skips
  // fails on any skip it does not list.
  GTEST_SKIP() << "measures glibc's allocator, which the sanitizer build replaces";
#endif
  // glibc's default: a fresh 16 MB block is mapped on its own (and unmapped,
  // pages and all, when freed).
  EXPECT_GE(AllocateAndFree().mapped_while_held, kShotBuffer);
  RetainFreedMemory();
  for (int shot = 0; shot < 3; ++shot) {
    const BigBlock block = AllocateAndFree();
    EXPECT_LT(block.mapped_while_held, kShotBuffer);
    EXPECT_GE(block.free_in_heap_after, kShotBuffer);
  }
}

}  // namespace
}  // namespace viewsphere
