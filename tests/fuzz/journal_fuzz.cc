// Journal parsing (capture/session_store.h, VerifySession): arbitrary bytes
// as journal.jsonl next to the manifest of an empty session and a real shot
// file (shots/0001.jpg), so entries that name it reach the shot checks.
// Reading a session never throws or aborts; damage is a SessionProblem.
#include <cstdint>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "capture/session_store.h"
#include "capture/status.h"
#include "tests/fuzz/fuzz_util.h"

namespace {

// The manifest SessionStore::Create writes for an empty session.
constexpr char kManifest[] = R"({
  "camera": {"backend": "folder", "model": "", "pixel_pitch_um": 0.0, "serial": "", "uri": "folder:/data/ring"},
  "created": "2026-01-01T00:00:00Z",
  "format": "viewsphere-session",
  "journal_seq": 0,
  "locked_controls": {},
  "schema_version": 1,
  "shots": [],
  "updated": "2026-01-01T00:00:00Z"
}
)";

const std::string& SessionDir() {
  static const std::string dir = [] {
    const std::string d = viewsphere::fuzz::ScratchDir("journal");
    viewsphere::fuzz::WriteBytes(d + "/session.json", kManifest);
    std::filesystem::create_directories(d + "/shots");
    std::vector<uint8_t> jpeg;
    VS_CHECK(cv::imencode(".jpg", cv::Mat(8, 8, CV_8UC3, cv::Scalar(40, 120, 200)), jpeg));
    viewsphere::fuzz::WriteBytes(d + "/shots/0001.jpg", jpeg.data(), jpeg.size());
    return d;
  }();
  return dir;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace viewsphere;
  const std::string& dir = SessionDir();
  fuzz::WriteBytes(dir + "/journal.jsonl", data, size);
  const SessionSnapshot snapshot = VerifySession(dir);
  const Status status = snapshot.status();
  if (!status.ok()) VS_CHECK(!status.message().empty());
  for (const SessionProblem& p : snapshot.problems) VS_CHECK(IsValidUtf8(p.message));
  return 0;
}
