// bench_measure: relative error of the metric scale and of the object's
// height per scale source (recon/measure/measure.h), on
//   synthetic     the synthetic world (EXIF with the true distance; an ArUco
//                 marker composited onto the table; a reference length
//                 between two true camera centres), truth from the world;
//   temple        middlebury_templeSparseRing: a model built by IncrementalSfm
//                 with the ground-truth intrinsics, a reference length between
//                 the two farthest ground-truth camera centres; truth scale from
//                 the similarity to the ground-truth cameras, truth height from
//                 the README's bounding box along the camera ring's normal;
//   kermit        bundler_kermit: IncrementalSfm with the EXIF focal prior, EXIF
//                 SubjectDistance; no metric truth exists (bundle.out has an
//                 arbitrary scale), so the per-shot spread and the size are printed.
// See docs/measure.md for the figures.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include <CLI/CLI.hpp>
#include <Eigen/SVD>
#include <open3d/geometry/PointCloud.h>
#include <open3d/io/PointCloudIO.h>
#include <opencv2/aruco.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "capture/exif.h"
#include "fixtures/synthetic_session.h"
#include "recon/sfm/incremental_sfm.h"
#include "recon/measure/measure.h"
#include "recon/sfm/eval.h"

namespace viewsphere {
namespace {
namespace fs = std::filesystem;

double RelErr(double value, double truth) { return (value - truth) / truth; }

void PrintRow(const std::string& dataset, const std::string& source, const std::string& points, double scale_err,
              double sigma, double height_mm, double truth_mm) {
  std::printf("%-10s %-22s %-18s scale %+7.3f %% (+-%5.2f %%)  height %7.2f mm  truth %7.2f mm  error %+7.3f %%\n",
              dataset.c_str(), source.c_str(), points.c_str(), 100.0 * scale_err, 100.0 * sigma, height_mm, truth_mm,
              truth_mm > 0 ? 100.0 * RelErr(height_mm, truth_mm) : 0.0);
}

int RunSynthetic(const std::string& work, int width, bool dense) {
  const std::string dir = work + "/synthetic";
  fs::remove_all(dir);
  SyntheticWorld world{SyntheticSceneOptions()};
  auto renderer = Renderer::Create();
  if (!renderer.ok()) {
    std::fprintf(stderr, "bench_measure: %s\n", renderer.status().ToString().c_str());
    return 1;
  }
  SyntheticSessionOptions options;
  options.width = width;
  options.height = width * 3 / 4;
  options.focal_px = 0.875 * width;
  options.ring_views = 12;
  options.upper_views = 6;
  options.ring_elevation_deg = 30.0;
  options.sparse_samples = 4000;
  options.render.msaa_samples = 1;
  StatusOr<SyntheticSessionTruth> truth = MakeSyntheticSession(dir, world, renderer->get(), options);
  if (!truth.ok()) {
    std::fprintf(stderr, "bench_measure: %s\n", truth.status().ToString().c_str());
    return 1;
  }
  const double side_m = 0.035;
  Status composited = CompositeTableMarker(dir, world, renderer->get(), *truth, options.render,
                                      Eigen::Vector3d(world.ObjectBounds().max().x() + 0.03, 0, 0), side_m, 3);
  if (!composited.ok()) {
    std::fprintf(stderr, "bench_measure: %s\n", composited.ToString().c_str());
    return 1;
  }
  const double true_scale = 1.0 / truth->model_from_world.scale;
  const double true_height = truth->object_dimensions_mm.z();
  std::printf("synthetic: %dx%d, %zu views, camera distance %.3f m, marker %.0f mm, true height %.2f mm\n", width,
              options.height, truth->image_names.size(), truth->camera_distance_m, 1000 * side_m, true_height);
  const double reference_mm =
      1000.0 * (CameraCenter(truth->cam_from_world[0]) - CameraCenter(truth->cam_from_world[6])).norm();
  for (int pass = 0; pass < (dense ? 2 : 1); ++pass) {
    if (pass == 1) {
      // An ideal dense cloud (the true surface) isolates the scale from the point set.
      fs::create_directories(dir + "/dense");
      open3d::geometry::PointCloud cloud;
      for (const SurfaceSample& s : world.SampleSurface(100000, 5, true))
        cloud.points_.push_back(truth->model_from_world.Apply(s.position));
      open3d::io::WritePointCloud(dir + "/dense/cleaned.ply", cloud);
    }
    for (const char* source : {"exif", "marker", "reference", "all"}) {
      MeasureOptions m;
      m.use_exif = std::string(source) == "exif" || std::string(source) == "all";
      if (std::string(source) == "marker" || std::string(source) == "all") {
        MarkerScaleOptions marker;
        marker.marker_side_mm = 1000.0 * side_m;
        m.marker = marker;
      }
      if (std::string(source) == "reference" || std::string(source) == "all")
        m.reference = ReferenceLength{truth->image_names[0], truth->image_names[6], reference_mm, 1.0};
      if (pass == 1) {
        m.low_quantile = 0.0;
        m.high_quantile = 1.0;
      }
      StatusOr<MeasureResult> r = MeasureSession(dir, m);
      if (!r.ok() || !r->scale) {
        std::printf("synthetic  %-22s failed: %s\n", source,
                    r.ok() ? r->notes.front().c_str() : r.status().ToString().c_str());
        continue;
      }
      PrintRow("synthetic", r->scale->source, r->points_source, RelErr(r->scale->m_per_unit, true_scale),
               r->scale->relative_sigma, r->DimensionsMm()->z(), true_height);
    }
  }
  return 0;
}

// Builds a model of `images` with IncrementalSfm (match with all earlier shots).
StatusOr<SparseModel> BuildModel(const std::string& workspace, const std::string& image_dir,
                                 const std::vector<std::string>& images,
                                 const std::optional<CameraIntrinsics>& intrinsics) {
  fs::remove_all(workspace);
  IncrementalSfmOptions options;
  options.workspace_dir = workspace;
  options.known_intrinsics = intrinsics;
  IncrementalSfm sfm(options);
  VS_RETURN_IF_ERROR(sfm.Begin());
  std::vector<std::string> names;
  auto place = [&](const std::string& name) -> StatusOr<bool> {
    StatusOr<RegisterResult> result = sfm.RegisterNext(name);
    if (!result.ok()) return result.status();
    const bool placed =
        result->outcome == RegisterOutcome::kRegistered || result->outcome == RegisterOutcome::kInitialized;
    if (placed) {
      VS_RETURN_IF_ERROR(sfm.Triangulate());
      VS_RETURN_IF_ERROR(sfm.Adjust(AdjustScope::kLocal));
    }
    return placed;
  };
  for (const std::string& image : images) {
    StatusOr<ImageAddResult> added = sfm.AddImage(image_dir + "/" + image);
    if (!added.ok()) return added.status();
    VS_RETURN_IF_ERROR(sfm.Match(added->name, names));
    names.push_back(added->name);
    StatusOr<bool> placed = place(added->name);
    if (!placed.ok()) return placed.status();
    std::fprintf(stderr, "  %s: %s (%d registered)\n", added->name.c_str(), *placed ? "placed" : "not yet",
                 sfm.NumRegistered());
  }
  for (size_t pass = 0; pass < images.size(); ++pass) {
    bool progress = false;
    for (const std::string& name : sfm.UnregisteredImages()) {
      StatusOr<bool> placed = place(name);
      if (!placed.ok()) return placed.status();
      progress = progress || *placed;
    }
    if (!progress) break;
  }
  VS_RETURN_IF_ERROR(sfm.Adjust(AdjustScope::kGlobal));
  return sfm.model();
}

// A session folder around a model: model/ and images/ links to the dataset.
Status MakeModelSession(const std::string& dir, const SparseModel& model, const std::string& image_dir) {
  fs::remove_all(dir);
  fs::create_directories(fs::path(dir) / "images");
  for (const auto& [id, image] : model.images)
    fs::create_symlink(fs::absolute(fs::path(image_dir) / image.name), fs::path(dir) / "images" / image.name);
  return WriteSparseModel(model, dir + "/model", ModelFormat::kBinary);
}

// Unit normal of the plane through the camera centres, on the side of the cameras' up.
Eigen::Vector3d RingNormal(const std::map<std::string, Rigid3d>& poses) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero(), up = Eigen::Vector3d::Zero();
  for (const auto& [name, pose] : poses) {
    mean += CameraCenter(pose) / poses.size();
    up += CameraUp(pose);
  }
  Eigen::MatrixXd A(poses.size(), 3);
  int row = 0;
  for (const auto& [name, pose] : poses) A.row(row++) = (CameraCenter(pose) - mean).transpose();
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeThinV);
  Eigen::Vector3d n = svd.matrixV().col(2);
  return n.dot(up) < 0 ? -n : n;
}

