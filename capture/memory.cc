#include "capture/memory.h"

#include <malloc.h>

namespace viewsphere {

void RetainFreedMemory() {
  // Blocks up to glibc's largest mmap threshold (32 MB on 64-bit) come from
  // the heap, and the heap's top is never trimmed.
  mallopt(M_MMAP_THRESHOLD, 32 * 1024 * 1024);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
  mallopt(M_TOP_PAD, 64 * 1024 * 1024);
}

}  // namespace viewsphere
