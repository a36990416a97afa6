// SCAFFOLD: replaced by the real backend.
#include "capture/source_registry.h"

namespace viewsphere {

Backend MakeAravisBackend() {
  Backend backend;
  backend.scheme = "aravis";
  backend.description = "not yet implemented";
  backend.built = false;
  return backend;
}

}  // namespace viewsphere
