#include "recon/sfm/colmap_runner.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cctype>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <deque>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <thread>

extern char** environ;

namespace viewsphere {

namespace {

constexpr const char* kInstallHint =
    "install Debian's colmap package (scripts/setup.sh) or set VIEWSPHERE_COLMAP";

bool IsExecutableFile(const std::string& path) {
  struct stat st;
  return ::stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode) && ::access(path.c_str(), X_OK) == 0;
}

std::string FormatSeconds(double s) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.1f s", s);
  return buffer;
}

std::string SignalName(int sig) {
  const char* description = ::strsignal(sig);
  return "signal " + std::to_string(sig) + (description ? std::string(" (") + description + ")" : "");
}

// Closes a file descriptor when it goes out of scope.
struct FdCloser {
  int fd = -1;
  ~FdCloser() {
    if (fd >= 0) ::close(fd);
  }
};

// Splits output into lines for the head, the tail, the log and the line
// callback, within fixed bounds (ColmapRunnerOptions: head_lines, tail_lines,
// max_line_bytes, max_log_bytes).
class OutputCollector {
 public:
  OutputCollector(const ColmapRunnerOptions& options, std::ofstream* log) : options_(options), log_(log) {}

  void Append(const char* data, size_t size) {
    if (log_ && *log_) {
      const uint64_t room = options_.max_log_bytes > logged_ ? options_.max_log_bytes - logged_ : 0;
      const uint64_t n = std::min<uint64_t>(room, size);
      log_->write(data, static_cast<std::streamsize>(n));
      logged_ += n;
      log_dropped_ += size - n;
    }
    for (size_t i = 0; i < size; ++i) {
      const char c = data[i];
      if (c == '\n' || c == '\r') {
        FlushLine();
      } else if (partial_.size() < static_cast<size_t>(options_.max_line_bytes)) {
        partial_ += c;
      } else {
        ++cut_;
      }
    }
  }
  void Finish() {
    FlushLine();
    if (log_ && *log_) {
      if (log_dropped_ > 0)
        *log_ << "\n# log capped at " << options_.max_log_bytes << " bytes: " << log_dropped_
              << " more bytes of output were not logged\n";
      log_->flush();
    }
  }
  void Fill(ColmapRunResult* result) const {
    result->head = head_;
    result->tail = {tail_.begin(), tail_.end()};
    result->lines_dropped = lines_dropped_;
    result->bytes_dropped = bytes_dropped_;
    result->log_bytes_dropped = log_dropped_;
  }

 private:
  void FlushLine() {
    if (partial_.empty() && cut_ == 0) return;
    if (cut_ > 0) {
      partial_ += " [" + std::to_string(cut_) + " more bytes cut]";
      bytes_dropped_ += cut_;
      cut_ = 0;
    }
    if (options_.on_line) options_.on_line(partial_);
    if (static_cast<int>(head_.size()) < options_.head_lines) head_.push_back(partial_);
    tail_.push_back(std::move(partial_));
    partial_.clear();
    while (static_cast<int>(tail_.size()) > options_.tail_lines) {
      tail_.pop_front();
      // Line number `popped_` leaves the tail; it is lost unless the head has it.
      if (popped_++ >= head_.size()) ++lines_dropped_;
    }
  }

  const ColmapRunnerOptions& options_;
  std::ofstream* log_;
  std::string partial_;
  uint64_t cut_ = 0;  // bytes of the current line beyond max_line_bytes
  std::vector<std::string> head_;
  std::deque<std::string> tail_;
  size_t popped_ = 0;  // lines that left the tail
  uint64_t lines_dropped_ = 0, bytes_dropped_ = 0, logged_ = 0, log_dropped_ = 0;
};

// How much of a call's output its result does not hold, for messages.
std::string DroppedNote(const ColmapRunResult& result) {
  if (result.lines_dropped == 0 && result.bytes_dropped == 0) return "";
  std::string note = " (" + std::to_string(result.lines_dropped) + " output lines and " +
                     std::to_string(result.bytes_dropped) + " bytes of over-long lines not kept in memory";
  if (!result.log_path.empty())
    note += result.log_bytes_dropped == 0 ? "; the log has them"
                                          : "; the log stopped after its cap, " +
                                                std::to_string(result.log_bytes_dropped) + " bytes were not logged";
  return note + ")";
}

