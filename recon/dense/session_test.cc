// The dense step on whole sessions: `viewsphere dense` end to end, the real
// `colmap stereo_fusion` reading our workspace, the COLMAP CUDA path with a
// fake colmap, and bad inputs (clear messages, non-zero exit codes).
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>

#include <gtest/gtest.h>
#include <open3d/geometry/PointCloud.h>
#include <opencv2/imgcodecs.hpp>

#include "fixtures/synthetic_session.h"
#include "recon/cloud/ply.h"
#include "recon/dense/reconstruction.h"
#include "tests/e2e_util.h"
#include "recon/sfm/colmap_database.h"

namespace viewsphere {
namespace {
namespace fs = std::filesystem;

std::string TempDir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("vs_dense_session_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir.string();
}

using viewsphere_test::FilesBelow;
using viewsphere_test::RunResult;
using viewsphere_test::WithTimeout;

// `viewsphere dense` and `colmap stereo_fusion` on the 10 small views (a
// minute at most here; generous for slow machines), stdout and stderr in `out`.
const viewsphere_test::RunOptions kDenseRun = WithTimeout(110).MergeOutput();
// The bad inputs fail before any work.
const viewsphere_test::RunOptions kRefusalRun = WithTimeout(60).MergeOutput();

// A rendered session with masks (10 views 320x240), made once per process.
const std::string& RenderedSession(SyntheticSessionTruth* truth_out = nullptr) {
  static std::string dir;
  static SyntheticSessionTruth truth;
  if (dir.empty()) {
    dir = TempDir("rendered") + "/session";
    SyntheticSessionOptions so = SmallSessionOptions(320, 240, 300.0, 6, 4, 1500);
    so.write_masks = true;
    auto made = MakeDefaultSyntheticSession(dir, so);
    EXPECT_TRUE(made.ok()) << made.status().ToString();
    if (made.ok()) truth = made->truth;
  }
  if (truth_out) *truth_out = truth;
  return dir;
}

// A session with two tiny images and a two-view model (no rendering); the
// camera model may be any of COLMAP's (pinhole part 60, 60, 32, 24, the rest
// zero), and the model names of the images may be replaced.
std::string TinySession(const std::string& name, int num_images, bool write_images,
                        const std::string& camera_model = "PINHOLE",
                        const std::map<int, std::string>& model_names = {}) {
  const std::string dir = TempDir(name);
  fs::create_directories(dir + "/images");
  SparseModel model;
  CameraIntrinsics k;
  k.model = camera_model;
  k.width = 64;
  k.height = 48;
  k.params = {60, 60, 32, 24};
  k.params.resize(ColmapCameraModelNumParams(ColmapCameraModelId(camera_model)), 0.0);
  model.cameras[1] = ModelCamera{1, k};
  for (int i = 0; i < num_images; ++i) {
    ModelImage image;
    image.image_id = i + 1;
    image.camera_id = 1;
    image.name = "img" + std::to_string(i) + ".png";
    image.cam_from_world = LookAt(Eigen::Vector3d(0.3 * i, 0.0, -2.0), Eigen::Vector3d::Zero(), -Eigen::Vector3d::UnitY());
    model.images[image.image_id] = image;
    if (write_images) cv::imwrite(dir + "/images/" + image.name, cv::Mat(48, 64, CV_8UC3, cv::Scalar(20, 90, 200)));
    if (auto it = model_names.find(i); it != model_names.end()) model.images[image.image_id].name = it->second;
  }
  EXPECT_TRUE(WriteSparseModel(model, dir + "/model", ModelFormat::kBinary).ok());
  ObjectVolume volume;
  volume.box_min = Eigen::Vector3d::Constant(-0.5);
  volume.box_max = Eigen::Vector3d::Constant(0.5);
  EXPECT_TRUE(WriteObjectVolume(dir + "/model/object.json", volume).ok());
  return dir;
}

TEST(DenseCommandTest, WritesFusedPlyAndColmapStereoFusionReadsTheWorkspace) {
  SyntheticSessionTruth truth;
  const std::string session = RenderedSession(&truth);
  const RunResult run = viewsphere_test::RunViewsphere({"dense", session, "--threads", "2"}, kDenseRun);
  ASSERT_EQ(run.exit_code, 0) << run.out;
  EXPECT_NE(run.out.find("dense: view 10/10"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("fused.ply"), std::string::npos);
  auto ours = ReadCloudPly(session + "/dense/fused.ply");
  ASSERT_TRUE(ours.ok()) << ours.status().ToString();
  EXPECT_GT(ours->points_.size(), 5000u);

  // The real colmap reads our images/, sparse/ and stereo/ (it exits 0 with 0
  // points when it cannot use them, so count). min_num_pixels 3 = our rule of
  // three agreeing views (its default 5 gave 1753 points against our 9192).
  const std::string colmap_ply = session + "/dense/colmap_fused.ply";
  const RunResult fusion = viewsphere_test::RunProcess(
      {"colmap", "stereo_fusion", "--workspace_path", session + "/dense", "--workspace_format", "COLMAP",
       "--input_type", "geometric", "--StereoFusion.min_num_pixels", "3", "--output_path", colmap_ply},
      kDenseRun);
  ASSERT_EQ(fusion.exit_code, 0) << fusion.out;
  auto theirs = ReadCloudPly(colmap_ply);
  ASSERT_TRUE(theirs.ok()) << theirs.status().ToString() << "\n" << fusion.out;
  std::printf("colmap stereo_fusion: %zu points from our maps (ours: %zu)\n", theirs->points_.size(), ours->points_.size());
  EXPECT_GT(theirs->points_.size(), ours->points_.size() / 4);
  // Its points lie on the object: within 1 % of the object size of the true surface.
  const SyntheticWorld world{SyntheticSceneOptions()};
  std::vector<Eigen::Vector3d> points, reference;
  points = theirs->points_;
  for (const SurfaceSample& s : world.SampleSurface(30000, 5, true))
    reference.push_back(truth.model_from_world.Apply(s.position));
  const double tau = 0.01 * truth.object_dimensions_mm.maxCoeff() / 1000.0 * truth.model_from_world.scale;
  EXPECT_GT(EvaluatePointCloud(points, reference, tau).accuracy, 0.9);
  fs::remove_all(fs::path(session).parent_path());
}

TEST(DenseCommandTest, BadInputsGiveClearMessagesAndNonZeroExit) {
  const std::string empty = TempDir("empty");
  RunResult r = viewsphere_test::RunViewsphere({"dense", empty}, kRefusalRun);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.out.find("no model"), std::string::npos) << r.out;

  const std::string one = TinySession("one_image", 1, true);
  r = viewsphere_test::RunViewsphere({"dense", one}, kRefusalRun);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.out.find("at least 2"), std::string::npos) << r.out;

