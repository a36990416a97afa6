// Shot quality gate: sharpness relative to the session's recent frames,
// exposure (clipped fraction), motion between consecutive frames.
#pragma once

#include <deque>
#include <string>

#include <opencv2/core.hpp>

#include "capture/status.h"

namespace viewsphere {

struct QualityGateOptions {
  // Frames are analysed at this width (pixels) so the cost is independent of resolution.
  int analysis_width = 640;
  // Number of recent frames whose median sharpness is the reference.
  int history = 15;
  // Minimum frames in the history before the relative-sharpness test applies.
  int min_history = 3;
  // Reject when variance of Laplacian < this fraction of the recent median.
  double min_relative_sharpness = 0.45;
  // Reject when more than this fraction of pixels is at or above 250.
  double max_clipped_high = 0.08;
  // Reject when more than this fraction of pixels is at or below 5.
  double max_clipped_low = 0.25;
  // Reject when the global shift to the previous frame exceeds this (pixels at analysis_width).
  double max_motion_px = 12.0;
  Status Check() const;
};

enum class QualityVerdict { kAccept, kBlurred, kOverexposed, kUnderexposed, kMotion };
const char* QualityVerdictName(QualityVerdict verdict);  // "accept", "blurred", ...

struct QualityReport {
  QualityVerdict verdict = QualityVerdict::kAccept;
  double sharpness = 0.0;           // variance of Laplacian at analysis width
  double relative_sharpness = 1.0;  // sharpness / median of recent frames (1 with no history)
  double clipped_high = 0.0;        // fraction of pixels >= 250
  double clipped_low = 0.0;         // fraction of pixels <= 5
  double motion_px = 0.0;           // shift to the previous frame, pixels at analysis width
  std::string reason;               // plain words for the user; empty when accepted
  bool accepted() const { return verdict == QualityVerdict::kAccept; }
};

class QualityGate {
 public:
  explicit QualityGate(const QualityGateOptions& options);
  // Judges `image` (BGR or gray) and adds it to the history.
  QualityReport Evaluate(const cv::Mat& image);
  void Reset();

 private:
  QualityGateOptions options_;
  std::deque<double> recent_sharpness_;
  cv::Mat previous_;  // previous frame, gray, analysis width, CV_32F
  cv::Mat window_;    // Hanning window for phase correlation, cached for previous_'s size
};

}  // namespace viewsphere
