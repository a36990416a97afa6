// End to end: `viewsphere calibrate --camera folder:DIR` on rendered board views.
#include <cmath>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "capture/calibration_test_util.h"
#include "capture/intrinsics.h"
#include "tests/e2e_util.h"

namespace viewsphere {
namespace {

class CalibrateCliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    char pattern[] = "/tmp/vs_calibrate_cli_XXXXXX";
    ASSERT_NE(mkdtemp(pattern), nullptr);
    dir_ = pattern;
    std::filesystem::create_directory(dir_ + "/frames");
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  void WriteViews(int count, uint64_t seed) {
    const BoardSpec board = *ParseBoardSpec("chessboard:9x6:25");
    std::vector<cv::Mat> views = testing_util::RenderBoardViews(board, testing_util::BoardTestCamera(), count, seed);
    for (size_t i = 0; i < views.size(); ++i)
      ASSERT_TRUE(cv::imwrite(dir_ + "/frames/" + cv::format("board_%02d.png", static_cast<int>(i + 1)), views[i]));
  }

  // Runs viewsphere with `args` (a calibration of up to 10 views: generous
  // for slow machines); returns its exit code, output in out_/err_.
  int Run(const std::vector<std::string>& args) {
    const viewsphere_test::RunResult r = viewsphere_test::RunViewsphere(args, viewsphere_test::WithTimeout(90));
    out_ = r.out;
    err_ = r.err;
    return r.exit_code;
  }

  std::string dir_, out_, err_;
};

TEST_F(CalibrateCliTest, CalibratesFromAFolderAndWritesTheFile) {
  WriteViews(10, 17);
  const std::string output = dir_ + "/camera.json";
  ASSERT_EQ(Run({"calibrate", "--camera", "folder:" + dir_ + "/frames", "--board", "chessboard:9x6:25", "--output",
                 output, "--model", "PINHOLE"}),
            0)
      << out_ << err_;
  EXPECT_NE(out_.find("view 1: 54 corners"), std::string::npos) << out_;
  EXPECT_NE(out_.find("view 10: 54 corners"), std::string::npos) << out_;
  EXPECT_NE(out_.find("RMS reprojection error"), std::string::npos) << out_;
  EXPECT_NE(out_.find("principal point"), std::string::npos) << out_;
  StatusOr<Calibration> c = LoadCalibration(output);
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  const CameraIntrinsics truth = testing_util::BoardTestCamera();
  EXPECT_EQ(c->intrinsics.model, "PINHOLE");
  EXPECT_EQ(c->num_views, 10);
  EXPECT_EQ(c->camera_uri, "folder:" + dir_ + "/frames");
  EXPECT_EQ(c->board, "chessboard:9x6:25");
  EXPECT_LT(std::abs(c->intrinsics.fx() - truth.fx()) / truth.fx(), 0.005) << c->intrinsics.fx();
  EXPECT_LT(std::abs(c->intrinsics.fy() - truth.fy()) / truth.fy(), 0.005) << c->intrinsics.fy();
  EXPECT_NEAR(c->intrinsics.cx(), truth.cx(), 3.0);
  EXPECT_NEAR(c->intrinsics.cy(), truth.cy(), 3.0);
}

TEST_F(CalibrateCliTest, TooFewViewsFailsAndKeepsTheOldFile) {
  WriteViews(3, 4);
  const std::string output = dir_ + "/camera.json";
  std::ofstream(output) << "previous calibration";
  EXPECT_NE(Run({"calibrate", "--camera", "folder:" + dir_ + "/frames", "--board", "chessboard:9x6:25", "--output",
                 output}),
            0);
  EXPECT_NE(err_.find("found in only 3 of 3 images"), std::string::npos) << err_;
  EXPECT_EQ(viewsphere_test::ReadText(output), "previous calibration");
}

TEST_F(CalibrateCliTest, BadArgumentsAreRejectedBeforeOpeningTheCamera) {
  EXPECT_EQ(Run({"calibrate", "--camera", "folder:" + dir_ + "/frames", "--board", "chessboard:9x6", "--output",
                 dir_ + "/c.json"}),
            2);
  EXPECT_NE(err_.find("--board 'chessboard:9x6'"), std::string::npos) << err_;
  EXPECT_NE(Run({"calibrate", "--camera", "folder:" + dir_ + "/frames", "--board", "chessboard:9x6:25", "--output",
                 dir_ + "/missing/c.json"}),
            0);
  EXPECT_NE(err_.find("does not exist"), std::string::npos) << err_;
}

}  // namespace
}  // namespace viewsphere