std::string TailText(const std::vector<std::string>& tail, size_t max_lines) {
  std::string out;
  const size_t start = tail.size() > max_lines ? tail.size() - max_lines : 0;
  for (size_t i = start; i < tail.size(); ++i) out += "\n  | " + tail[i];
  return out;
}

// Why the calls in progress should stop: 0 = they should not, a signal
// number (SIGINT/SIGTERM delivered to this process), or kCancelRequested.
// Lock-free, so the signal handler may set it.
constexpr int kCancelRequested = -1;
std::atomic<int> g_cancel{0};
static_assert(std::atomic<int>::is_always_lock_free);

// The stop-signal handlers are installed while at least one call runs, and
// pass every signal on to the handler they replaced (a loop's StopSignals).
std::mutex g_signals_mutex;
int g_running_calls = 0;
struct sigaction g_previous_int {};
struct sigaction g_previous_term {};
bool g_installed_int = false;
bool g_installed_term = false;

extern "C" void OnColmapStopSignal(int sig, siginfo_t* info, void* context) {
  g_cancel.store(sig);
  const struct sigaction& previous = sig == SIGINT ? g_previous_int : g_previous_term;
  if (previous.sa_flags & SA_SIGINFO) {
    if (previous.sa_sigaction) previous.sa_sigaction(sig, info, context);
  } else if (previous.sa_handler != SIG_DFL && previous.sa_handler != SIG_IGN && previous.sa_handler) {
    previous.sa_handler(sig);
  }
}

// Installs the handlers for its lifetime (the first of concurrent calls
// installs, the last restores). A signal the process ignores stays ignored.
class StopSignalScope {
 public:
  StopSignalScope() {
    std::lock_guard<std::mutex> lock(g_signals_mutex);
    if (g_running_calls++ > 0) return;
    g_installed_int = Install(SIGINT, &g_previous_int);
    g_installed_term = Install(SIGTERM, &g_previous_term);
  }
  ~StopSignalScope() {
    std::lock_guard<std::mutex> lock(g_signals_mutex);
    if (--g_running_calls > 0) return;
    if (g_installed_int) ::sigaction(SIGINT, &g_previous_int, nullptr);
    if (g_installed_term) ::sigaction(SIGTERM, &g_previous_term, nullptr);
    g_installed_int = g_installed_term = false;
  }
  StopSignalScope(const StopSignalScope&) = delete;
  StopSignalScope& operator=(const StopSignalScope&) = delete;

 private:
  static bool Install(int sig, struct sigaction* previous) {
    if (::sigaction(sig, nullptr, previous) != 0) return false;
    if (!(previous->sa_flags & SA_SIGINFO) && previous->sa_handler == SIG_IGN) return false;
    struct sigaction action {};
    action.sa_sigaction = OnColmapStopSignal;
    sigemptyset(&action.sa_mask);
    action.sa_flags = SA_SIGINFO | SA_RESTART;
    return ::sigaction(sig, &action, nullptr) == 0;
  }
};

std::string CancelReason(int cancel) {
  if (cancel == kCancelRequested) return "the run was cancelled";
  return std::string("viewsphere got ") + (cancel == SIGINT ? "SIGINT" : cancel == SIGTERM ? "SIGTERM" : "a signal") +
         " (" + ::strsignal(cancel) + ")";
}

// Blocks every signal for its lifetime (around fork, so no handler runs in
// the child before it resets them).
class BlockAllSignals {
 public:
  BlockAllSignals() {
    sigset_t all;
    sigfillset(&all);
    ::pthread_sigmask(SIG_SETMASK, &all, &saved_);
  }
  ~BlockAllSignals() { ::pthread_sigmask(SIG_SETMASK, &saved_, nullptr); }

 private:
  sigset_t saved_;
};

