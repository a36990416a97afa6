// Order statistics shared by every layer, so that a median or quantile means
// the same in capture/, recon/, guidance/, ui/ and bench/.
#pragma once

#include <vector>

namespace viewsphere {

// The q-quantile of `values`, interpolated linearly between the order
// statistics at q * (n - 1) (numpy's default, R type 7), with q clamped to
// [0, 1]; O(n) (std::nth_element, no full sort). NaN for no values or a NaN
// q: callers that want another answer for empty input check for it first.
double Quantile(std::vector<double> values, double q);

// Quantile() without the copy, for hot paths and scratch buffers: reorders
// *values.
double QuantileInPlace(std::vector<double>* values, double q);

// Quantile(values, 0.5): the middle value, for even sizes the mean of the two
// middle values; NaN for no values.
double Median(std::vector<double> values);

}  // namespace viewsphere
