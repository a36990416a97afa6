// End-to-end test of `viewsphere bench guidance --json`.
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/e2e_util.h"

namespace {

using viewsphere_test::RunResult;
using viewsphere_test::RunViewsphere;
using viewsphere_test::WithTimeout;

void ExpectStrategyShape(const nlohmann::json& s, int runs, int max_shots) {
  ASSERT_TRUE(s.is_object());
  for (const char* key : {"completed_runs", "shots_to_complete", "shots_taken", "registered_fraction", "rejected",
                          "failed", "face_certainty"})
    ASSERT_TRUE(s.contains(key)) << key;
  EXPECT_GE(s["completed_runs"].get<int>(), 0);
  EXPECT_LE(s["completed_runs"].get<int>(), runs);
  EXPECT_EQ(s["shots_to_complete"].is_null(), s["completed_runs"].get<int>() == 0);
  if (!s["shots_to_complete"].is_null()) {
    EXPECT_LE(s["shots_to_complete"].get<double>(), max_shots);
  }
  EXPECT_LE(s["shots_taken"].get<double>(), max_shots);
  EXPECT_GE(s["registered_fraction"].get<double>(), 0.0);
  EXPECT_LE(s["registered_fraction"].get<double>(), 1.0);
  for (const char* reason : {"facing-away", "upside-down", "off-hint"}) EXPECT_TRUE(s["rejected"].contains(reason)) << reason;
  for (const char* reason : {"far-distance", "lack-of-geometry", "unknown"}) EXPECT_TRUE(s["failed"].contains(reason)) << reason;
  ASSERT_TRUE(s["face_certainty"].is_array());
  ASSERT_EQ(s["face_certainty"].size(), 20u);
  for (const auto& c : s["face_certainty"]) {
    EXPECT_GE(c.get<double>(), 0.0);
    EXPECT_LE(c.get<double>(), 1.0);
  }
}

TEST(BenchGuidanceTest, GuidedCompletesWhereTheRingDoesNot) {
  // Two simulated runs of three strategies; generous for slow machines.
  const RunResult run = RunViewsphere({"bench", "guidance", "--json", "--runs", "2", "--quiet"}, WithTimeout(240));
  const std::string& output = run.out;
  ASSERT_EQ(run.exit_code, 0) << output << run.err;
  // Exactly one JSON object on stdout.
  nlohmann::json j;
  ASSERT_NO_THROW(j = nlohmann::json::parse(output)) << output;
  ASSERT_TRUE(j.is_object());
  EXPECT_EQ(j["runs"].get<int>(), 2);
  const int max_shots = j["max_shots"].get<int>();
  for (const char* strategy : {"guided", "ring", "random_walk"}) {
    SCOPED_TRACE(strategy);
    ASSERT_TRUE(j.contains(strategy));
    ExpectStrategyShape(j[strategy], 2, max_shots);
  }
  // Guidance completes every run within the shot budget (seed 002 needed
  // 35-73 shots); a ring at one elevation never covers the top.
  EXPECT_EQ(j["guided"]["completed_runs"].get<int>(), 2) << j.dump(2);
  EXPECT_LE(j["guided"]["shots_to_complete"].get<double>(), 40.0) << j.dump(2);
  EXPECT_EQ(j["ring"]["completed_runs"].get<int>(), 0) << j.dump(2);
  EXPECT_TRUE(j["ring"]["shots_to_complete"].is_null());
  EXPECT_EQ(j["ring"]["shots_taken"].get<double>(), max_shots);
}

TEST(BenchGuidanceTest, BadOptionsFailWithAMessage) {
  // Refused before any run.
  const RunResult runs = RunViewsphere({"bench", "guidance", "--runs", "0"}, WithTimeout(60).MergeOutput());
  const std::string& output = runs.out;
  EXPECT_NE(runs.exit_code, 0);
  EXPECT_NE(output.find("--runs must be in [1, 1000]"), std::string::npos) << output;
  const RunResult cube = RunViewsphere({"bench", "guidance", "--object", "cube"}, WithTimeout(60).MergeOutput());
  const std::string& object = cube.out;
  EXPECT_NE(cube.exit_code, 0);
  EXPECT_NE(object.find("unknown --object 'cube'"), std::string::npos) << object;
}

}  // namespace