std::string LogFileName(const std::string& subcommand) {
  static std::atomic<int> sequence{0};
  const std::time_t now = std::time(nullptr);
  std::tm tm_now;
  ::localtime_r(&now, &tm_now);
  char stamp[32];
  std::strftime(stamp, sizeof(stamp), "%Y%m%d-%H%M%S", &tm_now);
  std::string safe;
  for (char c : subcommand) safe += (std::isalnum(static_cast<unsigned char>(c)) || c == '_') ? c : '_';
  return std::string(stamp) + "-" + std::to_string(::getpid()) + "-" + std::to_string(sequence.fetch_add(1)) + "-" +
         safe + ".log";
}

}  // namespace

Status ColmapRunnerOptions::Check() const {
  if (timeout.count() <= 0) return Status(StatusCode::kInvalidArgument, "colmap timeout must be positive");
  if (kill_grace.count() < 0) return Status(StatusCode::kInvalidArgument, "colmap kill grace must be >= 0");
  if (tail_lines < 1 || tail_lines > 10000)
    return Status(StatusCode::kInvalidArgument, "colmap tail_lines must be in [1, 10000]");
  if (head_lines < 0 || head_lines > 10000)
    return Status(StatusCode::kInvalidArgument, "colmap head_lines must be in [0, 10000]");
  if (max_line_bytes < 80 || max_line_bytes > (1 << 20))
    return Status(StatusCode::kInvalidArgument, "colmap max_line_bytes must be in [80, 1048576]");
  if (max_log_bytes < 4096)
    return Status(StatusCode::kInvalidArgument, "colmap max_log_bytes must be at least 4096");
  return Status::Ok();
}

ColmapRunner::ColmapRunner(ColmapRunnerOptions options) : options_(std::move(options)) {
  VS_CHECK_MSG(options_.Check().ok(), options_.Check().message());
}

StatusOr<std::string> ColmapRunner::ResolveBinary() const {
  std::string name = options_.binary;
  bool from_env = false;
  if (name.empty()) {
    const char* env = std::getenv("VIEWSPHERE_COLMAP");
    if (env && *env) {
      name = env;
      from_env = true;
    } else {
      name = "colmap";
    }
  }
  if (name.find('/') != std::string::npos) {
    if (IsExecutableFile(name)) return name;
    return Status(StatusCode::kUnavailable, std::string(from_env ? "VIEWSPHERE_COLMAP=" : "colmap binary ") + name +
                                                " is not an executable file: " + kInstallHint);
  }
  const char* path_env = std::getenv("PATH");
  const std::string path = path_env && *path_env ? path_env : "/usr/local/bin:/usr/bin:/bin";
  size_t start = 0;
  while (start <= path.size()) {
    size_t colon = path.find(':', start);
    std::string dir = path.substr(start, colon == std::string::npos ? std::string::npos : colon - start);
    if (dir.empty()) dir = ".";
    const std::string candidate = dir + "/" + name;
    if (IsExecutableFile(candidate)) return candidate;
    if (colon == std::string::npos) break;
    start = colon + 1;
  }
  return Status(StatusCode::kUnavailable, name + " not found on PATH: " + kInstallHint);
}