  const std::string missing = TinySession("missing_image", 2, false);
  r = viewsphere_test::RunViewsphere({"dense", missing}, kRefusalRun);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.out.find("img0.png"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(missing + "/dense/fused.ply"));

  r = viewsphere_test::RunViewsphere({"dense", one, "--max-image-size", "10"}, kRefusalRun);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.out.find("max-image-size"), std::string::npos) << r.out;

  // Uniform images: no texture, nothing can be fused; an earlier fused.ply survives.
  const std::string flat = TinySession("flat", 2, true);
  fs::create_directories(flat + "/dense");
  std::ofstream(flat + "/dense/fused.ply") << "earlier";
  r = viewsphere_test::RunViewsphere({"dense", flat, "--backend", "cpu"}, kRefusalRun);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.out.find("no view has consistent depth"), std::string::npos) << r.out;
  std::ifstream earlier(flat + "/dense/fused.ply");
  std::string content;
  earlier >> content;
  EXPECT_EQ(content, "earlier");
  for (const std::string& d : {empty, one, missing, flat}) fs::remove_all(d);
}

// A fake colmap "with CUDA" that logs its calls and writes a 3-point PLY (or
// an empty one) for stereo_fusion.
std::string FakeCudaColmap(const std::string& dir, int fused_points) {
  const std::string path = dir + "/colmap";
  std::ofstream script(path);
  script << "#!/bin/bash\n"
         << "if [ \"$1\" = -h ]; then echo 'COLMAP 3.8 -- Structure-from-Motion'; "
            "echo '(Commit Unknown on Unknown with CUDA)'; exit 0; fi\n"
         << "echo \"$1\" >> " << dir << "/calls.txt\n"
         << "if [ \"$1\" = stereo_fusion ]; then\n"
         << "  while [ $# -gt 0 ]; do if [ \"$1\" = --output_path ]; then out=$2; fi; shift; done\n"
         << "  printf 'ply\\nformat binary_little_endian 1.0\\nelement vertex " << fused_points
         << "\\nproperty float x\\nproperty float y\\nproperty float z\\nend_header\\n' > \"$out\"\n"
         << "  head -c " << 12 * fused_points << " /dev/zero >> \"$out\"\n"
         << "fi\n";
  script.close();
  fs::permissions(path, fs::perms::owner_all);
  return path;
}

