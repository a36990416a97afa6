// Dense reconstruction benchmark (docs/dense.md):
//  - synthetic: a MakeSyntheticSession world (default 50 views at 1152x864),
//    `RunDenseReconstruction`, then accuracy / completeness / F-score of the
//    fused cloud against the true object surface at tau = 1 % of the object's
//    largest dimension, time per view and in total;
//  - temple: Middlebury templeSparseRing with its ground-truth cameras (no
//    sparse points, depth range from the README's bounding box); figures:
//    time, the fraction of fused points inside the true bounding box, and the
//    silhouette agreement (fraction of point projections that land on the
//    foreground of the other views; the background is black) - no GT surface
//    is public.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>

#include <sys/resource.h>

#include <CLI/CLI.hpp>
#include <open3d/geometry/PointCloud.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "capture/memory.h"
#include "fixtures/synthetic_session.h"
#include "recon/cloud/ply.h"
#include "recon/dense/reconstruction.h"

namespace fs = std::filesystem;
using namespace viewsphere;

namespace {

// Process CPU time (user + system), seconds: the machine is shared, so wall time alone misleads.
double CpuSeconds() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_utime.tv_sec + usage.ru_stime.tv_sec + 1e-6 * (usage.ru_utime.tv_usec + usage.ru_stime.tv_usec);
}

void AddDenseFlags(CLI::App* app, DenseOptions* o) {
  app->add_option("--max-image-size", o->max_image_size, "working resolution, longer side");
  app->add_option("--threads", o->threads, "0 = all cores");
  app->add_option("--iterations", o->patch_match.num_iterations, "PatchMatch sweeps");
  app->add_option("--num-neighbors", o->view_selection.num_neighbors, "source views per view");
  app->add_option("--best-sources", o->patch_match.num_best_sources, "sources averaged in the cost");
  app->add_option("--window-radius", o->patch_match.window_radius, "NCC window radius");
  app->add_option("--window-step", o->patch_match.window_step, "NCC window step");
  app->add_option("--max-cost", o->patch_match.max_cost, "1 - NCC threshold");
  app->add_option("--min-consistent", o->fusion.min_consistent_views, "agreeing views for check and fusion");
}

void PrintSummary(const DenseSummary& s, double cpu_s) {
  std::printf("  views %d (with depth %d) at %dx%d, %zu points\n", s.num_views, s.num_views_with_depth, s.width,
              s.height, s.num_points);
  std::printf("  time: load %.1f s, patch match %.1f s (%.2f s/view), check %.1f s, write %.1f s, fusion %.1f s, "
              "total %.1f s (%.2f s/view)\n",
              s.load_s, s.patch_match_s, s.patch_match_s / s.num_views, s.filter_s, s.write_s, s.fusion_s, s.total_s,
              s.total_s / s.num_views);
  std::printf("  cpu: %.1f s (%.2f s/view)\n", cpu_s, cpu_s / s.num_views);
}

// The dense step on a session, its progress (without the per-view lines) on
// stderr; nullopt (the error printed) when it fails. `cpu_s`: process CPU time.
std::optional<DenseSummary> TimedDense(const std::string& dir, const DenseOptions& options, double* cpu_s) {
  const double cpu_start = CpuSeconds();
  auto summary = RunDenseReconstruction(dir, options, [](const std::string& line) {
    if (line.find("dense: view") == std::string::npos) std::fprintf(stderr, "%s\n", line.c_str());
  });
  *cpu_s = CpuSeconds() - cpu_start;
  if (!summary.ok()) {
    std::fprintf(stderr, "%s\n", summary.status().ToString().c_str());
    return std::nullopt;
  }
  return *summary;
}

