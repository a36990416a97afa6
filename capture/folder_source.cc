// SCAFFOLD: replaced by the real backend.
#include "capture/source_registry.h"

namespace viewsphere {

Backend MakeFolderBackend() {
  Backend backend;
  backend.scheme = "folder";
  backend.description = "not yet implemented";
  backend.built = false;
  return backend;
}

}  // namespace viewsphere
