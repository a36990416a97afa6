// session.json parsing (capture/session_store.h, VerifySession): arbitrary
// bytes as the manifest of a session folder without a journal. Reading a
// session never throws or aborts; every problem is a SessionProblem.
#include <cstdint>
#include <string>

#include "capture/session_store.h"
#include "capture/status.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace viewsphere;
  const std::string& dir = fuzz::ScratchDir("session_json");
  fuzz::WriteBytes(dir + "/session.json", data, size);
  const SessionSnapshot snapshot = VerifySession(dir);
  const Status status = snapshot.status();
  if (!status.ok()) VS_CHECK(!status.message().empty());
  for (const SessionProblem& p : snapshot.problems) VS_CHECK(IsValidUtf8(p.message));
  return 0;
}
