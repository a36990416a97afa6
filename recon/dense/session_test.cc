// The dense step on whole sessions: `viewsphere dense` end to end, the real
// `colmap stereo_fusion` reading our workspace, the COLMAP CUDA path with a
// fake colmap, and bad inputs (clear messages, non-zero exit codes).
#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <open3d/geometry/PointCloud.h>
#include <opencv2/imgcodecs.hpp>

#include "fixtures/synthetic_session.h"
#include "recon/cloud/ply.h"
#include "recon/dense/reconstruction.h"

namespace viewsphere {
namespace {
namespace fs = std::filesystem;

std::string TempDir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("vs_dense_session_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir.string();
}

struct CommandResult {
  int exit_code = -1;
  std::string output;  // stdout and stderr
};

CommandResult RunCommand(const std::string& command) {
  CommandResult result;
  FILE* pipe = ::popen((command + " 2>&1").c_str(), "r");
  if (!pipe) return result;
  char buffer[4096];
  while (size_t n = std::fread(buffer, 1, sizeof(buffer), pipe)) result.output.append(buffer, n);
  const int status = ::pclose(pipe);
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return result;
}

// A rendered session with masks (10 views 320x240), made once per process.
const std::string& RenderedSession(SyntheticSessionTruth* truth_out = nullptr) {
  static std::string dir;
  static SyntheticSessionTruth truth;
  if (dir.empty()) {
    dir = TempDir("rendered") + "/session";
    const SyntheticWorld world{SyntheticSceneOptions()};
    auto renderer = Renderer::Create();
    EXPECT_TRUE(renderer.ok()) << renderer.status().ToString();
    SyntheticSessionOptions so;
    so.width = 320;
    so.height = 240;
    so.focal_px = 300.0;
    so.ring_views = 6;
    so.upper_views = 4;
    so.sparse_samples = 1500;
    so.write_masks = true;
    so.render.msaa_samples = 1;
    auto made = MakeSyntheticSession(dir, world, renderer->get(), so);
    EXPECT_TRUE(made.ok()) << made.status().ToString();
    if (made.ok()) truth = *made;
  }
  if (truth_out) *truth_out = truth;
  return dir;
}

// A session with two tiny images and a two-view model (no rendering).
std::string TinySession(const std::string& name, int num_images, bool write_images) {
  const std::string dir = TempDir(name);
  fs::create_directories(dir + "/images");
  SparseModel model;
  CameraIntrinsics k;
  k.model = "PINHOLE";
  k.width = 64;
  k.height = 48;
  k.params = {60, 60, 32, 24};
  model.cameras[1] = ModelCamera{1, k};
  for (int i = 0; i < num_images; ++i) {
    ModelImage image;
    image.image_id = i + 1;
    image.camera_id = 1;
    image.name = "img" + std::to_string(i) + ".png";
    image.cam_from_world = LookAt(Eigen::Vector3d(0.3 * i, 0.0, -2.0), Eigen::Vector3d::Zero(), -Eigen::Vector3d::UnitY());
    model.images[image.image_id] = image;
    if (write_images) cv::imwrite(dir + "/images/" + image.name, cv::Mat(48, 64, CV_8UC3, cv::Scalar(20, 90, 200)));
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
  const CommandResult run = RunCommand(std::string(VIEWSPHERE_EXE) + " dense " + session + " --threads 2");
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_NE(run.output.find("dense: view 10/10"), std::string::npos) << run.output;
  EXPECT_NE(run.output.find("fused.ply"), std::string::npos);
  auto ours = ReadCloudPly(session + "/dense/fused.ply");
  ASSERT_TRUE(ours.ok()) << ours.status().ToString();
  EXPECT_GT(ours->points_.size(), 5000u);

  // The real colmap reads our images/, sparse/ and stereo/ (it exits 0 with 0
  // points when it cannot use them, so count). min_num_pixels 3 = our rule of
  // three agreeing views (its default 5 gave 1753 points against our 9192).
  const std::string colmap_ply = session + "/dense/colmap_fused.ply";
  const CommandResult fusion = RunCommand("colmap stereo_fusion --workspace_path " + session +
                                          "/dense --workspace_format COLMAP --input_type geometric "
                                          "--StereoFusion.min_num_pixels 3 --output_path " +
                                          colmap_ply);
  ASSERT_EQ(fusion.exit_code, 0) << fusion.output;
  auto theirs = ReadCloudPly(colmap_ply);
  ASSERT_TRUE(theirs.ok()) << theirs.status().ToString() << "\n" << fusion.output;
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
  const std::string exe = VIEWSPHERE_EXE;
  const std::string empty = TempDir("empty");
  CommandResult r = RunCommand(exe + " dense " + empty);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("no model"), std::string::npos) << r.output;

  const std::string one = TinySession("one_image", 1, true);
  r = RunCommand(exe + " dense " + one);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("at least 2"), std::string::npos) << r.output;

  const std::string missing = TinySession("missing_image", 2, false);
  r = RunCommand(exe + " dense " + missing);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("img0.png"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(missing + "/dense/fused.ply"));

  r = RunCommand(exe + " dense " + one + " --max-image-size 10");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("max-image-size"), std::string::npos) << r.output;

  // Uniform images: no texture, nothing can be fused; an earlier fused.ply survives.
  const std::string flat = TinySession("flat", 2, true);
  fs::create_directories(flat + "/dense");
  std::ofstream(flat + "/dense/fused.ply") << "earlier";
  r = RunCommand(exe + " dense " + flat + " --backend cpu");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("no view has consistent depth"), std::string::npos) << r.output;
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

}  // namespace
}  // namespace viewsphere
