// The device calls the V4L2 backend makes, behind a table that tests replace.
// libv4l2 issues raw syscalls itself, so an LD_PRELOAD shim cannot stand in for
// a camera; instead V4l2Source calls the device only through this interface.
// Every call follows the C convention of the call it wraps: -1 (MAP_FAILED for
// Mmap) with errno set on failure.
#pragma once

#include <poll.h>
#include <sys/types.h>

#include <cstddef>
#include <memory>

namespace viewsphere {

class V4l2Syscalls {
 public:
  virtual ~V4l2Syscalls() = default;

  // The default implementations call libv4l2 (v4l2_open, v4l2_close,
  // v4l2_ioctl, v4l2_mmap, v4l2_munmap) and poll(2).
  virtual int Open(const char* path, int flags);
  virtual int Close(int fd);
  virtual int Ioctl(int fd, unsigned long request, void* arg);
  virtual void* Mmap(void* addr, size_t length, int prot, int flags, int fd, off_t offset);
  virtual int Munmap(void* addr, size_t length);
  virtual int Poll(pollfd* fds, nfds_t nfds, int timeout_ms);
};

// The libv4l2-backed table used for real cameras (shared, stateless).
std::shared_ptr<V4l2Syscalls> LibV4l2Syscalls();

// Ioctl retried while it fails with EINTR, as every V4L2 client must.
int V4l2IoctlRetry(V4l2Syscalls& syscalls, int fd, unsigned long request, void* arg);

}  // namespace viewsphere
