// Shots with known cameras (recon/sfm/known_poses.h, IncrementalSfmOptions::
// known_poses): the COLMAP model reader's checks, each naming the file; a
// ring of synthetic renders placed at its true poses, which stay bit-identical
// through every adjustment (COLMAP's included) while the points land on the
// true surface; a shot without a pose joining them by PnP; the Middlebury
// dinoSparseRing (weakly textured) with its ground-truth cameras.
#include "recon/sfm/known_poses.h"

#include <gtest/gtest.h>
#include <gmock/gmock.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "fixtures/renderer.h"
#include "fixtures/synthetic_world.h"
#include "recon/sfm/eval.h"
#include "recon/sfm/incremental_sfm.h"

namespace viewsphere {
namespace {

namespace fs = std::filesystem;
using ::testing::AllOf;
using ::testing::HasSubstr;

constexpr double kDeg = M_PI / 180.0;
constexpr int kWidth = 640;
constexpr int kHeight = 480;
constexpr double kFocalPx = 560.0;
constexpr int kViews = 12;
const std::string kDinoDir = std::string(VIEWSPHERE_SOURCE_DIR) + "/../shared/datasets/middlebury_dinoSparseRing";

std::string MakeTempDir(const std::string& tag) {
  std::string pattern = ::testing::TempDir() + "/known_poses_" + tag + "_XXXXXX";
  VS_CHECK(::mkdtemp(pattern.data()) != nullptr);
  return pattern;
}

CameraIntrinsics RingIntrinsics() {
  CameraIntrinsics intrinsics;
  intrinsics.model = "PINHOLE";
  intrinsics.width = kWidth;
  intrinsics.height = kHeight;
  intrinsics.params = {kFocalPx, kFocalPx, 0.5 * kWidth, 0.5 * kHeight};
  intrinsics.source = "known-pose";
  return intrinsics;
}

bool SameBits(const Rigid3d& a, const Rigid3d& b) {
  return std::memcmp(a.rotation.coeffs().data(), b.rotation.coeffs().data(), 4 * sizeof(double)) == 0 &&
         std::memcmp(a.translation.data(), b.translation.data(), 3 * sizeof(double)) == 0;
}

// A model of `names` with the given poses, one PINHOLE camera of `intrinsics`.
SparseModel PosesModel(const std::map<std::string, Rigid3d>& poses, const CameraIntrinsics& intrinsics) {
  KnownPoses known;
  for (const auto& [name, pose] : poses) known.by_name[name] = KnownPose{pose, intrinsics};
  return KnownPosesModel(known);
}

// A ring of 12 renders of the textured synthetic object (30° steps at 20°
// elevation, 640x480, f = 560 px) with their true poses, rendered once.
class KnownPosesSfmTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(MakeTempDir("ring"));
    world_ = new SyntheticWorld(SyntheticSceneOptions());
    StatusOr<std::unique_ptr<Renderer>> renderer = Renderer::Create();
    ASSERT_TRUE(renderer.ok()) << renderer.status().ToString();
    const Eigen::AlignedBox3d bounds = world_->ObjectBounds();
    const Eigen::Vector3d center = bounds.center();
    const double distance =
        std::max(bounds.sizes().z(), 0.6 * bounds.sizes().head<2>().norm()) * kFocalPx / (0.6 * kHeight);
    truth_ = new std::map<std::string, Rigid3d>();
    for (int v = 0; v < kViews; ++v) {
      const double az = v * 30.0 * kDeg, el = 20.0 * kDeg;
      const Eigen::Vector3d eye =
          center + distance * Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
      const Rigid3d pose = LookAt(eye, center, Eigen::Vector3d::UnitZ());
      RenderOptions options;
      options.msaa_samples = 4;
      StatusOr<RenderResult> render = (*renderer)->Render(*world_, RingIntrinsics(), pose, options);
      ASSERT_TRUE(render.ok()) << render.status().ToString();
      char name[32];
      std::snprintf(name, sizeof(name), "view%02d.png", v);
      ASSERT_TRUE(cv::imwrite(*dir_ + "/" + name, render->image));
      (*truth_)[name] = pose;
    }
  }
  static void TearDownTestSuite() {
    std::error_code ec;
    fs::remove_all(*dir_, ec);
    delete dir_;
    delete world_;
    delete truth_;
  }