StatusOr<ColmapRunResult> ColmapRunner::Run(const std::vector<std::string>& args) const {
  VS_CHECK_MSG(!args.empty(), "ColmapRunner::Run needs a subcommand");
  StatusOr<std::string> binary = ResolveBinary();
  if (!binary.ok()) return binary.status();

  ColmapRunResult result;
  result.argv.push_back(*binary);
  result.argv.insert(result.argv.end(), args.begin(), args.end());
  const std::string command = options_.program_name + " " + args[0];
  const std::string command_line = CommandLineText(result.argv);

  std::ofstream log;
  if (!options_.log_dir.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(options_.log_dir, ec);
    result.log_path = (std::filesystem::path(options_.log_dir) / LogFileName(args[0])).string();
    log.open(result.log_path, std::ios::binary | std::ios::trunc);
    if (!log)
      return Status(StatusCode::kIoError, "cannot write colmap log " + result.log_path +
                                              ": check that the log folder is writable");
    log << "$ " << command_line << "\n";
  }

  int pipe_fds[2];
  if (::pipe2(pipe_fds, O_CLOEXEC) != 0)
    return Status(StatusCode::kInternal, "cannot create a pipe for " + command + ": " + std::strerror(errno));
  FdCloser read_end{pipe_fds[0]};
  FdCloser write_end{pipe_fds[1]};

  // Interruptible from here on: SIGINT/SIGTERM stop colmap and the call.
  StopSignalScope stop_signals;
  if (const int cancel = g_cancel.load(); cancel != 0)
    return Status(StatusCode::kCancelled, command + " was not started: " + CancelReason(cancel) + ": " + command_line);

  // Reports an exec failure to the parent (closed by a successful exec).
  int exec_fds[2];
  if (::pipe2(exec_fds, O_CLOEXEC) != 0)
    return Status(StatusCode::kInternal, "cannot create a pipe for " + command + ": " + std::strerror(errno));
  FdCloser exec_read{exec_fds[0]};
  FdCloser exec_write{exec_fds[1]};

  std::vector<char*> argv;
  for (std::string& a : result.argv) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t parent_pid = ::getpid();
  const auto start = std::chrono::steady_clock::now();
  pid_t pid = -1;
  int fork_error = 0;
  {
    BlockAllSignals blocked;
    pid = ::fork();
    fork_error = errno;
    if (pid == 0) {
      // The child: async-signal-safe calls only until exec. Its own process
      // group, so a stop reaches everything it starts; killed when the thread
      // that started it dies (viewsphere SIGKILLed, crashed): PDEATHSIG.
      ::setpgid(0, 0);
      ::prctl(PR_SET_PDEATHSIG, SIGKILL);
      if (::getppid() != parent_pid) ::_exit(127);  // the parent died before prctl
      struct sigaction default_action {};
      default_action.sa_handler = SIG_DFL;
      sigemptyset(&default_action.sa_mask);
      for (int sig : {SIGPIPE, SIGINT, SIGTERM, SIGHUP, SIGQUIT, SIGCHLD}) ::sigaction(sig, &default_action, nullptr);
      const int null_fd = ::open("/dev/null", O_RDONLY | O_CLOEXEC);
      if (null_fd < 0 || ::dup2(null_fd, 0) < 0 || ::dup2(write_end.fd, 1) < 0 || ::dup2(write_end.fd, 2) < 0) {
        const int error = errno;
        (void)!::write(exec_fds[1], &error, sizeof(error));
        ::_exit(127);
      }
      sigset_t none;
      sigemptyset(&none);
      ::pthread_sigmask(SIG_SETMASK, &none, nullptr);
      ::execve(argv[0], argv.data(), environ);
      const int error = errno;
      (void)!::write(exec_fds[1], &error, sizeof(error));
      ::_exit(127);
    }
    // Also here, so a stop right after fork finds the group.
    if (pid > 0) ::setpgid(pid, pid);
  }
  if (pid < 0)
    return Status(StatusCode::kInternal, "cannot start " + command + ": fork failed: " + std::strerror(fork_error));
  ::close(exec_write.fd);
  exec_write.fd = -1;
  int exec_error = 0;
  ssize_t got = 0;
  while ((got = ::read(exec_read.fd, &exec_error, sizeof(exec_error))) < 0 && errno == EINTR) {
  }
  if (got == static_cast<ssize_t>(sizeof(exec_error))) {
    int ignored = 0;
    while (::waitpid(pid, &ignored, 0) < 0 && errno == EINTR) {
    }
    return Status(StatusCode::kUnavailable, "cannot run " + result.argv[0] + ": " + std::strerror(exec_error) + "; " +
                                                kInstallHint);
  }
  ::close(write_end.fd);
  write_end.fd = -1;
  ::fcntl(read_end.fd, F_SETFL, ::fcntl(read_end.fd, F_GETFL) | O_NONBLOCK);

  OutputCollector output(options_, log.is_open() ? &log : nullptr);
  const auto deadline = start + options_.timeout;
  bool timed_out = false;
  int cancelled = 0;  // g_cancel's value when the stop began
  bool killed = false;
  bool exited = false;
  std::chrono::steady_clock::time_point kill_at{};
  std::chrono::steady_clock::time_point exited_at{};
  bool pipe_open = true;
  char buffer[8192];
  // Read output until the process exits and its output ends (or, when
  // something it started keeps the pipe open, shortly after it exits).
  while (true) {
    const auto now = std::chrono::steady_clock::now();
    if (!exited) {
      siginfo_t info;
      info.si_pid = 0;
      if (::waitid(P_PID, static_cast<id_t>(pid), &info, WEXITED | WNOHANG | WNOWAIT) == 0 && info.si_pid == pid) {
        exited = true;
        exited_at = now;
        // The leader is a zombie, so its group id is still reserved: stop
        // anything it left behind.
        ::kill(-pid, SIGKILL);
      } else if (const bool asked = options_.cancel_requested && options_.cancel_requested();
                 !timed_out && !cancelled && (now >= deadline || g_cancel.load() != 0 || asked)) {
        if (now >= deadline) timed_out = true;
        else cancelled = g_cancel.load() != 0 ? g_cancel.load() : kCancelRequested;
        ::kill(-pid, SIGTERM);
        kill_at = now + options_.kill_grace;
      } else if ((timed_out || cancelled) && !killed && now >= kill_at) {
        killed = true;
        ::kill(-pid, SIGKILL);
      }
    }
    if (exited && (!pipe_open || now - exited_at > std::chrono::milliseconds(500))) break;
    if (!pipe_open) {
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
      continue;
    }
    pollfd fd{read_end.fd, POLLIN, 0};
    const int ready = ::poll(&fd, 1, 50);
    if (ready < 0 && errno != EINTR) break;
    if (ready <= 0) continue;
    while (true) {
      const ssize_t n = ::read(read_end.fd, buffer, sizeof(buffer));
      if (n > 0) {
        output.Append(buffer, static_cast<size_t>(n));
        continue;
      }
      if (n == 0) pipe_open = false;
      else if (errno != EAGAIN && errno != EINTR) pipe_open = false;
      break;
    }
  }
  int wait_status = 0;
  while (::waitpid(pid, &wait_status, 0) < 0 && errno == EINTR) {
  }
  output.Finish();
  result.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  output.Fill(&result);
  const std::string log_note = result.log_path.empty() ? "" : " (log: " + result.log_path + ")";
  if (log.is_open()) {
    log << "\n# wall time " << FormatSeconds(result.wall_s);
    if (WIFEXITED(wait_status)) log << ", exit code " << WEXITSTATUS(wait_status);
    if (WIFSIGNALED(wait_status)) log << ", " << SignalName(WTERMSIG(wait_status));
    log << (timed_out ? ", stopped after the timeout\n" : cancelled ? ", stopped: " + CancelReason(cancelled) + "\n" : "\n");
  }

  if (cancelled)
    return Status(StatusCode::kCancelled, command + " was stopped after " + FormatSeconds(result.wall_s) + " because " +
                                              CancelReason(cancelled) + "; its output is incomplete: " +
                                              command_line + log_note + DroppedNote(result) + TailText(result.tail, 5));

  if (timed_out)
    return Status(StatusCode::kTimeout,
                  command + " did not finish within " +
                      FormatSeconds(std::chrono::duration<double>(options_.timeout).count()) +
                      " and was stopped; raise the timeout or give it less work: " + command_line + log_note +
                      DroppedNote(result) + TailText(result.tail, 5));
  if (WIFSIGNALED(wait_status))
    return Status(StatusCode::kInternal, command + " was killed by " + SignalName(WTERMSIG(wait_status)) + " after " +
                                             FormatSeconds(result.wall_s) + ": " + command_line + log_note +
                                             DroppedNote(result) + TailText(result.tail, 10));
  result.exit_code = WIFEXITED(wait_status) ? WEXITSTATUS(wait_status) : -1;
  if (result.exit_code != 0)
    return Status(StatusCode::kInternal, command + " failed with exit code " + std::to_string(result.exit_code) +
                                             " after " + FormatSeconds(result.wall_s) + ": " + command_line +
                                             log_note + DroppedNote(result) + TailText(result.tail, 10));
  return result;
}

