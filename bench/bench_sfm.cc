// bench_sfm: per-shot latency of the incremental SfM engine (shutter -> model
// updated) on templeSparseRing and the snowmiku replay, with registration
// counts and rotation errors against the reference poses, next to COLMAP's
// own exhaustive pipeline (feature_extractor + exhaustive_matcher + mapper)
// with the same intrinsics, and optionally the per-call cost of the pure
// COLMAP command-line path for a few shots (--cli-steps).
//
//   bench_sfm [--dataset temple|snowmiku|synthetic|both|lund_door|sceaux|kermit|five] [--limit N]
//             [--skip-baseline] [--cli-steps N] [--loop] [--naive-at N,N,...] [--orders]
//             [--workdir DIR] [--verbose]
//
// --orders (issue 11): each dataset in three orders (as recorded, every
// second file removed, shuffled with seed 11) through the capture loop's
// replay path, one table row each, next to COLMAP's exhaustive pipeline on
// the same images (COLMAP runs once per image set: its result does not
// depend on the order). "five" = temple, snowmiku, lund_door, sceaux, kermit.
//
// --loop runs the shots through the guided capture loop (guidance/capture_loop.h:
// capped pair selection, examinations, triage, hints; the replay settings)
// instead of the engine with the benchmark's own pair policy: its latency is
// shutter -> new hint. --naive-at times the naive baseline at those shot
// counts: COLMAP's exhaustive pipeline re-run on all shots so far. The
// synthetic dataset renders 60 views of the synthetic world at 1152x864
// (~1 MP) along a walk with exact ground truth.
#include <time.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "bench/bench_stats.h"
#include "capture/memory.h"
#include "fixtures/renderer.h"
#include "fixtures/synthetic_world.h"
#include "guidance/capture_loop.h"
#include "recon/sfm/colmap_model.h"
#include "recon/sfm/colmap_runner.h"
#include "recon/sfm/incremental_sfm.h"
#include "recon/sfm/eval.h"

namespace fs = std::filesystem;
using namespace viewsphere;

