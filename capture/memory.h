// Process-wide allocator settings for a long-running capture process.
#pragma once

namespace viewsphere {

// Keeps freed memory in the heap for reuse instead of handing it back to the
// kernel: every shot allocates the same large buffers again (SIFT's doubled
// first octave alone is ~16 MB per layer at 1 MP), and glibc's defaults
// unmap them on free, so each shot paid for fresh, zeroed pages again (about
// half of SIFT's time per shot here; docs/benchmarks.md). Call once at start,
// before other threads run; the heap stays at its peak size.
void RetainFreedMemory();

}  // namespace viewsphere
