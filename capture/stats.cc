#include "capture/stats.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>

namespace viewsphere {

double Quantile(std::vector<double> values, double q) { return QuantileInPlace(&values, q); }

double QuantileInPlace(std::vector<double>* values, double q) {
  std::vector<double>& v = *values;
  if (v.empty() || std::isnan(q)) return std::numeric_limits<double>::quiet_NaN();
  const double pos = std::clamp(q, 0.0, 1.0) * static_cast<double>(v.size() - 1);
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(pos));
  const double t = pos - static_cast<double>(k);
  const auto nth = v.begin() + static_cast<std::ptrdiff_t>(k);
  std::nth_element(v.begin(), nth, v.end());
  const double lower = *nth;
  if (t <= 0.0 || k + 1 == v.size()) return lower;
  // Everything after nth is >= lower; the smallest of it is order statistic k + 1.
  const double upper = *std::min_element(nth + 1, v.end());
  // Halfway (every even-sized median): the mean of the two, as numpy's median.
  if (t == 0.5) return 0.5 * (lower + upper);
  return lower + t * (upper - lower);
}

double Median(std::vector<double> values) { return QuantileInPlace(&values, 0.5); }

}  // namespace viewsphere
