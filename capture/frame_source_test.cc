#include "capture/frame_source.h"

#include <gtest/gtest.h>

namespace viewsphere {
namespace {

// A minimal in-memory source to exercise the lifecycle and locking rules.
class CountingSource : public FrameSource {
 public:
  SourceInfo Info() const override { return {"test:0", "test", "counting", "", 0.0}; }
  std::vector<ControlInfo> ListControls() const override { return {}; }
  StatusOr<ControlValue> GetControl(ControlId id) const override {
    if (id == ControlId::kExposureUs) return ControlValue(exposure_);
    if (id == ControlId::kAutoExposure) return ControlValue(auto_exposure_);
    return FrameSource::GetControl(id);
  }
  bool auto_exposure_ = true;
  double exposure_ = 1000.0;
  bool fail_next_ = false;

 protected:
  Status DoOpen() override { return Status::Ok(); }
  ConfigStatus DoConfigure(StreamConfig* config, std::string* message) override {
    if (config->width > 1000) {
      config->width = 1000;
      *message = "width clamped to 1000";
      return ConfigStatus::kAdjusted;
    }
    return ConfigStatus::kValid;
  }
  Status DoStart() override { return Status::Ok(); }
  Status DoNext(Frame* frame, std::chrono::milliseconds) override {
    if (fail_next_) return Status(StatusCode::kDeviceLost, "test camera unplugged");
    frame->sequence = seq_++;
    frame->image = cv::Mat(2, 2, CV_8UC1, cv::Scalar(7));
    return Status::Ok();
  }
  Status DoStop() override { return Status::Ok(); }
  void DoClose() override {}
  Status DoSetControl(ControlId id, const ControlValue& value) override {
    if (id == ControlId::kExposureUs) exposure_ = std::get<double>(value);
    else if (id == ControlId::kAutoExposure) auto_exposure_ = std::get<bool>(value);
    else return FrameSource::DoSetControl(id, value);
    // Auto exposure would move the value; a locked source must not.
    return Status::Ok();
  }

 private:
  uint64_t seq_ = 0;
};

TEST(FrameSourceTest, LifecycleOrderIsEnforced) {
  CountingSource source;
  Frame frame;
  EXPECT_EQ(source.Start().code(), StatusCode::kFailedPrecondition);
  EXPECT_EQ(source.Next(&frame, std::chrono::milliseconds(1)).code(), StatusCode::kFailedPrecondition);
  ASSERT_TRUE(source.Open().ok());
  EXPECT_EQ(source.Open().code(), StatusCode::kFailedPrecondition);
  EXPECT_EQ(source.Start().code(), StatusCode::kFailedPrecondition);  // not configured
  StreamConfig config;
  config.width = 640;
  EXPECT_EQ(source.Configure(&config), ConfigStatus::kValid);
  ASSERT_TRUE(source.Start().ok());
  EXPECT_EQ(source.state(), SourceState::kStreaming);
  ASSERT_TRUE(source.Next(&frame, std::chrono::milliseconds(1)).ok());
  EXPECT_EQ(frame.sequence, 0u);
  ASSERT_TRUE(source.Stop().ok());
  EXPECT_EQ(source.state(), SourceState::kConfigured);
  source.Close();
  EXPECT_EQ(source.state(), SourceState::kClosed);
}

TEST(FrameSourceTest, ConfigureReportsAdjustment) {
  CountingSource source;
  ASSERT_TRUE(source.Open().ok());
  StreamConfig config;
  config.width = 4000;
  std::string message;
  EXPECT_EQ(source.Configure(&config, &message), ConfigStatus::kAdjusted);
  EXPECT_EQ(config.width, 1000);
  EXPECT_EQ(source.config().width, 1000);
  EXPECT_NE(message.find("clamped"), std::string::npos);
  config.buffer_count = 0;
  EXPECT_EQ(source.Configure(&config, &message), ConfigStatus::kInvalid);
  EXPECT_NE(message.find("buffer_count"), std::string::npos);
}

TEST(FrameSourceTest, DeviceLossMovesToErrorState) {
  CountingSource source;
  ASSERT_TRUE(source.Open().ok());
  StreamConfig config;
  ASSERT_NE(source.Configure(&config), ConfigStatus::kInvalid);
  ASSERT_TRUE(source.Start().ok());
  source.fail_next_ = true;
  Frame frame;
  EXPECT_EQ(source.Next(&frame, std::chrono::milliseconds(1)).code(), StatusCode::kDeviceLost);
  EXPECT_EQ(source.state(), SourceState::kError);
  // Sticky: the next call reports the same loss without touching the device.
  source.fail_next_ = false;
  Status again = source.Next(&frame, std::chrono::milliseconds(1));
  EXPECT_EQ(again.code(), StatusCode::kDeviceLost);
  EXPECT_NE(again.message().find("unplugged"), std::string::npos);
  source.Close();
  EXPECT_EQ(source.state(), SourceState::kClosed);
}

TEST(FrameSourceTest, LockedControlsTurnAutoOffAndRefuseChanges) {
  CountingSource source;
  ASSERT_TRUE(source.Open().ok());
  ASSERT_TRUE(source.LockControls({ControlId::kExposureUs}).ok());
  EXPECT_FALSE(source.auto_exposure_);
  ASSERT_EQ(source.locked_controls().count(ControlId::kExposureUs), 1u);
  EXPECT_DOUBLE_EQ(std::get<double>(source.locked_controls().at(ControlId::kExposureUs)), 1000.0);
  Status status = source.SetControl(ControlId::kExposureUs, 2000.0);
  EXPECT_EQ(status.code(), StatusCode::kBusy);
  EXPECT_NE(status.message().find("locked"), std::string::npos);
  EXPECT_DOUBLE_EQ(source.exposure_, 1000.0);
  EXPECT_EQ(source.SetControl(ControlId::kAutoExposure, true).code(), StatusCode::kBusy);
}

}  // namespace
}  // namespace viewsphere