int RunTemple(const std::string& root, const std::string& work) {
  const std::string image_dir = root + "/middlebury_templeSparseRing";
  StatusOr<std::map<std::string, MiddleburyCamera>> gt = ReadMiddleburyCameras(image_dir + "/templeSR_par.txt");
  if (!gt.ok()) {
    std::fprintf(stderr, "bench_measure: %s\n", gt.status().ToString().c_str());
    return 1;
  }
  std::vector<std::string> images;
  std::map<std::string, Rigid3d> gt_poses;
  for (const auto& [name, camera] : *gt) {
    images.push_back(name);
    gt_poses[name] = camera.cam_from_world;
  }
  const Eigen::Matrix3d& K = gt->begin()->second.K;
  CameraIntrinsics intrinsics;
  intrinsics.model = "PINHOLE";
  intrinsics.width = 640;
  intrinsics.height = 480;
  intrinsics.params = {K(0, 0), K(1, 1), K(0, 2), K(1, 2)};
  intrinsics.source = "calibration";
  std::fprintf(stderr, "temple: building the model (IncrementalSfm, ground-truth intrinsics)\n");
  StatusOr<SparseModel> model = BuildModel(work + "/temple_sfm", image_dir, images, intrinsics);
  if (!model.ok()) {
    std::fprintf(stderr, "bench_measure: %s\n", model.status().ToString().c_str());
    return 1;
  }
  StatusOr<PoseErrors> errors = ComparePoses(ModelPoses(*model), gt_poses);
  if (!errors.ok()) {
    std::fprintf(stderr, "bench_measure: %s\n", errors.status().ToString().c_str());
    return 1;
  }
  const double true_scale = errors->alignment.scale;  // metres per model unit
  // Reference: the two registered cameras farthest apart, at their ground-truth distance.
  std::string a, b;
  double best = 0.0;
  for (const auto& [ia, ima] : model->images)
    for (const auto& [ib, imb] : model->images) {
      const double d = (CameraCenter(gt_poses[ima.name]) - CameraCenter(gt_poses[imb.name])).norm();
      if (d > best) {
        best = d;
        a = ima.name;
        b = imb.name;
      }
    }
  // Truth height: the README's tight box along the ground-truth ring normal.
  const Eigen::Vector3d box_min(-0.073568, 0.021728, -0.012445), box_max(0.028855, 0.181892, 0.062736);
  const Eigen::Vector3d n = RingNormal(gt_poses);
  const double true_height = 1000.0 * n.cwiseAbs().dot(box_max - box_min);
  std::printf("temple: %zu/%zu registered, median rotation error %.3f deg, ring normal (%.3f %.3f %.3f), "
              "reference %s-%s %.1f mm, true height %.2f mm (box along the normal)\n",
              model->images.size(), images.size(), errors->median_rotation_deg, n.x(), n.y(), n.z(), a.c_str(),
              b.c_str(), 1000 * best, true_height);
  const std::string session = work + "/temple_session";
  Status made = MakeModelSession(session, *model, image_dir);
  if (!made.ok()) {
    std::fprintf(stderr, "bench_measure: %s\n", made.ToString().c_str());
    return 1;
  }
  MeasureOptions m;
  m.use_exif = false;
  m.reference = ReferenceLength{a, b, 1000.0 * best, 1.0};
  std::printf("temple: the box's y extent (the ring normal is within %.1f deg of y) is %.2f mm\n",
              std::acos(std::abs(n.y())) * 180.0 / 3.14159265358979, 1000.0 * (box_max.y() - box_min.y()));
  for (double q : {0.01, 0.005, 0.0}) {
    m.low_quantile = q;
    m.high_quantile = 1.0 - q;
    StatusOr<MeasureResult> r = MeasureSession(session, m);
    if (!r.ok()) {
      std::fprintf(stderr, "bench_measure: %s\n", r.status().ToString().c_str());
      return 1;
    }
    PrintRow("temple", r->scale->source, "sparse q" + std::to_string(q).substr(0, 5) + " " +
                                             std::to_string(r->num_points),
             RelErr(r->scale->m_per_unit, true_scale), r->scale->relative_sigma, r->DimensionsMm()->z(), true_height);
  }
  return 0;
}

