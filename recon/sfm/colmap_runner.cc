#include "recon/sfm/colmap_runner.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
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

// Splits output into lines for the tail, the log and the line callback.
class OutputCollector {
 public:
  OutputCollector(const ColmapRunnerOptions& options, std::ofstream* log) : options_(options), log_(log) {}

  void Append(const char* data, size_t size) {
    if (log_ && *log_) log_->write(data, static_cast<std::streamsize>(size));
    for (size_t i = 0; i < size; ++i) {
      const char c = data[i];
      if (c == '\n' || c == '\r') {
        FlushLine();
      } else {
        partial_ += c;
      }
    }
  }
  void Finish() {
    FlushLine();
    if (log_ && *log_) log_->flush();
  }
  std::vector<std::string> Tail() const { return {tail_.begin(), tail_.end()}; }

 private:
  void FlushLine() {
    if (partial_.empty()) return;
    if (options_.on_line) options_.on_line(partial_);
    tail_.push_back(std::move(partial_));
    partial_.clear();
    while (static_cast<int>(tail_.size()) > options_.tail_lines) tail_.pop_front();
  }

  const ColmapRunnerOptions& options_;
  std::ofstream* log_;
  std::string partial_;
  std::deque<std::string> tail_;
};

std::string TailText(const std::vector<std::string>& tail, size_t max_lines) {
  std::string out;
  const size_t start = tail.size() > max_lines ? tail.size() - max_lines : 0;
  for (size_t i = start; i < tail.size(); ++i) out += "\n  | " + tail[i];
  return out;
}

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
  const std::string command = "colmap " + args[0];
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

  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_adddup2(&actions, write_end.fd, 1);
  posix_spawn_file_actions_adddup2(&actions, write_end.fd, 2);
  posix_spawnattr_t attr;
  posix_spawnattr_init(&attr);
  // Its own process group, so a timeout stops everything it started.
  posix_spawnattr_setpgroup(&attr, 0);
  sigset_t no_signals, default_signals;
  sigemptyset(&no_signals);
  sigemptyset(&default_signals);
  for (int sig : {SIGPIPE, SIGINT, SIGTERM, SIGHUP, SIGCHLD}) sigaddset(&default_signals, sig);
  posix_spawnattr_setsigmask(&attr, &no_signals);
  posix_spawnattr_setsigdefault(&attr, &default_signals);
  posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETPGROUP | POSIX_SPAWN_SETSIGMASK | POSIX_SPAWN_SETSIGDEF);

  std::vector<char*> argv;
  for (std::string& a : result.argv) argv.push_back(a.data());
  argv.push_back(nullptr);
  const auto start = std::chrono::steady_clock::now();
  pid_t pid = -1;
  const int spawn_error = ::posix_spawn(&pid, argv[0], &actions, &attr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  posix_spawnattr_destroy(&attr);
  if (spawn_error != 0)
    return Status(StatusCode::kUnavailable, "cannot run " + result.argv[0] + ": " + std::strerror(spawn_error) +
                                                "; " + kInstallHint);
  ::close(write_end.fd);
  write_end.fd = -1;
  ::fcntl(read_end.fd, F_SETFL, ::fcntl(read_end.fd, F_GETFL) | O_NONBLOCK);

  OutputCollector output(options_, log.is_open() ? &log : nullptr);
  const auto deadline = start + options_.timeout;
  bool timed_out = false;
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
      } else if (!timed_out && now >= deadline) {
        timed_out = true;
        ::kill(-pid, SIGTERM);
        kill_at = now + options_.kill_grace;
      } else if (timed_out && !killed && now >= kill_at) {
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
  result.tail = output.Tail();
  const std::string log_note = result.log_path.empty() ? "" : " (log: " + result.log_path + ")";
  if (log.is_open()) {
    log << "\n# wall time " << FormatSeconds(result.wall_s);
    if (WIFEXITED(wait_status)) log << ", exit code " << WEXITSTATUS(wait_status);
    if (WIFSIGNALED(wait_status)) log << ", " << SignalName(WTERMSIG(wait_status));
    log << (timed_out ? ", stopped after the timeout\n" : "\n");
  }

  if (timed_out)
    return Status(StatusCode::kTimeout,
                  command + " did not finish within " +
                      FormatSeconds(std::chrono::duration<double>(options_.timeout).count()) +
                      " and was stopped; raise the timeout or give it less work: " + command_line + log_note +
                      TailText(result.tail, 5));
  if (WIFSIGNALED(wait_status))
    return Status(StatusCode::kInternal, command + " was killed by " + SignalName(WTERMSIG(wait_status)) + " after " +
                                             FormatSeconds(result.wall_s) + ": " + command_line + log_note +
                                             TailText(result.tail, 10));
  result.exit_code = WIFEXITED(wait_status) ? WEXITSTATUS(wait_status) : -1;
  if (result.exit_code != 0)
    return Status(StatusCode::kInternal, command + " failed with exit code " + std::to_string(result.exit_code) +
                                             " after " + FormatSeconds(result.wall_s) + ": " + command_line +
                                             log_note + TailText(result.tail, 10));
  return result;
}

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
