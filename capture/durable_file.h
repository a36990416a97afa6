// Writing a file so that a crash at any moment leaves either the old or the
// new file, never half of one, and so that two writers never share a temp
// file: the helper every output outside the session store goes through
// (dense maps and clouds, the cleaned cloud, meshes, exports, measure.json,
// the model). The session store writes its own files the same way.
//
// WriteFileDurably(path, ...) writes to a temp name unique to this process
// and call, in the same folder ("fused.tmp.<pid>.<16 hex>.ply": the
// extension stays last, since Open3D and OpenCV pick the format by it),
// fsyncs it, renames it over `path` and fsyncs the folder. On any failure the
// temp file is removed and `path` is left as it was. A temp file left by a
// process that died (its pid no longer runs) is removed by the next write of
// the same file.
//
// SessionLock takes the session's DIR/.lock, the flock() the session store
// holds while it records, so a post-SfM command and a recorder (or two
// commands) never write one session at once.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <string_view>

#include <opencv2/core.hpp>

#include "capture/status.h"

namespace viewsphere {

// The steps of a durable write, for fault injection in tests.
enum class DurableWriteStep {
  kWrite,     // the writer fills the temp file
  kFsync,     // fsync of the temp file
  kRename,    // rename over the final name
  kDirFsync,  // fsync of the folder
};
const char* DurableWriteStepName(DurableWriteStep step);  // "write", "fsync", "rename", "folder fsync"

// Called before each step with the temp path; a non-zero return is an errno
// the step then fails with.
using DurableWriteHook = std::function<int(DurableWriteStep step, const std::string& temp_path)>;

// A fresh temp path beside `path`: "<folder>/<stem>.tmp.<pid>.<16 hex><ext>".
std::string UniqueTempPath(const std::string& path);
// True when `name` (a file name, no folder) is a temp name UniqueTempPath
// makes for `target_name`; `*pid` is then the writer's pid.
bool IsTempNameOf(const std::string& name, const std::string& target_name, long* pid = nullptr);

// Writes `path` durably: `write` fills the temp path it is given (a Status
// for its own failure), then fsync, rename, folder fsync. The folder must
// exist. `hook` is for tests.
Status WriteFileDurably(const std::string& path, const std::function<Status(const std::string& temp_path)>& write,
                        const DurableWriteHook& hook = {});
// The same for bytes already in memory.
Status WriteFileDurably(const std::string& path, std::string_view bytes, const DurableWriteHook& hook = {});
// An image encoded by its extension (.png, .jpg at `jpeg_quality`) and written
// as above; kInternal naming the path when it cannot be encoded.
Status WriteImageDurably(const std::string& path, const cv::Mat& image, int jpeg_quality = 88);

// Holds DIR/.lock (flock, O_NOFOLLOW) until destroyed. The lock file names
// the holder's pid and command line ("4242\nviewsphere dense\n").
class SessionLock {
 public:
  // kBusy naming the session, the holder's pid and command when another
  // process holds the lock (nothing else is touched); kIoError/kCorrupt when
  // .lock cannot be opened (a link, a folder, a read-only disk).
  static StatusOr<std::unique_ptr<SessionLock>> Acquire(const std::string& dir);
  ~SessionLock();
  SessionLock(const SessionLock&) = delete;
  SessionLock& operator=(const SessionLock&) = delete;
  // The flock()ed file descriptor (the session store keeps it).
  int fd() const { return fd_; }
  // Gives the descriptor up to the caller (who then closes it).
  int Release();

 private:
  explicit SessionLock(int fd) : fd_(fd) {}
  int fd_ = -1;
};

// This process's command as the lock file records it: the program's name and
// its first argument ("viewsphere dense").
std::string ThisCommandForLock();

}  // namespace viewsphere