  // The ring replayed in order: each shot matched with the previous two,
  // registered, triangulated and locally adjusted; a global adjustment at the end.
  static std::unique_ptr<IncrementalSfm> RunRing(const std::map<std::string, KnownPose>& known,
                                                 const std::string& workspace) {
    IncrementalSfmOptions options;
    options.workspace_dir = workspace;
    options.known_poses = known;
    // The shot without a pose (if any) gets the ring's camera.
    options.known_intrinsics = RingIntrinsics();
    auto sfm = std::make_unique<IncrementalSfm>(options);
    EXPECT_TRUE(sfm->Begin().ok());
    std::vector<std::string> names;
    for (const auto& [name, pose] : *truth_) {
      StatusOr<ImageAddResult> added = sfm->AddImage(*dir_ + "/" + name);
      EXPECT_TRUE(added.ok()) << added.status().ToString();
      std::vector<std::string> partners;
      for (size_t k = names.size() >= 2 ? names.size() - 2 : 0; k < names.size(); ++k) partners.push_back(names[k]);
      // The last view closes the ring.
      if (names.size() + 1 == truth_->size()) partners.push_back(names.front());
      EXPECT_TRUE(sfm->Match(name, partners).ok());
      StatusOr<RegisterResult> result = sfm->RegisterNext(name);
      EXPECT_TRUE(result.ok()) << result.status().ToString();
      if (result.ok() && result->outcome == RegisterOutcome::kRegistered) {
        EXPECT_TRUE(sfm->Triangulate().ok());
        EXPECT_TRUE(sfm->Adjust(AdjustScope::kLocal).ok());
      }
      names.push_back(name);
    }
    EXPECT_TRUE(sfm->Adjust(AdjustScope::kGlobal).ok());
    return sfm;
  }

  static std::string* dir_;
  static SyntheticWorld* world_;
  static std::map<std::string, Rigid3d>* truth_;
};

std::string* KnownPosesSfmTest::dir_ = nullptr;
SyntheticWorld* KnownPosesSfmTest::world_ = nullptr;
std::map<std::string, Rigid3d>* KnownPosesSfmTest::truth_ = nullptr;

