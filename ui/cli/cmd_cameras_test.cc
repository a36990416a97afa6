// End to end: runs the built `viewsphere cameras` and checks what it prints.
#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "capture/aravis_fake_gv.h"
#include "capture/source_registry.h"
#include "tests/e2e_util.h"

namespace viewsphere {
namespace {

using viewsphere_test::RunResult;

// Listing the cameras probes every backend (libcamera, Aravis) in seconds: generous for slow machines.
RunResult RunCameras(const std::vector<std::string>& args) {
  return viewsphere_test::RunViewsphere(args, viewsphere_test::WithTimeout(45));
}

TEST(CamerasCommandTest, JsonListsEveryBackend) {
  RunResult run = RunCameras({"cameras", "--json"});
  ASSERT_EQ(run.exit_code, 0) << run.out;
  nlohmann::json json;
  ASSERT_NO_THROW(json = nlohmann::json::parse(run.out)) << run.out;
  ASSERT_TRUE(json.contains("backends"));
  ASSERT_TRUE(json["backends"].is_array());
  std::set<std::string> schemes;
  for (const nlohmann::json& backend : json["backends"]) {
    ASSERT_TRUE(backend["scheme"].is_string());
    const std::string scheme = backend["scheme"];
    schemes.insert(scheme);
    EXPECT_TRUE(backend["built"].is_boolean()) << scheme;
    EXPECT_TRUE(backend["capabilities"].is_array()) << scheme;
    EXPECT_TRUE(backend["devices"].is_array()) << scheme;
    EXPECT_TRUE(backend["error"].is_null() || backend["error"].is_string()) << scheme;
    for (const nlohmann::json& device : backend["devices"]) {
      EXPECT_TRUE(device["uri"].is_string());
      EXPECT_EQ(device["uri"].get<std::string>().rfind(scheme + ":", 0), 0u) << device.dump();
      EXPECT_TRUE(device["name"].is_string());
      EXPECT_TRUE(device.contains("interface")) << device.dump();
      EXPECT_TRUE(device["interface"].is_null() || device["interface"].is_string()) << device.dump();
      EXPECT_TRUE(device["details"].is_string());
    }
    if (scheme == "folder" || scheme == "video") {
      EXPECT_TRUE(backend["built"].get<bool>()) << scheme;
      EXPECT_TRUE(backend["devices"].empty()) << scheme;
      EXPECT_TRUE(backend["error"].is_null()) << scheme;
      const std::string hint = scheme == "folder" ? "replay: pass folder:<dir>" : "replay: pass video:<file>";
      EXPECT_EQ(backend["note"], hint);
      const std::vector<std::string> caps = backend["capabilities"];
      EXPECT_NE(std::find(caps.begin(), caps.end(), "replay"), caps.end()) << scheme;
    }
    if (scheme == "libcamera") {
      EXPECT_TRUE(backend["built"].get<bool>());
      EXPECT_TRUE(backend["error"].is_null()) << backend.dump();
      const std::vector<std::string> caps = backend["capabilities"];
      EXPECT_NE(std::find(caps.begin(), caps.end(), "enumerate"), caps.end());
    }
  }
  for (const char* expected : {"v4l2", "libcamera", "aravis", "folder", "video"})
    EXPECT_TRUE(schemes.count(expected)) << "missing backend " << expected << " in " << run.out;
}

TEST(CamerasCommandTest, TextListsEveryBackendAndExitsZero) {
  RunResult run = RunCameras({"cameras"});
  ASSERT_EQ(run.exit_code, 0) << run.out;
  for (const char* expected : {"v4l2", "libcamera", "aravis", "folder", "video", "replay: pass folder:<dir>",
                               "replay: pass video:<file>"})
    EXPECT_NE(run.out.find(expected), std::string::npos) << expected << " not in:\n" << run.out;
}

// Holds the lock that every user of the loopback GigE Vision fake takes
// (capture/aravis_fake_gv.h), so parallel Aravis tests wait for this one.
class FakeGvLock {
 public:
  FakeGvLock() : fd_(::open(viewsphere::FakeGvCamera::kLockPath, O_RDWR | O_CREAT | O_CLOEXEC, 0666)) {
    EXPECT_GE(fd_, 0) << viewsphere::FakeGvCamera::kLockPath;
    while (fd_ >= 0 && ::flock(fd_, LOCK_EX) < 0 && errno == EINTR) {
    }
  }
  ~FakeGvLock() {
    if (fd_ >= 0) ::close(fd_);
  }

