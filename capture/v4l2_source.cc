// SCAFFOLD: replaced by the real backend.
#include "capture/source_registry.h"

namespace viewsphere {

Backend MakeV4l2Backend() {
  Backend backend;
  backend.scheme = "v4l2";
  backend.description = "not yet implemented";
  backend.built = false;
  return backend;
}

}  // namespace viewsphere
