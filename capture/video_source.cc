// SCAFFOLD: replaced by the real backend.
#include "capture/source_registry.h"

namespace viewsphere {

Backend MakeVideoBackend() {
  Backend backend;
  backend.scheme = "video";
  backend.description = "not yet implemented";
  backend.built = false;
  return backend;
}

}  // namespace viewsphere
