#include "recon/dense/reconstruction.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <thread>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <open3d/geometry/PointCloud.h>

#include "capture/durable_file.h"
#include "recon/cloud/ply.h"
#include "recon/dense/depth_map_io.h"

namespace viewsphere {
namespace fs = std::filesystem;
namespace {

using Clock = std::chrono::steady_clock;
double SecondsSince(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

std::string Fixed(double value, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, value);
  return buf;
}

int EffectiveThreads(int threads) {
  if (threads > 0) return threads;
  return std::max(1u, std::thread::hardware_concurrency());
}

// Runs fn(k) for k in [0, n) on `threads` workers.
void ParallelFor(size_t n, int threads, const std::function<void(size_t)>& fn) {
  std::atomic<size_t> next{0};
  auto worker = [&] {
    for (size_t k = next++; k < n; k = next++) fn(k);
  };
  std::vector<std::thread> pool;
  const int extra = std::min<int>(threads, static_cast<int>(n)) - 1;
  for (int t = 0; t < extra; ++t) pool.emplace_back(worker);
  worker();
  for (std::thread& t : pool) t.join();
}

// The 8 corners of the object box grown by `margin`, model coordinates.
std::vector<Eigen::Vector3d> BoxCorners(const ObjectVolume& volume, double margin) {
  const Eigen::Vector3d grow = margin * (volume.box_max - volume.box_min);
  const Eigen::Vector3d lo = volume.box_min - grow, hi = volume.box_max + grow;
  std::vector<Eigen::Vector3d> corners;
  for (int k = 0; k < 8; ++k)
    corners.push_back(volume.ToModel(Eigen::Vector3d(k & 1 ? hi.x() : lo.x(), k & 2 ? hi.y() : lo.y(),
                                                     k & 4 ? hi.z() : lo.z())));
  return corners;
}

// Whether a fused/depth point belongs to the object: inside the grown box
// and above the support plane.
bool InObject(const ObjectVolume& volume, const DenseOptions& options, const Eigen::Vector3d& x_model) {
  if (!volume.Contains(x_model, options.box_margin)) return false;
  if (std::isfinite(volume.support_z)) {
    const double height = volume.box_max.z() - volume.box_min.z();
    if (volume.ToObject(x_model).z() < volume.support_z + options.support_margin * height) return false;
  }
  return true;
}

// Zeroes the depths whose points fall outside the object.
void ApplyVolume(const DenseView& view, const ObjectVolume& volume, const DenseOptions& options, DepthNormalMap* map) {
  const Rigid3d world_from_cam = view.cam_from_world.Inverse();
  for (int row = 0; row < map->depth.rows; ++row)
    for (int col = 0; col < map->depth.cols; ++col) {
      float& d = map->depth.at<float>(row, col);
      if (!(d > 0.0f)) continue;
      const Eigen::Vector3d x_cam((col + 0.5 - view.cx) / view.fx * d, (row + 0.5 - view.cy) / view.fy * d, d);
      if (!InObject(volume, options, world_from_cam * x_cam)) {
        d = 0.0f;
        map->normal.at<cv::Vec3f>(row, col) = cv::Vec3f(0.0f, 0.0f, 0.0f);
      }
    }
}

Status WriteLines(const fs::path& path, const std::vector<std::string>& lines) {
  std::string text;
  for (const std::string& line : lines) text += line + "\n";
  return WriteFileDurably(path.string(), std::string_view(text));
}

// The model for the undistorted working-resolution images: PINHOLE cameras
// (one per view, since sizes may differ after rounding), points2D moved with them.
SparseModel WorkspaceModel(const SessionModel& session, const std::vector<DenseView>& views) {
  SparseModel out;
  out.points3D = session.model.points3D;
  camera_id_t next_camera = 1;
  for (const DenseView& view : views) {
    ModelImage image = session.model.images.at(view.image_id);
    const CameraIntrinsics& original = session.model.cameras.at(image.camera_id).intrinsics;
    ModelCamera camera;
    camera.camera_id = next_camera++;
    camera.intrinsics.model = "PINHOLE";
    camera.intrinsics.width = view.width();
    camera.intrinsics.height = view.height();
    camera.intrinsics.params = {view.fx, view.fy, view.cx, view.cy};
    camera.intrinsics.source = original.source;
    image.camera_id = camera.camera_id;
    if (!image.points2D.empty()) {
      // Undistort with the original camera, re-project with the working pinhole.
      std::vector<cv::Point2f> pts, undistorted;
      for (const ModelPoint2D& p : image.points2D)
        pts.emplace_back(static_cast<float>(p.xy.x() - 0.5), static_cast<float>(p.xy.y() - 0.5));
      cv::undistortPoints(pts, undistorted, cv::Mat(original.OpenCvK()), original.DistortionCoeffs());
      for (size_t k = 0; k < pts.size(); ++k)
        image.points2D[k].xy = Eigen::Vector2d(view.fx * undistorted[k].x + view.cx, view.fy * undistorted[k].y + view.cy);
    }
    out.cameras[camera.camera_id] = camera;
    out.images[image.image_id] = image;
  }
  // Points seen only by views that were left out keep their tracks valid:
  // every model image is in `views`.
  return out;
}

StatusOr<DenseSummary> RunColmapCuda(const SessionModel& session, const DenseOptions& options,
                                     const std::function<void(const std::string&)>& progress) {
  const Clock::time_point start = Clock::now();
  DenseSummary summary;
  summary.backend = "colmap-cuda";
  const fs::path dense = fs::path(session.session_dir) / "dense";
  summary.workspace_dir = dense.string();
  summary.fused_path = (dense / "fused.ply").string();
  summary.num_views = static_cast<int>(session.model.images.size());
  std::error_code ec;
  fs::create_directories(dense, ec);
  // image_undistorter resolves names against one folder: link every resolved image into one.
  const fs::path input = dense / "input_images";
  fs::remove_all(input, ec);
  fs::create_directories(input, ec);
  for (const auto& [id, image] : session.model.images) {
    const fs::path link = input / image.name;
    fs::create_directories(link.parent_path(), ec);
    fs::create_symlink(fs::absolute(session.image_paths.at(id)), link, ec);
    if (ec) return Status(StatusCode::kIoError, link.string() + ": cannot link the image: " + ec.message());
  }
  ColmapRunner runner(options.colmap);
  const std::string size = std::to_string(options.max_image_size);
  const std::vector<std::vector<std::string>> steps = {
      {"image_undistorter", "--image_path", input.string(), "--input_path", session.model_dir, "--output_path",
       dense.string(), "--output_type", "COLMAP", "--max_image_size", size},
      {"patch_match_stereo", "--workspace_path", dense.string(), "--workspace_format", "COLMAP",
       "--PatchMatchStereo.max_image_size", size, "--PatchMatchStereo.geom_consistency", "true"},
      {"stereo_fusion", "--workspace_path", dense.string(), "--workspace_format", "COLMAP", "--input_type",
       "geometric", "--output_path", summary.fused_path}};
  for (const std::vector<std::string>& args : steps) {
    if (progress) progress("dense: colmap " + args[0]);
    StatusOr<ColmapRunResult> result = runner.Run(args);
    if (!result.ok()) return result.status();
  }
  StatusOr<open3d::geometry::PointCloud> cloud = ReadCloudPly(summary.fused_path);
  if (!cloud.ok()) return cloud.status();
  summary.num_points = cloud->points_.size();
  if (summary.num_points == 0)
    return Status(StatusCode::kFailedPrecondition,
                  summary.fused_path + ": colmap stereo_fusion fused 0 points; see the colmap logs");
  summary.total_s = SecondsSince(start);
  return summary;
}

}  // namespace

const char* DenseBackendName(DenseBackend backend) {
  switch (backend) {
    case DenseBackend::kAuto: return "auto";
    case DenseBackend::kCpu: return "cpu";
    case DenseBackend::kColmap: return "colmap";
  }
  return "?";
}

Status DenseOptions::Check() const {
  if (max_image_size < 64 || max_image_size > 8192)
    return Status(StatusCode::kInvalidArgument, "dense: --max-image-size must be in [64, 8192]");
  if (threads < 0) return Status(StatusCode::kInvalidArgument, "dense: --threads must be >= 0 (0 = all cores)");
  if (box_margin < 0.0 || support_margin < 0.0 || mask_dilation_px < 0)
    return Status(StatusCode::kInvalidArgument, "dense: margins and mask dilation must be >= 0");
  VS_RETURN_IF_ERROR(view_selection.Check());
  VS_RETURN_IF_ERROR(patch_match.Check());
  VS_RETURN_IF_ERROR(fusion.Check());
  return Status::Ok();
}

bool ColmapHasCuda(const ColmapRunnerOptions& options) {
  ColmapRunnerOptions probe = options;
  probe.timeout = std::chrono::seconds(30);
  probe.log_dir.clear();
  probe.on_line = {};
  StatusOr<ColmapRunResult> result = ColmapRunner(probe).Run({"-h"});
  if (!result.ok()) return false;
  for (const std::string& line : result->tail)
    if (line.find("with CUDA") != std::string::npos) return true;
  return false;
}

StatusOr<DenseView> PrepareDenseView(const SessionModel& session, image_id_t image_id, const DenseOptions& options) {
  const ModelImage& image = session.model.images.at(image_id);
  const CameraIntrinsics& camera = session.model.cameras.at(image.camera_id).intrinsics;
  const std::string& path = session.image_paths.at(image_id);
  cv::Mat full = cv::imread(path, cv::IMREAD_COLOR);
  if (full.empty()) return Status(StatusCode::kCorrupt, path + ": cannot decode the image of model image " + image.name);
  if (full.cols != camera.width || full.rows != camera.height)
    return Status(StatusCode::kCorrupt, path + ": image is " + std::to_string(full.cols) + "x" +
                                            std::to_string(full.rows) + " but its model camera is " +
                                            std::to_string(camera.width) + "x" + std::to_string(camera.height));
  const double scale = std::min(1.0, static_cast<double>(options.max_image_size) / std::max(full.cols, full.rows));
  const cv::Size size(std::max(1, static_cast<int>(std::lround(full.cols * scale))),
                      std::max(1, static_cast<int>(std::lround(full.rows * scale))));
  const CameraIntrinsics scaled = camera.Scaled(size.width, size.height);
  DenseView view;
  view.image_id = image_id;
  view.name = image.name;
  view.cam_from_world = image.cam_from_world;
  view.fx = scaled.fx();
  view.fy = scaled.fy();
  view.cx = scaled.cx();
  view.cy = scaled.cy();
  cv::Mat small;
  if (size == full.size()) small = full;
  else cv::resize(full, small, size, 0, 0, cv::INTER_AREA);
  const std::vector<double> dist = scaled.DistortionCoeffs();
  const bool distorted = std::any_of(dist.begin(), dist.end(), [](double d) { return d != 0.0; });
  cv::Mat map_x, map_y;
  if (distorted) {
    // Same pinhole K out as in: the working view is the undistorted image.
    cv::initUndistortRectifyMap(cv::Mat(scaled.OpenCvK()), dist, cv::Mat(), cv::Mat(scaled.OpenCvK()), size, CV_32FC1,
                                map_x, map_y);
    cv::remap(small, view.color, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  } else {
    view.color = small;
  }
  cv::Mat gray;
  cv::cvtColor(view.color, gray, cv::COLOR_BGR2GRAY);
  gray.convertTo(view.gray, CV_32F, 1.0 / 255.0);

  view.roi = cv::Mat(size, CV_8U, cv::Scalar(255));
  if (session.volume) {
    std::vector<cv::Point> projected;
    double min_z = std::numeric_limits<double>::infinity(), max_z = 0.0;
    bool all_in_front = true;
    for (const Eigen::Vector3d& corner : BoxCorners(*session.volume, options.box_margin)) {
      const Eigen::Vector3d x = view.cam_from_world * corner;
      min_z = std::min(min_z, x.z());
      max_z = std::max(max_z, x.z());
      if (x.z() <= 0.0) {
        all_in_front = false;
        continue;
      }
      projected.emplace_back(static_cast<int>(std::lround(view.fx * x.x() / x.z() + view.cx)),
                             static_cast<int>(std::lround(view.fy * x.y() / x.z() + view.cy)));
    }
    if (!(max_z > 0.0))
      return Status(StatusCode::kFailedPrecondition,
                    image.name + ": the object box is behind the camera; check SESSION/model/object.json");
    view.max_depth = max_z;
    view.min_depth = std::max(min_z, 1e-3 * max_z);
    if (all_in_front) {
      std::vector<cv::Point> hull;
      cv::convexHull(projected, hull);
      view.roi.setTo(0);
      cv::fillConvexPoly(view.roi, hull, cv::Scalar(255));
    }
  } else {
    std::vector<double> depths;
    for (const ModelPoint2D& p : image.points2D) {
      auto it = session.model.points3D.find(p.point3D_id);
      if (it == session.model.points3D.end()) continue;
      const double z = (view.cam_from_world * it->second.xyz).z();
      if (z > 0.0) depths.push_back(z);
    }
    if (depths.size() < 3)
      return Status(StatusCode::kFailedPrecondition,
                    image.name + ": no depth range: SESSION/model/object.json is missing and the image sees fewer "
                                 "than 3 sparse points");
    std::sort(depths.begin(), depths.end());
    view.min_depth = 0.8 * depths[depths.size() * 2 / 100];
    view.max_depth = 1.25 * depths[std::min(depths.size() - 1, depths.size() * 98 / 100)];
  }

  if (options.use_masks) {
    auto it = session.mask_paths.find(image_id);
    if (it != session.mask_paths.end()) {
      cv::Mat mask = cv::imread(it->second, cv::IMREAD_GRAYSCALE);
      if (mask.empty()) return Status(StatusCode::kCorrupt, it->second + ": cannot decode the mask");
      if (mask.size() != full.size())
        return Status(StatusCode::kCorrupt, it->second + ": mask size differs from its image " + path);
      cv::Mat mask_small;
      cv::resize(mask, mask_small, size, 0, 0, cv::INTER_AREA);
      if (distorted) cv::remap(mask_small, mask_small, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
      cv::threshold(mask_small, mask_small, 0, 255, cv::THRESH_BINARY);
      if (options.mask_dilation_px > 0) {
        const int k = 2 * options.mask_dilation_px + 1;
        cv::dilate(mask_small, mask_small, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(k, k)));
      }
      cv::bitwise_and(view.roi, mask_small, view.roi);
    }
  }
  return view;
}

StatusOr<DenseSummary> RunDenseReconstruction(const std::string& session_dir, const DenseOptions& options,
                                              const std::function<void(const std::string&)>& progress) {
  VS_RETURN_IF_ERROR(options.Check());
  const Clock::time_point start = Clock::now();
  auto say = [&progress](const std::string& line) {
    if (progress) progress(line);
  };
  // The cameras are checked once the backend is known: COLMAP's takes any model.
  SessionModelNeeds needs;
  needs.min_images = 2;
  needs.supported_cameras = false;
  StatusOr<SessionModel> loaded = LoadSessionModel(session_dir, needs);
  if (!loaded.ok()) return loaded.status();
  const SessionModel& session = *loaded;
  // Views index cameras and points by id below: a broken model must fail here.
  if (const Status valid = session.model.Validate(); !valid.ok())
    return Status(valid.code(), session.model_dir + ": " + valid.message() + "; re-run the reconstruction");

  if (options.backend != DenseBackend::kCpu) {
    const bool cuda = ColmapHasCuda(options.colmap);
    if (ColmapCancelRequested())
      return Status(StatusCode::kCancelled,
                    "dense: stopped (SIGINT/SIGTERM) while probing colmap; nothing was written");
    if (cuda) {
      say("dense: colmap has CUDA: running image_undistorter, patch_match_stereo, stereo_fusion");
      return RunColmapCuda(session, options, progress);
    }
    if (options.backend == DenseBackend::kColmap)
      return Status(StatusCode::kUnavailable,
                    "dense: the colmap on PATH has no CUDA (patch_match_stereo needs it); use --backend cpu or auto");
  }

  // PrepareDenseView undistorts with CameraIntrinsics: only its models.
  VS_RETURN_IF_ERROR(CheckSessionCameras(session, "dense (CPU backend)"));

  DenseSummary summary;
  summary.backend = "cpu";
  const fs::path dense = fs::path(session_dir) / "dense";
  summary.workspace_dir = dense.string();
  summary.fused_path = (dense / "fused.ply").string();
  summary.num_views = static_cast<int>(session.model.images.size());
  const int threads = EffectiveThreads(options.threads);

  // Load every view (parallel: decoding dominates).
  std::vector<image_id_t> ids;
  for (const auto& [id, image] : session.model.images) ids.push_back(id);
  std::vector<StatusOr<DenseView>> prepared(ids.size(), Status(StatusCode::kInternal, "not prepared"));
  ParallelFor(ids.size(), threads, [&](size_t k) { prepared[k] = PrepareDenseView(session, ids[k], options); });
  std::vector<DenseView> views;
  for (StatusOr<DenseView>& view : prepared) {
    if (!view.ok()) return view.status();
    views.push_back(std::move(view).value());
  }
  summary.width = views[0].width();
  summary.height = views[0].height();
  summary.load_s = SecondsSince(start);
  say("dense: " + std::to_string(views.size()) + " views at " + std::to_string(summary.width) + "x" +
      std::to_string(summary.height) + " loaded in " + Fixed(summary.load_s, 1) + " s, " + std::to_string(threads) +
      " threads");

  std::map<image_id_t, size_t> index_of;
  for (size_t k = 0; k < views.size(); ++k) index_of[views[k].image_id] = k;
  std::optional<Eigen::Vector3d> center;
  if (session.volume) center = session.volume->center;
  const auto selected = SelectSourceViews(session.model, options.view_selection, center);
  std::vector<std::vector<size_t>> neighbors(views.size());
  for (size_t k = 0; k < views.size(); ++k)
    for (image_id_t id : selected.at(views[k].image_id)) neighbors[k].push_back(index_of.at(id));

  // PatchMatch per view.
  const Clock::time_point pm_start = Clock::now();
  std::vector<DepthNormalMap> maps(views.size());
  std::mutex progress_mutex;
  std::atomic<int> done{0};
  ParallelFor(views.size(), threads, [&](size_t k) {
    const Clock::time_point view_start = Clock::now();
    if (neighbors[k].empty()) {
      maps[k].depth = cv::Mat::zeros(views[k].gray.size(), CV_32F);
      maps[k].normal = cv::Mat::zeros(views[k].gray.size(), CV_32FC3);
      maps[k].cost = cv::Mat(views[k].gray.size(), CV_32F, cv::Scalar(2.0f));
    } else {
      std::vector<const DenseView*> sources;
      for (size_t j : neighbors[k]) sources.push_back(&views[j]);
      maps[k] = RunPatchMatch(views[k], sources, options.patch_match);
      if (session.volume) ApplyVolume(views[k], *session.volume, options, &maps[k]);
    }
    const int valid = cv::countNonZero(maps[k].depth > 0.0f);
    const int roi = cv::countNonZero(views[k].roi);
    const int n = ++done;
    std::lock_guard<std::mutex> lock(progress_mutex);
    say("dense: view " + std::to_string(n) + "/" + std::to_string(views.size()) + " " + views[k].name + ": " +
        (neighbors[k].empty() ? std::string("no source views, skipped")
                              : std::to_string(valid) + "/" + std::to_string(roi) + " ROI pixels with depth, " +
                                    std::to_string(neighbors[k].size()) + " sources, " +
                                    Fixed(SecondsSince(view_start), 2) + " s"));
  });
  summary.patch_match_s = SecondsSince(pm_start);

  // Geometric consistency against the neighbours' maps.
  const Clock::time_point filter_start = Clock::now();
  std::vector<DepthNormalMap> geometric(views.size());
  ParallelFor(views.size(), threads, [&](size_t k) {
    geometric[k] = FilterGeometricConsistency(k, views, maps, neighbors[k], options.fusion);
  });
  for (const DepthNormalMap& map : geometric)
    if (cv::countNonZero(map.depth > 0.0f) > 0) ++summary.num_views_with_depth;
  summary.filter_s = SecondsSince(filter_start);
  say("dense: geometric check: " + std::to_string(summary.num_views_with_depth) + "/" + std::to_string(views.size()) +
      " views keep depth (" + Fixed(summary.filter_s, 1) + " s)");
  if (summary.num_views_with_depth == 0)
    return Status(StatusCode::kFailedPrecondition,
                  session_dir + ": no view has consistent depth; the views may not overlap, or the object box "
                                "(model/object.json) may be wrong");

  // COLMAP workspace.
  const Clock::time_point write_start = Clock::now();
  std::error_code ec;
  const fs::path stereo = dense / "stereo";
  for (const fs::path& dir : {dense / "images", dense / "sparse", stereo / "depth_maps", stereo / "normal_maps"}) {
    fs::create_directories(dir, ec);
    if (ec) return Status(StatusCode::kIoError, dir.string() + ": cannot create: " + ec.message());
  }
  std::vector<std::string> fusion_cfg, patch_match_cfg;
  for (size_t k = 0; k < views.size(); ++k) {
    const fs::path image_path = dense / "images" / views[k].name;
    fs::create_directories(image_path.parent_path(), ec);
    // cv::imwrite picks the format by the extension, which the temp name keeps.
    VS_RETURN_IF_ERROR(WriteFileDurably(image_path.string(), [&](const std::string& temp) {
      if (!cv::imwrite(temp, views[k].color))
        return Status(StatusCode::kIoError, image_path.string() + ": cannot write the undistorted image");
      return Status::Ok();
    }));
    const std::string file = views[k].name + ".geometric.bin";
    for (const fs::path& dir : {stereo / "depth_maps", stereo / "normal_maps"})
      fs::create_directories((dir / file).parent_path(), ec);
    VS_RETURN_IF_ERROR(WriteColmapArray((stereo / "depth_maps" / file).string(), geometric[k].depth));
    VS_RETURN_IF_ERROR(WriteColmapArray((stereo / "normal_maps" / file).string(), geometric[k].normal));
    if (options.write_photometric) {
      const std::string photometric = views[k].name + ".photometric.bin";
      VS_RETURN_IF_ERROR(WriteColmapArray((stereo / "depth_maps" / photometric).string(), maps[k].depth));
      VS_RETURN_IF_ERROR(WriteColmapArray((stereo / "normal_maps" / photometric).string(), maps[k].normal));
    }
    fusion_cfg.push_back(views[k].name);
    std::string sources;
    for (size_t j : neighbors[k]) sources += (sources.empty() ? "" : ", ") + views[j].name;
    patch_match_cfg.push_back(views[k].name);
    patch_match_cfg.push_back(sources.empty() ? "__auto__, 0" : sources);
  }
  VS_RETURN_IF_ERROR(WriteSparseModel(WorkspaceModel(session, views), (dense / "sparse").string(), ModelFormat::kBinary));
  VS_RETURN_IF_ERROR(WriteLines(stereo / "fusion.cfg", fusion_cfg));
  VS_RETURN_IF_ERROR(WriteLines(stereo / "patch-match.cfg", patch_match_cfg));
  summary.write_s = SecondsSince(write_start);

  // Fusion.
  const Clock::time_point fusion_start = Clock::now();
  PointCloudData cloud = FuseDepthMaps(views, geometric, neighbors, options.fusion);
  summary.num_points = cloud.size();
  summary.fusion_s = SecondsSince(fusion_start);
  if (cloud.size() == 0)
    return Status(StatusCode::kFailedPrecondition, session_dir + ": fusion produced no points; lower "
                                                                "--min-consistent or check the model");
  open3d::geometry::PointCloud out;
  for (size_t k = 0; k < cloud.size(); ++k) {
    out.points_.push_back(cloud.points[k].cast<double>());
    out.normals_.push_back(cloud.normals[k].cast<double>());
    out.colors_.push_back(Eigen::Vector3d(cloud.colors[k][0], cloud.colors[k][1], cloud.colors[k][2]) / 255.0);
  }
  VS_RETURN_IF_ERROR(WriteCloudPly(summary.fused_path, out));
  summary.total_s = SecondsSince(start);
  say("dense: fused " + std::to_string(cloud.size()) + " points into " + summary.fused_path + " (" +
      Fixed(summary.fusion_s, 1) + " s); total " + Fixed(summary.total_s, 1) + " s");
  return summary;
}

}  // namespace viewsphere
