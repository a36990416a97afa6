// Known answers of the shared quantile/median (numpy's np.quantile and
// np.median, worked by hand), the empty-input rule and the in-place variant.
#include "capture/stats.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <gtest/gtest.h>

namespace viewsphere {
namespace {

TEST(StatsTest, MedianOddSize) {
  EXPECT_DOUBLE_EQ(Median({7, 1, 3, 10, 4}), 4.0);
  EXPECT_DOUBLE_EQ(Median({-2, 8, 0}), 0.0);
}

TEST(StatsTest, MedianEvenSizeIsTheMeanOfTheTwoMiddleValues) {
  EXPECT_DOUBLE_EQ(Median({4, 1, 3, 2}), 2.5);
  EXPECT_DOUBLE_EQ(Median({40, 3, 50, 20, 15, 35}), 27.5);
  EXPECT_DOUBLE_EQ(Median({1, 2}), 1.5);
}

// Sorted: 3 15 20 35 40 50; position q * 5.
TEST(StatsTest, QuantileInterpolatesLinearlyOnUnsortedInput) {
  const std::vector<double> v = {40, 3, 50, 20, 15, 35};
  EXPECT_DOUBLE_EQ(Quantile(v, 0.0), 3.0);
  EXPECT_DOUBLE_EQ(Quantile(v, 1.0), 50.0);
  EXPECT_DOUBLE_EQ(Quantile(v, 0.25), 16.25);  // 15 + 0.25 * (20 - 15)
  EXPECT_DOUBLE_EQ(Quantile(v, 0.75), 38.75);  // 35 + 0.75 * (40 - 35)
  EXPECT_DOUBLE_EQ(Quantile(v, 0.5), 27.5);
  EXPECT_DOUBLE_EQ(Quantile(v, 0.1), 9.0);  // halfway between 3 and 15
  EXPECT_DOUBLE_EQ(Quantile(v, 0.9), 45.0);
  EXPECT_DOUBLE_EQ(Quantile(v, 0.2), 15.0);  // exactly an order statistic
}

// Sorted: 1 3 4 7 10; position q * 4.
TEST(StatsTest, QuantileOddSize) {
  const std::vector<double> v = {7, 1, 3, 10, 4};
  EXPECT_DOUBLE_EQ(Quantile(v, 0.0), 1.0);
  EXPECT_DOUBLE_EQ(Quantile(v, 1.0), 10.0);
  EXPECT_DOUBLE_EQ(Quantile(v, 0.25), 3.0);
  EXPECT_DOUBLE_EQ(Quantile(v, 0.1), 1.8);  // 1 + 0.4 * (3 - 1)
  EXPECT_DOUBLE_EQ(Quantile(v, 0.6), 5.2);  // 4 + 0.4 * (7 - 4)
  EXPECT_DOUBLE_EQ(Quantile(v, 0.5), Median(v));
}

TEST(StatsTest, QIsClampedToZeroOne) {
  const std::vector<double> v = {7, 1, 3, 10, 4};
  EXPECT_DOUBLE_EQ(Quantile(v, -0.5), 1.0);
  EXPECT_DOUBLE_EQ(Quantile(v, 1.5), 10.0);
  EXPECT_TRUE(std::isnan(Quantile(v, std::nan(""))));
}

TEST(StatsTest, Duplicates) {
  EXPECT_DOUBLE_EQ(Median({2, 5, 2, 5, 2}), 2.0);
  // Sorted: 1 2 2 2 9 9.
  const std::vector<double> v = {9, 2, 1, 2, 9, 2};
  EXPECT_DOUBLE_EQ(Median(v), 2.0);
  EXPECT_DOUBLE_EQ(Quantile(v, 0.75), 7.25);  // 2 + 0.75 * (9 - 2)
  EXPECT_DOUBLE_EQ(Quantile(v, 0.3), 2.0);
  const std::vector<double> same(7, 0.1);
  for (double q : {0.0, 0.13, 0.5, 0.77, 1.0}) EXPECT_EQ(Quantile(same, q), 0.1) << q;
}

TEST(StatsTest, SingleValue) {
  for (double q : {0.0, 0.25, 0.5, 1.0}) EXPECT_EQ(Quantile({4.5}, q), 4.5) << q;
  EXPECT_EQ(Median({4.5}), 4.5);
}

TEST(StatsTest, EmptyInputIsNaN) {
  EXPECT_TRUE(std::isnan(Median({})));
  EXPECT_TRUE(std::isnan(Quantile({}, 0.0)));
  EXPECT_TRUE(std::isnan(Quantile({}, 1.0)));
  std::vector<double> empty;
  EXPECT_TRUE(std::isnan(QuantileInPlace(&empty, 0.5)));
}

TEST(StatsTest, InPlaceEqualsCopyingAndKeepsTheValues) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> uniform(-100.0, 100.0);
  for (size_t n : {1u, 2u, 3u, 10u, 11u, 100u, 1001u}) {
    std::vector<double> values(n);
    for (double& x : values) x = uniform(rng);
    std::vector<double> sorted = values;
    std::sort(sorted.begin(), sorted.end());
    for (double q : {0.0, 0.01, 0.1, 0.25, 0.5, 0.75, 0.9, 0.99, 1.0}) {
      std::vector<double> scratch = values;
      EXPECT_EQ(QuantileInPlace(&scratch, q), Quantile(values, q)) << "n " << n << " q " << q;
      std::sort(scratch.begin(), scratch.end());
      EXPECT_EQ(scratch, sorted);
      // Against the sorted-vector definition.
      const double pos = q * static_cast<double>(n - 1);
      const size_t lo = static_cast<size_t>(pos), hi = std::min(n - 1, lo + 1);
      EXPECT_NEAR(Quantile(values, q), sorted[lo] + (pos - static_cast<double>(lo)) * (sorted[hi] - sorted[lo]), 1e-12);
    }
  }
}

}  // namespace
}  // namespace viewsphere