namespace {

using bench::LoadAverage;
using bench::Percentile;
using bench::Slope;

struct Dataset {
  std::string label;
  std::string image_dir;
  std::vector<std::string> images;  // capture order
  CameraIntrinsics intrinsics;
  std::map<std::string, Rigid3d> reference;  // reference poses by name
  bool match_all_registered = true;          // pair policy, see PartnersFor
  // false: no known intrinsics (engine: EXIF prior refined; COLMAP: EXIF prior, refined).
  bool intrinsics_known = true;
  std::vector<std::string> cli_order;        // order of the --cli-steps run (neighbours follow each other)
};

// CPU time of the whole process (all threads), seconds.
double ProcessCpuSeconds() {
  timespec t;
  ::clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}

double Seconds(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

StatusOr<Dataset> LoadTemple(const std::string& root) {
  Dataset d;
  d.label = "templeSparseRing";
  d.image_dir = root + "/middlebury_templeSparseRing";
  for (int i = 1; i <= 16; ++i) {
    char name[32];
    std::snprintf(name, sizeof(name), "templeSR%04d.png", i);
    d.images.push_back(name);
  }
  StatusOr<std::map<std::string, MiddleburyCamera>> truth = ReadMiddleburyCameras(d.image_dir + "/templeSR_par.txt");
  if (!truth.ok()) return truth.status();
  for (const auto& [name, camera] : *truth) d.reference[name] = camera.cam_from_world;
  const Eigen::Matrix3d& K = truth->begin()->second.K;
  d.intrinsics.model = "PINHOLE";
  d.intrinsics.width = 640;
  d.intrinsics.height = 480;
  d.intrinsics.params = {K(0, 0), K(1, 1), K(0, 2), K(1, 2)};
  d.intrinsics.source = "calibration";
  // 16 shots taken out of ring order: match against every registered shot.
  d.match_all_registered = true;
  // Around the ring (templeSR_ang.txt, with (lat, lon) = (-lat, lon + 180)).
  for (int i : {1, 2, 14, 3, 4, 5, 13, 12, 16, 15, 6, 7, 8, 9, 10, 11}) {
    char name[32];
    std::snprintf(name, sizeof(name), "templeSR%04d.png", i);
    d.cli_order.push_back(name);
  }
  return d;
}

StatusOr<Dataset> LoadSnowmiku(const std::string& root, int limit) {
  Dataset d;
  d.label = "snowmiku_plush";
  const std::string dir = root + "/snowmiku_plush";
  d.image_dir = dir + "/images_quarter";
  std::error_code ec;
  for (const fs::directory_entry& entry : fs::directory_iterator(d.image_dir, ec))
    if (entry.path().extension() == ".jpg") d.images.push_back(entry.path().filename().string());
  if (ec || d.images.empty())
    return Status(StatusCode::kNotFound, "no snowmiku images in " + d.image_dir + "; check the datasets folder");
  // File names are capture times (1 s cadence).
  std::sort(d.images.begin(), d.images.end());
  if (limit > 0 && static_cast<int>(d.images.size()) > limit) d.images.resize(limit);
  StatusOr<std::map<std::string, Rigid3d>> poses = ReadSplatCameras(dir + "/cameras_3dgs.json", ".jpg");
  if (!poses.ok()) return poses.status();
  d.reference = *poses;
  // README: quarter-size images of the SIMPLE_RADIAL COLMAP camera.
  d.intrinsics.model = "SIMPLE_RADIAL";
  d.intrinsics.width = 1008;
  d.intrinsics.height = 756;
  d.intrinsics.params = {3276.9157129770406 / 4.0, 504.0, 378.0, 0.032123};
  d.intrinsics.source = "calibration";
  // A walk around: match the previous shots and registered shots that look the same way.
  d.match_all_registered = false;
  d.cli_order = d.images;
  return d;
}

// 60 views of the synthetic world at ~1 MP along a walk: a ring of 24 at 20°,
// then 18 at 40° and 18 at 60° elevation, each ring walked in order.
StatusOr<Dataset> LoadSynthetic(const std::string& workdir, int limit) {
  Dataset d;
  d.label = "synthetic";
  d.image_dir = workdir + "/synthetic_images";
  fs::create_directories(d.image_dir);
  const SyntheticWorld world{SyntheticSceneOptions()};
  StatusOr<std::unique_ptr<Renderer>> renderer = Renderer::Create();
  if (!renderer.ok()) return renderer.status();
  d.intrinsics.model = "PINHOLE";
  d.intrinsics.width = 1152;
  d.intrinsics.height = 864;
  d.intrinsics.params = {900.0, 900.0, 576.0, 432.0};
  d.intrinsics.source = "synthetic";
  const Eigen::AlignedBox3d bounds = world.ObjectBounds();
  const double distance = 2.6 * 0.5 * bounds.diagonal().norm();
  std::vector<std::pair<double, double>> walk;
  for (int i = 0; i < 24; ++i) walk.push_back({15.0 * i, 20.0});
  for (int i = 0; i < 18; ++i) walk.push_back({360.0 - 20.0 * i, 40.0});
  for (int i = 0; i < 18; ++i) walk.push_back({20.0 * i + 10.0, 60.0});
  if (limit > 0 && static_cast<int>(walk.size()) > limit) walk.resize(limit);
  for (size_t i = 0; i < walk.size(); ++i) {
    const double az = walk[i].first * M_PI / 180.0, el = walk[i].second * M_PI / 180.0;
    const Eigen::Vector3d eye =
        bounds.center() + distance * Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
    const Rigid3d pose = LookAt(eye, bounds.center(), Eigen::Vector3d::UnitZ());
    StatusOr<RenderResult> render = (*renderer)->Render(world, d.intrinsics, pose, RenderOptions());
    if (!render.ok()) return render.status();
    char name[32];
    std::snprintf(name, sizeof(name), "view_%03zu.png", i);
    if (!cv::imwrite(d.image_dir + "/" + name, render->image))
      return Status(StatusCode::kIoError, d.image_dir + ": cannot write " + name);
    d.images.push_back(name);
    d.reference[name] = pose;
  }
  d.match_all_registered = false;
  d.cli_order = d.images;
  return d;
}

// lund_door: 12 portrait DSLR shots, reference poses and intrinsics from its COLMAP text model.
StatusOr<Dataset> LoadLundDoor(const std::string& root) {
  Dataset d;
  d.label = "lund_door";
  d.image_dir = root + "/lund_door/images";
  StatusOr<SparseModel> model = ReadSparseModel(root + "/lund_door/colmap_ground_truth");
  if (!model.ok()) return model.status();
  d.reference = ModelPoses(*model);
  for (const auto& [name, pose] : d.reference) d.images.push_back(name);
  if (model->cameras.empty()) return Status(StatusCode::kCorrupt, "lund_door: the reference model has no camera");
  d.intrinsics = model->cameras.begin()->second.intrinsics;
  d.intrinsics.source = "calibration";
  d.match_all_registered = true;
  d.cli_order = d.images;
  return d;
}

// openmvg_sceaux_castle: 11 shots of 2832x2128 with K.txt; no reference poses.
StatusOr<Dataset> LoadSceaux(const std::string& root) {
  Dataset d;
  d.label = "openmvg_sceaux_castle";
  d.image_dir = root + "/openmvg_sceaux_castle/images";
  std::error_code ec;
  for (const fs::directory_entry& entry : fs::directory_iterator(d.image_dir, ec))
    if (entry.path().extension() == ".JPG") d.images.push_back(entry.path().filename().string());
  if (ec || d.images.empty()) return Status(StatusCode::kNotFound, "no images in " + d.image_dir);
  std::sort(d.images.begin(), d.images.end());
  std::ifstream k(d.image_dir + "/K.txt");
  double K[9];
  for (double& v : K)
    if (!(k >> v)) return Status(StatusCode::kCorrupt, d.image_dir + "/K.txt: expected 9 numbers");
  d.intrinsics.model = "PINHOLE";
  d.intrinsics.width = 2832;
  d.intrinsics.height = 2128;
  d.intrinsics.params = {K[0], K[4], K[2], K[5]};
  d.intrinsics.source = "calibration";
  d.match_all_registered = true;
  d.cli_order = d.images;
  return d;
}

// bundler_kermit: 11 shots, EXIF focal only; reference poses from Bundler's
// bundle.out (cameras in file-name order; f = 0 marks an unregistered one;
// Bundler's camera looks down -z with y up: flip y and z for COLMAP's).
StatusOr<Dataset> LoadKermit(const std::string& root) {
  Dataset d;
  d.label = "bundler_kermit";
  d.image_dir = root + "/bundler_kermit";
  for (int i = 0; i <= 10; ++i) {
    char name[32];
    std::snprintf(name, sizeof(name), "kermit%03d.jpg", i);
    d.images.push_back(name);
  }
  const std::string path = d.image_dir + "/results.example/bundle.out";
  std::ifstream in(path);
  std::string header;
  std::getline(in, header);
  int num_cameras = 0, num_points = 0;
  if (!(in >> num_cameras >> num_points) || num_cameras != static_cast<int>(d.images.size()))
    return Status(StatusCode::kCorrupt, path + ": expected 11 cameras");
  for (int c = 0; c < num_cameras; ++c) {
    double f, k1, k2;
    Eigen::Matrix3d R;
    Eigen::Vector3d t;
    if (!(in >> f >> k1 >> k2)) return Status(StatusCode::kCorrupt, path + ": camera " + std::to_string(c));
    for (int r = 0; r < 3; ++r)
      for (int col = 0; col < 3; ++col) in >> R(r, col);
    in >> t.x() >> t.y() >> t.z();
    if (!in) return Status(StatusCode::kCorrupt, path + ": camera " + std::to_string(c));
    if (f == 0.0) continue;
    const Eigen::Matrix3d flip = Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();
    d.reference[d.images[c]] = Rigid3d(Eigen::Quaterniond(flip * R), flip * t);
  }
  d.intrinsics_known = false;
  d.match_all_registered = true;
  d.cli_order = d.images;
  return d;
}

// Registered shots matched per round beyond the previous ones (see PartnersFor).
constexpr int kMaxNearPartners = 3;

// The pair policy of the benchmark (the live loop's guidance has its own):
// the previous 3 shots, plus every registered shot (temple), or registered
// shots whose viewing direction is within 35 degrees of the last registered
// shot's, nearest first, at most kMaxNearPartners (a walk around).
std::vector<std::string> PartnersFor(const IncrementalSfm& sfm, const Dataset& dataset,
                                     const std::vector<std::string>& previous, const std::string& last_registered) {
  std::vector<std::string> partners = previous;
  const std::vector<std::string> registered = sfm.RegisteredImages();
  if (dataset.match_all_registered) {
    partners.insert(partners.end(), registered.begin(), registered.end());
    return partners;
  }
  const ModelImage* anchor = sfm.model().FindImageByName(last_registered);
  if (!anchor) return partners;
  const Eigen::Vector3d direction = ViewingDirection(anchor->cam_from_world);
  std::vector<std::pair<double, std::string>> near;
  for (const auto& [id, image] : sfm.model().images) {
    if (std::find(partners.begin(), partners.end(), image.name) != partners.end()) continue;
    const double angle = std::acos(std::clamp(ViewingDirection(image.cam_from_world).dot(direction), -1.0, 1.0));
    if (angle < 35.0 * M_PI / 180.0) near.push_back({angle, image.name});
  }
  std::sort(near.begin(), near.end());
  for (size_t i = 0; i < near.size() && static_cast<int>(i) < kMaxNearPartners; ++i) partners.push_back(near[i].second);
  return partners;
}

struct EngineRun {
  std::vector<double> latency_s;  // per shot, in capture order (wall time)
  std::vector<double> cpu_s;      // per shot, process CPU time (all threads)
  std::vector<double> extraction_s;
  int registered = 0;
  int registered_in_order = 0;  // without the retry pass
  double retry_s = 0.0;
  double final_ba_s = 0.0;
  double total_s = 0.0;
  std::optional<PoseErrors> errors;
  SfmTimings timings;
};

StatusOr<EngineRun> RunEngine(const Dataset& dataset, const std::string& workspace, bool verbose) {
  IncrementalSfmOptions options;
  options.workspace_dir = workspace;
  if (dataset.intrinsics_known) options.known_intrinsics = dataset.intrinsics;
  if (verbose) options.on_progress = [](const std::string& line) { std::printf("    %s\n", line.c_str()); };
  IncrementalSfm sfm(options);
  VS_RETURN_IF_ERROR(sfm.Begin());
  EngineRun run;
  const auto start_all = std::chrono::steady_clock::now();
  std::vector<std::string> names;
  std::string last_registered;
  auto update = [&](const std::string& name, const std::vector<std::string>& previous) -> StatusOr<RegisterResult> {
    VS_RETURN_IF_ERROR(sfm.Match(name, PartnersFor(sfm, dataset, previous, last_registered)));
    StatusOr<RegisterResult> result = sfm.RegisterNext(name);
    if (!result.ok()) return result;
    if (result->outcome == RegisterOutcome::kRegistered || result->outcome == RegisterOutcome::kInitialized) {
      last_registered = name;
      // Shots registered by PnP get a second round of matches with the
      // registered shots near their now known pose.
      if (!dataset.match_all_registered && result->outcome == RegisterOutcome::kRegistered)
        VS_RETURN_IF_ERROR(sfm.Match(name, PartnersFor(sfm, dataset, {}, name)));
      VS_RETURN_IF_ERROR(sfm.Triangulate());
      VS_RETURN_IF_ERROR(sfm.Adjust(AdjustScope::kLocal));
      if (sfm.GlobalAdjustDue()) VS_RETURN_IF_ERROR(sfm.Adjust(AdjustScope::kGlobal));
    }
    return result;
  };
  for (size_t i = 0; i < dataset.images.size(); ++i) {
    const auto shutter = std::chrono::steady_clock::now();
    const double cpu_start = ProcessCpuSeconds();
    StatusOr<ImageAddResult> added = sfm.AddImage(dataset.image_dir + "/" + dataset.images[i]);
    if (!added.ok()) return added.status();
    const std::vector<std::string> previous(names.end() - std::min<size_t>(3, names.size()), names.end());
    StatusOr<RegisterResult> result = update(added->name, previous);
    if (!result.ok()) return result.status();
    run.latency_s.push_back(Seconds(shutter));
    run.cpu_s.push_back(ProcessCpuSeconds() - cpu_start);
    run.extraction_s.push_back(added->extraction_s);
    names.push_back(added->name);
    if (verbose)
      std::printf("  shot %3zu %-24s %-20s %6.0f ms wall %6.0f ms cpu (%d registered)\n", i + 1, added->name.c_str(),
                  RegisterOutcomeName(result->outcome), 1000 * run.latency_s.back(), 1000 * run.cpu_s.back(),
                  sfm.NumRegistered());
  }
  run.registered_in_order = sfm.NumRegistered();
  const auto retry_start = std::chrono::steady_clock::now();
  for (size_t pass = 0; pass < dataset.images.size(); ++pass) {
    bool progress = false;
    for (const std::string& name : sfm.UnregisteredImages()) {
      const std::vector<std::string> registered = sfm.RegisteredImages();
      VS_RETURN_IF_ERROR(sfm.Match(name, registered));
      StatusOr<RegisterResult> result = update(name, {});
      if (!result.ok()) return result.status();
      progress = progress || result->outcome == RegisterOutcome::kRegistered;
    }
    if (!progress) break;
  }
  run.retry_s = Seconds(retry_start);
  const auto ba_start = std::chrono::steady_clock::now();
  VS_RETURN_IF_ERROR(sfm.Adjust(AdjustScope::kGlobal));
  run.final_ba_s = Seconds(ba_start);
  run.total_s = Seconds(start_all);
  run.registered = sfm.NumRegistered();
  run.timings = sfm.timings();
  StatusOr<PoseErrors> errors = ComparePoses(ModelPoses(sfm.model()), dataset.reference);
  if (errors.ok()) run.errors = *errors;
  VS_RETURN_IF_ERROR(sfm.WriteModel(workspace + "/sparse", ModelFormat::kBinary));
  return run;
}

// The shots through the guided capture loop, as `viewsphere replay` runs them.
StatusOr<EngineRun> RunCaptureLoop(const Dataset& dataset, const std::string& workspace, bool verbose,
                                   int certainty_max_points) {
  CaptureLoopOptions options;
  if (certainty_max_points >= 0) options.guidance.certainty.max_points = certainty_max_points;
  options.sfm.workspace_dir = workspace;
  if (dataset.intrinsics_known) options.sfm.known_intrinsics = dataset.intrinsics;
  options.hints_followed = false;
  options.retry_failed_at_finish = true;
  options.retry_failed_after_registration = true;
  // As `viewsphere replay` does: COLMAP's bundle_adjuster refines the final model (timed as the final BA).
  options.final_colmap_adjust = true;
  options.guidance.examination.reject_off_hint = false;
  if (verbose)
    options.sfm.on_progress = [](const std::string& line) {
      if (line.find("bundle adjustment") != std::string::npos) std::printf("           %s\n", line.c_str());
    };
  CaptureLoop loop(options);
  VS_RETURN_IF_ERROR(loop.Begin());
  EngineRun run;
  const auto start_all = std::chrono::steady_clock::now();
  for (size_t i = 0; i < dataset.images.size(); ++i) {
    const double cpu_start = ProcessCpuSeconds();
    const SfmTimings before = loop.sfm().timings();
    StatusOr<ShotOutcome> outcome = loop.ProcessShot(dataset.image_dir + "/" + dataset.images[i]);
    if (!outcome.ok()) return outcome.status();
    run.latency_s.push_back(outcome->latency_ms / 1000.0);
    run.cpu_s.push_back(ProcessCpuSeconds() - cpu_start);
    run.extraction_s.push_back(loop.sfm().timings().extraction_s - before.extraction_s);
    if (verbose)
      std::printf("  shot %3zu %-24s %-10s %6.0f ms (%zu partners, %d registered, hint %s)\n", i + 1,
                  outcome->name.c_str(), ShotStateName(outcome->state), outcome->latency_ms, outcome->partners.size(),
                  outcome->num_registered, HintKindName(outcome->next_hint.kind));
    if (verbose) {
      // Step times of this shot (matching and verification are summed over the threads that ran pairs).
      const SfmTimings& after = loop.sfm().timings();
      const double engine_ms = 1000.0 * ((after.extraction_s - before.extraction_s) +
                                         (after.registration_s - before.registration_s) +
                                         (after.triangulation_s - before.triangulation_s) +
                                         (after.local_ba_s - before.local_ba_s) + (after.global_ba_s - before.global_ba_s) +
                                         (after.database_s - before.database_s));
      std::printf("           sift %4.0f  match %4.0f  verify %3.0f  register %3.0f  triangulate %3.0f  local BA %4.0f"
                  "  global BA %5.0f  db %3.0f  (ms); rest (matching wall, guidance) %4.0f ms\n",
                  1000.0 * (after.extraction_s - before.extraction_s), 1000.0 * (after.matching_s - before.matching_s),
                  1000.0 * (after.verification_s - before.verification_s),
                  1000.0 * (after.registration_s - before.registration_s),
                  1000.0 * (after.triangulation_s - before.triangulation_s),
                  1000.0 * (after.local_ba_s - before.local_ba_s), 1000.0 * (after.global_ba_s - before.global_ba_s),
                  1000.0 * (after.database_s - before.database_s), outcome->latency_ms - engine_ms);
    }
  }
  run.registered_in_order = loop.NumRegistered();
  const auto finish_start = std::chrono::steady_clock::now();
  VS_RETURN_IF_ERROR(loop.Finish(workspace + "/sparse"));
  run.final_ba_s = Seconds(finish_start);
  run.total_s = Seconds(start_all);
  run.registered = loop.NumRegistered();
  run.timings = loop.sfm().timings();
  StatusOr<PoseErrors> errors = ComparePoses(ModelPoses(loop.sfm().model()), dataset.reference);
  if (errors.ok()) run.errors = *errors;
  return run;
}

// Keeps the known intrinsics fixed: `prefix` is "Mapper.ba_" (mapper,
// image_registrator, point_triangulator) or "BundleAdjustment." (bundle_adjuster).
std::vector<std::string> FixedIntrinsicsArgs(const std::string& prefix) {
  return {"--" + prefix + "refine_focal_length", "0", "--" + prefix + "refine_principal_point", "0",
          "--" + prefix + "refine_extra_params", "0"};
}

std::vector<std::string> Concat(std::vector<std::string> a, const std::vector<std::string>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

// The largest model COLMAP's mapper wrote under `dir` (sparse/0, 1, ...).
StatusOr<SparseModel> LargestModel(const std::string& dir) {
  std::optional<SparseModel> best;
  std::error_code ec;
  for (const fs::directory_entry& entry : fs::directory_iterator(dir, ec)) {
    if (!entry.is_directory()) continue;
    StatusOr<SparseModel> model = ReadSparseModel(entry.path().string());
    if (model.ok() && (!best || model->images.size() > best->images.size())) best = *model;
  }
  if (!best) return Status(StatusCode::kNotFound, "COLMAP's mapper wrote no model under " + dir);
  return *best;
}

struct BaselineRun {
  double extraction_s = 0.0, matching_s = 0.0, mapping_s = 0.0;
  int registered = 0;
  std::optional<PoseErrors> errors;
};

StatusOr<BaselineRun> RunColmapBaseline(const Dataset& dataset, const std::string& workspace) {
  fs::create_directories(workspace + "/sparse");
  const std::string database = workspace + "/database.db";
  const std::string list = workspace + "/images.txt";
  {
    std::ofstream out(list);
    for (const std::string& name : dataset.images) out << name << "\n";
  }
  ColmapRunnerOptions runner_options;
  runner_options.log_dir = workspace + "/logs";
  ColmapRunner runner(runner_options);
  BaselineRun run;
  FeatureExtractionOptions extraction;
  extraction.database_path = database;
  extraction.image_path = dataset.image_dir;
  extraction.image_list_path = list;
  if (dataset.intrinsics_known) extraction.camera = dataset.intrinsics;
  StatusOr<ColmapRunResult> r = runner.Run(FeatureExtractorArgs(extraction));
  if (!r.ok()) return r.status();
  run.extraction_s = r->wall_s;
  ExhaustiveMatchingOptions matching;
  matching.database_path = database;
  r = runner.Run(ExhaustiveMatcherArgs(matching));
  if (!r.ok()) return r.status();
  run.matching_s = r->wall_s;
  r = runner.Run(Concat({"mapper", "--database_path", database, "--image_path", dataset.image_dir, "--output_path",
                         workspace + "/sparse"},
                        dataset.intrinsics_known ? FixedIntrinsicsArgs("Mapper.ba_") : std::vector<std::string>{}));
  if (!r.ok()) return r.status();
  run.mapping_s = r->wall_s;
  StatusOr<SparseModel> model = LargestModel(workspace + "/sparse");
  if (!model.ok()) return model.status();
  run.registered = static_cast<int>(model->images.size());
  StatusOr<PoseErrors> errors = ComparePoses(ModelPoses(*model), dataset.reference);
  if (errors.ok()) run.errors = *errors;
  return run;
}

// The pure command-line incremental path: a base model from the first
// `base` shots, then per shot feature_extractor (one image, existing camera),
// matches_importer (pairs with the previous 3), image_registrator,
// point_triangulator and a global bundle_adjuster, each timed.
Status RunCliSteps(const Dataset& dataset, const std::string& workspace, int base, int steps) {
  fs::create_directories(workspace + "/sparse");
  const std::string database = workspace + "/database.db";
  ColmapRunnerOptions runner_options;
  runner_options.log_dir = workspace + "/logs";
  ColmapRunner runner(runner_options);
  const int n = std::min<int>(base + steps, static_cast<int>(dataset.cli_order.size()));
  {
    std::ofstream out(workspace + "/base.txt");
    for (int i = 0; i < base; ++i) out << dataset.cli_order[i] << "\n";
  }
  FeatureExtractionOptions extraction;
  extraction.database_path = database;
  extraction.image_path = dataset.image_dir;
  extraction.image_list_path = workspace + "/base.txt";
  extraction.camera = dataset.intrinsics;
  StatusOr<ColmapRunResult> r = runner.Run(FeatureExtractorArgs(extraction));
  if (!r.ok()) return r.status();
  ExhaustiveMatchingOptions matching;
  matching.database_path = database;
  r = runner.Run(ExhaustiveMatcherArgs(matching));
  if (!r.ok()) return r.status();
  // A relaxed start: the base is only there to have a model to add shots to.
  r = runner.Run(Concat({"mapper", "--database_path", database, "--image_path", dataset.image_dir, "--output_path",
                         workspace + "/sparse", "--Mapper.init_min_tri_angle", "4", "--Mapper.min_model_size", "3"},
                        FixedIntrinsicsArgs("Mapper.ba_")));
  if (!r.ok()) return r.status();
  std::string model = workspace + "/sparse/0";
  std::printf("  CLI path on %s: base model of %d shots, then per shot (seconds):\n", dataset.label.c_str(), base);
  std::printf("  %-22s %9s %9s %9s %9s %9s %9s\n", "shot", "extract", "match5", "register", "triang", "globalBA",
              "total");
  std::vector<double> totals;
  for (int i = base; i < n; ++i) {
    const std::string one = workspace + "/one.txt";
    std::ofstream(one) << dataset.cli_order[i] << "\n";
    extraction.image_list_path = one;
    extraction.existing_camera_id = 1;
    r = runner.Run(FeatureExtractorArgs(extraction));
    if (!r.ok()) return r.status();
    const double t_extract = r->wall_s;
    const std::string pairs = workspace + "/pairs.txt";
    {
      std::ofstream out(pairs);
      for (int j = std::max(0, i - 5); j < i; ++j) out << dataset.cli_order[i] << " " << dataset.cli_order[j] << "\n";
    }
    PairMatchingOptions pair_matching;
    pair_matching.database_path = database;
    pair_matching.pairs_path = pairs;
    r = runner.Run(MatchesImporterArgs(pair_matching));
    if (!r.ok()) return r.status();
    const double t_match = r->wall_s;
    const std::string registered = workspace + "/sparse/reg" + std::to_string(i);
    const std::string triangulated = workspace + "/sparse/tri" + std::to_string(i);
    const std::string adjusted = workspace + "/sparse/ba" + std::to_string(i);
    for (const std::string& d : {registered, triangulated, adjusted}) fs::create_directories(d);
    r = runner.Run(
        Concat({"image_registrator", "--database_path", database, "--input_path", model, "--output_path", registered},
               FixedIntrinsicsArgs("Mapper.ba_")));
    if (!r.ok()) return r.status();
    const double t_register = r->wall_s;
    r = runner.Run(Concat({"point_triangulator", "--database_path", database, "--image_path", dataset.image_dir,
                           "--input_path", registered, "--output_path", triangulated},
                          FixedIntrinsicsArgs("Mapper.ba_")));
    if (!r.ok()) return r.status();
    const double t_triangulate = r->wall_s;
    r = runner.Run(Concat({"bundle_adjuster", "--input_path", triangulated, "--output_path", adjusted},
                          FixedIntrinsicsArgs("BundleAdjustment.")));
    if (!r.ok()) return r.status();
    const double t_ba = r->wall_s;
    model = adjusted;
    const double total = t_extract + t_match + t_register + t_triangulate + t_ba;
    totals.push_back(total);
    std::printf("  %-22s %9.2f %9.2f %9.2f %9.2f %9.2f %9.2f\n", dataset.cli_order[i].c_str(), t_extract, t_match,
                t_register, t_triangulate, t_ba, total);
  }
  std::printf("  CLI path median per shot %.2f s (with a global BA per shot)\n", Percentile(totals, 0.5));
  return Status::Ok();
}

void PrintEngine(const Dataset& dataset, const EngineRun& run) {
  std::vector<double> index(run.latency_s.size());
  std::iota(index.begin(), index.end(), 1.0);
  std::printf("  engine: %zu shots, per-shot latency median %.0f ms, p90 %.0f ms, max %.0f ms, slope %.1f ms/shot\n",
              run.latency_s.size(), 1000 * Percentile(run.latency_s, 0.5), 1000 * Percentile(run.latency_s, 0.9),
              1000 * Percentile(run.latency_s, 1.0), 1000 * Slope(index, run.latency_s));
  std::printf(
      "          process CPU time per shot (all threads): median %.0f ms, p90 %.0f ms, max %.0f ms, slope %.1f "
      "ms/shot\n",
      1000 * Percentile(run.cpu_s, 0.5), 1000 * Percentile(run.cpu_s, 0.9), 1000 * Percentile(run.cpu_s, 1.0),
      1000 * Slope(index, run.cpu_s));
  std::printf(
      "          SIFT median %.0f ms; totals: extraction %.1f s, matching %.1f s, verification %.1f s, "
      "registration %.1f s, triangulation %.1f s, local BA %.1f s, global BA %.1f s, database %.1f s\n",
      1000 * Percentile(run.extraction_s, 0.5), run.timings.extraction_s, run.timings.matching_s,
      run.timings.verification_s, run.timings.registration_s, run.timings.triangulation_s, run.timings.local_ba_s,
      run.timings.global_ba_s, run.timings.database_s);
  std::printf(
      "          registered %d/%zu (%d in capture order, the rest in a retry pass of %.1f s); final global BA "
      "%.2f s; total %.1f s\n",
      run.registered, dataset.images.size(), run.registered_in_order, run.retry_s, run.final_ba_s, run.total_s);
  if (run.errors)
    std::printf("          vs reference: median rotation error %.3f°, max %.3f° (%d images)\n",
                run.errors->median_rotation_deg, run.errors->max_rotation_deg, run.errors->num_compared);
}

// Issue 11, benchmark 1: the dataset as recorded, with every second file
// removed and shuffled (seed 11), each through the capture loop's replay
// path, next to COLMAP's exhaustive pipeline on the same images.
int RunOrders(const std::vector<Dataset>& datasets, const std::string& workdir, bool skip_baseline, bool verbose,
              int certainty_max_points) {
  int exit_code = 0;
  std::printf("| dataset | order | images | engine registered | engine median rot. error | COLMAP registered | "
              "COLMAP median rot. error | engine s | COLMAP s |\n|---|---|---|---|---|---|---|---|---|\n");
  auto rotation = [](const std::optional<PoseErrors>& errors) {
    char text[32] = "n/a (no reference)";
    if (errors && errors->num_compared >= 3) std::snprintf(text, sizeof(text), "%.3f°", errors->median_rotation_deg);
    return std::string(text);
  };
  for (const Dataset& dataset : datasets) {
    Dataset half = dataset;
    half.images.clear();
    for (size_t i = 0; i < dataset.images.size(); i += 2) half.images.push_back(dataset.images[i]);
    Dataset shuffled = dataset;
    std::mt19937 rng(11);
    std::shuffle(shuffled.images.begin(), shuffled.images.end(), rng);
    std::optional<BaselineRun> colmap_all, colmap_half;
    const std::string base = workdir + "/" + dataset.label;
    for (const auto& [order, variant] : std::vector<std::pair<std::string, const Dataset*>>{
             {"as recorded", &dataset}, {"every 2nd removed", &half}, {"shuffled (seed 11)", &shuffled}}) {
      const std::string tag = order.substr(0, order.find(' '));
      StatusOr<EngineRun> run = RunCaptureLoop(*variant, base + "/loop_" + tag, verbose, certainty_max_points);
      if (!run.ok()) {
        std::fprintf(stderr, "bench_sfm: %s (%s): %s\n", dataset.label.c_str(), order.c_str(),
                     run.status().ToString().c_str());
        exit_code = 1;
        continue;
      }
      // COLMAP's exhaustive result does not depend on the order: once per image set.
      std::optional<BaselineRun>& colmap = variant == &half ? colmap_half : colmap_all;
      if (!skip_baseline && !colmap) {
        StatusOr<BaselineRun> baseline = RunColmapBaseline(*variant, base + "/colmap_" + tag);
        if (baseline.ok()) {
          colmap = *baseline;
        } else {
          std::fprintf(stderr, "bench_sfm: COLMAP on %s (%s): %s\n", dataset.label.c_str(), order.c_str(),
                       baseline.status().ToString().c_str());
          exit_code = 1;
        }
      }
      std::printf("| %s | %s | %zu | %d | %s | %s | %s | %.1f | %s |\n", dataset.label.c_str(), order.c_str(),
                  variant->images.size(), run->registered, rotation(run->errors).c_str(),
                  colmap ? std::to_string(colmap->registered).c_str() : "-",
                  colmap ? rotation(colmap->errors).c_str() : "-", run->total_s,
                  colmap ? std::to_string(static_cast<int>(colmap->extraction_s + colmap->matching_s +
                                                           colmap->mapping_s + 0.5)).c_str()
                         : "-");
    }
  }
  return exit_code;
}

}  // namespace

int main(int argc, char** argv) {
  viewsphere::RetainFreedMemory();  // as the viewsphere executable does
  CLI::App app{"Per-shot latency of the incremental SfM engine vs COLMAP's exhaustive pipeline"};
  std::string dataset_name = "both";
  std::string datasets_root;
  std::string workdir;
  int limit = 0;
  bool skip_baseline = false;
  int cli_steps = 0;
  bool verbose = false;
  bool through_loop = false;
  std::vector<int> naive_at;
  int certainty_max_points = -1;
  bool orders = false;
  app.add_option("--dataset", dataset_name,
                 "temple, snowmiku, synthetic, both (temple and snowmiku), lund_door, sceaux, kermit, or five "
                 "(temple, snowmiku, lund_door, sceaux, kermit)")
      ->check(CLI::IsMember({"temple", "snowmiku", "synthetic", "both", "lund_door", "sceaux", "kermit", "five"}));
  app.add_flag("--orders", orders,
               "each dataset as recorded, with every second file removed and shuffled, through the loop's replay "
               "path, next to COLMAP exhaustive (issue 11 benchmark 1)");
  app.add_flag("--loop", through_loop, "run the shots through the guided capture loop (latency shutter -> new hint)");
  app.add_option("--naive-at", naive_at, "time COLMAP's exhaustive pipeline re-run on the first N shots, for each N")
      ->delimiter(',');
  app.add_option("--certainty-max-points", certainty_max_points,
                 "--loop: points the face certainty samples per shot (0 = all; default: guidance's)");
  app.add_option("--datasets", datasets_root, "datasets folder (default: <source>/../shared/datasets)");
  app.add_option("--limit", limit, "snowmiku: only the first N frames (0 = all 97)");
  app.add_flag("--skip-baseline", skip_baseline, "skip COLMAP's exhaustive pipeline (~10 min on all of snowmiku)");
  app.add_option("--cli-steps", cli_steps, "also time the pure COLMAP CLI path for N shots per dataset");
  app.add_option("--workdir", workdir, "scratch folder (default: a new folder under /tmp, removed at the end)");
  app.add_flag("--verbose", verbose, "a line per shot and per engine step");
  CLI11_PARSE(app, argc, argv);
  // A line at a time, also into a file: runs take minutes.
  std::setvbuf(stdout, nullptr, _IOLBF, 0);
  if (datasets_root.empty()) datasets_root = std::string(VIEWSPHERE_SOURCE_DIR) + "/../shared/datasets";

  bool remove_workdir = false;
  if (workdir.empty()) {
    std::string pattern = "/tmp/bench_sfm_XXXXXX";
    if (!::mkdtemp(pattern.data())) {
      std::fprintf(stderr, "bench_sfm: cannot create a scratch folder under /tmp\n");
      return 1;
    }
    workdir = pattern;
    remove_workdir = true;
  }
  std::vector<Dataset> datasets;
  const bool five = dataset_name == "five";
  if (dataset_name == "temple" || dataset_name == "both" || five) {
    StatusOr<Dataset> d = LoadTemple(datasets_root);
    if (!d.ok()) {
      std::fprintf(stderr, "bench_sfm: %s\n", d.status().ToString().c_str());
      return 1;
    }
    datasets.push_back(*d);
  }
  if (dataset_name == "snowmiku" || dataset_name == "both" || five) {
    StatusOr<Dataset> d = LoadSnowmiku(datasets_root, limit);
    if (!d.ok()) {
      std::fprintf(stderr, "bench_sfm: %s\n", d.status().ToString().c_str());
      return 1;
    }
    datasets.push_back(*d);
  }
  for (const auto& [key, loader] : std::vector<std::pair<std::string, StatusOr<Dataset> (*)(const std::string&)>>{
           {"lund_door", LoadLundDoor}, {"sceaux", LoadSceaux}, {"kermit", LoadKermit}}) {
    if (dataset_name != key && !five) continue;
    StatusOr<Dataset> d = loader(datasets_root);
    if (!d.ok()) {
      std::fprintf(stderr, "bench_sfm: %s\n", d.status().ToString().c_str());
      return 1;
    }
    datasets.push_back(*d);
  }
  if (dataset_name == "synthetic") {
    StatusOr<Dataset> d = LoadSynthetic(workdir, limit);
    if (!d.ok()) {
      std::fprintf(stderr, "bench_sfm: %s\n", d.status().ToString().c_str());
      return 1;
    }
    datasets.push_back(*d);
  }
  std::printf("bench_sfm: %ld cores online, load average %s, scratch %s\n", ::sysconf(_SC_NPROCESSORS_ONLN),
              LoadAverage().c_str(), workdir.c_str());
  if (orders) {
    const int code = RunOrders(datasets, workdir, skip_baseline, verbose, certainty_max_points);
    std::error_code ec;
    if (remove_workdir) fs::remove_all(workdir, ec);
    return code;
  }
  int exit_code = 0;
  for (const Dataset& dataset : datasets) {
    std::printf("%s: %zu shots, %s %s\n", dataset.label.c_str(), dataset.images.size(),
                dataset.intrinsics.model.c_str(), dataset.intrinsics.ParamsString().c_str());
    const std::string base = workdir + "/" + dataset.label;
    StatusOr<EngineRun> run =
        through_loop ? RunCaptureLoop(dataset, base + "/loop", verbose, certainty_max_points) : RunEngine(dataset, base + "/engine", verbose);
    std::printf("  (%s)\n", through_loop ? "through the guided capture loop, replay settings"
                                          : "engine with the benchmark's pair policy");
    if (!run.ok()) {
      std::fprintf(stderr, "bench_sfm: engine on %s: %s\n", dataset.label.c_str(), run.status().ToString().c_str());
      exit_code = 1;
      continue;
    }
    PrintEngine(dataset, *run);
    std::printf("          load average after the run: %s\n", LoadAverage().c_str());
    const bool skip = skip_baseline;
    if (!skip) {
      StatusOr<BaselineRun> baseline = RunColmapBaseline(dataset, base + "/colmap");
      if (!baseline.ok()) {
        std::fprintf(stderr, "bench_sfm: COLMAP baseline on %s: %s\n", dataset.label.c_str(),
                     baseline.status().ToString().c_str());
        exit_code = 1;
      } else {
        std::printf(
            "  COLMAP exhaustive: extraction %.1f s + matching %.1f s + mapper %.1f s = %.1f s, registered "
            "%d/%zu",
            baseline->extraction_s, baseline->matching_s, baseline->mapping_s,
            baseline->extraction_s + baseline->matching_s + baseline->mapping_s, baseline->registered,
            dataset.images.size());
        if (baseline->errors)
          std::printf(", median rotation error %.3f°, max %.3f°", baseline->errors->median_rotation_deg,
                      baseline->errors->max_rotation_deg);
        std::printf("\n");
      }
    } else {
      std::printf("  COLMAP exhaustive: skipped (--skip-baseline)\n");
    }
    for (int n : naive_at) {
      if (n < 2 || n > static_cast<int>(dataset.images.size())) continue;
      Dataset first = dataset;
      first.images.resize(static_cast<size_t>(n));
      StatusOr<BaselineRun> naive = RunColmapBaseline(first, base + "/naive" + std::to_string(n));
      if (!naive.ok()) {
        std::fprintf(stderr, "bench_sfm: naive baseline at %d shots: %s\n", n, naive.status().ToString().c_str());
        exit_code = 1;
        continue;
      }
      const double total = naive->extraction_s + naive->matching_s + naive->mapping_s;
      std::printf("  naive baseline at shot %d (COLMAP exhaustive on all %d so far): %.1f s per shot "
                  "(extraction %.1f + matching %.1f + mapper %.1f), registered %d; ratio to the median above: %.0fx\n",
                  n, n, total, naive->extraction_s, naive->matching_s, naive->mapping_s, naive->registered,
                  total / std::max(1e-3, Percentile(run->latency_s, 0.5)));
    }
    if (cli_steps > 0) {
      const int base_shots = dataset.label == "templeSparseRing" ? 8 : 10;
      Status status = RunCliSteps(dataset, base + "/cli", base_shots, cli_steps);
      if (!status.ok()) {
        std::fprintf(stderr, "bench_sfm: CLI path on %s: %s\n", dataset.label.c_str(), status.ToString().c_str());
        exit_code = 1;
      }
    }
  }
  if (remove_workdir) {
    std::error_code ec;
    fs::remove_all(workdir, ec);
  }
  return exit_code;
}
