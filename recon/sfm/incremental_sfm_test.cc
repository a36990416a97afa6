// The incremental SfM engine on real images: the 16 templeSparseRing shots fed
// in capture order through the step API with the ground-truth intrinsics
// (registration count, rotation error against the Middlebury ground truth,
// the model and database read by COLMAP itself), and the outcomes a live
// loop must handle: waiting for baseline, a blank shot, a shot of another
// scene, removal, and colmap failing or hanging.
#include "recon/sfm/incremental_sfm.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <set>
#include <sstream>

#include "recon/sfm/colmap_database.h"
#include "recon/sfm/eval.h"

namespace viewsphere {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

const std::string kDatasets = std::string(VIEWSPHERE_SOURCE_DIR) + "/../shared/datasets";
const std::string kTempleDir = kDatasets + "/middlebury_templeSparseRing";

std::string TempleImage(int index) {
  char name[32];
  std::snprintf(name, sizeof(name), "/templeSR%04d.png", index);
  return kTempleDir + name;
}

// The ground-truth K of templeSR_par.txt (the same for all 16 views).
CameraIntrinsics TempleIntrinsics() {
  CameraIntrinsics intrinsics;
  intrinsics.model = "PINHOLE";
  intrinsics.width = 640;
  intrinsics.height = 480;
  intrinsics.params = {1520.4, 1525.9, 302.32, 246.87};
  intrinsics.source = "calibration";
  return intrinsics;
}

std::string MakeTempDir(const std::string& tag) {
  std::string pattern = ::testing::TempDir() + "/sfm_" + tag + "_XXXXXX";
  VS_CHECK(::mkdtemp(pattern.data()) != nullptr);
  return pattern;
}

std::string ReadFileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

IncrementalSfmOptions TempleOptions(const std::string& workspace) {
  IncrementalSfmOptions options;
  options.workspace_dir = workspace;
  options.known_intrinsics = TempleIntrinsics();
  options.colmap.timeout = std::chrono::seconds(120);
  return options;
}

// One shot through the step API: match with the previous k shots and every
// registered shot, register, triangulate and adjust.
StatusOr<RegisterResult> FeedShot(IncrementalSfm* sfm, const std::string& name,
                                  const std::vector<std::string>& previous) {
  std::vector<std::string> partners = previous;
  for (const std::string& registered : sfm->RegisteredImages()) partners.push_back(registered);
  VS_RETURN_IF_ERROR(sfm->Match(name, partners));
  StatusOr<RegisterResult> result = sfm->RegisterNext(name);
  if (!result.ok()) return result;
  if (result->outcome == RegisterOutcome::kRegistered || result->outcome == RegisterOutcome::kInitialized) {
    VS_RETURN_IF_ERROR(sfm->Triangulate());
    VS_RETURN_IF_ERROR(sfm->Adjust(AdjustScope::kLocal));
    if (sfm->GlobalAdjustDue()) VS_RETURN_IF_ERROR(sfm->Adjust(AdjustScope::kGlobal));
  }
  return result;
}

class TempleSequenceTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    workspace_ = new std::string(MakeTempDir("temple"));
    sfm_ = new IncrementalSfm(TempleOptions(*workspace_ + "/work"));
    ASSERT_TRUE(sfm_->Begin().ok());
    std::vector<std::string> names;
    for (int i = 1; i <= 16; ++i) {
      StatusOr<ImageAddResult> added = sfm_->AddImage(TempleImage(i));
      ASSERT_TRUE(added.ok()) << added.status().ToString();
      const std::vector<std::string> previous(names.end() - std::min<size_t>(3, names.size()), names.end());
      StatusOr<RegisterResult> result = FeedShot(sfm_, added->name, previous);
      ASSERT_TRUE(result.ok()) << result.status().ToString();
      names.push_back(added->name);
    }
    // Shots that came before the model (or before their neighbours) get
    // another chance against the shots registered since, as a live loop would.
    for (size_t pass = 0; pass < 16; ++pass) {
      bool progress = false;
      for (const std::string& name : sfm_->UnregisteredImages()) {
        StatusOr<RegisterResult> result = FeedShot(sfm_, name, {});
        ASSERT_TRUE(result.ok()) << result.status().ToString();
        progress = progress || result->outcome == RegisterOutcome::kRegistered;
      }
      if (!progress) break;
    }
    ASSERT_TRUE(sfm_->Adjust(AdjustScope::kGlobal).ok());
  }
  static void TearDownTestSuite() {
    delete sfm_;
    sfm_ = nullptr;
    fs::remove_all(*workspace_);
    delete workspace_;
  }

  static std::string* workspace_;
  static IncrementalSfm* sfm_;
};

