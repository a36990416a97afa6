#include "capture/durable_file.h"

#include <filesystem>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include <dirent.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <random>
#include <utility>
#include <vector>

namespace viewsphere {

namespace {

constexpr const char* kTempTag = ".tmp.";
constexpr const char* kLockName = ".lock";

struct PathParts {
  std::string folder;  // "" for the current folder, else with a trailing '/'
  std::string stem;    // "fused"
  std::string ext;     // ".ply", or "" (a leading dot is not an extension: ".hidden")
};

PathParts Split(const std::string& path) {
  PathParts p;
  const size_t slash = path.rfind('/');
  p.folder = slash == std::string::npos ? "" : path.substr(0, slash + 1);
  const std::string name = slash == std::string::npos ? path : path.substr(slash + 1);
  const size_t dot = name.rfind('.');
  if (dot == std::string::npos || dot == 0) {
    p.stem = name;
  } else {
    p.stem = name.substr(0, dot);
    p.ext = name.substr(dot);
  }
  return p;
}

std::string FolderOf(const std::string& path) {
  const std::string folder = Split(path).folder;
  return folder.empty() ? "." : folder;
}

Status WriteErrorStatus(int err, const std::string& path, const std::string& what) {
  if (err == ENOSPC || err == EDQUOT)
    return Status(StatusCode::kNoSpace, "no space left on the device while writing " + path +
                                            "; free some space and run the command again (the previous " + what +
                                            " is unchanged)");
  if (err == ELOOP)
    return Status(StatusCode::kCorrupt, path + " is a symbolic link; a session's own files must not be links: "
                                               "remove it");
  if (err == EROFS)
    return Status(StatusCode::kIoError, path + " is on a read-only file system; copy the session somewhere writable");
  if (err == EACCES || err == EPERM)
    return Status(StatusCode::kIoError, "permission denied writing " + path + "; fix the folder's permissions");
  return Status(StatusCode::kIoError, "cannot write " + path + " (" + what + "): " + std::strerror(err) +
                                          "; check the disk (the previous file is unchanged)");
}

bool ProcessRuns(long pid) {
  if (pid <= 0) return false;
  return ::kill(static_cast<pid_t>(pid), 0) == 0 || errno == EPERM;
}

// Removes temp files of `path` whose writer no longer runs.
void RemoveStaleTemps(const std::string& path) {
  const PathParts parts = Split(path);
  const std::string target = parts.stem + parts.ext;
  DIR* dir = ::opendir(FolderOf(path).c_str());
  if (!dir) return;
  std::vector<std::string> stale;
  while (const dirent* entry = ::readdir(dir)) {
    long pid = 0;
    if (IsTempNameOf(entry->d_name, target, &pid) && pid != ::getpid() && !ProcessRuns(pid))
      stale.push_back(entry->d_name);
  }
  ::closedir(dir);
  for (const std::string& name : stale) (void)::unlink((parts.folder + name).c_str());
}

int FsyncPath(const std::string& path, int flags) {
  const int fd = ::open(path.c_str(), flags | O_CLOEXEC | O_NOFOLLOW);
  if (fd < 0) return errno;
  const int err = ::fsync(fd) == 0 ? 0 : errno;
  ::close(fd);
  return err;
}

}  // namespace

const char* DurableWriteStepName(DurableWriteStep step) {
  switch (step) {
    case DurableWriteStep::kWrite: return "write";
    case DurableWriteStep::kFsync: return "fsync";
    case DurableWriteStep::kRename: return "rename";
    case DurableWriteStep::kDirFsync: return "folder fsync";
  }
  return "?";
}

std::string UniqueTempPath(const std::string& path) {
  // pid + a per-process counter make the name unique among live writers; the
  // random part keeps a recycled pid from meeting a dead writer's leftover.
  static std::atomic<uint64_t> counter{0};
  static const uint64_t salt = [] {
    std::random_device device;
    return (static_cast<uint64_t>(device()) << 32) ^ device();
  }();
  const uint64_t unique = salt ^ (counter.fetch_add(1) * 0x9e3779b97f4a7c15ull);
  char hex[17];
  std::snprintf(hex, sizeof(hex), "%016llx", static_cast<unsigned long long>(unique));
  const PathParts p = Split(path);
  return p.folder + p.stem + kTempTag + std::to_string(::getpid()) + "." + hex + p.ext;
}

bool IsTempNameOf(const std::string& name, const std::string& target_name, long* pid) {
  const PathParts t = Split(target_name);
  const std::string prefix = t.stem + kTempTag;
  if (name.size() < prefix.size() + t.ext.size() + 2 + 16 || name.compare(0, prefix.size(), prefix) != 0 ||
      name.compare(name.size() - t.ext.size(), t.ext.size(), t.ext) != 0)
    return false;
  // <pid>.<16 hex> between the prefix and the extension.
  const std::string middle = name.substr(prefix.size(), name.size() - prefix.size() - t.ext.size());
  const size_t dot = middle.find('.');
  if (dot == std::string::npos || dot == 0 || middle.size() - dot - 1 != 16) return false;
  long value = 0;
  for (size_t i = 0; i < dot; ++i) {
    if (middle[i] < '0' || middle[i] > '9' || value > 100000000) return false;
    value = value * 10 + (middle[i] - '0');
  }
  for (size_t i = dot + 1; i < middle.size(); ++i)
    if (!std::isxdigit(static_cast<unsigned char>(middle[i]))) return false;
  if (pid) *pid = value;
  return true;
}

Status WriteFileDurably(const std::string& path, const std::function<Status(const std::string& temp_path)>& write,
                        const DurableWriteHook& hook) {
  RemoveStaleTemps(path);
  const std::string temp = UniqueTempPath(path);
  const auto inject = [&](DurableWriteStep step) { return hook ? hook(step, temp) : 0; };
  const auto fail = [&](Status status) {
    (void)::unlink(temp.c_str());
    return status;
  };
  if (int err = inject(DurableWriteStep::kWrite)) return fail(WriteErrorStatus(err, temp, "write"));
  if (Status written = write(temp); !written.ok()) return fail(written);
  struct stat st{};
  if (::lstat(temp.c_str(), &st) != 0 || !S_ISREG(st.st_mode))
    return fail(Status(StatusCode::kIoError, "the writer of " + path + " left no file at " + temp));
  int err = inject(DurableWriteStep::kFsync);
  if (err == 0) err = FsyncPath(temp, O_RDONLY);
  if (err != 0) return fail(WriteErrorStatus(err, temp, "fsync"));
  err = inject(DurableWriteStep::kRename);
  if (err == 0 && ::rename(temp.c_str(), path.c_str()) != 0) err = errno;
  if (err != 0) return fail(WriteErrorStatus(err, path, "rename"));
  // The rename is done: a folder fsync failure means the new name may not
  // survive a power cut, which is reported, but the file stays.
  err = inject(DurableWriteStep::kDirFsync);
  if (err == 0) err = FsyncPath(FolderOf(path), O_RDONLY | O_DIRECTORY);
  if (err != 0) return WriteErrorStatus(err, FolderOf(path), "folder fsync");
  return Status::Ok();
}

Status WriteFileDurably(const std::string& path, std::string_view bytes, const DurableWriteHook& hook) {
  return WriteFileDurably(
      path,
      [&bytes, &path](const std::string& temp) {
        const int fd = ::open(temp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC | O_NOFOLLOW, 0644);
        if (fd < 0) return WriteErrorStatus(errno, temp, "write");
        size_t done = 0;
        while (done < bytes.size()) {
          const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
          if (n < 0 && errno == EINTR) continue;
          if (n <= 0) {
            const int err = n < 0 ? errno : EIO;
            ::close(fd);
            return WriteErrorStatus(err, path, "write");
          }
          done += static_cast<size_t>(n);
        }
        if (::close(fd) != 0) return WriteErrorStatus(errno, path, "write");
        return Status::Ok();
      },
      hook);
}

std::string ThisCommandForLock() {
  std::ifstream in("/proc/self/cmdline", std::ios::binary);
  std::string program, first;
  std::getline(in, program, '\0');
  std::getline(in, first, '\0');
  const size_t slash = program.rfind('/');
  if (slash != std::string::npos) program = program.substr(slash + 1);
  std::string out = first.empty() || first[0] == '-' ? program : program + " " + first;
  // One line of printable ASCII: it is read back into a message.
  for (char& c : out)
    if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) > 0x7e) c = '?';
  return out.substr(0, 80);
}