TEST(DenseColmapBackendTest, UsesColmapWhenItHasCuda) {
  const std::string session = TinySession("cuda", 2, true);
  DenseOptions options;
  options.colmap.binary = FakeCudaColmap(session, 3);
  EXPECT_TRUE(ColmapHasCuda(options.colmap));
  auto summary = RunDenseReconstruction(session, options);
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  EXPECT_EQ(summary->backend, "colmap-cuda");
  EXPECT_EQ(summary->num_points, 3u);
  std::ifstream calls(session + "/calls.txt");
  std::string a, b, c;
  calls >> a >> b >> c;
  EXPECT_EQ(a, "image_undistorter");
  EXPECT_EQ(b, "patch_match_stereo");
  EXPECT_EQ(c, "stereo_fusion");
  // The undistorter sees every image under one folder.
  EXPECT_TRUE(fs::exists(session + "/dense/input_images/img1.png"));

  // Zero fused points is a failure, not a success.
  options.colmap.binary = FakeCudaColmap(session, 0);
  auto empty = RunDenseReconstruction(session, options);
  EXPECT_EQ(empty.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(empty.status().message().find("0 points"), std::string::npos);
  fs::remove_all(session);
}

TEST(DenseColmapBackendTest, RealColmapWithoutCudaIsReportedForBackendColmap) {
  DenseOptions options;
  EXPECT_FALSE(ColmapHasCuda(options.colmap));  // colmap 3.8 here is built without CUDA
  const std::string session = TinySession("nocuda", 2, true);
  options.backend = DenseBackend::kColmap;
  auto summary = RunDenseReconstruction(session, options);
  EXPECT_EQ(summary.status().code(), StatusCode::kUnavailable);
  EXPECT_NE(summary.status().message().find("CUDA"), std::string::npos);
  fs::remove_all(session);
}

// Model image names that lead outside the session are refused before any
// backend writes dense/images/NAME or links dense/input_images/NAME.
TEST(DenseBadInputTest, ImageNamesOutsideTheSessionAreRefused) {
  const fs::path root = TempDir("escape");
  const fs::path victim = root / "victim.png";
  cv::imwrite(victim.string(), cv::Mat(48, 64, CV_8UC3, cv::Scalar(1, 2, 3)));
  const std::string root_name = root.filename().string();
  int k = 0;
  // SESSION = ROOT/sN; the ".." name resolves (through SESSION/images) to the
  // victim and, under SESSION/dense/input_images, to ROOT/ROOT/victim.png.
  for (const std::string& name : {victim.string(), "../../../" + root_name + "/victim.png"}) {
    const std::string made = TinySession("escape_s" + std::to_string(k), 2, true, "PINHOLE", {{1, name}});
    const std::string session = (root / ("s" + std::to_string(k++))).string();
    fs::rename(made, session);
    const std::string fake_colmap = FakeCudaColmap(session, 3);
    const std::set<std::string> before = FilesBelow(root);
    for (const bool cuda : {true, false}) {
      DenseOptions options;
      options.threads = 1;
      if (cuda) options.colmap.binary = fake_colmap;
      else options.backend = DenseBackend::kCpu;
      const Status s = RunDenseReconstruction(session, options).status();
      EXPECT_EQ(s.code(), StatusCode::kCorrupt) << s.ToString();
      EXPECT_NE(s.message().find(session + "/model/images.bin"), std::string::npos) << s.message();
      EXPECT_NE(s.message().find("image 2 '" + name + "'"), std::string::npos) << s.message();
      EXPECT_FALSE(fs::exists(root / root_name)) << "dense wrote outside the session";
      EXPECT_EQ(FilesBelow(root), before) << s.message();
    }
    const RunResult run = viewsphere_test::RunViewsphere({"dense", session, "--backend", "cpu"}, kRefusalRun);
    EXPECT_EQ(run.exit_code, 4) << run.out;  // kCorrupt
    EXPECT_NE(run.out.find("image 2 '" + name + "'"), std::string::npos) << run.out;
    EXPECT_TRUE(fs::is_regular_file(victim));
  }
  fs::remove_all(root);
}

// Camera models the CPU backend cannot undistort are refused up front (never
// a failed check); COLMAP's CUDA backend takes any model.
TEST(DenseBadInputTest, UnsupportedCameraModelsAreRefusedNotAborted) {
  for (const std::string model : {"FULL_OPENCV", "FOV", "THIN_PRISM_FISHEYE", "OPENCV_FISHEYE"}) {
    const std::string session = TinySession("camera_" + model, 2, true, model);
    const RunResult run = viewsphere_test::RunViewsphere({"dense", session, "--backend", "cpu"}, kRefusalRun);
    EXPECT_EQ(run.exit_code, 1) << run.out;  // kUnsupported; -1 is a crash
    EXPECT_NE(run.out.find(session + "/model/cameras.bin: camera 1 uses model " + model), std::string::npos)
        << run.out;
    EXPECT_NE(run.out.find("dense (CPU backend) supports SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL and OPENCV"),
              std::string::npos)
        << run.out;
    EXPECT_NE(run.out.find("colmap image_undistorter"), std::string::npos) << run.out;
    EXPECT_FALSE(fs::exists(session + "/dense/fused.ply"));

    DenseOptions options;
    options.colmap.binary = FakeCudaColmap(session, 3);
    auto summary = RunDenseReconstruction(session, options);
    EXPECT_TRUE(summary.ok()) << model << ": " << summary.status().ToString();
    fs::remove_all(session);
  }
  // Parameters that fail the intrinsics' own check (focal <= 0) are named too.
  const std::string session = TinySession("camera_bad_focal", 2, true, "PINHOLE");
  SparseModel model = *ReadSparseModel(session + "/model");
  model.cameras.at(1).intrinsics.params[0] = -5.0;
  ASSERT_TRUE(WriteSparseModel(model, session + "/model", ModelFormat::kBinary).ok());
  const RunResult run = viewsphere_test::RunViewsphere({"dense", session, "--backend", "cpu"}, kRefusalRun);
  EXPECT_EQ(run.exit_code, 4) << run.out;  // kCorrupt
  EXPECT_NE(run.out.find("camera 1"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("focal length must be positive"), std::string::npos) << run.out;
  fs::remove_all(session);
}

}  // namespace
}  // namespace viewsphere