std::string* TempleSequenceTest::workspace_ = nullptr;
IncrementalSfm* TempleSequenceTest::sfm_ = nullptr;

// One pipeline run (ctest starts a process per test, so the checks share one test).
TEST_F(TempleSequenceTest, RegistersTheRingAccuratelyAndColmapReadsTheResult) {
  ASSERT_NE(sfm_, nullptr);
  // Measured (deterministic, 3 runs): 16/16 registered, 2990 points, rotation error median 0.184° and max 0.307°,
  // camera centres median 1.44 mm and max 3.19 mm after the similarity alignment. Bounds are ~1.5x those.
  EXPECT_EQ(sfm_->NumRegistered(), 16) << "unregistered: " << ::testing::PrintToString(sfm_->UnregisteredImages());
  EXPECT_TRUE(sfm_->model().Validate().ok()) << sfm_->model().Validate().ToString();
  EXPECT_GT(sfm_->model().points3D.size(), 2400u);

  StatusOr<std::map<std::string, MiddleburyCamera>> truth = ReadMiddleburyCameras(kTempleDir + "/templeSR_par.txt");
  ASSERT_TRUE(truth.ok()) << truth.status().ToString();
  std::map<std::string, Rigid3d> reference;
  for (const auto& [name, camera] : *truth) reference[name] = camera.cam_from_world;
  StatusOr<PoseErrors> errors = ComparePoses(ModelPoses(sfm_->model()), reference);
  ASSERT_TRUE(errors.ok()) << errors.status().ToString();
  EXPECT_EQ(errors->num_compared, sfm_->NumRegistered());
  double max_position = 0.0;
  for (const auto& [name, position] : errors->position) max_position = std::max(max_position, position);
  std::printf("temple ring: %d/16 registered, rotation median %.4f deg max %.4f deg, centre median %.5f m max %.5f m, "
              "%zu points\n",
              sfm_->NumRegistered(), errors->median_rotation_deg, errors->max_rotation_deg, errors->median_position,
              max_position, sfm_->model().points3D.size());
  EXPECT_LE(errors->median_rotation_deg, 0.28);
  EXPECT_LE(errors->max_rotation_deg, 0.46);
  // Camera centres (the cameras are ~0.55 m from the temple).
  EXPECT_LE(errors->median_position, 0.0022);
  EXPECT_LE(max_position, 0.0048);
  // The intrinsics stayed fixed.
  EXPECT_EQ(sfm_->model().cameras.at(1).intrinsics.params, TempleIntrinsics().params);
  // Every point is seen by at least two registered shots within the threshold.
  for (const auto& [id, point] : sfm_->model().points3D) {
    ASSERT_GE(point.track.size(), 2u);
    ASSERT_LE(point.error, sfm_->options().max_reprojection_error_px);
  }

  // The model, written, is what COLMAP reads.
  const std::string model_dir = *workspace_ + "/model";
  ASSERT_TRUE(sfm_->WriteModel(model_dir, ModelFormat::kBinary).ok());
  const std::string text_dir = *workspace_ + "/model_txt";
  fs::create_directories(text_dir);
  ColmapRunnerOptions runner_options;
  runner_options.timeout = std::chrono::seconds(120);
  ColmapRunner runner(runner_options);
  StatusOr<ColmapRunResult> converted =
      runner.Run({"model_converter", "--input_path", model_dir, "--output_path", text_dir, "--output_type", "TXT"});
  ASSERT_TRUE(converted.ok()) << converted.status().ToString();
  // Image names in COLMAP's own text output are the input file names.
  std::set<std::string> names;
  std::ifstream images(text_dir + "/images.txt");
  std::string line;
  while (std::getline(images, line)) {
    if (line.empty() || line[0] == '#') continue;
    // "IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME"; the points lines have 3k fields.
    std::istringstream fields(line);
    std::vector<std::string> tokens;
    for (std::string token; fields >> token;) tokens.push_back(token);
    if (tokens.size() == 10) names.insert(tokens[9]);
  }
  const std::vector<std::string> registered = sfm_->RegisteredImages();
  EXPECT_EQ(names, std::set<std::string>(registered.begin(), registered.end()));
  StatusOr<SparseModel> back = ReadSparseModel(text_dir);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->points3D.size(), sfm_->model().points3D.size());

  // COLMAP's point_triangulator reads our database (keypoints, verified
  // pairs) together with the model: ids, names and keypoint counts agree.
  const std::string triangulated = *workspace_ + "/triangulated";
  fs::create_directories(triangulated);
  StatusOr<ColmapRunResult> run =
      runner.Run({"point_triangulator", "--database_path", sfm_->DatabasePath(), "--image_path", kTempleDir,
                  "--input_path", model_dir, "--output_path", triangulated, "--Mapper.ba_refine_focal_length", "0",
                  "--Mapper.ba_refine_principal_point", "0", "--Mapper.ba_refine_extra_params", "0"});
  ASSERT_TRUE(run.ok()) << run.status().ToString();
  StatusOr<SparseModel> retriangulated = ReadSparseModel(triangulated);
  ASSERT_TRUE(retriangulated.ok()) << retriangulated.status().ToString();
  EXPECT_EQ(retriangulated->images.size(), sfm_->model().images.size());
  EXPECT_GT(retriangulated->points3D.size(), sfm_->model().points3D.size() / 2);

  StatusOr<ColmapDatabase> database = ColmapDatabase::Open(sfm_->DatabasePath());
  ASSERT_TRUE(database.ok()) << database.status().ToString();
  EXPECT_EQ(database->Images()->size(), 16u);
  for (const auto& [id, image] : sfm_->model().images)
    EXPECT_EQ(database->KeypointCounts()->at(id), static_cast<int>(image.points2D.size()));
}

