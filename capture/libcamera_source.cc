// SCAFFOLD: replaced by the real backend.
#include "capture/source_registry.h"

namespace viewsphere {

Backend MakeLibcameraBackend() {
  Backend backend;
  backend.scheme = "libcamera";
  backend.description = "not yet implemented";
  backend.built = false;
  return backend;
}

}  // namespace viewsphere
