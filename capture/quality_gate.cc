#include "capture/quality_gate.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "capture/stats.h"

namespace viewsphere {

const char* QualityVerdictName(QualityVerdict verdict) {
  switch (verdict) {
    case QualityVerdict::kAccept: return "accept";
    case QualityVerdict::kBlurred: return "blurred";
    case QualityVerdict::kOverexposed: return "overexposed";
    case QualityVerdict::kUnderexposed: return "underexposed";
    case QualityVerdict::kMotion: return "motion";
  }
  return "unknown";
}

Status QualityGateOptions::Check() const {
  if (analysis_width < 32 || analysis_width > 8192)
    return Status(StatusCode::kInvalidArgument, "quality gate analysis_width must be in [32, 8192] pixels");
  if (history < 1) return Status(StatusCode::kInvalidArgument, "quality gate history must be >= 1 frame");
  if (min_history < 1 || min_history > history)
    return Status(StatusCode::kInvalidArgument, "quality gate min_history must be in [1, history]");
  if (!(min_relative_sharpness >= 0.0 && min_relative_sharpness <= 1.0))
    return Status(StatusCode::kInvalidArgument, "quality gate min_relative_sharpness must be in [0, 1]");
  if (!(max_clipped_high > 0.0 && max_clipped_high <= 1.0) || !(max_clipped_low > 0.0 && max_clipped_low <= 1.0))
    return Status(StatusCode::kInvalidArgument, "quality gate clipped-pixel limits must be in (0, 1]");
  if (!(max_motion_px > 0.0)) return Status(StatusCode::kInvalidArgument, "quality gate max_motion_px must be > 0");
  return Status::Ok();
}

namespace {

// 8-bit grey at the analysis width, whatever the input layout.
cv::Mat AnalysisGray(const cv::Mat& image, int analysis_width) {
  cv::Mat eight_bit = image;
  if (image.depth() != CV_8U) {
    const double scale = image.depth() == CV_16U ? 1.0 / 257.0 : (image.depth() == CV_32F ? 255.0 : 1.0);
    image.convertTo(eight_bit, CV_8U, scale);
  }
  cv::Mat gray;
  if (eight_bit.channels() == 3) cv::cvtColor(eight_bit, gray, cv::COLOR_BGR2GRAY);
  else if (eight_bit.channels() == 4) cv::cvtColor(eight_bit, gray, cv::COLOR_BGRA2GRAY);
  else gray = eight_bit;
  if (gray.cols == analysis_width) return gray;
  const double scale = static_cast<double>(analysis_width) / gray.cols;
  const int height = std::max(1, static_cast<int>(std::lround(gray.rows * scale)));
  cv::Mat resized;
  cv::resize(gray, resized, cv::Size(analysis_width, height), 0, 0, scale < 1.0 ? cv::INTER_AREA : cv::INTER_LINEAR);
  return resized;
}

std::string Format(const char* format, double value) {
  char text[256];
  std::snprintf(text, sizeof(text), format, value);
  return text;
}

}  // namespace

QualityGate::QualityGate(const QualityGateOptions& options) : options_(options) {
  const Status check = options_.Check();
  VS_CHECK_MSG(check.ok(), check.message());
}

void QualityGate::Reset() {
  recent_sharpness_.clear();
  previous_.release();
  window_.release();
}

QualityReport QualityGate::Evaluate(const cv::Mat& image) {
  VS_CHECK_MSG(!image.empty(), "QualityGate::Evaluate needs an image");
  QualityReport report;
  const cv::Mat gray = AnalysisGray(image, options_.analysis_width);
  const double total = static_cast<double>(gray.total());

  report.clipped_high = cv::countNonZero(gray >= 250) / total;
  report.clipped_low = cv::countNonZero(gray <= 5) / total;

  cv::Mat laplacian;
  cv::Laplacian(gray, laplacian, CV_32F);
  cv::Scalar mean, stddev;
  cv::meanStdDev(laplacian, mean, stddev);
  report.sharpness = stddev[0] * stddev[0];

  if (static_cast<int>(recent_sharpness_.size()) >= options_.min_history) {
    const double median = Median(std::vector<double>(recent_sharpness_.begin(), recent_sharpness_.end()));
    report.relative_sharpness = median > 0.0 ? report.sharpness / median : 1.0;
  }

  // Global shift to the previous frame: phase correlation of the grey images.
  cv::Mat current;
  gray.convertTo(current, CV_32F);
  if (!previous_.empty() && previous_.size() == current.size()) {
    if (window_.size() != current.size()) cv::createHanningWindow(window_, current.size(), CV_32F);
    const cv::Point2d shift = cv::phaseCorrelate(previous_, current, window_);
    report.motion_px = std::hypot(shift.x, shift.y);
  }
  previous_ = current;

  const bool exposure_ok =
      report.clipped_high <= options_.max_clipped_high && report.clipped_low <= options_.max_clipped_low;
  if (report.clipped_high > options_.max_clipped_high) {
    report.verdict = QualityVerdict::kOverexposed;
    report.reason = Format("overexposed: %.0f%% of pixels clipped white; lower the exposure or avoid direct light",
                           100.0 * report.clipped_high);
  } else if (report.clipped_low > options_.max_clipped_low) {
    report.verdict = QualityVerdict::kUnderexposed;
    report.reason = Format("underexposed: %.0f%% of pixels clipped black; add light or raise the exposure",
                           100.0 * report.clipped_low);
  } else if (report.motion_px > options_.max_motion_px) {
    report.verdict = QualityVerdict::kMotion;
    report.reason = Format("moving: %.0f px shift since the last frame; hold the camera still", report.motion_px);
  } else if (report.relative_sharpness < options_.min_relative_sharpness) {
    report.verdict = QualityVerdict::kBlurred;
    report.reason = Format("blurred: sharpness %.2f\u00d7 the recent frames; hold still or wait for focus",
                           report.relative_sharpness);
  }

  // Every well-exposed frame joins the reference, so the gate follows scene
  // changes; clipped frames say nothing about focus and are left out.
  if (exposure_ok) {
    recent_sharpness_.push_back(report.sharpness);
    while (static_cast<int>(recent_sharpness_.size()) > options_.history) recent_sharpness_.pop_front();
  }
  return report;
}

}  // namespace viewsphere
