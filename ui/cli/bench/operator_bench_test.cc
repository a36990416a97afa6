// End-to-end test of `viewsphere bench operator`: with a tiny budget it runs
// both strategies and prints figures that parse and agree with each other
// (the per-run lines add up to each strategy's summary).
#include <algorithm>
#include <cmath>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "tests/e2e_util.h"

namespace {

using viewsphere_test::Describe;
using viewsphere_test::RunResult;
using viewsphere_test::RunViewsphere;
using viewsphere_test::WithTimeout;

constexpr int kRuns = 2;
constexpr int kBudget = 5;

// Sum of "name n" pairs after `label` ("  failed by triage: far-distance 2 lack-of-geometry 1"), 0 for "none";
// -1 when the line is missing or malformed.
int CountsOnLine(const std::string& block, const std::string& label) {
  const std::regex line_re("\n  " + label + ":((?: [a-z-]+ \\d+)+| none)\n");
  std::smatch line;
  if (!std::regex_search(block, line, line_re)) return -1;
  if (line[1] == " none") return 0;
  int sum = 0;
  const std::string pairs = line[1];
  const std::regex pair_re(" [a-z-]+ (\\d+)");
  for (auto it = std::sregex_iterator(pairs.begin(), pairs.end(), pair_re); it != std::sregex_iterator(); ++it)
    sum += std::stoi((*it)[1]);
  return sum;
}

// The figures of one strategy's block: its run lines, summary line and the three lines under it.
void ExpectConsistentStrategy(const std::string& out, const std::string& strategy, const std::string& label) {
  SCOPED_TRACE(strategy);
  const std::regex run_re("\n  " + strategy + " run (\\d+): (\\d+) shots, (\\d+) registered, (complete at shot (\\d+)|not complete)(?=\n)");
  int runs = 0, shots = 0, registered = 0, completed = 0, shots_to_complete = 0;
  for (auto it = std::sregex_iterator(out.begin(), out.end(), run_re); it != std::sregex_iterator(); ++it) {
    const std::smatch& m = *it;
    ++runs;
    EXPECT_EQ(std::stoi(m[1]), runs);
    const int s = std::stoi(m[2]), r = std::stoi(m[3]);
    EXPECT_GE(s, 2);
    EXPECT_LE(s, kBudget);
    EXPECT_LE(r, s);
    shots += s;
    registered += r;
    if (m[5].matched) {
      ++completed;
      shots_to_complete += std::stoi(m[5]);
      EXPECT_LE(std::stoi(m[5]), s);
    }
  }
  ASSERT_EQ(runs, kRuns) << out;

  const std::regex summary_re("\n" + label + ": complete (\\d+)/(\\d+), mean shots to complete ([0-9.]+), registered "
                              "([0-9.]+)% of (\\d+) shots, latency median ([0-9.]+) ms\n");
  std::smatch m;
  ASSERT_TRUE(std::regex_search(out, m, summary_re)) << out;
  EXPECT_EQ(std::stoi(m[1]), completed);
  EXPECT_EQ(std::stoi(m[2]), kRuns);
  EXPECT_NEAR(std::stod(m[3]), completed > 0 ? static_cast<double>(shots_to_complete) / completed : 0.0, 0.051);
  EXPECT_NEAR(std::stod(m[4]), 100.0 * registered / shots, 0.051);
  EXPECT_EQ(std::stoi(m[5]), shots);
  EXPECT_GT(std::stod(m[6]), 0.0);

  // The lines under the summary, up to the next strategy's runs.
  const std::string block = out.substr(static_cast<size_t>(m.position(0)) + m.length(0) - 1);
  const int failed = CountsOnLine(block, "failed by triage");
  const int rejected = CountsOnLine(block, "rejected");
  ASSERT_GE(failed, 0) << block;
  ASSERT_GE(rejected, 0) << block;
  // Registered, failed and rejected are different shots (no retry at the end in the benchmark).
  EXPECT_LE(registered + failed + rejected, shots);

  const std::regex live_re("\n  live pose: median ([0-9.]+) ms per preview \\(([0-9.]+) Hz\\); prediction vs SfM: "
                           "TP (\\d+) FP (\\d+) FN (\\d+) TN (\\d+), precision ([0-9.]+), recall ([0-9.]+); (\\d+) moves");
  std::smatch live;
  ASSERT_TRUE(std::regex_search(block, live, live_re)) << block;
  const double median_ms = std::stod(live[1]);
  EXPECT_GT(median_ms, 0.0);
  EXPECT_NEAR(std::stod(live[2]), 1000.0 / std::max(1.0, median_ms), 0.05 * 1000.0 / std::max(1.0, median_ms) + 0.1);
  const int tp = std::stoi(live[3]), fp = std::stoi(live[4]), fn = std::stoi(live[5]), tn = std::stoi(live[6]);
  EXPECT_GT(tp + fp + fn + tn, 0);
  EXPECT_LE(tp + fp + fn + tn, shots);
  EXPECT_NEAR(std::stod(live[7]), tp + fp > 0 ? static_cast<double>(tp) / (tp + fp) : 0.0, 0.0006);
  EXPECT_NEAR(std::stod(live[8]), tp + fn > 0 ? static_cast<double>(tp) / (tp + fn) : 0.0, 0.0006);
  if (strategy == "ring") {
    EXPECT_EQ(std::stoi(live[9]), 0) << "the ring ignores the live pose";
  }
}

TEST(BenchOperatorTest, TinyBudgetPrintsConsistentFiguresForBothStrategies) {
  const RunResult run = RunViewsphere(
      {"bench", "operator", "--runs", std::to_string(kRuns), "--max-shots", std::to_string(kBudget)}, WithTimeout(240));
  ASSERT_EQ(run.exit_code, 0) << Describe(run);
  EXPECT_NE(run.out.find("bench operator: textured object, 2 runs, 640x480, budget 5 shots, real SfM"),
            std::string::npos)
      << Describe(run);
  ExpectConsistentStrategy(run.out, "guided", "guided");
  ExpectConsistentStrategy(run.out, "ring", "ring 10°");
}

}  // namespace