// Placing shots from their two-view geometry when PnP cannot: with PnP made
// impossible (a correspondence minimum no shot reaches), templeSR0010, 0009
// and 0008 each join from their verified pair with a registered neighbour
// ~24 degrees away, only the baseline length taken from the model's points;
// the poses agree with the ground truth. Switched off, or with pairs limited
// to 1 degree of relative rotation, the same shots fail.
TEST(IncrementalSfmPairExtensionTest, PlacesShotsFromTheirPairWhenPnPCannot) {
  StatusOr<std::map<std::string, MiddleburyCamera>> truth = ReadMiddleburyCameras(kTempleDir + "/templeSR_par.txt");
  ASSERT_TRUE(truth.ok()) << truth.status().ToString();
  std::map<std::string, Rigid3d> reference;
  for (const auto& [name, camera] : *truth) reference[name] = camera.cam_from_world;
  enum class Mode { kOn, kOff, kNarrow };
  for (const Mode mode : {Mode::kOn, Mode::kOff, Mode::kNarrow}) {
    const bool extension = mode == Mode::kOn;
    SCOPED_TRACE(mode == Mode::kOn ? "pair extension on" : mode == Mode::kOff ? "off" : "at most 1 degree");
    const std::string dir = MakeTempDir("pair_extension");
    IncrementalSfmOptions options = TempleOptions(dir + "/work");
    options.min_correspondences = 1000000;
    if (mode == Mode::kOff) options.pair_extension_min_inliers = 0;
    if (mode == Mode::kNarrow) options.pair_extension_max_rotation_deg = 1.0;
    IncrementalSfm sfm(options);
    ASSERT_TRUE(sfm.Begin().ok());
    std::vector<std::string> names;
    for (int index : {1, 2, 10, 9, 8}) {
      StatusOr<ImageAddResult> added = sfm.AddImage(TempleImage(index));
      ASSERT_TRUE(added.ok()) << added.status().ToString();
      StatusOr<RegisterResult> result = FeedShot(&sfm, added->name, names);
      ASSERT_TRUE(result.ok()) << result.status().ToString();
      names.push_back(added->name);
      if (index == 2) {
        ASSERT_EQ(result->outcome, RegisterOutcome::kInitialized) << result->message;
      }
      if (index == 1 || index == 2) continue;
      if (extension) {
        EXPECT_EQ(result->outcome, RegisterOutcome::kRegistered) << result->message;
        EXPECT_THAT(result->message, HasSubstr("two-view geometry"));
        EXPECT_GE(result->num_inliers, options.pair_extension_min_points);
      } else {
        EXPECT_EQ(result->outcome, RegisterOutcome::kNotRegistered) << result->message;
      }
    }
    if (extension) {
      ASSERT_EQ(sfm.NumRegistered(), 5);
      ASSERT_TRUE(sfm.Adjust(AdjustScope::kGlobal).ok());
      StatusOr<PoseErrors> errors = ComparePoses(ModelPoses(sfm.model()), reference);
      ASSERT_TRUE(errors.ok()) << errors.status().ToString();
      EXPECT_EQ(errors->num_compared, 5);
      // A five-shot arc of ~72 degrees is weak geometry (the full ring reaches ~0.2 degrees).
      EXPECT_LE(errors->median_rotation_deg, 1.0);
      EXPECT_LE(errors->max_rotation_deg, 2.0);
      EXPECT_LE(errors->median_position, 0.01);
      std::printf("pair extension: median %.3f deg, max %.3f deg, median position %.4f m\n", errors->median_rotation_deg,
                  errors->max_rotation_deg, errors->median_position);
    } else {
      EXPECT_EQ(sfm.NumRegistered(), 2);
    }
    fs::remove_all(dir);
  }
}

