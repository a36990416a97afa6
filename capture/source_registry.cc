#include "capture/source_registry.h"

namespace viewsphere {

std::string CapabilityNames(uint32_t c) {
  std::string out;
  auto add = [&out](const char* name) {
    if (!out.empty()) out += ",";
    out += name;
  };
  if (c & kCapLive) add("live");
  if (c & kCapReplay) add("replay");
  if (c & kCapControls) add("controls");
  if (c & kCapEnumerate) add("enumerate");
  if (c & kCapMetadata) add("metadata");
  if (c & kCapPoseControl) add("pose-control");
  return out;
}

void SourceRegistry::Register(Backend backend) {
  for (Backend& existing : backends_) {
    if (existing.scheme == backend.scheme) {
      existing = std::move(backend);
      return;
    }
  }
  backends_.push_back(std::move(backend));
}

const Backend* SourceRegistry::Find(const std::string& scheme) const {
  for (const Backend& b : backends_)
    if (b.scheme == scheme) return &b;
  return nullptr;
}

StatusOr<std::unique_ptr<FrameSource>> SourceRegistry::Create(const std::string& uri) const {
  std::string known;
  for (const Backend& b : backends_) known += (known.empty() ? "" : ", ") + b.scheme + ":";
  size_t colon = uri.find(':');
  if (colon == std::string::npos || colon == 0)
    return Status(StatusCode::kInvalidArgument,
                  "camera URI '" + uri + "' has no scheme; use one of " + known);
  std::string scheme = uri.substr(0, colon);
  const Backend* backend = Find(scheme);
  if (!backend)
    return Status(StatusCode::kInvalidArgument,
                  "unknown camera scheme '" + scheme + ":' in '" + uri + "'; use one of " + known);
  if (!backend->built || !backend->create)
    return Status(StatusCode::kUnavailable,
                  "backend '" + scheme + "' was not built into this viewsphere; rebuild with its library installed");
  return backend->create(uri.substr(colon + 1));
}

SourceRegistry MakeBuiltinRegistry() {
  SourceRegistry registry;
  registry.Register(MakeV4l2Backend());
  registry.Register(MakeLibcameraBackend());
  registry.Register(MakeAravisBackend());
  registry.Register(MakeFolderBackend());
  registry.Register(MakeVideoBackend());
  return registry;
}

}  // namespace viewsphere
