// Helpers of the end-to-end tests: a temporary folder, and the one runner of
// child processes (the built viewsphere executable, or any other program):
// started from an argv vector with posix_spawnp (never through a shell), in
// a process group of its own, stdin from /dev/null (or a file), stdout and stderr
// captured separately (or merged, as 2>&1), optional extra environment and
// working directory, and a timeout after which the child's whole process
// group gets SIGKILL and the result says it timed out.
//
//   RunResult r = RunViewsphere({"session", "info", dir, "--json"}, WithTimeout(60));
//   RunResult c = RunProcess({"colmap", "model_converter", ...}, WithTimeout(120).MergeOutput());
//
// A test that signals the child itself (SIGKILL in the middle of a run, say)
// holds a ChildProcess (StartViewsphere): read OutSoFar(), Signal(), then Wait().
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/mman.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

extern char** environ;

namespace viewsphere_test {

namespace fs = std::filesystem;

class TempDir {
 public:
  TempDir() {
    std::string pattern = ::testing::TempDir() + "viewsphere_e2e_XXXXXX";
    EXPECT_NE(::mkdtemp(pattern.data()), nullptr);
    path_ = pattern;
  }
  ~TempDir() { fs::remove_all(path_); }
  std::string Sub(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

// Every file and folder below `root`, relative to it (for "nothing else was
// written or removed").
inline std::set<std::string> FilesBelow(const fs::path& root) {
  std::set<std::string> out;
  std::error_code ec;
  for (auto it = fs::recursive_directory_iterator(root, ec); it != fs::recursive_directory_iterator(); it.increment(ec))
    out.insert(fs::relative(it->path(), root).string());
  return out;
}

inline std::string ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

inline void WriteBytes(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << bytes;
}

struct RunOptions {
  // From the start; then SIGKILL to the child's process group, timed_out, and a test failure.
  double timeout_s = 120.0;
  // Set (or replaced) on top of this process's environment.
  std::vector<std::pair<std::string, std::string>> env;
  // The child's working directory; empty: this process's.
  std::string cwd;
  // stderr into `out` as well, interleaved as written (2>&1); `err` then stays empty.
  bool merge_output = false;
  // The file the child reads as stdin (keys for `capture --keys`, say); empty: /dev/null.
  std::string stdin_path;

  // Setters for one expression: WithTimeout(180).Env("NAME", "value").MergeOutput().
  RunOptions& Env(const std::string& name, const std::string& value) & {
    env.emplace_back(name, value);
    return *this;
  }
  RunOptions& Cwd(const std::string& dir) & {
    cwd = dir;
    return *this;
  }
  RunOptions& MergeOutput() & {
    merge_output = true;
    return *this;
  }
  RunOptions& Stdin(const std::string& path) & {
    stdin_path = path;
    return *this;
  }
  // On a temporary, a new value (nothing refers into the temporary).
  RunOptions Env(const std::string& name, const std::string& value) && { return std::move(Env(name, value)); }
  RunOptions Cwd(const std::string& dir) && { return std::move(Cwd(dir)); }
  RunOptions MergeOutput() && { return std::move(MergeOutput()); }
  RunOptions Stdin(const std::string& path) && { return std::move(Stdin(path)); }
};

// RunOptions with `seconds` as the timeout.
inline RunOptions WithTimeout(double seconds) {
  RunOptions options;
  options.timeout_s = seconds;
  return options;
}

struct RunResult {
  int exit_code = -1;      // its exit status; 128 + signal when a signal ended it; -1 when it did not start
  int signal = 0;          // the signal that ended it, else 0
  bool timed_out = false;  // stopped at the timeout (SIGKILL to its process group)
  std::string out;         // stdout (and stderr with merge_output)
  std::string err;         // stderr; why, when it did not start
};

inline std::string CommandLineText(const std::vector<std::string>& argv) {
  std::string text;
  for (const std::string& a : argv) text += (text.empty() ? "" : " ") + a;
  return text;
}

inline std::string Describe(const RunResult& r) {
  std::string head = "exit " + std::to_string(r.exit_code);
  if (r.signal != 0) head += " (signal " + std::to_string(r.signal) + ")";
  if (r.timed_out) head += " (timed out)";
  return head + "\n--- stdout\n" + r.out + "\n--- stderr\n" + r.err;
}

// A child process started from `argv` (argv[0] searched on PATH when it has
// no '/'); reaped by Wait() or, still running, killed and reaped by the
// destructor (so a failed ASSERT leaves nothing behind).
class ChildProcess {
 public:
  explicit ChildProcess(std::vector<std::string> argv, RunOptions options = {})
      : argv_(std::move(argv)), options_(std::move(options)) {
    deadline_ = std::chrono::steady_clock::now() +
                std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                    std::chrono::duration<double>(options_.timeout_s));
    if (argv_.empty()) {
      Fail("nothing to run: empty argv");
      return;
    }
    // Output into anonymous in-memory files: nothing blocks the child while
    // the test sleeps, and what it wrote so far can be read at any time.
    out_fd_ = ::memfd_create("test_child_stdout", MFD_CLOEXEC);
    err_fd_ = ::memfd_create("test_child_stderr", MFD_CLOEXEC);
    if (out_fd_ < 0 || err_fd_ < 0) {
      Fail(std::string("memfd_create: ") + std::strerror(errno));
      return;
    }
    // This process's environment, then options.env, a later entry replacing an earlier one of the same name.
    std::vector<std::string> env;
    const auto set = [&env](const std::string& name, const std::string& entry) {
      for (std::string& e : env) {
        if (e.compare(0, name.size() + 1, name + "=") == 0) {
          e = entry;
          return;
        }
      }
      env.push_back(entry);
    };
    for (char** e = environ; e != nullptr && *e != nullptr; ++e) env.emplace_back(*e);
    for (const auto& [name, value] : options_.env) set(name, name + "=" + value);
    std::vector<char*> argv_ptrs, env_ptrs;
    for (std::string& a : argv_) argv_ptrs.push_back(a.data());
    argv_ptrs.push_back(nullptr);
    for (std::string& e : env) env_ptrs.push_back(e.data());
    env_ptrs.push_back(nullptr);

    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    const char* stdin_path = options_.stdin_path.empty() ? "/dev/null" : options_.stdin_path.c_str();
    posix_spawn_file_actions_addopen(&actions, STDIN_FILENO, stdin_path, O_RDONLY, 0);
    posix_spawn_file_actions_adddup2(&actions, out_fd_, STDOUT_FILENO);
    posix_spawn_file_actions_adddup2(&actions, options_.merge_output ? out_fd_ : err_fd_, STDERR_FILENO);
    if (!options_.cwd.empty()) posix_spawn_file_actions_addchdir_np(&actions, options_.cwd.c_str());
    // A process group of its own, so that the timeout stops everything it
    // started; no signal blocked and every one at its default action,
    // whatever this test process set up.
    sigset_t none, all;
    sigemptyset(&none);
    sigfillset(&all);
    posix_spawnattr_t attr;
    posix_spawnattr_init(&attr);
    posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETPGROUP | POSIX_SPAWN_SETSIGMASK | POSIX_SPAWN_SETSIGDEF);
    posix_spawnattr_setpgroup(&attr, 0);
    posix_spawnattr_setsigmask(&attr, &none);
    posix_spawnattr_setsigdefault(&attr, &all);
    pid_t pid = -1;
    const int error = ::posix_spawnp(&pid, argv_ptrs[0], &actions, &attr, argv_ptrs.data(), env_ptrs.data());
    posix_spawn_file_actions_destroy(&actions);
    posix_spawnattr_destroy(&attr);
    if (error != 0) {
      Fail("cannot start " + argv_[0] + ": " + std::strerror(error));
      return;
    }
    pid_ = pid;
  }

  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  ~ChildProcess() {
    if (pid_ > 0) {
      ::kill(-pid_, SIGKILL);
      Reap();
    }
    CloseFds();
  }

