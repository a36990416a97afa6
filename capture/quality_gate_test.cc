#include "capture/quality_gate.h"

#include <gtest/gtest.h>

#include <cstdio>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace viewsphere {
namespace {

const std::string kKermitDir = VIEWSPHERE_SOURCE_DIR "/../shared/datasets/bundler_kermit";

// kermit000.jpg ... kermit010.jpg: real 640x480 photos of a textured toy.
cv::Mat Kermit(int index) {
  char name[32];
  std::snprintf(name, sizeof(name), "/kermit%03d.jpg", index);
  cv::Mat image = cv::imread(kKermitDir + name, cv::IMREAD_COLOR);
  EXPECT_FALSE(image.empty()) << "dataset missing: " << kKermitDir + name;
  return image;
}

cv::Mat Shifted(const cv::Mat& image, double dx, double dy) {
  const cv::Mat transform = (cv::Mat_<double>(2, 3) << 1, 0, dx, 0, 1, dy);
  cv::Mat out;
  cv::warpAffine(image, out, transform, image.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
  return out;
}

cv::Mat Scaled(const cv::Mat& image, double gain) {
  cv::Mat out;
  image.convertTo(out, -1, gain);
  return out;
}

TEST(QualityGateTest, BlurredFrameIsRejectedAfterSharpHistory) {
  QualityGateOptions options;
  options.max_motion_px = 1e9;  // consecutive dataset views differ a lot; judge sharpness only
  QualityGate gate(options);
  for (int i = 0; i <= 5; ++i) {
    QualityReport report = gate.Evaluate(Kermit(i));
    EXPECT_TRUE(report.accepted()) << "kermit" << i << ": " << report.reason;
    EXPECT_GT(report.sharpness, 0.0);
  }
  cv::Mat blurred;
  cv::GaussianBlur(Kermit(6), blurred, cv::Size(0, 0), 3.0);
  QualityReport report = gate.Evaluate(blurred);
  EXPECT_EQ(report.verdict, QualityVerdict::kBlurred);
  EXPECT_LT(report.relative_sharpness, options.min_relative_sharpness);
  EXPECT_EQ(report.reason.rfind("blurred: sharpness 0.", 0), 0u) << report.reason;
  EXPECT_NE(report.reason.find("the recent frames; hold still or wait for focus"), std::string::npos)
      << report.reason;

  // Stronger blur scores lower: the measure is graded, not a switch.
  cv::Mat slight;
  cv::GaussianBlur(Kermit(6), slight, cv::Size(0, 0), 0.5);
  QualityGate fresh(options);
  for (int i = 0; i <= 5; ++i) fresh.Evaluate(Kermit(i));
  EXPECT_GT(fresh.Evaluate(slight).relative_sharpness, 2.0 * report.relative_sharpness);
  QualityReport sharp = gate.Evaluate(Kermit(8));
  EXPECT_TRUE(sharp.accepted()) << sharp.reason;
  EXPECT_GT(sharp.relative_sharpness, 0.6);
}

TEST(QualityGateTest, NoBlurJudgementWithoutHistory) {
  QualityGate gate(QualityGateOptions{});
  cv::Mat blurred;
  cv::GaussianBlur(Kermit(0), blurred, cv::Size(0, 0), 3.0);
  QualityReport report = gate.Evaluate(blurred);
  EXPECT_TRUE(report.accepted()) << report.reason;
  EXPECT_DOUBLE_EQ(report.relative_sharpness, 1.0);
}

TEST(QualityGateTest, OverAndUnderExposedFramesAreRejected) {
  const cv::Mat image = Kermit(2);
  {
    QualityGate gate(QualityGateOptions{});
    QualityReport normal = gate.Evaluate(image);
    EXPECT_TRUE(normal.accepted()) << normal.reason;
    EXPECT_LT(normal.clipped_high, 0.08);
    EXPECT_LT(normal.clipped_low, 0.25);
  }
  {
    QualityGate gate(QualityGateOptions{});
    QualityReport report = gate.Evaluate(Scaled(image, 3.0));
    EXPECT_EQ(report.verdict, QualityVerdict::kOverexposed);
    EXPECT_GT(report.clipped_high, 0.08);
    EXPECT_EQ(report.reason.rfind("overexposed: ", 0), 0u) << report.reason;
    EXPECT_NE(report.reason.find("% of pixels clipped"), std::string::npos) << report.reason;
  }
  {
    QualityGate gate(QualityGateOptions{});
    QualityReport report = gate.Evaluate(Scaled(image, 0.04));
    EXPECT_EQ(report.verdict, QualityVerdict::kUnderexposed);
    EXPECT_GT(report.clipped_low, 0.25);
    EXPECT_EQ(report.reason.rfind("underexposed: ", 0), 0u) << report.reason;
  }
}

TEST(QualityGateTest, LargeShiftIsMotionSmallShiftIsAccepted) {
  const cv::Mat image = Kermit(4);
  {
    QualityGate gate(QualityGateOptions{});
    ASSERT_TRUE(gate.Evaluate(image).accepted());
    QualityReport report = gate.Evaluate(Shifted(image, 30, 0));
    EXPECT_EQ(report.verdict, QualityVerdict::kMotion);
    EXPECT_NEAR(report.motion_px, 30.0, 1.5);
    EXPECT_EQ(report.reason.rfind("moving: 30 px shift since the last frame; hold the camera still", 0), 0u)
        << report.reason;
  }
  {
    QualityGate gate(QualityGateOptions{});
    ASSERT_TRUE(gate.Evaluate(image).accepted());
    QualityReport report = gate.Evaluate(Shifted(image, 2, 0));
    EXPECT_TRUE(report.accepted()) << report.reason;
    EXPECT_NEAR(report.motion_px, 2.0, 0.5);
  }
  {
    // Motion is measured at the analysis width: 60 px at 1280 wide is 30 px at 640.
    cv::Mat large;
    cv::resize(image, large, cv::Size(1280, 960), 0, 0, cv::INTER_CUBIC);
    QualityGate gate(QualityGateOptions{});
    ASSERT_TRUE(gate.Evaluate(large).accepted());
    QualityReport report = gate.Evaluate(Shifted(large, 0, 60));
    EXPECT_EQ(report.verdict, QualityVerdict::kMotion);
    EXPECT_NEAR(report.motion_px, 30.0, 1.5);
  }
}

TEST(QualityGateTest, GreyInputAndResetWork) {
  cv::Mat grey;
  cv::cvtColor(Kermit(1), grey, cv::COLOR_BGR2GRAY);
  QualityGate gate(QualityGateOptions{});
  ASSERT_TRUE(gate.Evaluate(grey).accepted());
  EXPECT_EQ(gate.Evaluate(Shifted(grey, 25, 25)).verdict, QualityVerdict::kMotion);
  gate.Reset();  // no previous frame: no motion judgement
  QualityReport report = gate.Evaluate(Shifted(grey, 0, 0));
  EXPECT_TRUE(report.accepted()) << report.reason;
  EXPECT_EQ(report.motion_px, 0.0);
}

TEST(QualityGateTest, OptionsAreChecked) {
  EXPECT_TRUE(QualityGateOptions{}.Check().ok());
  QualityGateOptions options;
  options.analysis_width = 8;
  EXPECT_EQ(options.Check().code(), StatusCode::kInvalidArgument);
  options = QualityGateOptions{};
  options.min_history = options.history + 1;
  EXPECT_EQ(options.Check().code(), StatusCode::kInvalidArgument);
  options = QualityGateOptions{};
  options.max_clipped_high = 0.0;
  EXPECT_EQ(options.Check().code(), StatusCode::kInvalidArgument);
  options = QualityGateOptions{};
  options.max_motion_px = -1;
  EXPECT_EQ(options.Check().code(), StatusCode::kInvalidArgument);
  EXPECT_STREQ(QualityVerdictName(QualityVerdict::kMotion), "motion");
  EXPECT_STREQ(QualityVerdictName(QualityVerdict::kBlurred), "blurred");
}

}  // namespace
}  // namespace viewsphere