// A small model (templeSR0001, 0002 and 0011) for the outcomes around it.
class TempleOutcomesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = MakeTempDir("outcomes");
    IncrementalSfmOptions options = TempleOptions(dir_ + "/work");
    options.colmap.timeout = std::chrono::seconds(8);
    options.colmap.kill_grace = std::chrono::milliseconds(500);
    sfm_ = std::make_unique<IncrementalSfm>(options);
    ASSERT_TRUE(sfm_->Begin().ok());
  }
  void TearDown() override {
    sfm_.reset();
    fs::remove_all(dir_);
  }
  // Adds the shot at `path` and matches it with every earlier shot.
  StatusOr<RegisterResult> Shoot(const std::string& path) {
    StatusOr<ImageAddResult> added = sfm_->AddImage(path);
    if (!added.ok()) return added.status();
    std::vector<std::string> earlier;
    for (const std::string& name : sfm_->RegisteredImages()) earlier.push_back(name);
    for (const std::string& name : sfm_->UnregisteredImages())
      if (name != added->name) earlier.push_back(name);
    return FeedShot(sfm_.get(), added->name, earlier);
  }
  // templeSR0001 alone, 0011 from the same spot, then 0002 ~23 degrees away.
  void BuildSmallModel() {
    StatusOr<RegisterResult> first = Shoot(TempleImage(1));
    ASSERT_TRUE(first.ok()) << first.status().ToString();
    EXPECT_EQ(first->outcome, RegisterOutcome::kWaitingForBaseline);
    EXPECT_THAT(first->message, HasSubstr("15°"));
    StatusOr<RegisterResult> same_spot = Shoot(TempleImage(11));
    ASSERT_TRUE(same_spot.ok()) << same_spot.status().ToString();
    EXPECT_EQ(same_spot->outcome, RegisterOutcome::kWaitingForBaseline);
    EXPECT_THAT(same_spot->message, HasSubstr("too close"));
    EXPECT_LT(same_spot->triangulation_angle_deg, 8.0);
    EXPECT_GT(same_spot->stats.best_inlier_matches, 500);
    StatusOr<RegisterResult> second = Shoot(TempleImage(2));
    ASSERT_TRUE(second.ok()) << second.status().ToString();
    ASSERT_EQ(second->outcome, RegisterOutcome::kInitialized) << second->message;
    EXPECT_GT(second->triangulation_angle_deg, 8.0);
    // The model started from 0002 and 0001 or 0011 (the same view); the other joins by PnP.
    EXPECT_THAT(second->partner_name, ::testing::AnyOf("templeSR0001.png", "templeSR0011.png"));
    const std::vector<std::string> waiting = sfm_->UnregisteredImages();
    ASSERT_EQ(waiting.size(), 1u);
    StatusOr<RegisterResult> retry = FeedShot(sfm_.get(), waiting.front(), {});
    ASSERT_TRUE(retry.ok()) << retry.status().ToString();
    ASSERT_EQ(retry->outcome, RegisterOutcome::kRegistered) << retry->message;
    ASSERT_EQ(sfm_->NumRegistered(), 3);
  }

  std::string dir_;
  std::unique_ptr<IncrementalSfm> sfm_;
};