// `compare_masks`: the same session (masks written) run twice, without and
// with its masks, so time and F-score of the two compare in one run (issue 14,
// benchmark 3; seed 004 reports 3 h without silhouettes, 8 min with).
int RunSynthetic(const std::string& dir, int views, int width, int height, const DenseOptions& options, bool masks,
                 SyntheticSceneOptions::Object object, bool compare_masks) {
  SyntheticSceneOptions scene;
  scene.object = object;
  const SyntheticWorld world{scene};
  std::error_code ec;
  if (!fs::exists(fs::path(dir) / "truth.json", ec)) {
    auto renderer = Renderer::Create();
    if (!renderer.ok()) {
      std::fprintf(stderr, "%s\n", renderer.status().ToString().c_str());
      return 1;
    }
    SyntheticSessionOptions so;
    so.width = width;
    so.height = height;
    so.focal_px = 900.0 * width / 1024.0;
    so.ring_views = views * 3 / 5;
    so.upper_views = views - so.ring_views;
    so.write_masks = masks;
    fs::remove_all(dir, ec);
    auto truth = MakeSyntheticSession(dir, world, renderer->get(), so);
    if (!truth.ok()) {
      std::fprintf(stderr, "%s\n", truth.status().ToString().c_str());
      return 1;
    }
  }
  auto truth = ReadSyntheticSessionTruth(dir);
  if (!truth.ok()) return 1;
  std::vector<Eigen::Vector3d> reference;
  for (const SurfaceSample& s : world.SampleSurface(200000, 11, true))
    reference.push_back(truth->model_from_world.Apply(s.position));
  const double size_model = truth->object_dimensions_mm.maxCoeff() / 1000.0 * truth->model_from_world.scale;
  std::vector<bool> runs = {masks};
  if (compare_masks) runs = {false, true};
  for (bool use_masks : runs) {
    DenseOptions run = options;
    run.use_masks = use_masks;
    fs::remove_all(fs::path(dir) / "dense", ec);
    double cpu_s = 0.0;
    const std::optional<DenseSummary> summary = TimedDense(dir, run, &cpu_s);
    if (!summary) return 1;
    std::printf("synthetic %s (object %s): %d views %dx%d, max image size %d, iterations %d, neighbors %d, masks %s\n",
                dir.c_str(), SyntheticObjectName(object), views, width, height, run.max_image_size,
                run.patch_match.num_iterations, run.view_selection.num_neighbors, use_masks ? "yes" : "no");
    PrintSummary(*summary, cpu_s);
    auto cloud = ReadCloudPly(summary->fused_path);
    if (!cloud.ok()) return 1;
    const std::vector<Eigen::Vector3d>& points = cloud->points_;
    std::printf("  %zu fused points\n", points.size());
    for (double fraction : {0.005, 0.01, 0.02}) {
      const CloudAccuracy acc = EvaluatePointCloud(points, reference, fraction * size_model);
      std::printf("  tau %.1f %% of object size (%.2f mm): accuracy %.3f completeness %.3f F %.3f (median error %.2f mm)\n",
                  100 * fraction, fraction * size_model / truth->model_from_world.scale * 1000, acc.accuracy,
                  acc.completeness, acc.fscore, acc.median_error / truth->model_from_world.scale * 1000);
    }
  }
  return 0;
}