int RunKermit(const std::string& root, const std::string& work) {
  const std::string image_dir = root + "/bundler_kermit";
  std::vector<std::string> images;
  for (int i = 0; i <= 10; ++i) {
    char name[32];
    std::snprintf(name, sizeof(name), "kermit%03d.jpg", i);
    images.push_back(name);
  }
  std::fprintf(stderr, "kermit: building the model (IncrementalSfm, EXIF focal prior)\n");
  StatusOr<SparseModel> model = BuildModel(work + "/kermit_sfm", image_dir, images, std::nullopt);
  if (!model.ok()) {
    std::fprintf(stderr, "bench_measure: %s\n", model.status().ToString().c_str());
    return 1;
  }
  const std::string session = work + "/kermit_session";
  Status made = MakeModelSession(session, *model, image_dir);
  if (!made.ok()) {
    std::fprintf(stderr, "bench_measure: %s\n", made.ToString().c_str());
    return 1;
  }
  const CameraIntrinsics& k = model->cameras.begin()->second.intrinsics;
  std::printf("kermit: %zu/%zu registered, focal %.1f px (Bundler: 637-729 px); no metric truth exists\n",
              model->images.size(), images.size(), 0.5 * (k.fx() + k.fy()));
  for (const char* subject : {"central", "center"}) {
    MeasureOptions m;
    if (std::string(subject) == "center") {
      // The object centre from the cameras, as object.json would give it.
      StatusOr<ObjectVolume> volume = EstimateObjectVolumeFromCameras(*model);
      if (!volume.ok() || !WriteObjectVolume(session + "/model/object.json", *volume).ok()) continue;
      m.exif.subject = ExifScaleOptions::Subject::kObjectCenter;
    } else {
      m.exif.subject = ExifScaleOptions::Subject::kCentralPoints;
    }
    StatusOr<MeasureResult> r = MeasureSession(session, m);
    if (!r.ok() || !r->scale) {
      std::printf("kermit     exif (%s) failed: %s\n", subject,
                  r.ok() ? r->notes.front().c_str() : r.status().ToString().c_str());
      continue;
    }
    std::printf("kermit     exif subject %-8s scale %.5g m/unit, %s; height %.1f mm, width %.1f mm, depth %.1f mm\n",
                subject, r->scale->m_per_unit, r->scale->detail.c_str(), r->DimensionsMm()->z(),
                r->DimensionsMm()->x(), r->DimensionsMm()->y());
  }
  return 0;
}

}  // namespace
}  // namespace viewsphere

int main(int argc, char** argv) {
  using namespace viewsphere;
  CLI::App app{"bench_measure: scale and height error per scale source"};
  std::string datasets = std::string(VIEWSPHERE_SOURCE_DIR) + "/../shared/datasets";
  std::string work = (fs::temp_directory_path() / "vs_bench_measure").string();
  std::vector<std::string> only;
  int width = 640;
  bool dense = true;
  app.add_option("--datasets", datasets, "Datasets folder")->capture_default_str();
  app.add_option("--work", work, "Scratch folder (replaced)")->capture_default_str();
  app.add_option("--only", only, "synthetic, temple, kermit (default all)");
  app.add_option("--width", width, "Synthetic image width")->capture_default_str();
  app.add_flag("!--no-dense", dense, "Skip the ideal-dense-cloud pass on the synthetic session");
  CLI11_PARSE(app, argc, argv);
  fs::create_directories(work);
  auto want = [&](const std::string& name) { return only.empty() || std::count(only.begin(), only.end(), name); };
  int rc = 0;
  if (want("synthetic")) rc |= RunSynthetic(work, width, dense);
  if (want("temple")) rc |= RunTemple(datasets, work);
  if (want("kermit")) rc |= RunKermit(datasets, work);
  return rc;
}