// A copy of the first shot (a camera that did not move): every feature
// matches, no camera motion explains the matches, and the message says the
// shot was taken from the same spot, not that it overlaps too little.
TEST_F(TempleOutcomesTest, AShotFromTheSameSpotIsToldItHasNoBaseline) {
  StatusOr<RegisterResult> first = Shoot(TempleImage(1));
  ASSERT_TRUE(first.ok()) << first.status().ToString();
  const std::string copy = dir_ + "/copy_of_0001.png";
  fs::copy_file(TempleImage(1), copy);
  StatusOr<RegisterResult> again = Shoot(copy);
  ASSERT_TRUE(again.ok()) << again.status().ToString();
  EXPECT_EQ(again->outcome, RegisterOutcome::kWaitingForBaseline);
  ASSERT_EQ(again->stats.partners.size(), 1u);
  EXPECT_GT(again->stats.partners[0].num_matches, 500);
  EXPECT_THAT(again->message, HasSubstr("copy_of_0001.png and templeSR0001.png share"));
  EXPECT_THAT(again->message, HasSubstr("taken from the same spot; move sideways ~15°"));
}

TEST_F(TempleOutcomesTest, BlankShotIsNotRegisteredWithZeroKeypoints) {
  ASSERT_NO_FATAL_FAILURE(BuildSmallModel());
  const std::string blank = dir_ + "/blank.png";
  ASSERT_TRUE(cv::imwrite(blank, cv::Mat(480, 640, CV_8UC3, cv::Scalar(90, 90, 90))));
  const size_t points_before = sfm_->model().points3D.size();
  StatusOr<RegisterResult> result = Shoot(blank);
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  EXPECT_EQ(result->outcome, RegisterOutcome::kNotRegistered);
  EXPECT_EQ(result->stats.num_keypoints, 0);
  EXPECT_EQ(sfm_->StatsFor("blank.png").num_keypoints, 0);
  EXPECT_EQ(result->stats.best_inlier_matches, 0);
  EXPECT_THAT(result->message, HasSubstr("blank.png matches no shot of the model well (best 0 inlier matches"));
  EXPECT_EQ(sfm_->NumRegistered(), 3);
  EXPECT_EQ(sfm_->model().points3D.size(), points_before);
}

TEST_F(TempleOutcomesTest, ShotOfAnotherSceneIsNotRegisteredWithFewInliers) {
  ASSERT_NO_FATAL_FAILURE(BuildSmallModel());
  StatusOr<RegisterResult> result = Shoot(kDatasets + "/middlebury_dinoSparseRing/dinoSR0001.png");
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  EXPECT_EQ(result->outcome, RegisterOutcome::kNotRegistered);
  EXPECT_GT(result->stats.num_keypoints, 100);
  EXPECT_EQ(result->stats.partners.size(), 3u);
  EXPECT_LT(result->stats.best_inlier_matches, 30);
  EXPECT_LT(result->stats.correspondences_2d3d, 20);
  EXPECT_THAT(result->message, HasSubstr("closer to the earlier shots"));
  EXPECT_EQ(sfm_->NumRegistered(), 3);
}