int RunTemple(const std::string& data, const std::string& dir, const DenseOptions& options) {
  std::ifstream par(fs::path(data) / "templeSR_par.txt");
  if (!par) {
    std::fprintf(stderr, "%s/templeSR_par.txt: not found\n", data.c_str());
    return 1;
  }
  std::error_code ec;
  fs::remove_all(dir, ec);
  fs::create_directories(fs::path(dir) / "images", ec);
  int count = 0;
  par >> count;
  SparseModel model;
  std::vector<cv::Mat> silhouettes;
  std::vector<ModelImage> images;
  for (int k = 0; k < count; ++k) {
    std::string name;
    double K[9], R[9], t[3];
    par >> name;
    for (double& v : K) par >> v;
    for (double& v : R) par >> v;
    for (double& v : t) par >> v;
    const cv::Mat image = cv::imread((fs::path(data) / name).string(), cv::IMREAD_GRAYSCALE);
    if (image.empty()) return 1;
    fs::create_symlink(fs::path(data) / name, fs::path(dir) / "images" / name, ec);
    ModelCamera camera;
    camera.camera_id = static_cast<camera_id_t>(k + 1);
    // Middlebury pixel centres are integers; COLMAP's are at +0.5.
    camera.intrinsics.model = "PINHOLE";
    camera.intrinsics.width = image.cols;
    camera.intrinsics.height = image.rows;
    camera.intrinsics.params = {K[0], K[4], K[2] + 0.5, K[5] + 0.5};
    camera.intrinsics.source = "calibration";
    model.cameras[camera.camera_id] = camera;
    ModelImage mi;
    mi.image_id = static_cast<image_id_t>(k + 1);
    mi.camera_id = camera.camera_id;
    mi.name = name;
    Eigen::Matrix3d Rm;
    Rm << R[0], R[1], R[2], R[3], R[4], R[5], R[6], R[7], R[8];
    mi.cam_from_world = Rigid3d(Eigen::Quaterniond(Rm), Eigen::Vector3d(t[0], t[1], t[2]));
    model.images[mi.image_id] = mi;
    images.push_back(mi);
    cv::Mat fg;
    cv::threshold(image, fg, 40, 255, cv::THRESH_BINARY);
    cv::dilate(fg, fg, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(5, 5)));
    silhouettes.push_back(fg);
  }
  const std::string model_dir = (fs::path(dir) / "model").string();
  if (!WriteSparseModel(model, model_dir, ModelFormat::kBinary).ok()) return 1;
  // README_middlebury.txt: the tight bounding box.
  const Eigen::Vector3d lo(-0.073568, 0.021728, -0.012445), hi(0.028855, 0.181892, 0.062736);
  ObjectVolume volume;
  volume.center = 0.5 * (lo + hi);
  volume.radius = 0.5 * (hi - lo).norm();
  volume.box_min = lo - volume.center;
  volume.box_max = hi - volume.center;
  volume.source = "middlebury-bbox";
  if (!WriteObjectVolume(model_dir + "/object.json", volume).ok()) return 1;

  double cpu_s = 0.0;
  const std::optional<DenseSummary> summary = TimedDense(dir, options, &cpu_s);
  if (!summary) return 1;
  std::printf("templeSparseRing %s: max image size %d, iterations %d, neighbors %d\n", data.c_str(),
              options.max_image_size, options.patch_match.num_iterations, options.view_selection.num_neighbors);
  PrintSummary(*summary, cpu_s);
  auto cloud = ReadCloudPly(summary->fused_path);
  if (!cloud.ok()) return 1;
  size_t in_box = 0, on_fg = 0, projections = 0;
  Eigen::AlignedBox3d extent;
  for (const Eigen::Vector3d& p : cloud->points_) {
    extent.extend(p);
    if ((p.array() >= lo.array()).all() && (p.array() <= hi.array()).all()) ++in_box;
    for (size_t k = 0; k < images.size(); ++k) {
      const Eigen::Vector3d x = images[k].cam_from_world * p;
      const auto& c = model.cameras.at(images[k].camera_id).intrinsics;
      const int u = static_cast<int>(std::floor(c.fx() * x.x() / x.z() + c.cx()));
      const int v = static_cast<int>(std::floor(c.fy() * x.y() / x.z() + c.cy()));
      if (u < 0 || v < 0 || u >= silhouettes[k].cols || v >= silhouettes[k].rows) continue;
      ++projections;
      if (silhouettes[k].at<uint8_t>(v, u)) ++on_fg;
    }
  }
  const Eigen::Vector3d size = extent.sizes();
  std::printf("  inside the true bounding box: %.3f of points; silhouette agreement %.3f of %zu projections\n",
              cloud->points_.empty() ? 0.0 : double(in_box) / cloud->points_.size(), projections ? double(on_fg) / projections : 0.0,
              projections);
  std::printf("  cloud extent %.1f x %.1f x %.1f mm vs true box %.1f x %.1f x %.1f mm\n", 1000 * size.x(),
              1000 * size.y(), 1000 * size.z(), 1000 * (hi - lo).x(), 1000 * (hi - lo).y(), 1000 * (hi - lo).z());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  viewsphere::RetainFreedMemory();  // as the viewsphere executable does
  CLI::App app("Dense reconstruction benchmark (docs/dense.md)");
  std::string dir = (fs::temp_directory_path() / "vs_bench_dense").string();
  std::string temple = "/work/shared/datasets/middlebury_templeSparseRing";
  int views = 50, width = 1152, height = 864;
  bool masks = false, run_synthetic = true, run_temple = true, compare_masks = false;
  std::string object = "textured";
  DenseOptions options;
  options.backend = DenseBackend::kCpu;
  app.add_option("--dir", dir, "work folder (the synthetic session is kept and reused)");
  app.add_option("--views", views, "synthetic views");
  app.add_option("--width", width, "synthetic image width");
  app.add_option("--height", height, "synthetic image height");
  app.add_flag("--masks", masks, "write and use object masks");
  app.add_flag("--compare-masks", compare_masks, "write masks, run dense without and then with them (same session)");
  app.add_option("--object", object, "synthetic object: textured, weak-top or plain")->capture_default_str();
  app.add_option("--temple", temple, "templeSparseRing folder");
  app.add_flag("!--no-synthetic", run_synthetic, "skip the synthetic world");
  app.add_flag("!--no-temple", run_temple, "skip templeSparseRing");
  AddDenseFlags(&app, &options);
  CLI11_PARSE(app, argc, argv);
  const std::optional<SyntheticSceneOptions::Object> kind = ParseSyntheticObject(object);
  if (!kind) {
    std::fprintf(stderr, "--object %s: use textured, weak-top or plain\n", object.c_str());
    return 2;
  }
  masks = masks || compare_masks;
  int rc = 0;
  if (run_synthetic)
    rc |= RunSynthetic(dir + "/synthetic_" + std::string(SyntheticObjectName(*kind)) + "_" + std::to_string(views) + "_" +
                           std::to_string(width) + (masks ? "_m" : ""),
                       views, width, height, options, masks, *kind, compare_masks);
  if (run_temple) rc |= RunTemple(temple, dir + "/temple", options);
  return rc;
}