TEST_F(KnownPosesSfmTest, EveryShotKeepsItsGivenPoseBitForBitAndThePointsLieOnTheSurface) {
  // Written and read back as a COLMAP text model, as `replay --poses` gets it.
  const std::string model_dir = MakeTempDir("ring_model");
  ASSERT_TRUE(WriteSparseModel(PosesModel(*truth_, RingIntrinsics()), model_dir, ModelFormat::kText).ok());
  fs::remove(model_dir + "/points3D.txt");  // optional
  StatusOr<KnownPoses> known = ReadKnownPoses(model_dir);
  ASSERT_TRUE(known.ok()) << known.status().ToString();
  ASSERT_EQ(known->by_name.size(), truth_->size());
  for (const auto& [name, pose] : *truth_) {
    const Rigid3d& read = known->by_name.at(name).cam_from_world;
    EXPECT_LT((read.rotation.coeffs() - pose.rotation.coeffs()).cwiseAbs().maxCoeff(), 1e-15) << name;
    EXPECT_LT((read.translation - pose.translation).cwiseAbs().maxCoeff(), 1e-15) << name;
  }

  const std::string workspace = MakeTempDir("ring_sfm");
  std::unique_ptr<IncrementalSfm> sfm = RunRing(known->by_name, workspace);
  ASSERT_EQ(sfm->NumRegistered(), kViews) << ::testing::PrintToString(sfm->UnregisteredImages());
  ASSERT_TRUE(sfm->model().Validate().ok());
  // COLMAP's bundle adjuster (the loop's last step) keeps them too.
  ASSERT_TRUE(sfm->Adjust(AdjustScope::kColmap).ok());
  const SparseModel& model = sfm->model();
  for (const auto& [id, image] : model.images) {
    EXPECT_TRUE(SameBits(image.cam_from_world, known->by_name.at(image.name).cam_from_world)) << image.name;
    EXPECT_EQ(model.cameras.at(image.camera_id).intrinsics.params, RingIntrinsics().params) << image.name;
  }
  EXPECT_EQ(model.cameras.size(), 1u);
  EXPECT_TRUE(sfm->Intrinsics().fixed);

  // Each point against the surface along the ray of the first camera that sees it.
  std::vector<double> errors_mm;
  for (const auto& [id, point] : model.points3D) {
    double best = 1e9;
    for (const TrackElement& element : point.track) {
      const Eigen::Vector3d center = CameraCenter(model.images.at(element.image_id).cam_from_world);
      const Eigen::Vector3d ray = point.xyz - center;
      const std::optional<RayHit> hit = world_->Raycast(center, ray.normalized());
      if (hit) best = std::min(best, 1000.0 * std::abs(ray.norm() - hit->distance));
    }
    if (best < 1e9) errors_mm.push_back(best);
  }

  ASSERT_GT(errors_mm.size(), 1500u);
  std::sort(errors_mm.begin(), errors_mm.end());
  auto quantile = [&](double q) { return errors_mm[static_cast<size_t>(q * (errors_mm.size() - 1))]; };
  const Eigen::Vector3d object_center = world_->ObjectBounds().center();
  std::printf("known ring: %d/%d registered at their given poses, %zu points, depth error to the surface (nearest "
              "along an observing ray) median %.3f mm, 80th percentile %.3f mm, 95th %.3f mm (cameras %.0f mm from "
              "the object, 1 px = %.2f mm there)\n",
              sfm->NumRegistered(), kViews, model.points3D.size(), quantile(0.5), quantile(0.8), quantile(0.95),
              1000.0 * (CameraCenter(truth_->begin()->second) - object_center).norm(),
              1000.0 * (CameraCenter(truth_->begin()->second) - object_center).norm() / kFocalPx);
  // Measured: median 0.27 mm, 80th 1.7 mm, 95th 6.9 mm over 3987 points.
  EXPECT_LT(quantile(0.5), 0.5);
  EXPECT_LT(quantile(0.8), 2.5);
  EXPECT_LT(quantile(0.95), 10.0);
  std::error_code ec;
  fs::remove_all(model_dir, ec);
  fs::remove_all(workspace, ec);
}

TEST_F(KnownPosesSfmTest, AShotWithoutAPoseJoinsByPnpAgainstTheKnownOnes) {
  std::map<std::string, KnownPose> known;
  for (const auto& [name, pose] : *truth_) known[name] = KnownPose{pose, RingIntrinsics()};
  const std::string left_out = "view07.png";
  known.erase(left_out);
  const std::string workspace = MakeTempDir("ring_mixed");
  std::unique_ptr<IncrementalSfm> sfm = RunRing(known, workspace);
  ASSERT_EQ(sfm->NumRegistered(), kViews);
  for (const auto& [id, image] : sfm->model().images) {
    if (image.name == left_out) continue;
    EXPECT_TRUE(SameBits(image.cam_from_world, known.at(image.name).cam_from_world)) << image.name;
  }
  // Its pose comes out in the known poses' frame, no alignment needed.
  const Rigid3d estimated = sfm->model().FindImageByName(left_out)->cam_from_world;
  const Rigid3d& truth = truth_->at(left_out);
  const double rotation_deg = Eigen::AngleAxisd(estimated.rotation * truth.rotation.inverse()).angle() / kDeg;
  const double centre_mm = 1000.0 * (CameraCenter(estimated) - CameraCenter(truth)).norm();
  std::printf("%s by PnP among known poses: rotation error %.4f deg, centre error %.3f mm\n", left_out.c_str(),
              rotation_deg, centre_mm);
  EXPECT_LT(rotation_deg, 0.1);
  EXPECT_LT(centre_mm, 2.0);
  std::error_code ec;
  fs::remove_all(workspace, ec);
}