TEST_F(TempleOutcomesTest, RemovedShotLeavesModelAndDatabase) {
  ASSERT_NO_FATAL_FAILURE(BuildSmallModel());
  ASSERT_TRUE(sfm_->Remove("templeSR0011.png").ok());
  EXPECT_EQ(sfm_->NumRegistered(), 2);
  EXPECT_EQ(sfm_->model().FindImageByName("templeSR0011.png"), nullptr);
  EXPECT_TRUE(sfm_->model().Validate().ok()) << sfm_->model().Validate().ToString();
  EXPECT_EQ(sfm_->StatsFor("templeSR0001.png").partners.size(), 1u);
  StatusOr<ColmapDatabase> database = ColmapDatabase::Open(sfm_->DatabasePath());
  ASSERT_TRUE(database.ok());
  const StatusOr<std::vector<ColmapImage>> images = database->Images();
  ASSERT_TRUE(images.ok());
  for (const ColmapImage& image : *images) EXPECT_NE(image.name, "templeSR0011.png");
  EXPECT_EQ(database->ImagePairs()->size(), 1u);
  EXPECT_EQ(sfm_->Remove("templeSR0011.png").code(), StatusCode::kNotFound);
  // Down to one shot: no model, waiting again.
  ASSERT_TRUE(sfm_->Remove("templeSR0002.png").ok());
  EXPECT_FALSE(sfm_->HasModel());
  EXPECT_TRUE(sfm_->model().points3D.empty());
}

// Without known intrinsics the camera comes from the shots' EXIF (LG V50,
// 35 mm equivalent) and global adjustment refines the focal length toward
// the reference COLMAP calibration (f = 819.23 px at 1008x756, README).
TEST(IncrementalSfmExifTest, UnknownIntrinsicsComeFromExifAndAreRefined) {
  const std::string dir = MakeTempDir("exif");
  IncrementalSfmOptions options;
  options.workspace_dir = dir + "/work";
  IncrementalSfm sfm(options);
  ASSERT_TRUE(sfm.Begin().ok());
  const std::string images = kDatasets + "/snowmiku_plush/images_quarter/";
  std::vector<std::string> names;
  for (const char* name : {"20240212_003919.jpg", "20240212_003920.jpg", "20240212_003921.jpg", "20240212_003922.jpg",
                           "20240212_003923.jpg", "20240212_003924.jpg"}) {
    StatusOr<ImageAddResult> added = sfm.AddImage(images + name);
    ASSERT_TRUE(added.ok()) << added.status().ToString();
    const std::vector<std::string> previous(names.end() - std::min<size_t>(3, names.size()), names.end());
    StatusOr<RegisterResult> result = FeedShot(&sfm, added->name, previous);
    ASSERT_TRUE(result.ok()) << result.status().ToString();
    names.push_back(added->name);
  }
  const CameraIntrinsics& camera = sfm.model().cameras.at(1).intrinsics;
  EXPECT_THAT(camera.source, HasSubstr("exif"));
  EXPECT_EQ(camera.width, 1008);
  const double exif_focal = camera.fx();
  EXPECT_GE(sfm.NumRegistered(), 5);
  ASSERT_TRUE(sfm.Adjust(AdjustScope::kGlobal).ok());
  const double refined_focal = sfm.model().cameras.at(1).intrinsics.fx();
  std::printf("focal from EXIF %.1f px, after global adjustment %.1f px, reference 819.2 px\n", exif_focal,
              refined_focal);
  EXPECT_LT(std::abs(refined_focal - 819.23), std::abs(exif_focal - 819.23))
      << "EXIF focal " << exif_focal << " px, refined " << refined_focal << " px";
  fs::remove_all(dir);
}

// Puts a fake `colmap` (a shell script) first on PATH for the test's lifetime.
class FakeColmapOnPath {
 public:
  FakeColmapOnPath(const std::string& dir, const std::string& body) {
    fs::create_directories(dir);
    const std::string path = dir + "/colmap";
    std::ofstream(path) << "#!/bin/sh\n" << body << "\n";
    ::chmod(path.c_str(), 0755);
    const char* old = std::getenv("PATH");
    old_path_ = old ? old : "";
    ::setenv("PATH", (dir + ":" + old_path_).c_str(), 1);
  }
  ~FakeColmapOnPath() { ::setenv("PATH", old_path_.c_str(), 1); }

 private:
  std::string old_path_;
};