StatusOr<std::unique_ptr<SessionLock>> SessionLock::Acquire(const std::string& dir) {
  const std::string path = dir.empty() || dir.back() == '/' ? dir + kLockName : dir + "/" + kLockName;
  const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC | O_NOFOLLOW | O_NONBLOCK, 0644);
  if (fd < 0) {
    const int err = errno;
    if (err == ELOOP)
      return Status(StatusCode::kCorrupt, path + " is a symbolic link, and a session's own files must not be links "
                                                 "(one planted in a session could redirect its writes): remove it");
    return WriteErrorStatus(err, path, "the session lock");
  }
  struct stat st{};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    return Status(StatusCode::kCorrupt, path + " is not a regular file (a folder, FIFO or device is in its place); "
                                               "move it out of the session folder");
  }
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    const int err = errno;
    char buf[160] = {};
    const ssize_t n = ::pread(fd, buf, sizeof(buf) - 1, 0);
    ::close(fd);
    if (err != EWOULDBLOCK) return Status(StatusCode::kIoError, "cannot lock " + path + ": " + std::strerror(err));
    // "pid\ncommand\n" (older recorders wrote the pid only).
    std::string text(buf, n > 0 ? static_cast<size_t>(n) : 0);
    const size_t nl = text.find('\n');
    const std::string pid = text.substr(0, nl);
    std::string command = nl == std::string::npos ? "" : text.substr(nl + 1);
    command = command.substr(0, command.find('\n'));
    std::string holder;
    if (!pid.empty()) holder = "pid " + pid + (command.empty() ? "" : ": " + command);
    return Status(StatusCode::kBusy, "session " + dir + " is being written by another recorder or command" +
                                         (holder.empty() ? std::string() : " (" + holder + ")") +
                                         "; wait for it to finish or stop it, then run this again (nothing was "
                                         "changed)");
  }
  const std::string record = std::to_string(::getpid()) + "\n" + ThisCommandForLock() + "\n";
  if (::ftruncate(fd, 0) == 0) (void)!::pwrite(fd, record.data(), record.size(), 0);
  return std::unique_ptr<SessionLock>(new SessionLock(fd));
}

SessionLock::~SessionLock() {
  if (fd_ >= 0) ::close(fd_);
}

int SessionLock::Release() { return std::exchange(fd_, -1); }

}  // namespace viewsphere

namespace viewsphere {

Status WriteImageDurably(const std::string& path, const cv::Mat& image, int jpeg_quality) {
  std::vector<uchar> bytes;
  const std::string ext = std::filesystem::path(path).extension().string();
  std::vector<int> params;
  if (ext == ".jpg" || ext == ".jpeg") params = {cv::IMWRITE_JPEG_QUALITY, jpeg_quality};
  if (!cv::imencode(ext, image, bytes, params))
    return Status(StatusCode::kInternal, path + ": the picture could not be encoded as " + ext);
  return WriteFileDurably(path, std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
}

}  // namespace viewsphere
