// Values given on the command line are checked before anything runs: a bad
// one is a clear message and exit code 2 (invalid argument), never an abort
// in the loop's invariant checks, and no session folder is created.
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "tests/e2e_util.h"

namespace viewsphere_test {
namespace {

namespace fs = std::filesystem;

struct BadValue {
  std::vector<std::string> flags;
  std::string message;
};

class CliArgsTest : public ::testing::TestWithParam<BadValue> {};

TEST_P(CliArgsTest, ReplayRefusesTheValueWithoutStarting) {
  TempDir tmp;
  const std::string input = tmp.Sub("input");
  fs::create_directories(input);
  cv::Mat image(120, 160, CV_8UC3, cv::Scalar(90, 120, 150));
  cv::circle(image, {80, 60}, 30, cv::Scalar(20, 200, 40), -1);
  ASSERT_TRUE(cv::imwrite(input + "/a.png", image));
  const std::string session = tmp.Sub("session");
  std::vector<std::string> args = {"replay", input, "--session", session};
  args.insert(args.end(), GetParam().flags.begin(), GetParam().flags.end());
  const RunResult r = RunViewsphere(args, WithTimeout(60));
  EXPECT_EQ(r.exit_code, 2) << Describe(r);  // kInvalidArgument, not SIGABRT (134)
  EXPECT_NE(r.err.find(GetParam().message), std::string::npos) << Describe(r);
  EXPECT_FALSE(fs::exists(session)) << "a refused command must not create the session";
}

INSTANTIATE_TEST_SUITE_P(
    BadValues, CliArgsTest,
    ::testing::Values(BadValue{{"--global-ba-every", "-1"}, "--global-ba-every must be >= 0"},
                      BadValue{{"--colmap-timeout", "0.0001"}, "--colmap-timeout must be a number of seconds >= 0.001"},
                      BadValue{{"--colmap-timeout", "-3"}, "--colmap-timeout must be a number of seconds >= 0.001"},
                      BadValue{{"--max-partners", "0"}, "--max-partners must be >= 1"}));

}  // namespace
}  // namespace viewsphere_test