void CancelColmapRuns() { g_cancel.store(kCancelRequested); }
void ClearColmapCancel() { g_cancel.store(0); }
bool ColmapCancelRequested() { return g_cancel.load() != 0; }

std::string CommandLineText(const std::vector<std::string>& argv) {
  std::string out;
  for (const std::string& a : argv) {
    if (!out.empty()) out += ' ';
    if (a.empty() || a.find_first_of(" \t\"'\\$") != std::string::npos) {
      out += '\'';
      for (char c : a) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
      out += '\'';
    } else {
      out += a;
    }
  }
  return out;
}

Status FeatureExtractionOptions::Check() const {
  if (database_path.empty()) return Status(StatusCode::kInvalidArgument, "feature extraction needs a database path");
  if (image_path.empty()) return Status(StatusCode::kInvalidArgument, "feature extraction needs an image folder");
  if (camera) {
    Status check = camera->Check();
    if (!check.ok()) return Status(StatusCode::kInvalidArgument, "feature extraction camera: " + check.message());
  } else if (CameraModelNumParams(camera_model) == 0) {
    return Status(StatusCode::kInvalidArgument, "feature extraction: unknown camera model '" + camera_model + "'");
  }
  if (max_image_size < 0 || max_num_features < 0)
    return Status(StatusCode::kInvalidArgument, "feature extraction limits must be >= 0");
  return Status::Ok();
}

