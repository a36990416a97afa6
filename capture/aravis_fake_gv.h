// TEST AND BENCHMARK ONLY: runs Aravis' fake GigE Vision camera
// (arv-fake-gv-camera-0.8) on loopback as a child process, so that tests can
// stream over the real GigE Vision path and "unplug" the camera by killing it.
//
// The fake always serves GVCP on 127.0.0.1:3956, so only one can answer at a
// time: Start() takes an exclusive lock file that parallel test processes wait
// on, and checks that the camera answering on 127.0.0.1 has its serial.
#pragma once

#include <sys/types.h>

#include <chrono>
#include <memory>
#include <string>
#include <utility>

#include "capture/status.h"

namespace viewsphere {

class FakeGvCamera {
 public:
  // Starts the fake with `serial` and waits until it answers on 127.0.0.1.
  // kUnavailable when the tool is not installed or another device holds the port.
  static StatusOr<std::unique_ptr<FakeGvCamera>> Start(
      const std::string& serial, std::chrono::milliseconds timeout = std::chrono::seconds(15));
  // A serial unique to this process ("VS<pid>"), so parallel runs do not clash.
  static std::string UniqueSerial();

  FakeGvCamera(const FakeGvCamera&) = delete;
  FakeGvCamera& operator=(const FakeGvCamera&) = delete;
  ~FakeGvCamera();  // kills the fake and releases the lock

  // Kills the fake (SIGKILL) and reaps it: the camera vanishes as if unplugged.
  void Kill();
  bool running() const { return pid_ > 0; }
  const std::string& serial() const { return serial_; }
  // Aravis device id, as `arv-tool-0.8` lists it.
  std::string device_id() const { return "Aravis-Fake-" + serial_; }
  static constexpr const char* kAddress = "127.0.0.1";
  // The fake's executable, and the lock file every user of the loopback fake
  // holds (flock LOCK_EX) while its fake runs: a test that starts the tool
  // itself (e.g. next to a child `viewsphere cameras`) takes the same lock.
  static constexpr const char* kTool = "arv-fake-gv-camera-0.8";
  static constexpr const char* kLockPath = "/tmp/viewsphere-aravis-fake-gv.lock";

 private:
  FakeGvCamera(int lock_fd, pid_t pid, std::string serial)
      : lock_fd_(lock_fd), pid_(pid), serial_(std::move(serial)) {}

  int lock_fd_ = -1;
  pid_t pid_ = -1;
  std::string serial_;
};

}  // namespace viewsphere
