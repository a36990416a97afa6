// Linked into every executable of the ThreadSanitizer build only (VIEWSPHERE_TSAN).
// OpenCV's parallel_for_ hands work to TBB worker threads; libtbb is not instrumented, so TSan
// cannot see the synchronisation between a worker filling a buffer and the caller reading it,
// and reports each such hand-over as a race. One OpenCV thread keeps the reports to viewsphere's
// own threads, which are what the TSan run checks.
#include <opencv2/core.hpp>

namespace {

struct OpenCvOnTheCallingThread {
  OpenCvOnTheCallingThread() { cv::setNumThreads(1); }
};

const OpenCvOnTheCallingThread kOpenCvOnTheCallingThread;

}  // namespace
