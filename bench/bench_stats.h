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

namespace viewsphere::bench {

// Linear interpolation between the order statistics; 0 for no values.
inline double Percentile(std::vector<double> values, double q) {
  if (values.empty()) return 0.0;
  std::sort(values.begin(), values.end());
  const double pos = q * static_cast<double>(values.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(pos));
  const size_t hi = std::min(values.size() - 1, lo + 1);
  return values[lo] + (pos - static_cast<double>(lo)) * (values[hi] - values[lo]);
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