// Bad input: each error names the file (and what is wrong), nothing is read half.
class KnownPosesReadTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = MakeTempDir("read");
    images_ = dir_ + "/images";
    fs::create_directories(images_);
    const cv::Mat image(kHeight, kWidth, CV_8UC3, cv::Scalar(40, 80, 120));
    for (const char* name : {"a.png", "b.png"}) ASSERT_TRUE(cv::imwrite(images_ + "/" + name, image));
    poses_["a.png"] = LookAt(Eigen::Vector3d(1, 0, 0.3), Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ());
    poses_["b.png"] = LookAt(Eigen::Vector3d(0, 1, 0.3), Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ());
    poses_["c.png"] = LookAt(Eigen::Vector3d(-1, 0, 0.3), Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ());
    model_ = dir_ + "/model";
    ASSERT_TRUE(WriteSparseModel(PosesModel(poses_, RingIntrinsics()), model_, ModelFormat::kText).ok());
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  std::vector<std::string> Files() const { return {images_ + "/a.png", images_ + "/b.png"}; }
  // images.txt with its first image line's fields replaced by `line`.
  void ReplaceFirstImageLine(const std::string& line) {
    std::ifstream in(model_ + "/images.txt");
    std::string text, row;
    bool replaced = false;
    while (std::getline(in, row)) {
      if (!replaced && !row.empty() && row[0] != '#') {
        row = line;
        replaced = true;
      }
      text += row + "\n";
    }
    std::ofstream(model_ + "/images.txt") << text;
  }

  std::string dir_, images_, model_;
  std::map<std::string, Rigid3d> poses_;
};

TEST_F(KnownPosesReadTest, MatchesFilesByNameAndCountsTheModelsOtherImages) {
  StatusOr<KnownPoses> known = ReadKnownPoses(model_);
  ASSERT_TRUE(known.ok()) << known.status().ToString();
  StatusOr<KnownPosesMatch> match = MatchKnownPoses(*known, Files());
  ASSERT_TRUE(match.ok()) << match.status().ToString();
  EXPECT_EQ(match->matched, 2);
  EXPECT_EQ(match->unused_names, std::vector<std::string>{"c.png"});
  EXPECT_EQ(known->by_name.at("a.png").intrinsics.params, RingIntrinsics().params);
  // The binary format reads the same.
  const std::string binary = dir_ + "/binary";
  ASSERT_TRUE(WriteSparseModel(PosesModel(poses_, RingIntrinsics()), binary, ModelFormat::kBinary).ok());
  StatusOr<KnownPoses> from_binary = ReadKnownPoses(binary);
  ASSERT_TRUE(from_binary.ok()) << from_binary.status().ToString();
  for (const auto& [name, pose] : poses_)
    EXPECT_TRUE(SameBits(from_binary->by_name.at(name).cam_from_world, poses_.at(name))) << name;
}

TEST_F(KnownPosesReadTest, AMissingFolderOrFileIsNamed) {
  StatusOr<KnownPoses> none = ReadKnownPoses(dir_ + "/nowhere");
  EXPECT_EQ(none.status().code(), StatusCode::kNotFound);
  EXPECT_THAT(none.status().message(), HasSubstr(dir_ + "/nowhere"));
  fs::remove(model_ + "/images.txt");
  StatusOr<KnownPoses> no_images = ReadKnownPoses(model_);
  EXPECT_EQ(no_images.status().code(), StatusCode::kNotFound);
  EXPECT_THAT(no_images.status().message(), HasSubstr(model_ + "/images.txt"));
}

TEST_F(KnownPosesReadTest, AFileWithoutAPoseIsNamed) {
  poses_.erase("b.png");
  ASSERT_TRUE(WriteSparseModel(PosesModel(poses_, RingIntrinsics()), model_, ModelFormat::kText).ok());
  StatusOr<KnownPoses> known = ReadKnownPoses(model_);
  ASSERT_TRUE(known.ok());
  StatusOr<KnownPosesMatch> match = MatchKnownPoses(*known, Files());
  EXPECT_EQ(match.status().code(), StatusCode::kNotFound);
  EXPECT_THAT(match.status().message(), AllOf(HasSubstr(images_ + "/b.png"), HasSubstr("has no pose"), HasSubstr(model_)));
}

