// End-to-end test of `viewsphere bench gui`: a tiny budget prints one row per
// measurement whose figures add up, the model screen drawing fewer points
// while it orbits, the key-to-shot-saved latency over a live synthetic camera;
// bad options are refused.
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "tests/e2e_util.h"

namespace {

using viewsphere_test::Describe;
using viewsphere_test::RunResult;
using viewsphere_test::RunViewsphere;
using viewsphere_test::WithTimeout;

TEST(BenchGuiTest, TinyBudgetPrintsARowPerMeasurement) {
  const RunResult r = RunViewsphere({"bench", "gui", "--seconds", "0.5", "--no-sfm", "--points", "1000,20000",
                                     "--cloud-frames", "3", "--moving-points", "5000", "--shots", "3",
                                     "--latency-camera", "synthetic:textured?width=640&height=480&fps=30"},
                                    WithTimeout(300));
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  std::istringstream lines(r.out);
  std::string line;
  int rows = 0;
  while (std::getline(lines, line)) {
    if (line.rfind("what", 0) == 0) continue;
    ++rows;
    // The last five columns: frames, fps, median, p95, max.
    std::istringstream words(line.substr(78));
    int frames = 0;
    double fps = 0, median = 0, p95 = 0, max = 0;
    ASSERT_TRUE(words >> frames >> fps >> median >> p95 >> max) << line;
    EXPECT_GT(frames, 0) << line;
    // The latency row counts shots saved, not frames per second.
    const bool latency = line.rfind("key to shot saved", 0) == 0;
    if (latency) {
      EXPECT_EQ(frames, 3) << line;
      EXPECT_EQ(fps, 0.0) << line;
      EXPECT_GT(median, 0.0) << line;
    } else {
      EXPECT_GT(fps, 0.0) << line;
    }
    EXPECT_LE(median, p95 + 1e-9) << line;
    EXPECT_LE(p95, max + 1e-9) << line;
    if (line.find("model screen") != std::string::npos) {
      EXPECT_EQ(frames, 3) << line;
    }
  }
  EXPECT_EQ(rows, 6) << r.out;  // capture screen idle; two cloud sizes, orbiting and still; the latency
  EXPECT_NE(r.out.find("key to shot saved, live synthetic:textured?width=640&height=480&fps=30"), std::string::npos) << r.out;
  // The level of detail: a quarter of the 20000 points while orbiting, all of them still.
  EXPECT_NE(r.out.find("model screen, 20000 points, orbiting (5000 drawn), headless"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("model screen, 20000 points, still (20000 drawn), headless"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("model screen, 1000 points, orbiting (1000 drawn), headless"), std::string::npos) << r.out;
}

TEST(BenchGuiTest, BadOptionsAreRefused) {
  const RunResult r = RunViewsphere({"bench", "gui", "--seconds", "0"}, WithTimeout(60));
  EXPECT_EQ(r.exit_code, 2) << Describe(r);
  EXPECT_NE(r.err.find("--seconds must be > 0"), std::string::npos) << Describe(r);
}

}  // namespace