  // -1 when it did not start or has been reaped.
  pid_t pid() const { return pid_; }
  // Sends `sig` to the child alone (not to its process group).
  void Signal(int sig) const {
    if (pid_ > 0) ::kill(pid_, sig);
  }
  // What it has written so far.
  std::string OutSoFar() const { return ReadAll(out_fd_); }
  std::string ErrSoFar() const { return ReadAll(err_fd_); }

  // Waits until it exits or the timeout; whatever is left of its process
  // group then gets SIGKILL. Later calls return the same result.
  RunResult Wait() {
    if (pid_ <= 0) return result_;
    for (;;) {
      siginfo_t info;
      info.si_pid = 0;
      // WNOWAIT: the exited leader stays a zombie, so its group id stays reserved for the kill below.
      if (::waitid(P_PID, static_cast<id_t>(pid_), &info, WEXITED | WNOHANG | WNOWAIT) == 0 && info.si_pid == pid_)
        break;
      if (std::chrono::steady_clock::now() >= deadline_) {
        result_.timed_out = true;
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    ::kill(-pid_, SIGKILL);  // the timed-out child, or anything the exited one left behind
    const int status = Reap();
    if (WIFEXITED(status)) {
      result_.exit_code = WEXITSTATUS(status);
    } else if (WIFSIGNALED(status)) {
      result_.signal = WTERMSIG(status);
      result_.exit_code = 128 + result_.signal;
    }
    result_.out = ReadAll(out_fd_);
    result_.err = ReadAll(err_fd_);
    CloseFds();
    if (result_.timed_out)
      ADD_FAILURE() << CommandLineText(argv_) << "\ndid not finish within " << options_.timeout_s
                    << " s: its process group was killed\n"
                    << Describe(result_);
    return result_;
  }

 private:
  void Fail(const std::string& why) {
    result_.err = why;
    ADD_FAILURE() << why;
  }
  int Reap() {
    int status = 0;
    while (::waitpid(pid_, &status, 0) < 0 && errno == EINTR) {
    }
    pid_ = -1;
    return status;
  }
  void CloseFds() {
    for (int* fd : {&out_fd_, &err_fd_}) {
      if (*fd >= 0) ::close(*fd);
      *fd = -1;
    }
  }
  static std::string ReadAll(int fd) {
    std::string text;
    if (fd < 0) return text;
    char buffer[65536];
    for (off_t offset = 0;;) {
      const ssize_t n = ::pread(fd, buffer, sizeof(buffer), offset);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) break;
      text.append(buffer, static_cast<size_t>(n));
      offset += n;
    }
    return text;
  }

  std::vector<std::string> argv_;
  RunOptions options_;
  std::chrono::steady_clock::time_point deadline_;
  pid_t pid_ = -1;
  int out_fd_ = -1, err_fd_ = -1;
  RunResult result_;
};

// Runs `argv` to completion (or its timeout).
inline RunResult RunProcess(const std::vector<std::string>& argv, const RunOptions& options = {}) {
  return ChildProcess(argv, options).Wait();
}

#ifdef VIEWSPHERE_EXE
// The built viewsphere executable with `args`, libcamera's logging quiet
// (LIBCAMERA_LOG_LEVELS=*:ERROR) unless options.env says otherwise.
inline std::vector<std::string> ViewsphereArgv(const std::vector<std::string>& args) {
  std::vector<std::string> argv = {VIEWSPHERE_EXE};
  argv.insert(argv.end(), args.begin(), args.end());
  return argv;
}
inline RunOptions ViewsphereOptions(RunOptions options) {
  options.env.insert(options.env.begin(), {"LIBCAMERA_LOG_LEVELS", "*:ERROR"});
  return options;
}
inline RunResult RunViewsphere(const std::vector<std::string>& args, const RunOptions& options = {}) {
  return RunProcess(ViewsphereArgv(args), ViewsphereOptions(options));
}
inline ChildProcess StartViewsphere(const std::vector<std::string>& args, const RunOptions& options = {}) {
  return ChildProcess(ViewsphereArgv(args), ViewsphereOptions(options));
}
#endif

// A virtual X server of the test's own for the window's tests (xvfb-run's
// clean-up can fail after the command and replace its exit status).
class VirtualDisplay {
 public:
  bool Start() {
    for (int n = 90; n < 140; ++n) {
      if (fs::exists("/tmp/.X11-unix/X" + std::to_string(n)) || fs::exists("/tmp/.X" + std::to_string(n) + "-lock"))
        continue;
      server_ = std::make_unique<ChildProcess>(
          std::vector<std::string>{"Xvfb", ":" + std::to_string(n), "-screen", "0", "1280x720x24", "-nolisten", "tcp"},
          WithTimeout(600));
      for (int wait = 0; wait < 100; ++wait) {
        if (fs::exists("/tmp/.X11-unix/X" + std::to_string(n))) {
          display_ = ":" + std::to_string(n);
          return true;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
      }
      server_.reset();
    }
    return false;
  }
  ~VirtualDisplay() {
    if (server_) {
      server_->Signal(SIGTERM);
      server_->Wait();
    }
  }
  const std::string& display() const { return display_; }

 private:
  std::unique_ptr<ChildProcess> server_;
  std::string display_;
};

}  // namespace viewsphere_test
