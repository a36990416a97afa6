// bench_live_pose: the live localizer (recon/sfm/live_localizer.h) on one core.
//   (1) live pose rate: median / p90 time per preview frame at 640 px
//       (SIFT extraction shown separately) for several configurations
//       (matcher, SIFT resolution, keypoints), on the synthetic world and on
//       snowmiku_plush frames;
//   (2) the registration prediction against the truth: for each candidate
//       shot, LivePose::would_register at 640 px, and whether the engine
//       actually registers the full-resolution shot (AddImage + Match with
//       every registered shot + RegisterNext, then Remove so the model stays
//       as it was). Precision and recall, and a sweep of the inlier threshold.
//
//   bench_live_pose [--dataset synthetic|snowmiku|both] [--model-shots N]
//                   [--candidates N] [--workdir DIR] [--verbose]
#include <time.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <string>
#include <vector>

#include "bench/bench_stats.h"
#include "capture/memory.h"
#include "fixtures/renderer.h"
#include "fixtures/synthetic_world.h"
#include "recon/sfm/incremental_sfm.h"
#include "recon/sfm/live_localizer.h"
#include "recon/sfm/eval.h"

namespace fs = std::filesystem;
using namespace viewsphere;

namespace {

using bench::LoadAverage;
using bench::Percentile;

constexpr double kDeg = M_PI / 180.0;

double ThreadCpuSeconds() {
  timespec t;
  ::clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}

// One candidate shot: the preview frame (any size, localized at 640 px) and
// the full-resolution shot file the engine tries to register.
struct Candidate {
  std::string label;
  cv::Mat frame;
  std::string shot_path;
  std::optional<Rigid3d> true_pose;  // cam_from_world in the truth's frame (synthetic only)
};

// A model built by the engine: every shot matched with the previous 3 and
// every registered shot.
Status BuildModel(IncrementalSfm* sfm, const std::vector<std::string>& paths, bool verbose) {
  VS_RETURN_IF_ERROR(sfm->Begin());
  std::vector<std::string> names;
  for (const std::string& path : paths) {
    StatusOr<ImageAddResult> add = sfm->AddImage(path);
    if (!add.ok()) return add.status();
    std::vector<std::string> partners(names.end() - std::min<size_t>(3, names.size()), names.end());
    for (const std::string& r : sfm->RegisteredImages())
      if (std::find(partners.begin(), partners.end(), r) == partners.end()) partners.push_back(r);
    VS_RETURN_IF_ERROR(sfm->Match(add->name, partners));
    names.push_back(add->name);
    StatusOr<RegisterResult> result = sfm->RegisterNext(add->name);
    if (!result.ok()) return result.status();
    if (result->outcome == RegisterOutcome::kRegistered || result->outcome == RegisterOutcome::kInitialized) {
      VS_RETURN_IF_ERROR(sfm->Triangulate());
      VS_RETURN_IF_ERROR(sfm->Adjust(AdjustScope::kLocal));
      if (sfm->GlobalAdjustDue()) VS_RETURN_IF_ERROR(sfm->Adjust(AdjustScope::kGlobal));
    }
    if (verbose) std::printf("    model: %s %s\n", add->name.c_str(), RegisterOutcomeName(result->outcome));
  }
  VS_RETURN_IF_ERROR(sfm->Adjust(AdjustScope::kGlobal));
  std::fprintf(stderr, "  model: %d of %zu shots registered, %zu points\n", sfm->NumRegistered(), paths.size(),
               sfm->model().points3D.size());
  return Status::Ok();
}

// The truth: does the engine register the full-resolution shot? The model is
// left as it was (the shot is removed again).
// Tries the shot against the model and takes it out again; `pose` gets its
// pose when it registered.
StatusOr<RegisterResult> TryRegister(IncrementalSfm* sfm, const std::string& path, std::optional<Rigid3d>* pose) {
  StatusOr<ImageAddResult> add = sfm->AddImage(path);
  if (!add.ok()) return add.status();
  Status match = sfm->Match(add->name, sfm->RegisteredImages());
  StatusOr<RegisterResult> result = match.ok() ? sfm->RegisterNext(add->name) : StatusOr<RegisterResult>(match);
  pose->reset();
  if (const ModelImage* image = sfm->model().FindImageByName(add->name)) *pose = image->cam_from_world;
  Status removed = sfm->Remove(add->name);
  if (!result.ok()) return result;
  if (!removed.ok()) return removed;
  return result;
}

// A live configuration compared in the benchmark.
struct Config {
  std::string name;
  LiveLocalizerOptions options;
};

std::vector<Config> Configs() {
  std::vector<Config> configs;
  auto add = [&](const std::string& name, LiveMatcher matcher, int sift_size, int features) {
    LiveLocalizerOptions options;
    options.matcher = matcher;
    options.sift.max_image_size = sift_size;
    options.sift.max_num_features = features;
    configs.push_back({name, options});
  };
  add("default (auto, SIFT 640/2)", LiveMatcher::kAuto, 320, 1000);
  add("brute force, SIFT 640/2", LiveMatcher::kBruteForce, 320, 1000);
  add("flann, SIFT 640/2", LiveMatcher::kFlann, 320, 1000);
  add("auto, SIFT 640/2, 2000 kp", LiveMatcher::kAuto, 320, 2000);
  add("auto, SIFT at 480", LiveMatcher::kAuto, 480, 1000);
  add("auto, SIFT at 640 (2x octave)", LiveMatcher::kAuto, 0, 1000);
  return configs;
}

struct Outcome {
  std::string label;
  bool truth = false;              // the engine registered the full-resolution shot
  std::vector<LivePose> pose;      // per configuration
  std::vector<double> cpu_s;       // thread CPU time of Localize, per configuration
  std::vector<double> sift_cpu_s;  // of its SIFT extraction alone, per configuration
};

struct Counts {
  int tp = 0, fp = 0, fn = 0, tn = 0;
  double precision() const { return tp + fp > 0 ? static_cast<double>(tp) / (tp + fp) : 1.0; }
  double recall() const { return tp + fn > 0 ? static_cast<double>(tp) / (tp + fn) : 1.0; }
};

template <typename Predict>
Counts Count(const std::vector<Outcome>& outcomes, Predict predict) {
  Counts c;
  for (const Outcome& o : outcomes) {
    const bool p = predict(o);
    c.tp += p && o.truth;
    c.fp += p && !o.truth;
    c.fn += !p && o.truth;
    c.tn += !p && !o.truth;
  }
  return c;
}

void PrintResults(const std::string& label, const std::vector<Config>& configs, const std::vector<Outcome>& outcomes,
                  const std::vector<int>& points, int engine_min_inliers, bool verbose) {
  int positives = 0;
  for (const Outcome& o : outcomes) positives += o.truth ? 1 : 0;
  if (verbose) {
    std::printf("\n  %-26s %6s %6s %6s %6s %7s %6s  %s\n", "candidate (default config)", "kp", "match", "inl",
                "ratio", "predict", "truth", "live message");
    for (const Outcome& o : outcomes) {
      const LivePose& p = o.pose[0];
      std::printf("  %-26s %6d %6d %6d %6.2f %7s %6s  %s\n", o.label.c_str(), p.num_keypoints, p.num_matches,
                  p.num_inliers, p.inlier_ratio, p.would_register ? "yes" : "no", o.truth ? "reg" : "not",
                  p.message.c_str());
    }
  }
  std::printf("\n%s: %zu candidates (%d registered by the engine); one thread (cv::setNumThreads(1)), load %s\n",
              label.c_str(), outcomes.size(), positives, LoadAverage().c_str());
  std::printf("  %-30s %6s %7s %7s %8s %8s %8s %6s %5s %5s %5s %5s %6s %6s\n", "configuration", "points", "wall", "p90",
              "cpu", "cpu p90", "SIFT cpu", "Hz", "TP", "FP", "FN", "TN", "prec", "recall");
  for (size_t k = 0; k < configs.size(); ++k) {
    std::vector<double> wall, cpu, sift;
    for (const Outcome& o : outcomes) {
      wall.push_back(o.pose[k].seconds);
      cpu.push_back(o.cpu_s[k]);
      sift.push_back(o.sift_cpu_s[k]);
    }
    const Counts c = Count(outcomes, [k](const Outcome& o) { return o.pose[k].would_register; });
    const double cpu_median = Percentile(cpu, 0.5);
    std::printf("  %-30s %6d %4.0f ms %4.0f ms %5.0f ms %5.0f ms %5.0f ms %6.1f %5d %5d %5d %5d %6.3f %6.3f\n",
                configs[k].name.c_str(), points[k], 1000 * Percentile(wall, 0.5), 1000 * Percentile(wall, 0.9),
                1000 * cpu_median, 1000 * Percentile(cpu, 0.9), 1000 * Percentile(sift, 0.5),
                cpu_median > 0 ? 1.0 / cpu_median : 0.0, c.tp, c.fp, c.fn, c.tn, c.precision(), c.recall());
  }
  std::printf("  (Hz = 1 / median CPU time of one frame on one core; wall times include waiting for a core)\n");
  std::printf("\n  default configuration, prediction rule swept:\n");
  std::printf("  %-44s %4s %4s %4s %4s %10s %8s\n", "rule", "TP", "FP", "FN", "TN", "precision", "recall");
  auto row = [&](const std::string& rule, auto predict) {
    const Counts c = Count(outcomes, predict);
    std::printf("  %-44s %4d %4d %4d %4d %10.3f %8.3f\n", rule.c_str(), c.tp, c.fp, c.fn, c.tn, c.precision(),
                c.recall());
  };
  row("would_register (default)", [](const Outcome& o) { return o.pose[0].would_register; });
  row("localized", [](const Outcome& o) { return o.pose[0].localized; });
  for (int k : {12, 16, 20, 25, 30, 40, 60}) {
    const std::string rule =
        "localized, inliers >= " + std::to_string(k) + ", ratio >= 0.25" + (k == engine_min_inliers ? " *" : "");
    row(rule, [k](const Outcome& o) {
      return o.pose[0].localized && o.pose[0].num_inliers >= k && o.pose[0].inlier_ratio >= 0.25;
    });
  }
  std::printf("  (* the engine's min_inliers_to_register and min_inlier_ratio)\n");
}

// Whether the engine's registrations are right, not only made: each registered
// candidate's pose against the truth, after the similarity that aligns the
// model's own shots with theirs. Wrong: > 2 degrees or > 5 % of the distance
// to the object centre off.
struct PoseCheck {
  int registered = 0, by_pair_extension = 0, wrong = 0;
  double max_rotation_deg = 0.0, max_position_ratio = 0.0;
};

Status Evaluate(const std::string& label, IncrementalSfm* sfm, const std::vector<Candidate>& candidates, bool verbose,
                const std::map<std::string, Rigid3d>& model_truth = {}, const Eigen::Vector3d& object_center = {}) {
  std::optional<Similarity3d> to_truth;
  if (!model_truth.empty()) {
    StatusOr<PoseErrors> model_errors = ComparePoses(ModelPoses(sfm->model()), model_truth);
    if (!model_errors.ok()) return model_errors.status();
    to_truth = model_errors->alignment;
  }
  PoseCheck check;
  const std::vector<Config> configs = Configs();
  std::vector<std::unique_ptr<LiveLocalizer>> lives;
  std::vector<int> points;
  for (const Config& config : configs) {
    lives.push_back(std::make_unique<LiveLocalizer>(config.options));
    VS_RETURN_IF_ERROR(lives.back()->Update(*sfm));
    points.push_back(lives.back()->NumIndexedPoints());
    std::fprintf(stderr, "  index %-30s %d points, built in %.0f ms\n", config.name.c_str(), points.back(),
                 1000 * lives.back()->LastUpdateSeconds());
  }
  std::vector<Outcome> outcomes;
  for (const Candidate& c : candidates) {
    Outcome o;
    o.label = c.label;
    for (size_t k = 0; k < configs.size(); ++k) {
      double cpu0 = ThreadCpuSeconds();
      StatusOr<LivePose> pose = lives[k]->Localize(c.frame);
      o.cpu_s.push_back(ThreadCpuSeconds() - cpu0);
      if (!pose.ok()) return pose.status();
      o.pose.push_back(*pose);
      // SIFT alone on the frame as Localize sees it (downscaled to 640 px).
      const LiveLocalizerOptions& options = configs[k].options;
      cpu0 = ThreadCpuSeconds();
      cv::Mat image = c.frame;
      const int longest = std::max(image.cols, image.rows);
      if (longest > options.max_image_size) {
        const double s = static_cast<double>(options.max_image_size) / longest;
        cv::resize(c.frame, image, cv::Size(std::lround(c.frame.cols * s), std::lround(c.frame.rows * s)), 0, 0,
                   cv::INTER_AREA);
      }
      (void)ExtractSiftFeatures(image, options.sift);
      o.sift_cpu_s.push_back(ThreadCpuSeconds() - cpu0);
    }
    std::optional<Rigid3d> engine_pose;
    StatusOr<RegisterResult> truth = TryRegister(sfm, c.shot_path, &engine_pose);
    if (!truth.ok()) return truth.status();
    o.truth = truth->outcome == RegisterOutcome::kRegistered;
    if (o.truth && to_truth && c.true_pose && engine_pose) {
      const Eigen::Matrix3d rotation =
          engine_pose->rotation.toRotationMatrix() * to_truth->rotation.transpose();
      const double cos = 0.5 * ((rotation * c.true_pose->rotation.toRotationMatrix().transpose()).trace() - 1.0);
      const double rotation_deg = std::acos(std::clamp(cos, -1.0, 1.0)) / kDeg;
      const Eigen::Vector3d true_center = CameraCenter(*c.true_pose);
      const double position_ratio = (to_truth->Apply(CameraCenter(*engine_pose)) - true_center).norm() /
                                    (true_center - object_center).norm();
      ++check.registered;
      if (truth->message.find("two-view geometry") != std::string::npos) ++check.by_pair_extension;
      if (rotation_deg > 2.0 || position_ratio > 0.05) {
        ++check.wrong;
        std::fprintf(stderr, "  %-26s registered %.2f deg and %.1f %% of the distance off: %s\n", c.label.c_str(),
                     rotation_deg, 100.0 * position_ratio, truth->message.c_str());
      }
      check.max_rotation_deg = std::max(check.max_rotation_deg, rotation_deg);
      check.max_position_ratio = std::max(check.max_position_ratio, position_ratio);
    }
    std::fprintf(stderr, "  %-26s live %-3s (%3d inliers)  engine %s\n", c.label.c_str(),
                 o.pose[0].would_register ? "yes" : "no", o.pose[0].num_inliers, RegisterOutcomeName(truth->outcome));
    outcomes.push_back(std::move(o));
  }
  PrintResults(label, configs, outcomes, points, sfm->options().min_inliers_to_register, verbose);
  if (to_truth)
    std::printf("\n  engine registrations against the truth: %d registered (%d by pair extension), %d wrong (> 2 deg or "
                "> 5 %% of the distance); worst %.2f deg, %.1f %% of the distance\n",
                check.registered, check.by_pair_extension, check.wrong, check.max_rotation_deg,
                100.0 * check.max_position_ratio);
  std::fflush(stdout);
  return Status::Ok();
}

// Synthetic world: shots 1024x768 on an arc of azimuths 0..150 (30° steps,
// elevation 20°); candidates all around (up to 120° from any shot), higher,
// very close and far, looking away.
Status RunSynthetic(const std::string& workdir, bool verbose) {
  std::printf("\n=== synthetic world (textured object, seed 1) ===\n");
  SyntheticWorld world{SyntheticSceneOptions()};
  StatusOr<std::unique_ptr<Renderer>> renderer = Renderer::Create();
  if (!renderer.ok()) return renderer.status();
  const int width = 1024, height = 768;
  CameraIntrinsics intrinsics;
  intrinsics.model = "PINHOLE";
  intrinsics.width = width;
  intrinsics.height = height;
  intrinsics.params = {900.0, 900.0, 0.5 * width, 0.5 * height};
  intrinsics.source = "synthetic";
  const Eigen::AlignedBox3d bounds = world.ObjectBounds();
  const Eigen::Vector3d center = bounds.center();
  const double distance =
      std::max(bounds.sizes().z(), 0.6 * bounds.sizes().head<2>().norm()) * 900.0 / (0.6 * height);
  RenderOptions render_options;
  render_options.msaa_samples = 1;
  auto pose_at = [&](double az_deg, double el_deg, double factor) {
    const double az = az_deg * kDeg, el = el_deg * kDeg;
    const Eigen::Vector3d eye = center + factor * distance * Eigen::Vector3d(std::cos(el) * std::cos(az),
                                                                              std::cos(el) * std::sin(az), std::sin(el));
    return LookAt(eye, center, Eigen::Vector3d::UnitZ());
  };
  auto render = [&](const Rigid3d& pose, const std::string& stem, cv::Mat* image) -> StatusOr<std::string> {
    StatusOr<RenderResult> r = (*renderer)->Render(world, intrinsics, pose, render_options);
    if (!r.ok()) return r.status();
    const std::string path = workdir + "/synthetic/" + stem + ".png";
    if (!cv::imwrite(path, r->image)) return Status(StatusCode::kIoError, "cannot write " + path);
    if (image) *image = r->image;
    return path;
  };
  fs::create_directories(workdir + "/synthetic");
  std::vector<std::string> shots;
  std::map<std::string, Rigid3d> model_truth;  // by image name (the file name)
  for (int az = 0; az <= 150; az += 30) {
    const Rigid3d pose = pose_at(az, 20, 1.0);
    StatusOr<std::string> path = render(pose, "shot_az" + std::to_string(az), nullptr);
    if (!path.ok()) return path.status();
    shots.push_back(*path);
    model_truth[fs::path(*path).filename().string()] = pose;
  }
  IncrementalSfmOptions sfm_options;
  sfm_options.workspace_dir = workdir + "/synthetic/workspace";
  sfm_options.known_intrinsics = intrinsics;
  IncrementalSfm sfm(sfm_options);
  VS_RETURN_IF_ERROR(BuildModel(&sfm, shots, verbose));

  std::vector<Candidate> candidates;
  auto add = [&](const std::string& label, const Rigid3d& pose) -> Status {
    Candidate c;
    c.label = label;
    StatusOr<std::string> path = render(pose, "cand_" + std::to_string(candidates.size()), &c.frame);
    if (!path.ok()) return path.status();
    c.shot_path = *path;
    c.true_pose = pose;
    candidates.push_back(std::move(c));
    return Status::Ok();
  };
  for (int az = -120; az <= 270; az += 15)
    VS_RETURN_IF_ERROR(add("ring az " + std::to_string(az), pose_at(az, 20, 1.0)));
  for (int az : {0, 45, 90, 135, 200})
    VS_RETURN_IF_ERROR(add("high el 50 az " + std::to_string(az), pose_at(az, 50, 1.0)));
  for (int az : {45, 105})
    for (double f : {0.45, 0.6, 1.8, 2.5}) {
      char label[64];
      std::snprintf(label, sizeof(label), "az %d distance x%.2f", az, f);
      VS_RETURN_IF_ERROR(add(label, pose_at(az, 20, f)));
    }
  for (int az : {45, 105}) {
    const Eigen::Vector3d eye = CameraCenter(pose_at(az, 20, 1.0));
    const Eigen::Vector3d away = eye + (eye - center).cwiseProduct(Eigen::Vector3d(1, 1, 0));
    VS_RETURN_IF_ERROR(add("az " + std::to_string(az) + " looking away", LookAt(eye, away, Eigen::Vector3d::UnitZ())));
  }
  return Evaluate("synthetic", &sfm, candidates, verbose, model_truth, center);
}

// snowmiku_plush: a model from the first `model_shots` of the walk (quarter
// size 1008x756, the dataset's COLMAP camera), candidates the next
// `num_candidates` frames of the replay, and frames of other datasets
// (Middlebury temple and dino, Bundler kermit; resized to 1008x756) as negatives.
Status RunSnowmiku(const std::string& workdir, int model_shots, int num_candidates, bool verbose) {
  std::printf("\n=== snowmiku_plush (model: first %d shots) ===\n", model_shots);
  const std::string datasets = std::string(VIEWSPHERE_SOURCE_DIR) + "/../shared/datasets";
  const std::string dir = datasets + "/snowmiku_plush/images_quarter";
  std::vector<std::string> images;
  std::error_code ec;
  for (const fs::directory_entry& entry : fs::directory_iterator(dir, ec))
    if (entry.path().extension() == ".jpg") images.push_back(entry.path().string());
  if (ec || images.size() < static_cast<size_t>(model_shots + 1))
    return Status(StatusCode::kNotFound, "too few snowmiku images in " + dir + "; check the datasets folder");
  std::sort(images.begin(), images.end());  // names are capture times
  CameraIntrinsics intrinsics;
  intrinsics.model = "SIMPLE_RADIAL";
  intrinsics.width = 1008;
  intrinsics.height = 756;
  intrinsics.params = {3276.9157129770406 / 4.0, 504.0, 378.0, 0.032123};
  intrinsics.source = "calibration";
  IncrementalSfmOptions sfm_options;
  sfm_options.workspace_dir = workdir + "/snowmiku/workspace";
  sfm_options.known_intrinsics = intrinsics;
  IncrementalSfm sfm(sfm_options);
  VS_RETURN_IF_ERROR(BuildModel(&sfm, std::vector<std::string>(images.begin(), images.begin() + model_shots), verbose));

  std::vector<Candidate> candidates;
  for (int i = model_shots; i < std::min<int>(images.size(), model_shots + num_candidates); ++i) {
    Candidate c;
    c.label = "next +" + std::to_string(i - model_shots + 1) + " " + fs::path(images[i]).stem().string().substr(9);
    c.frame = cv::imread(images[i], cv::IMREAD_COLOR);
    c.shot_path = images[i];
    if (c.frame.empty()) return Status(StatusCode::kCorrupt, "cannot decode " + images[i]);
    candidates.push_back(std::move(c));
  }
  fs::create_directories(workdir + "/snowmiku/others");
  std::vector<std::string> others;
  for (int i : {1, 5, 9, 13}) {
    char name[64];
    std::snprintf(name, sizeof(name), "/middlebury_templeSparseRing/templeSR%04d.png", i);
    others.push_back(datasets + name);
    std::snprintf(name, sizeof(name), "/middlebury_dinoSparseRing/dinoSR%04d.png", i);
    others.push_back(datasets + name);
  }
  for (const fs::directory_entry& entry : fs::directory_iterator(datasets + "/bundler_kermit", ec))
    if (entry.path().extension() == ".jpg" || entry.path().extension() == ".JPG") others.push_back(entry.path().string());
  for (const std::string& path : others) {
    const cv::Mat image = cv::imread(path, cv::IMREAD_COLOR);
    if (image.empty() || std::abs(image.cols * 3 - image.rows * 4) > 4) continue;  // 4:3 frames only
    Candidate c;
    c.label = "other " + fs::path(path).filename().string();
    c.frame = image;
    cv::Mat shot;
    cv::resize(image, shot, cv::Size(1008, 756), 0, 0, cv::INTER_CUBIC);
    c.shot_path = workdir + "/snowmiku/others/" + fs::path(path).stem().string() + ".png";
    if (!cv::imwrite(c.shot_path, shot)) return Status(StatusCode::kIoError, "cannot write " + c.shot_path);
    candidates.push_back(std::move(c));
  }
  return Evaluate("snowmiku", &sfm, candidates, verbose);
}

}  // namespace

