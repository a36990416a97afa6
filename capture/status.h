// Status: expected outcomes carried to the user, with a message that names the
// file or device and what to do. Invariants are checks (VS_CHECK), not Status.
#pragma once

#include <cstdlib>
#include <optional>
#include <string>
#include <utility>

namespace viewsphere {

enum class StatusCode {
  kOk = 0,
  kInvalidArgument,    // bad option, URI or parameter value
  kNotFound,           // no such file, device or camera
  kBusy,               // device in use by another process, or control locked
  kUnavailable,        // backend not built, or dependency (colmap, display) missing
  kTimeout,            // no frame or no answer within the deadline
  kDeviceLost,         // camera unplugged or stopped mid-stream
  kIoError,            // read/write failure
  kNoSpace,            // disk full (ENOSPC)
  kCorrupt,            // damaged file or session
  kUnsupported,        // format or operation the device cannot do
  kFailedPrecondition, // call out of lifecycle order
  kEndOfStream,        // replay source exhausted
  kCancelled,
  kInternal,
};

// Short lowercase name of a code ("not found"), for messages and JSON.
const char* StatusCodeName(StatusCode code);

class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(StatusCode code, std::string message)
      : code_(code), message_(std::move(message)) {}
  static Status Ok() { return Status(); }

  bool ok() const { return code_ == StatusCode::kOk; }
  StatusCode code() const { return code_; }
  const std::string& message() const { return message_; }
  // "not found: /dev/video3 does not exist; plug the camera in or ...".
  std::string ToString() const;

 private:
  StatusCode code_ = StatusCode::kOk;
  std::string message_;
};

// A value or the Status that explains why there is none.
template <typename T>
class [[nodiscard]] StatusOr {
 public:
  StatusOr(T value) : value_(std::move(value)) {}  // NOLINT: implicit by design
  StatusOr(Status status) : status_(std::move(status)) {  // NOLINT
    if (status_.ok()) status_ = Status(StatusCode::kInternal, "StatusOr built from OK status without a value");
  }
  bool ok() const { return value_.has_value(); }
  const Status& status() const { return status_; }
  T& value() & { return *value_; }
  const T& value() const& { return *value_; }
  T&& value() && { return std::move(*value_); }
  T* operator->() { return &*value_; }
  const T* operator->() const { return &*value_; }
  T& operator*() & { return *value_; }
  const T& operator*() const& { return *value_; }

 private:
  Status status_;
  std::optional<T> value_;
};

[[noreturn]] void CheckFailed(const char* file, int line, const char* expr, const std::string& msg);

}  // namespace viewsphere

// Invariant check: a programming error, not a user-facing outcome.
#define VS_CHECK(cond)                                                  \
  do {                                                                  \
    if (!(cond)) ::viewsphere::CheckFailed(__FILE__, __LINE__, #cond, ""); \
  } while (0)
#define VS_CHECK_MSG(cond, msg)                                            \
  do {                                                                     \
    if (!(cond)) ::viewsphere::CheckFailed(__FILE__, __LINE__, #cond, (msg)); \
  } while (0)
// Returns from the enclosing function when `expr` yields a non-OK Status.
#define VS_RETURN_IF_ERROR(expr)                  \
  do {                                            \
    ::viewsphere::Status vs_status_ = (expr);     \
    if (!vs_status_.ok()) return vs_status_;      \
  } while (0)
