#include "ui/cli/guard.h"

#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

namespace viewsphere {
namespace {

TEST(RunGuardedTest, ReturnsTheBodysExitCode) {
  EXPECT_EQ(RunGuarded([] { return 0; }), 0);
  EXPECT_EQ(RunGuarded([] { return 3; }), 3);
}

TEST(RunGuardedTest, AnEscapingExceptionBecomesAMessageAndExitCode) {
  testing::internal::CaptureStderr();
  const int code = RunGuarded([]() -> int { throw std::runtime_error("journal line 7 is not UTF-8"); });
  const std::string err = testing::internal::GetCapturedStderr();
  EXPECT_EQ(code, kExitInternalError);
  EXPECT_NE(err.find("viewsphere: internal error"), std::string::npos) << err;
  EXPECT_NE(err.find("journal line 7 is not UTF-8"), std::string::npos) << err;
  EXPECT_NE(err.find("viewsphere resume"), std::string::npos) << err;
}

TEST(RunGuardedTest, OutOfMemoryAndUnknownExceptions) {
  testing::internal::CaptureStderr();
  EXPECT_EQ(RunGuarded([]() -> int { throw std::bad_alloc(); }), kExitInternalError);
  EXPECT_EQ(RunGuarded([]() -> int { throw 42; }), kExitInternalError);
  const std::string err = testing::internal::GetCapturedStderr();
  EXPECT_NE(err.find("out of memory"), std::string::npos) << err;
  EXPECT_NE(err.find("unknown type"), std::string::npos) << err;
}

}  // namespace
}  // namespace viewsphere
