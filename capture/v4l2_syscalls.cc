#include "capture/v4l2_syscalls.h"

#include <libv4l2.h>

#include <cerrno>

namespace viewsphere {

int V4l2Syscalls::Open(const char* path, int flags) { return v4l2_open(path, flags); }

int V4l2Syscalls::Close(int fd) { return v4l2_close(fd); }

int V4l2Syscalls::Ioctl(int fd, unsigned long request, void* arg) { return v4l2_ioctl(fd, request, arg); }

void* V4l2Syscalls::Mmap(void* addr, size_t length, int prot, int flags, int fd, off_t offset) {
  return v4l2_mmap(addr, length, prot, flags, fd, offset);
}

int V4l2Syscalls::Munmap(void* addr, size_t length) { return v4l2_munmap(addr, length); }

int V4l2Syscalls::Poll(pollfd* fds, nfds_t nfds, int timeout_ms) { return ::poll(fds, nfds, timeout_ms); }

std::shared_ptr<V4l2Syscalls> LibV4l2Syscalls() {
  static const std::shared_ptr<V4l2Syscalls> syscalls = std::make_shared<V4l2Syscalls>();
  return syscalls;
}

int V4l2IoctlRetry(V4l2Syscalls& syscalls, int fd, unsigned long request, void* arg) {
  int result;
  do {
    result = syscalls.Ioctl(fd, request, arg);
  } while (result == -1 && errno == EINTR);
  return result;
}

}  // namespace viewsphere