TEST_F(KnownPosesReadTest, AnotherImageSizeNamesBothSizes) {
  CameraIntrinsics half = RingIntrinsics();
  half.width = kWidth / 2;
  half.height = kHeight / 2;
  half.params = {280, 280, 160, 120};
  ASSERT_TRUE(WriteSparseModel(PosesModel(poses_, half), model_, ModelFormat::kText).ok());
  StatusOr<KnownPoses> known = ReadKnownPoses(model_);
  ASSERT_TRUE(known.ok());
  StatusOr<KnownPosesMatch> match = MatchKnownPoses(*known, Files());
  EXPECT_EQ(match.status().code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(match.status().message(), AllOf(HasSubstr(images_ + "/a.png"), HasSubstr("640x480"), HasSubstr("320x240")));
}

TEST_F(KnownPosesReadTest, AQuaternionThatIsNoRotationIsRefusedInTextAndBinary) {
  ReplaceFirstImageLine("1 0.9 0.1 0.1 0.1 0 0 1 1 a.png");
  StatusOr<KnownPoses> text = ReadKnownPoses(model_);
  EXPECT_EQ(text.status().code(), StatusCode::kCorrupt);
  EXPECT_THAT(text.status().message(), AllOf(HasSubstr(model_ + "/images.txt"), HasSubstr("a.png"), HasSubstr("norm")));
  // Rounded to 9 digits, as a hand-written file is: within the tolerance.
  const Eigen::Quaterniond q = poses_.at("a.png").rotation;
  char line[256];
  std::snprintf(line, sizeof(line), "1 %.9f %.9f %.9f %.9f 0 0 1 1 a.png", q.w(), q.x(), q.y(), q.z());
  ReplaceFirstImageLine(line);
  EXPECT_TRUE(ReadKnownPoses(model_).ok());

  SparseModel bad = PosesModel(poses_, RingIntrinsics());
  const std::string binary = dir_ + "/binary";
  ASSERT_TRUE(WriteSparseModel(bad, binary, ModelFormat::kBinary).ok());
  // Scale the first image's stored quaternion (w, x, y, z after its 4-byte id, past the 8-byte count) by 2.
  std::fstream file(binary + "/images.bin", std::ios::in | std::ios::out | std::ios::binary);
  double qvec[4];
  file.seekg(12);
  file.read(reinterpret_cast<char*>(qvec), sizeof(qvec));
  for (double& v : qvec) v *= 2.0;
  file.seekp(12);
  file.write(reinterpret_cast<const char*>(qvec), sizeof(qvec));
  file.close();
  StatusOr<KnownPoses> from_binary = ReadKnownPoses(binary);
  EXPECT_EQ(from_binary.status().code(), StatusCode::kCorrupt);
  EXPECT_THAT(from_binary.status().message(), AllOf(HasSubstr(binary + "/images.bin"), HasSubstr("norm 2")));
}

TEST_F(KnownPosesReadTest, AnUnsupportedCameraModelIsNamed) {
  std::ofstream(model_ + "/cameras.txt") << "1 SIMPLE_RADIAL_FISHEYE 640 480 560 320 240 0\n";
  StatusOr<KnownPoses> known = ReadKnownPoses(model_);
  EXPECT_EQ(known.status().code(), StatusCode::kUnsupported);
  EXPECT_THAT(known.status().message(),
              AllOf(HasSubstr(model_ + "/cameras.txt"), HasSubstr("camera 1"), HasSubstr("SIMPLE_RADIAL_FISHEYE")));
}

TEST(KnownPosesMiddleburyTest, TheDinoRingAsACOLMAPModelReadsBackExactly) {
  StatusOr<KnownPoses> dino = KnownPosesFromMiddlebury(kDinoDir + "/dinoSR_par.txt");
  ASSERT_TRUE(dino.ok()) << dino.status().ToString();
  ASSERT_EQ(dino->by_name.size(), 16u);
  const KnownPose& first = dino->by_name.at("dinoSR0001.png");
  EXPECT_EQ(first.intrinsics.model, "PINHOLE");
  EXPECT_EQ(first.intrinsics.width, 640);
  EXPECT_EQ(first.intrinsics.height, 480);
  EXPECT_EQ(first.intrinsics.params, (std::vector<double>{3310.4, 3325.5, 316.73, 200.55}));
  // x_cam = R X + t of the file's first line.
  const Eigen::Vector3d t(-0.010415508744, -0.0294278883669, 0.673097816109);
  EXPECT_LT((first.cam_from_world.translation - t).norm(), 1e-12);
  const Eigen::Vector3d row0 = first.cam_from_world.rotation.toRotationMatrix().row(0);
  EXPECT_LT((row0 - Eigen::Vector3d(-0.14396457836077139, 0.96965263281337499, 0.19760617153779569)).norm(), 1e-6);

  const std::string out = MakeTempDir("dino_model");
  const SparseModel model = KnownPosesModel(*dino);
  ASSERT_TRUE(WriteSparseModel(model, out, ModelFormat::kText).ok());
  StatusOr<KnownPoses> back = ReadKnownPoses(out);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  for (const auto& [name, pose] : dino->by_name) {
    const KnownPose& read = back->by_name.at(name);
    EXPECT_LT((read.cam_from_world.rotation.coeffs() - pose.cam_from_world.rotation.coeffs()).norm(), 1e-15) << name;
    EXPECT_LT((read.cam_from_world.translation - pose.cam_from_world.translation).norm(), 1e-15) << name;
    EXPECT_EQ(read.intrinsics.params, pose.intrinsics.params);
  }
  EXPECT_EQ(ReadMiddleburyCameras(kDinoDir + "/missing_par.txt").status().code(), StatusCode::kNotFound);
  std::error_code ec;
  fs::remove_all(out, ec);
}

// The real weakly textured dino with its ground-truth cameras: every view
// placed, sparse points inside the dataset's tight bounding box.
TEST(KnownPosesMiddleburyTest, TheDinoRingRegistersEveryViewAndGivesPointsOnTheObject) {
  StatusOr<KnownPoses> dino = KnownPosesFromMiddlebury(kDinoDir + "/dinoSR_par.txt");
  ASSERT_TRUE(dino.ok()) << dino.status().ToString();
  IncrementalSfmOptions options;
  options.workspace_dir = MakeTempDir("dino_sfm");
  options.known_poses = dino->by_name;
  IncrementalSfm sfm(options);
  ASSERT_TRUE(sfm.Begin().ok());
  std::vector<std::string> names;
  for (const auto& [name, pose] : dino->by_name) {
    ASSERT_TRUE(sfm.AddImage(kDinoDir + "/" + name).ok());
    std::vector<std::string> partners;
    for (size_t k = names.size() >= 2 ? names.size() - 2 : 0; k < names.size(); ++k) partners.push_back(names[k]);
    if (names.size() == 15) partners.push_back(names.front());
    ASSERT_TRUE(sfm.Match(name, partners).ok());
    StatusOr<RegisterResult> result = sfm.RegisterNext(name);
    ASSERT_TRUE(result.ok());
    EXPECT_EQ(result->outcome, RegisterOutcome::kRegistered);
    ASSERT_TRUE(sfm.Triangulate().ok());
    ASSERT_TRUE(sfm.Adjust(AdjustScope::kLocal).ok());
    names.push_back(name);
  }
  ASSERT_TRUE(sfm.Adjust(AdjustScope::kGlobal).ok());
  EXPECT_EQ(sfm.NumRegistered(), 16);
  // README_middlebury.txt's tight box, padded 5 mm.
  const Eigen::Vector3d lo(-0.061897 - 0.005, -0.018874 - 0.005, -0.057845 - 0.005);
  const Eigen::Vector3d hi(0.010897 + 0.005, 0.068227 + 0.005, 0.015495 + 0.005);
  int inside = 0;
  for (const auto& [id, point] : sfm.model().points3D)
    inside += (point.xyz.array() >= lo.array()).all() && (point.xyz.array() <= hi.array()).all() ? 1 : 0;
  const int total = static_cast<int>(sfm.model().points3D.size());
  std::printf("dino with known poses: %d/16 registered, %d points, %d (%.1f %%) inside the object's box\n",
              sfm.NumRegistered(), total, inside, total > 0 ? 100.0 * inside / total : 0.0);
  EXPECT_GT(total, 200);
  EXPECT_GT(inside, 0.9 * total);
  for (const auto& [id, image] : sfm.model().images)
    EXPECT_TRUE(SameBits(image.cam_from_world, dino->by_name.at(image.name).cam_from_world)) << image.name;
  std::error_code ec;
  fs::remove_all(options.workspace_dir, ec);
}

}  // namespace
}  // namespace viewsphere