int main(int argc, char** argv) {
  viewsphere::RetainFreedMemory();  // as the viewsphere executable does
  CLI::App app{"Live pose localization: rate on one core and registration prediction vs the engine"};
  std::string dataset = "both";
  int model_shots = 25;
  int num_candidates = 40;
  std::string workdir;
  bool verbose = false;
  app.add_option("--dataset", dataset, "synthetic, snowmiku or both")->check(CLI::IsMember({"synthetic", "snowmiku", "both"}));
  app.add_option("--model-shots", model_shots, "snowmiku: shots in the model")->check(CLI::Range(3, 90));
  app.add_option("--candidates", num_candidates, "snowmiku: next frames of the replay tried")->check(CLI::Range(1, 90));
  app.add_option("--workdir", workdir, "scratch folder (default: a new temporary one, removed at the end)");
  app.add_flag("--verbose", verbose, "per-candidate table and engine progress");
  CLI11_PARSE(app, argc, argv);

  // The preview thread gets one core; the other runs SfM.
  cv::setNumThreads(1);
  bool temporary = false;
  if (workdir.empty()) {
    std::string pattern = (fs::temp_directory_path() / "bench_live_pose_XXXXXX").string();
    if (!::mkdtemp(pattern.data())) {
      std::fprintf(stderr, "cannot create a temporary folder; pass --workdir\n");
      return 1;
    }
    workdir = pattern;
    temporary = true;
  }
  Status status;
  if (dataset == "synthetic" || dataset == "both") status = RunSynthetic(workdir, verbose);
  if (status.ok() && (dataset == "snowmiku" || dataset == "both"))
    status = RunSnowmiku(workdir, model_shots, num_candidates, verbose);
  if (temporary) {
    std::error_code ec;
    fs::remove_all(workdir, ec);
  }
  if (!status.ok()) {
    std::fprintf(stderr, "bench_live_pose: %s\n", status.ToString().c_str());
    return 1;
  }
  return 0;
}