std::vector<std::string> FeatureExtractorArgs(const FeatureExtractionOptions& options) {
  VS_CHECK_MSG(options.Check().ok(), options.Check().message());
  std::vector<std::string> args = {"feature_extractor",  "--database_path", options.database_path,
                                   "--image_path",       options.image_path};
  if (!options.image_list_path.empty()) args.insert(args.end(), {"--image_list_path", options.image_list_path});
  args.insert(args.end(), {"--ImageReader.single_camera", options.single_camera ? "1" : "0"});
  if (options.camera) {
    args.insert(args.end(), {"--ImageReader.camera_model", options.camera->model, "--ImageReader.camera_params",
                             options.camera->ParamsString()});
  } else {
    args.insert(args.end(), {"--ImageReader.camera_model", options.camera_model});
  }
  if (options.existing_camera_id > 0)
    args.insert(args.end(), {"--ImageReader.existing_camera_id", std::to_string(options.existing_camera_id)});
  args.insert(args.end(), {"--SiftExtraction.use_gpu", "0"});
  if (options.max_image_size > 0)
    args.insert(args.end(), {"--SiftExtraction.max_image_size", std::to_string(options.max_image_size)});
  if (options.max_num_features > 0)
    args.insert(args.end(), {"--SiftExtraction.max_num_features", std::to_string(options.max_num_features)});
  args.insert(args.end(), {"--SiftExtraction.num_threads", std::to_string(options.num_threads)});
  return args;
}

Status ExhaustiveMatchingOptions::Check() const {
  if (database_path.empty()) return Status(StatusCode::kInvalidArgument, "matching needs a database path");
  return Status::Ok();
}

std::vector<std::string> ExhaustiveMatcherArgs(const ExhaustiveMatchingOptions& options) {
  VS_CHECK_MSG(options.Check().ok(), options.Check().message());
  return {"exhaustive_matcher",    "--database_path", options.database_path,
          "--SiftMatching.use_gpu", "0",               "--SiftMatching.num_threads",
          std::to_string(options.num_threads)};
}

Status PairMatchingOptions::Check() const {
  if (database_path.empty()) return Status(StatusCode::kInvalidArgument, "matching needs a database path");
  if (pairs_path.empty()) return Status(StatusCode::kInvalidArgument, "pair matching needs a pairs file");
  return Status::Ok();
}

std::vector<std::string> MatchesImporterArgs(const PairMatchingOptions& options) {
  VS_CHECK_MSG(options.Check().ok(), options.Check().message());
  return {"matches_importer",
          "--database_path",
          options.database_path,
          "--match_list_path",
          options.pairs_path,
          "--match_type",
          "pairs",
          "--SiftMatching.use_gpu",
          "0",
          "--SiftMatching.num_threads",
          std::to_string(options.num_threads)};
}

}  // namespace viewsphere