TEST_F(TempleOutcomesTest, ColmapFailureOrTimeoutLeavesModelAndWorkspaceIntact) {
  ASSERT_NO_FATAL_FAILURE(BuildSmallModel());
  const char* env = std::getenv("VIEWSPHERE_COLMAP");
  ASSERT_TRUE(env == nullptr || *env == '\0') << "unset VIEWSPHERE_COLMAP to run this test";
  const std::string saved = dir_ + "/work/sparse";
  ASSERT_TRUE(sfm_->WriteModel(saved, ModelFormat::kBinary).ok());
  const std::string images_bin = ReadFileBytes(saved + "/images.bin");
  const std::string points_bin = ReadFileBytes(saved + "/points3D.bin");
  const SparseModel before = sfm_->model();
  auto expect_unchanged = [&] {
    ASSERT_EQ(sfm_->model().images.size(), before.images.size());
    for (const auto& [id, image] : before.images) {
      EXPECT_EQ(sfm_->model().images.at(id).cam_from_world.translation, image.cam_from_world.translation);
      EXPECT_EQ(sfm_->model().images.at(id).cam_from_world.rotation.coeffs(), image.cam_from_world.rotation.coeffs());
    }
    EXPECT_EQ(sfm_->model().points3D.size(), before.points3D.size());
    EXPECT_EQ(ReadFileBytes(saved + "/images.bin"), images_bin);
    EXPECT_EQ(ReadFileBytes(saved + "/points3D.bin"), points_bin);
  };
  {
    FakeColmapOnPath fake(dir_ + "/fail_bin", "echo 'fake colmap: simulated bundle_adjuster crash' >&2\nexit 1");
    const Status status = sfm_->Adjust(AdjustScope::kColmap);
    EXPECT_EQ(status.code(), StatusCode::kInternal);
    EXPECT_THAT(status.message(), HasSubstr("bundle_adjuster"));
    EXPECT_THAT(status.message(), HasSubstr("--input_path"));
    EXPECT_THAT(status.message(), HasSubstr("simulated bundle_adjuster crash"));
    EXPECT_THAT(status.message(), HasSubstr("model is unchanged"));
    expect_unchanged();
  }
  {
    FakeColmapOnPath fake(dir_ + "/hang_bin", "echo 'fake colmap: hanging'\nsleep 60");
    const Status status = sfm_->Adjust(AdjustScope::kColmap);
    EXPECT_EQ(status.code(), StatusCode::kTimeout);
    EXPECT_THAT(status.message(), HasSubstr("bundle_adjuster"));
    EXPECT_THAT(status.message(), HasSubstr("fake colmap: hanging"));
    expect_unchanged();
  }
  // The real colmap then adjusts the same model; the poses move only a little.
  ASSERT_TRUE(sfm_->Adjust(AdjustScope::kColmap).ok());
  for (const auto& [id, image] : before.images)
    EXPECT_LT(
        sfm_->model().images.at(id).cam_from_world.rotation.angularDistance(image.cam_from_world.rotation) * 180 / M_PI,
        0.5);
  EXPECT_TRUE(sfm_->model().Validate().ok());
}

TEST_F(TempleOutcomesTest, BadInputsGiveClearStatuses) {
  EXPECT_EQ(sfm_->AddImage(dir_ + "/missing.png").status().code(), StatusCode::kNotFound);
  const std::string garbage = dir_ + "/garbage.png";
  std::ofstream(garbage) << "not an image";
  EXPECT_EQ(sfm_->AddImage(garbage).status().code(), StatusCode::kCorrupt);
  ASSERT_TRUE(sfm_->AddImage(TempleImage(1)).ok());
  EXPECT_EQ(sfm_->AddImage(TempleImage(1)).status().code(), StatusCode::kInvalidArgument);
  const std::string small = dir_ + "/small.png";
  ASSERT_TRUE(cv::imwrite(small, cv::Mat(240, 320, CV_8UC3, cv::Scalar(1, 2, 3))));
  const StatusOr<ImageAddResult> wrong_size = sfm_->AddImage(small);
  EXPECT_EQ(wrong_size.status().code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(wrong_size.status().message(), HasSubstr("640x480"));
  EXPECT_EQ(sfm_->Match("templeSR0001.png", {"nope.png"}).code(), StatusCode::kNotFound);
  EXPECT_EQ(sfm_->RegisterNext("nope.png").status().code(), StatusCode::kNotFound);
  EXPECT_EQ(sfm_->WriteModel(dir_ + "/m", ModelFormat::kText).code(), StatusCode::kFailedPrecondition);
  IncrementalSfm second(TempleOptions(dir_ + "/work"));
  EXPECT_EQ(second.Begin().code(), StatusCode::kFailedPrecondition);  // database exists
}

}  // namespace
}  // namespace viewsphere
