// Replays whose file order says little about where the shots were taken:
// templeSparseRing shuffled with a fixed seed and with every second file
// removed, through the capture loop with the replay settings (as `viewsphere
// replay` runs them), against the Middlebury ground truth and the ordered run.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <random>

#include "guidance/capture_loop.h"
#include "recon/sfm/eval.h"

namespace viewsphere {
namespace {
namespace fs = std::filesystem;

const std::string kDatasets = std::string(VIEWSPHERE_SOURCE_DIR) + "/../shared/datasets";
const std::string kTempleDir = kDatasets + "/middlebury_templeSparseRing";
const std::string kSnowmikuDir = kDatasets + "/snowmiku_plush";

struct ReplayResult {
  int registered = 0;
  PoseErrors errors;
  std::vector<std::string> registered_names;
};

std::string TempDir(const std::string& tag) {
  std::string pattern = ::testing::TempDir() + "/unordered_" + tag + "_XXXXXX";
  VS_CHECK(::mkdtemp(pattern.data()) != nullptr);
  return pattern;
}

// The files of `image_dir` through the loop as `viewsphere replay` does
// (hints not followed, retries after registrations and at the end), with
// the reference intrinsics fixed; poses compared with `reference`.
StatusOr<ReplayResult> Replay(const std::string& image_dir, const std::vector<std::string>& files,
                              const CameraIntrinsics& intrinsics, const std::map<std::string, Rigid3d>& reference,
                              const std::string& tag, bool relax_inliers = true) {
  const std::string dir = TempDir(tag);
  CaptureLoopOptions options;
  options.sfm.workspace_dir = dir + "/sfm";
  options.sfm.known_intrinsics = intrinsics;
  options.sfm.init_relax_inliers = relax_inliers;
  options.hints_followed = false;
  options.retry_failed_at_finish = true;
  options.retry_failed_after_registration = true;
  options.final_colmap_adjust = false;
  options.guidance.examination.reject_off_hint = false;
  CaptureLoop loop(options);
  VS_RETURN_IF_ERROR(loop.Begin());
  for (const std::string& file : files) {
    StatusOr<ShotOutcome> outcome = loop.ProcessShot(image_dir + "/" + file);
    if (!outcome.ok()) return outcome.status();
  }
  VS_RETURN_IF_ERROR(loop.Finish(dir + "/model"));
  std::map<std::string, Rigid3d> compared;
  for (const std::string& file : files)
    if (reference.count(file)) compared[file] = reference.at(file);
  StatusOr<PoseErrors> errors = ComparePoses(ModelPoses(loop.sfm().model()), compared);
  if (!errors.ok()) return errors.status();
  ReplayResult result{loop.NumRegistered(), *errors, loop.sfm().RegisteredImages()};
  std::printf("%s: %d/%zu registered, median rotation error %.3f deg (max %.3f)\n", tag.c_str(), result.registered,
              files.size(), errors->median_rotation_deg, errors->max_rotation_deg);
  fs::remove_all(dir);
  return result;
}

StatusOr<ReplayResult> ReplayTemple(const std::vector<std::string>& files, const std::string& tag,
                                    bool relax_inliers = true) {
  StatusOr<std::map<std::string, MiddleburyCamera>> truth = ReadMiddleburyCameras(kTempleDir + "/templeSR_par.txt");
  if (!truth.ok()) return truth.status();
  CameraIntrinsics intrinsics;
  intrinsics.model = "PINHOLE";
  intrinsics.width = 640;
  intrinsics.height = 480;
  const Eigen::Matrix3d& K = truth->begin()->second.K;
  intrinsics.params = {K(0, 0), K(1, 1), K(0, 2), K(1, 2)};
  intrinsics.source = "calibration";
  std::map<std::string, Rigid3d> reference;
  for (const auto& [name, camera] : *truth) reference[name] = camera.cam_from_world;
  return Replay(kTempleDir, files, intrinsics, reference, tag, relax_inliers);
}

std::vector<std::string> TempleFiles() {
  std::vector<std::string> files;
  for (int i = 1; i <= 16; ++i) {
    char name[32];
    std::snprintf(name, sizeof(name), "templeSR%04d.png", i);
    files.push_back(name);
  }
  return files;
}

TEST(UnorderedReplayTest, ShuffledTempleRegistersAllAsAccuratelyAsTheOrderedRun) {
  const std::vector<std::string> ordered = TempleFiles();
  std::vector<std::string> shuffled = ordered;
  std::mt19937 rng(11);
  std::shuffle(shuffled.begin(), shuffled.end(), rng);
  ASSERT_NE(shuffled, ordered);
  StatusOr<ReplayResult> in_order = ReplayTemple(ordered, "ordered");
  ASSERT_TRUE(in_order.ok()) << in_order.status().ToString();
  StatusOr<ReplayResult> out_of_order = ReplayTemple(shuffled, "shuffled");
  ASSERT_TRUE(out_of_order.ok()) << out_of_order.status().ToString();
  EXPECT_EQ(in_order->registered, 16);
  EXPECT_EQ(out_of_order->registered, 16);
  EXPECT_EQ(out_of_order->errors.num_compared, 16);
  // Close to the ordered run (0.18-0.26 deg on this ring, docs/sfm.md).
  EXPECT_LE(out_of_order->errors.median_rotation_deg, in_order->errors.median_rotation_deg + 0.1);
  EXPECT_LE(out_of_order->errors.max_rotation_deg, 1.0);
}

// The 8 odd-numbered views lie ~45° apart (0001 and 0011 from one spot); the
// only pair with >= 100 inliers and >= 8° is 0005-0013 (107 inliers, 21°).
// COLMAP's exhaustive pipeline on these 8 (same fixed K, 2026-12-16) keeps no
// model ("No good initial image pair found" after its relaxations). Halving
// the inlier threshold as COLMAP does started the engine from 0003-0005 (50
// inliers, 50 points) and registered 2 (init_relax_inliers, the default, see
// incremental_sfm.h); lowering the angle only, it must start from 0005-0013.
TEST(UnorderedReplayTest, TempleWithEverySecondFileRemovedStartsFromTheStrongPair) {
  std::vector<std::string> half;
  const std::vector<std::string> all = TempleFiles();
  for (size_t i = 0; i < all.size(); i += 2) half.push_back(all[i]);
  ASSERT_EQ(half.size(), 8u);
  StatusOr<ReplayResult> result = ReplayTemple(half, "half", /*relax_inliers=*/false);
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  const std::vector<std::string>& names = result->registered_names;
  EXPECT_NE(std::find(names.begin(), names.end(), "templeSR0005.png"), names.end());
  EXPECT_NE(std::find(names.begin(), names.end(), "templeSR0013.png"), names.end());
  EXPECT_GE(result->registered, 3);
  EXPECT_LE(result->errors.median_rotation_deg, 1.0);
}

// snowmiku_plush (97 frames of a handheld walk at 1 s cadence) with every
// second file removed: 49 frames, as when a user deletes the blurred ones.
TEST(UnorderedReplayTest, SnowmikuWithEverySecondFileRemovedRegistersAtLeastWhatColmapRegisters) {
  std::vector<std::string> all;
  std::error_code ec;
  for (const fs::directory_entry& entry : fs::directory_iterator(kSnowmikuDir + "/images_quarter", ec))
    if (entry.path().extension() == ".jpg") all.push_back(entry.path().filename().string());
  ASSERT_FALSE(ec) << ec.message();
  ASSERT_EQ(all.size(), 97u);
  std::sort(all.begin(), all.end());
  std::vector<std::string> half;
  for (size_t i = 0; i < all.size(); i += 2) half.push_back(all[i]);
  ASSERT_EQ(half.size(), 49u);
  StatusOr<std::map<std::string, Rigid3d>> reference = ReadSplatCameras(kSnowmikuDir + "/cameras_3dgs.json", ".jpg");
  ASSERT_TRUE(reference.ok()) << reference.status().ToString();
  // README: quarter-size images of the SIMPLE_RADIAL COLMAP camera.
  CameraIntrinsics intrinsics;
  intrinsics.model = "SIMPLE_RADIAL";
  intrinsics.width = 1008;
  intrinsics.height = 756;
  intrinsics.params = {3276.9157129770406 / 4.0, 504.0, 378.0, 0.032123};
  intrinsics.source = "calibration";
  StatusOr<ReplayResult> result = Replay(kSnowmikuDir + "/images_quarter", half, intrinsics, *reference, "snowmiku_half");
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  // COLMAP 3.8's exhaustive pipeline on the same 49 images with the same fixed
  // intrinsics registered 48 of 49 (one model, 0.85 px), measured 2026-12-16:
  //   colmap feature_extractor --image_list_path LIST --ImageReader.single_camera 1
  //     --ImageReader.camera_model SIMPLE_RADIAL --ImageReader.camera_params 819.229,504,378,0.032123
  //     --SiftExtraction.use_gpu 0; colmap exhaustive_matcher --SiftMatching.use_gpu 0;
  //   colmap mapper --Mapper.ba_refine_focal_length 0 --Mapper.ba_refine_principal_point 0
  //     --Mapper.ba_refine_extra_params 0
  // It took 17 min here (137 s + 842 s + 23 s at load ~10): too long to run in the test.
  constexpr int kColmapRegistered = 48;
  EXPECT_GE(result->registered, kColmapRegistered);
  EXPECT_LE(result->errors.median_rotation_deg, 1.0);
}

}  // namespace
}  // namespace viewsphere
