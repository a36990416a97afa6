// Figures the benchmarks print: percentiles, least-squares slopes, the load
// they ran under. Header-only; each benchmark is one translation unit.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numeric>
#include <string>
#include <vector>

#include "capture/stats.h"

namespace viewsphere::bench {

// viewsphere::Quantile (linear interpolation between the order statistics),
// but 0 for no values: the tables print 0 for a figure without samples.
inline double Percentile(std::vector<double> values, double q) {
  return values.empty() ? 0.0 : Quantile(std::move(values), q);
}

// Least-squares slope of y over x.
inline double Slope(const std::vector<double>& x, const std::vector<double>& y) {
  if (x.size() < 2) return 0.0;
  const double mx = std::accumulate(x.begin(), x.end(), 0.0) / static_cast<double>(x.size());
  const double my = std::accumulate(y.begin(), y.end(), 0.0) / static_cast<double>(y.size());
  double sxy = 0.0, sxx = 0.0;
  for (size_t i = 0; i < x.size(); ++i) {
    sxy += (x[i] - mx) * (y[i] - my);
    sxx += (x[i] - mx) * (x[i] - mx);
  }
  return sxx > 0.0 ? sxy / sxx : 0.0;
}

// "1.2 0.9 0.8": figures are only comparable on an otherwise idle machine.
inline std::string LoadAverage() {
  double load[3] = {0, 0, 0};
  if (::getloadavg(load, 3) < 0) return "unknown";
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.1f %.1f %.1f", load[0], load[1], load[2]);
  return buffer;
}

}  // namespace viewsphere::bench
