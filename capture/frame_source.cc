#include "capture/frame_source.h"

namespace viewsphere {

const char* SourceStateName(SourceState state) {
  switch (state) {
    case SourceState::kClosed: return "closed";
    case SourceState::kOpen: return "open";
    case SourceState::kConfigured: return "configured";
    case SourceState::kStreaming: return "streaming";
    case SourceState::kError: return "error";
  }
  return "unknown";
}

Status StreamConfig::Check() const {
  if (width < 0 || height < 0) return Status(StatusCode::kInvalidArgument, "stream size must be >= 0");
  if (width > 65535 || height > 65535)
    return Status(StatusCode::kInvalidArgument, "stream size exceeds 65535 pixels");
  if (frame_rate < 0) return Status(StatusCode::kInvalidArgument, "frame rate must be >= 0");
  if (buffer_count < 1 || buffer_count > 64)
    return Status(StatusCode::kInvalidArgument, "buffer_count must be in [1, 64]");
  if (offset_x < 0 || offset_y < 0) return Status(StatusCode::kInvalidArgument, "ROI offset must be >= 0");
  return Status::Ok();
}

namespace {
Status OutOfOrder(const char* call, SourceState state) {
  return Status(StatusCode::kFailedPrecondition,
                std::string(call) + " called while the source is " + SourceStateName(state));
}
}  // namespace

SourceState FrameSource::state() const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  return state_;
}

void FrameSource::SetError(const Status& status) {
  std::lock_guard<std::mutex> lock(state_mutex_);
  state_ = SourceState::kError;
  error_ = status;
}

Status FrameSource::Open() {
  if (state() != SourceState::kClosed) return OutOfOrder("Open()", state());
  Status status = DoOpen();
  if (status.ok()) {
    std::lock_guard<std::mutex> lock(state_mutex_);
    state_ = SourceState::kOpen;
  }
  return status;
}

ConfigStatus FrameSource::Configure(StreamConfig* config, std::string* message) {
  SourceState s = state();
  if (s != SourceState::kOpen && s != SourceState::kConfigured) {
    if (message) *message = OutOfOrder("Configure()", s).message();
    return ConfigStatus::kInvalid;
  }
  Status check = config->Check();
  if (!check.ok()) {
    if (message) *message = check.message();
    return ConfigStatus::kInvalid;
  }
  std::string local_message;
  ConfigStatus result = DoConfigure(config, message ? message : &local_message);
  if (result != ConfigStatus::kInvalid) {
    std::lock_guard<std::mutex> lock(state_mutex_);
    config_ = *config;
    state_ = SourceState::kConfigured;
  }
  return result;
}

Status FrameSource::Start() {
  if (state() != SourceState::kConfigured) return OutOfOrder("Start()", state());
  Status status = DoStart();
  if (status.ok()) {
    std::lock_guard<std::mutex> lock(state_mutex_);
    state_ = SourceState::kStreaming;
  }
  return status;
}

Status FrameSource::Next(Frame* frame, std::chrono::milliseconds timeout) {
  SourceState s = state();
  if (s == SourceState::kError) {
    std::lock_guard<std::mutex> lock(state_mutex_);
    return error_;
  }
  if (s != SourceState::kStreaming) return OutOfOrder("Next()", s);
  Status status = DoNext(frame, timeout);
  if (status.code() == StatusCode::kDeviceLost) SetError(status);
  return status;
}

Status FrameSource::Stop() {
  SourceState s = state();
  if (s != SourceState::kStreaming && s != SourceState::kError) return OutOfOrder("Stop()", s);
  Status status = DoStop();
  std::lock_guard<std::mutex> lock(state_mutex_);
  // A failed device stays in kError; Close() is still allowed.
  if (state_ == SourceState::kStreaming) state_ = SourceState::kConfigured;
  return status;
}

void FrameSource::Close() {
  SourceState s = state();
  if (s == SourceState::kClosed) return;
  if (s == SourceState::kStreaming) (void)DoStop();
  DoClose();
  std::lock_guard<std::mutex> lock(state_mutex_);
  state_ = SourceState::kClosed;
  error_ = Status::Ok();
}

Status FrameSource::SetControl(ControlId id, const ControlValue& value) {
  if (locked_.count(id))
    return Status(StatusCode::kBusy, std::string("control ") + ControlName(id) +
                                         " is locked for this session; unlock it before changing it");
  SourceState s = state();
  if (s == SourceState::kClosed) return OutOfOrder("SetControl()", s);
  return DoSetControl(id, value);
}

StatusOr<ControlValue> FrameSource::GetControl(ControlId id) const {
  return Status(StatusCode::kUnsupported,
                std::string("control ") + ControlName(id) + " is not supported by " + Info().backend);
}

Status FrameSource::DoSetControl(ControlId id, const ControlValue&) {
  return Status(StatusCode::kUnsupported,
                std::string("control ") + ControlName(id) + " is not supported by " + Info().backend);
}

Status FrameSource::LockControls(const std::vector<ControlId>& ids) {
  // Switch auto modes off first so the values read back stay put.
  for (ControlId id : ids) {
    ControlId automatic;
    if (id == ControlId::kExposureUs) automatic = ControlId::kAutoExposure;
    else if (id == ControlId::kFocus) automatic = ControlId::kAutoFocus;
    else if (id == ControlId::kWhiteBalanceK) automatic = ControlId::kAutoWhiteBalance;
    else continue;
    if (GetControl(automatic).ok()) VS_RETURN_IF_ERROR(DoSetControl(automatic, false));
  }
  for (ControlId id : ids) {
    StatusOr<ControlValue> value = GetControl(id);
    if (!value.ok()) continue;  // a control the device lacks cannot drift either
    if (id != ControlId::kPixelFormat && id != ControlId::kWidth && id != ControlId::kHeight)
      VS_RETURN_IF_ERROR(DoSetControl(id, *value));
    locked_[id] = *value;
  }
  for (ControlId id : {ControlId::kAutoExposure, ControlId::kAutoFocus, ControlId::kAutoWhiteBalance}) {
    StatusOr<ControlValue> value = GetControl(id);
    if (value.ok() && !locked_.count(id)) {
      bool related = false;
      for (ControlId l : ids)
        related |= (id == ControlId::kAutoExposure && l == ControlId::kExposureUs) ||
                   (id == ControlId::kAutoFocus && l == ControlId::kFocus) ||
                   (id == ControlId::kAutoWhiteBalance && l == ControlId::kWhiteBalanceK);
      if (related) locked_[id] = *value;
    }
  }
  return Status::Ok();
}

}  // namespace viewsphere