 private:
  int fd_;
};

// The aravis backend's entry of `cameras --json`.
nlohmann::json AravisEntry(const RunResult& run) {
  nlohmann::json json = nlohmann::json::parse(run.out, nullptr, /*allow_exceptions=*/false);
  if (!json.is_object() || !json["backends"].is_array()) return nullptr;
  for (const nlohmann::json& backend : json["backends"])
    if (backend["scheme"] == "aravis") return backend;
  return nullptr;
}

// Aravis' fake GigE Vision camera on loopback shows up in `cameras --json`
// with the interface it was found on, and in the text listing too.
TEST(CamerasCommandTest, SaysWhichInterfaceEachAravisCameraIsOn) {
  FakeGvLock lock;
  const std::string serial = "VSCLI" + std::to_string(::getpid());
  viewsphere_test::ChildProcess fake({viewsphere::FakeGvCamera::kTool, "-i", viewsphere::FakeGvCamera::kAddress,
                                      "-s", serial},
                                     viewsphere_test::WithTimeout(120));
  ASSERT_GT(fake.pid(), 0) << "install aravis-tools (Debian) for " << viewsphere::FakeGvCamera::kTool;
  const std::string uri = "aravis:Aravis-Fake-" + serial;
  nlohmann::json listed;
  RunResult run;
  // The fake answers discovery a moment after it starts.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (listed.is_null() && std::chrono::steady_clock::now() < deadline) {
    run = RunCameras({"cameras", "--json"});
    ASSERT_EQ(run.exit_code, 0) << run.out << run.err;
    nlohmann::json aravis = AravisEntry(run);
    ASSERT_TRUE(aravis.is_object()) << run.out;
    for (const nlohmann::json& device : aravis["devices"])
      if (device["uri"] == uri) listed = device;
    if (listed.is_null()) std::this_thread::sleep_for(std::chrono::milliseconds(300));
  }
  ASSERT_TRUE(listed.is_object()) << uri << " not listed in:\n" << run.out;
  EXPECT_EQ(listed["interface"], "GigEVision") << listed.dump();
  EXPECT_NE(listed["details"].get<std::string>().find("address 127.0.0.1"), std::string::npos) << listed.dump();
  EXPECT_NE(listed["details"].get<std::string>().find("serial " + serial), std::string::npos) << listed.dump();

  RunResult text = RunCameras({"cameras"});
  ASSERT_EQ(text.exit_code, 0) << text.out;
  const size_t line = text.out.find(uri);
  ASSERT_NE(line, std::string::npos) << text.out;
  const std::string row = text.out.substr(line, text.out.find('\n', line) - line);
  EXPECT_NE(row.find("interface GigEVision"), std::string::npos) << row;
}

// video: and libcamera: read their locations with ParseUriLocation, so every
// parse error names the whole URI, scheme included.
TEST(CameraUriMessagesTest, VideoAndLibcameraErrorsNameTheWholeUri) {
  const viewsphere::SourceRegistry registry = viewsphere::MakeBuiltinRegistry();
  struct Case {
    std::string uri;
    std::string says;
  };
  for (const Case& c : std::vector<Case>{
           {"video:/v/walk.mp4?", "'video:/v/walk.mp4?' has nothing after '?'"},
           {"video:/v/walk.mp4?fps=5&fps=6", "parameter 'fps' is given twice in 'video:/v/walk.mp4?fps=5&fps=6'"},
           {"video:/v/walk.mp4?loop", "'loop' in 'video:/v/walk.mp4?loop' has no '='"},
           {"video:/v/walk.mp4?speed=2", "unknown option 'speed' in 'video:/v/walk.mp4?speed=2'; known: fps, realtime, loop, api"},
           {"video:/v/walk.mp4?fps=fast", "fps=fast in 'video:/v/walk.mp4?fps=fast' is not a number"},
           {"video:/v/walk.mp4?loop=maybe", "loop=maybe in 'video:/v/walk.mp4?loop=maybe' must be 0 or 1"},
           {"libcamera:0?", "'libcamera:0?' has nothing after '?'"},
           {"libcamera:0?role=still&&x=1", "has an empty parameter"},
           {"libcamera:0?role=still&role=raw", "parameter 'role' is given twice in 'libcamera:0?role=still&role=raw'"},
           {"libcamera:0?speed=2", "unknown option 'speed' in 'libcamera:0?speed=2'; known: role"},
           {"libcamera:0?role=sideways",
            "role=sideways in 'libcamera:0?role=sideways' is not one of viewfinder, still, video, raw"},
       }) {
    viewsphere::StatusOr<std::unique_ptr<viewsphere::FrameSource>> source = registry.Create(c.uri);
    ASSERT_FALSE(source.ok()) << c.uri;
    EXPECT_EQ(source.status().code(), viewsphere::StatusCode::kInvalidArgument) << c.uri;
    EXPECT_NE(source.status().message().find(c.says), std::string::npos)
        << c.uri << ": " << source.status().message();
    if (c.says == "has an empty parameter") {
      EXPECT_NE(source.status().message().find("'" + c.uri + "'"), std::string::npos) << source.status().message();
    }
  }
}

}  // namespace
}  // namespace viewsphere
