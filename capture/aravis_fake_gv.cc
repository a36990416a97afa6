#include "capture/aravis_fake_gv.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <thread>
#include <vector>

#include <arv.h>

namespace viewsphere {

namespace {

constexpr const char* kFakeTool = FakeGvCamera::kTool;
constexpr const char* kLockPath = FakeGvCamera::kLockPath;

void KillAndReap(pid_t pid) {
  if (pid <= 0) return;
  kill(pid, SIGKILL);
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
}

// The serial of the GigE Vision camera answering on 127.0.0.1, or empty.
std::string SerialAnsweringOnLoopback() {
  GError* error = nullptr;
  ArvCamera* camera = arv_camera_new(FakeGvCamera::kAddress, &error);
  if (error) g_error_free(error);
  if (!camera) return "";
  const char* serial = arv_camera_get_device_serial_number(camera, nullptr);
  std::string result = serial ? serial : "";
  g_object_unref(camera);
  return result;
}

}  // namespace

std::string FakeGvCamera::UniqueSerial() { return "VS" + std::to_string(getpid()); }

StatusOr<std::unique_ptr<FakeGvCamera>> FakeGvCamera::Start(const std::string& serial,
                                                            std::chrono::milliseconds timeout) {
  int lock_fd = open(kLockPath, O_RDWR | O_CREAT | O_CLOEXEC, 0666);
  if (lock_fd < 0)
    return Status(StatusCode::kIoError, std::string("cannot open ") + kLockPath + ": " + std::strerror(errno));
  while (flock(lock_fd, LOCK_EX) < 0) {
    if (errno != EINTR) {
      close(lock_fd);
      return Status(StatusCode::kIoError, std::string("cannot lock ") + kLockPath + ": " + std::strerror(errno));
    }
  }

  std::vector<std::string> args = {kFakeTool, "-i", kAddress, "-s", serial};
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = fork();
  if (pid < 0) {
    close(lock_fd);
    return Status(StatusCode::kIoError, std::string("fork failed: ") + std::strerror(errno));
  }
  if (pid == 0) {
    // Child: die with the parent so that a crashed test leaves no fake behind.
    prctl(PR_SET_PDEATHSIG, SIGKILL);
    int null_fd = open("/dev/null", O_RDWR);
    if (null_fd >= 0) {
      dup2(null_fd, STDIN_FILENO);
      dup2(null_fd, STDOUT_FILENO);
    }
    execvp(argv[0], argv.data());
    _exit(127);
  }
  std::unique_ptr<FakeGvCamera> fake(new FakeGvCamera(lock_fd, pid, serial));

  auto deadline = std::chrono::steady_clock::now() + timeout;
  std::string answering;
  while (std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(150));
    int status = 0;
    if (waitpid(pid, &status, WNOHANG) == pid) {
      fake->pid_ = -1;
      int code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
      return Status(StatusCode::kUnavailable,
                    std::string(kFakeTool) + " exited with status " + std::to_string(code) +
                        (code == 127 ? "; install aravis-tools (Debian package)" : "; see its output above"));
    }
    answering = SerialAnsweringOnLoopback();
    if (answering == serial) return fake;
    if (!answering.empty()) break;
  }
  return Status(StatusCode::kUnavailable,
                answering.empty()
                    ? std::string(kFakeTool) + " -s " + serial + " did not answer on " + kAddress + " in time"
                    : std::string("another GigE Vision camera (serial ") + answering + ") answers on " + kAddress +
                          ":3956; stop it (e.g. a leftover " + kFakeTool + ") and rerun");
}

void FakeGvCamera::Kill() {
  KillAndReap(pid_);
  pid_ = -1;
}

FakeGvCamera::~FakeGvCamera() {
  Kill();
  if (lock_fd_ >= 0) close(lock_fd_);  // releases the flock
}

}  // namespace viewsphere
