// The edit list (recon/cloud/edits.h, ParseEditList): arbitrary text must
// give edits that pass their Check() and survive a write/parse round trip,
// or a kCorrupt Status; never an exception or an abort.
#include <cstdint>
#include <string>
#include <type_traits>
#include <variant>
#include <vector>

#include "capture/status.h"
#include "recon/cloud/edits.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace viewsphere;
  const std::string text(reinterpret_cast<const char*>(data), size);
  StatusOr<std::vector<CloudEdit>> edits = ParseEditList(text, "edits.json");
  if (!edits.ok()) {
    VS_CHECK_MSG(edits.status().code() == StatusCode::kCorrupt, edits.status().message());
    return 0;
  }
  for (const CloudEdit& edit : *edits) {
    (void)EditName(edit);
    std::visit(
        [](const auto& e) {
          Status check;
          if constexpr (std::is_same_v<std::decay_t<decltype(e)>, AutomaticEdit>)
            check = e.options.Check();
          else
            check = e.Check();
          VS_CHECK_MSG(check.ok(), check.message());
        },
        edit);
  }
  // What was accepted is what the GUI writes back: it must read again.
  StatusOr<std::vector<CloudEdit>> again = ParseEditList(EditListToJson(*edits), "edits.json (written)");
  VS_CHECK_MSG(again.ok(), again.status().message());
  VS_CHECK(again->size() == edits->size());
  return 0;
}
