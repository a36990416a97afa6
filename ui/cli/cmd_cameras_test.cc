// End to end: runs the built `viewsphere cameras` and checks what it prints.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cstdio>
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace viewsphere {
namespace {

struct CliRun {
  int exit_code = -1;
  std::string out;
};

CliRun RunViewsphere(const std::string& arguments) {
  CliRun run;
  const std::string command = std::string("'") + VIEWSPHERE_EXE + "' " + arguments + " 2>/dev/null";
  FILE* pipe = popen(command.c_str(), "r");
  if (!pipe) return run;
  char buffer[4096];
  size_t n;
  while ((n = fread(buffer, 1, sizeof(buffer), pipe)) > 0) run.out.append(buffer, n);
  const int status = pclose(pipe);
  run.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return run;
}

TEST(CamerasCommandTest, JsonListsEveryBackend) {
  CliRun run = RunViewsphere("cameras --json");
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
  CliRun run = RunViewsphere("cameras");
  ASSERT_EQ(run.exit_code, 0) << run.out;
  for (const char* expected : {"v4l2", "libcamera", "aravis", "folder", "video", "replay: pass folder:<dir>",
                               "replay: pass video:<file>"})
    EXPECT_NE(run.out.find(expected), std::string::npos) << expected << " not in:\n" << run.out;
}

}  // namespace
}  // namespace viewsphere
