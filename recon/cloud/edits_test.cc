// Manual edits on constructed clouds: exact box and polygon selections against
// known geometry and a known camera, plane removal, undo/redo, the edit-list
// JSON (round trip, replay, errors), keep_masks against exact silhouettes of
// a sphere on a table, and the PLY writer.
#include "recon/cloud/edits.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <random>
#include <set>
#include <tuple>

#include <gtest/gtest.h>
#include <open3d/geometry/PointCloud.h>
#include <open3d/geometry/TriangleMesh.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "recon/cloud/ply.h"
#include "recon/cloud/session.h"

namespace viewsphere {
namespace {
namespace fs = std::filesystem;
using open3d::geometry::PointCloud;

std::shared_ptr<PointCloud> CloudOf(const std::vector<Eigen::Vector3d>& points) {
  auto cloud = std::make_shared<PointCloud>();
  cloud->points_ = points;
  for (size_t i = 0; i < points.size(); ++i) {
    cloud->colors_.emplace_back((i % 7) / 7.0, 0.5, 1.0);
    cloud->normals_.push_back(Eigen::Vector3d::UnitZ());
  }
  return cloud;
}

TEST(DeleteBox, RemovesExactlyThePointsInsideARotatedBox) {
  DeleteBoxEdit box;
  box.center = Eigen::Vector3d(0.3, -0.2, 1.5);
  box.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()));
  box.half_size = Eigen::Vector3d(0.1, 0.2, 0.05);
  // Points on a grid in the box frame: inside when every |coordinate| is at
  // most 90 % of the half size, outside when one is at least 110 %.
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  std::vector<Eigen::Vector3d> points;
  std::set<size_t> inside;
  while (points.size() < 5000) {
    const Eigen::Vector3d unit(u(rng), u(rng), u(rng));  // in half sizes
    const double m = unit.cwiseAbs().maxCoeff();
    if (m > 0.9 && m < 1.1) continue;
    if (m <= 0.9) inside.insert(points.size());
    points.push_back(box.center + box.rotation * unit.cwiseProduct(box.half_size));
  }
  ASSERT_GT(inside.size(), 100u);
  CloudEditor editor(CloudOf(points));
  auto removed = editor.Apply(box, EditContext());
  ASSERT_TRUE(removed.ok()) << removed.status().ToString();
  EXPECT_EQ(*removed, inside.size());
  const std::vector<size_t> removed_indices = editor.applied().back().removed;
  EXPECT_EQ(std::set<size_t>(removed_indices.begin(), removed_indices.end()), inside);
  EXPECT_EQ(editor.num_points(), points.size() - inside.size());
}

// One PINHOLE camera 640x480 looking down +z of the world from the origin.
SparseModel OneCameraModel(const Rigid3d& cam_from_world) {
  SparseModel model;
  ModelCamera camera;
  camera.camera_id = 1;
  camera.intrinsics.model = "PINHOLE";
  camera.intrinsics.width = 640;
  camera.intrinsics.height = 480;
  camera.intrinsics.params = {500.0, 500.0, 320.0, 240.0};
  model.cameras[1] = camera;
  ModelImage image;
  image.image_id = 1;
  image.camera_id = 1;
  image.name = "0001.jpg";
  image.cam_from_world = cam_from_world;
  model.images[1] = image;
  return model;
}

TEST(PolygonEdit, DeleteAndKeepAgainstAKnownCamera) {
  const Rigid3d cam_from_world = LookAt(Eigen::Vector3d(1, 2, 3), Eigen::Vector3d(0, 0, 0), Eigen::Vector3d::UnitZ());
  const SparseModel model = OneCameraModel(cam_from_world);
  const Rigid3d world_from_cam = cam_from_world.Inverse();
  // A triangle in pixels; points back-projected from pixels clearly inside
  // (barycentric coordinates all >= 0.05) or clearly outside (one <= -0.05)
  // at random depths, plus points behind the camera.
  const std::vector<Eigen::Vector2d> triangle = {{100, 80}, {560, 150}, {250, 420}};
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> px(0.0, 640.0), py(0.0, 480.0), depth(0.5, 6.0);
  std::vector<Eigen::Vector3d> points;
  std::set<size_t> inside, behind;
  const Eigen::Vector2d a = triangle[0], b = triangle[1], c = triangle[2];
  const double area = (b - a).x() * (c - a).y() - (b - a).y() * (c - a).x();
  while (points.size() < 4000) {
    const Eigen::Vector2d p(px(rng), py(rng));
    const double l1 = ((b - p).x() * (c - p).y() - (b - p).y() * (c - p).x()) / area;
    const double l2 = ((c - p).x() * (a - p).y() - (c - p).y() * (a - p).x()) / area;
    const double l3 = 1.0 - l1 - l2;
    const double lmin = std::min({l1, l2, l3});
    if (lmin > -0.05 && lmin < 0.05) continue;
    const double z = depth(rng);
    const Eigen::Vector3d x_cam((p.x() - 320.0) / 500.0 * z, (p.y() - 240.0) / 500.0 * z, z);
    if (lmin >= 0.05) inside.insert(points.size());
    points.push_back(world_from_cam * x_cam);
    if (points.size() % 10 == 0) {
      // The mirror image behind the camera projects to the same pixel.
      behind.insert(points.size());
      points.push_back(world_from_cam * (-x_cam));
    }
  }
  ASSERT_GT(inside.size(), 500u);
  auto cloud = CloudOf(points);
  EditContext context;
  context.model = &model;

  CloudEditor editor(cloud);
  PolygonEdit edit;
  edit.image_name = "0001.jpg";
  edit.polygon_px = triangle;
  auto removed = editor.Apply(edit, context);
  ASSERT_TRUE(removed.ok()) << removed.status().ToString();
  const auto& deleted = editor.applied().back().removed;
  EXPECT_EQ(std::set<size_t>(deleted.begin(), deleted.end()), inside);

  CloudEditor keeper(cloud);
  edit.keep_inside = true;
  ASSERT_TRUE(keeper.Apply(edit, context).ok());
  const std::vector<size_t> kept = keeper.KeptIndices();
  EXPECT_EQ(std::set<size_t>(kept.begin(), kept.end()), inside);
  // The mirrored points behind the camera project to their twin's pixel
  // (inside for many); the equalities above say none was deleted or kept.
  ASSERT_GT(behind.size(), 100u);

  // Errors: unknown image, no model.
  edit.image_name = "nope.jpg";
  auto unknown = keeper.Apply(edit, context);
  ASSERT_FALSE(unknown.ok());
  EXPECT_EQ(unknown.status().code(), StatusCode::kNotFound);
  EXPECT_NE(unknown.status().message().find("nope.jpg"), std::string::npos);
  edit.image_name = "0001.jpg";
  EXPECT_EQ(keeper.Apply(edit, EditContext()).status().code(), StatusCode::kFailedPrecondition);
  EXPECT_EQ(keeper.applied().size(), 1u);  // failed edits change nothing
}

TEST(DeletePlane, AutomaticPlaneOnNoisyTableWithSphere) {
  // Table: the tilted plane n.x + d = 0 with Gaussian noise; a sphere resting above it.
  const Eigen::Vector3d n = Eigen::Vector3d(0.1, -0.2, 1.0).normalized();
  const double d = -0.3;
  const Eigen::Vector3d u = n.unitOrthogonal(), v = n.cross(u);
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  std::normal_distribution<double> noise(0.0, 0.002);
  std::vector<Eigen::Vector3d> points;
  std::vector<int> is_table;
  const Eigen::Vector3d on_plane = -d * n;
  for (int i = 0; i < 20000; ++i) {
    points.push_back(on_plane + uniform(rng) * u + uniform(rng) * v + noise(rng) * n);
    is_table.push_back(1);
  }
  const Eigen::Vector3d sphere_center = on_plane + 0.32 * n;
  for (int i = 0; i < 10000; ++i) {
    Eigen::Vector3d dir(noise(rng), noise(rng), noise(rng));
    points.push_back(sphere_center + 0.3 * dir.normalized());
    is_table.push_back(0);
  }
  auto cloud = CloudOf(points);
  CleanupOptions options;
  options.crop_to_volume = false;
  options.remove_outliers = false;
  options.keep_central_components = false;
  auto result = AutomaticCleanup(*cloud, nullptr, options);
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  ASSERT_TRUE(result->plane.has_value());
  const Eigen::Vector3d found = result->plane->head<3>();
  EXPECT_GT(std::abs(found.dot(n)), std::cos(0.5 * M_PI / 180.0));
  EXPECT_NEAR(std::abs((*result->plane)[3]), std::abs(d), 0.002);
  size_t table_kept = 0, sphere_kept = 0;
  for (size_t i : result->kept) (is_table[i] ? table_kept : sphere_kept)++;
  EXPECT_LT(table_kept, 200u);       // < 1 % of the table survives
  EXPECT_GT(sphere_kept, 9800u);     // the sphere touches the table only at its bottom

  // The manual edit with the true plane removes the table band and what lies below.
  CloudEditor editor(cloud);
  DeletePlaneEdit plane;
  plane.plane = Eigen::Vector4d(n.x(), n.y(), n.z(), d) * 3.0;  // normalised when applied
  plane.distance = 0.008;
  plane.below = true;
  auto removed = editor.Apply(plane, EditContext());
  ASSERT_TRUE(removed.ok());
  size_t expected = 0;
  for (const Eigen::Vector3d& p : points) expected += n.dot(p) + d <= 0.008;
  EXPECT_EQ(*removed, expected);
  EXPECT_GT(*removed, 19990u);
}

TEST(CloudEditor, UndoRestoresExactlyAndRedoReapplies) {
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < 3000; ++i) points.emplace_back(u(rng), u(rng), u(rng));
  auto cloud = CloudOf(points);
  CloudEditor editor(cloud);
  DeleteBoxEdit box1;
  box1.half_size = Eigen::Vector3d(0.5, 0.5, 0.5);
  DeleteBoxEdit box2;
  box2.center = Eigen::Vector3d(0.5, 0.5, 0.5);
  box2.half_size = Eigen::Vector3d(0.4, 0.4, 0.4);  // overlaps box1: only what is left counts
  DeletePlaneEdit plane;
  plane.plane = Eigen::Vector4d(1, 0, 0, -0.8);
  plane.distance = 0.0;
  plane.below = true;  // removes x <= 0.8
  ASSERT_TRUE(editor.Apply(box1, EditContext()).ok());
  const std::vector<size_t> after_one = editor.KeptIndices();
  ASSERT_TRUE(editor.Apply(box2, EditContext()).ok());
  const std::vector<size_t> after_two = editor.KeptIndices();
  ASSERT_TRUE(editor.Apply(plane, EditContext()).ok());
  EXPECT_LT(editor.num_points(), after_two.size());
  EXPECT_LT(after_two.size(), after_one.size());

  EXPECT_TRUE(editor.Undo());
  EXPECT_EQ(editor.KeptIndices(), after_two);
  EXPECT_TRUE(editor.Undo());
  EXPECT_EQ(editor.KeptIndices(), after_one);
  EXPECT_TRUE(editor.Redo());
  EXPECT_EQ(editor.KeptIndices(), after_two);
  EXPECT_TRUE(editor.Undo());
  EXPECT_TRUE(editor.Undo());
  EXPECT_FALSE(editor.Undo());
  EXPECT_EQ(editor.num_points(), points.size());
  const auto restored = editor.Result();
  ASSERT_EQ(restored->points_.size(), points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    ASSERT_EQ(restored->points_[i], cloud->points_[i]);
    ASSERT_EQ(restored->colors_[i], cloud->colors_[i]);
  }
  // A new edit after undo drops the redo stack.
  EXPECT_TRUE(editor.CanRedo());
  ASSERT_TRUE(editor.Apply(box2, EditContext()).ok());
  EXPECT_FALSE(editor.CanRedo());
  EXPECT_EQ(editor.Edits().size(), 1u);
}

// The GUI's lasso is drawn in its own pinhole view: the same camera given as
// a view selects exactly what the model image's camera selects, and the view
// round-trips through the edit list.
TEST(PolygonEdit, AViewCameraSelectsWhatTheSameModelCameraSelects) {
  const Rigid3d cam_from_world = LookAt(Eigen::Vector3d(2, -1, 1.5), Eigen::Vector3d(0, 0, 0), Eigen::Vector3d::UnitZ());
  const SparseModel model = OneCameraModel(cam_from_world);
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < 6000; ++i) points.emplace_back(u(rng), u(rng), u(rng));
  auto cloud = CloudOf(points);
  EditContext context;
  context.model = &model;
  PolygonEdit by_image;
  by_image.image_name = "0001.jpg";
  by_image.polygon_px = {{120, 90}, {520, 110}, {470, 400}, {200, 360}};
  PolygonEdit by_view = by_image;
  by_view.image_name.clear();
  by_view.view = PolygonView{cam_from_world, 500.0, Eigen::Vector2d(320.0, 240.0)};
  for (bool keep : {false, true}) {
    by_image.keep_inside = by_view.keep_inside = keep;
    CloudEditor a(cloud), b(cloud);
    ASSERT_TRUE(a.Apply(by_image, context).ok());
    // A view needs no model.
    ASSERT_TRUE(b.Apply(by_view, EditContext()).ok());
    EXPECT_EQ(a.KeptIndices(), b.KeptIndices());
    EXPECT_GT(a.num_points(), 300u);
    EXPECT_LT(a.num_points(), 5700u);
  }
  const std::string json = EditListToJson({by_view});
  auto parsed = ParseEditList(json, "edits.json");
  ASSERT_TRUE(parsed.ok()) << parsed.status().ToString();
  EXPECT_EQ(EditListToJson(*parsed), json);
  CloudEditor replay(cloud), direct(cloud);
  ASSERT_TRUE(replay.Apply(parsed->front(), EditContext()).ok());
  ASSERT_TRUE(direct.Apply(by_view, EditContext()).ok());
  EXPECT_EQ(replay.KeptIndices(), direct.KeptIndices());

  auto both = ParseEditList(R"({"edits": [{"op": "delete_polygon", "image": "a.jpg", "view": {},
      "polygon_px": [[0, 0], [1, 0], [1, 1]]}]})", "e.json");
  ASSERT_FALSE(both.ok());
  EXPECT_NE(both.status().message().find("exactly one"), std::string::npos) << both.status().message();
  auto bad_focal = ParseEditList(R"({"edits": [{"op": "delete_polygon", "view": {"cam_from_model":
      {"rotation_wxyz": [1, 0, 0, 0], "translation": [0, 0, 0]}, "focal_px": -3, "principal_px": [1, 1]},
      "polygon_px": [[0, 0], [1, 0], [1, 1]]}]})", "e.json");
  ASSERT_FALSE(bad_focal.ok());
  EXPECT_NE(bad_focal.status().message().find("focal_px"), std::string::npos) << bad_focal.status().message();
}

// --- keep_masks ---

// A sphere (the object) resting on a table, seen by two rings of PINHOLE
// cameras whose masks are the sphere's exact silhouettes.
struct MaskScene {
  static constexpr double kRadius = 0.3;
  static constexpr int kWidth = 320;
  static constexpr int kHeight = 240;
  static constexpr double kFocal = 300.0;
  SparseModel model;
  SessionMasks masks;

  MaskScene() {
    ModelCamera camera;
    camera.camera_id = 1;
    camera.intrinsics.model = "PINHOLE";
    camera.intrinsics.width = kWidth;
    camera.intrinsics.height = kHeight;
    camera.intrinsics.params = {kFocal, kFocal, kWidth / 2.0, kHeight / 2.0};
    model.cameras[1] = camera;
    image_id_t id = 1;
    for (const auto& [views, elevation_deg] : std::vector<std::pair<int, double>>{{12, 25.0}, {6, 55.0}}) {
      for (int k = 0; k < views; ++k) {
        const double azimuth = 2.0 * M_PI * (k + 0.5 * (elevation_deg > 30.0)) / views;
        const double elevation = elevation_deg * M_PI / 180.0;
        const Eigen::Vector3d eye = 3.0 * Eigen::Vector3d(std::cos(elevation) * std::cos(azimuth),
                                                          std::cos(elevation) * std::sin(azimuth), std::sin(elevation));
        ModelImage image;
        image.image_id = id;
        image.camera_id = 1;
        image.name = "view" + std::to_string(id) + ".jpg";
        image.cam_from_world = LookAt(eye, Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ());
        model.images[id] = image;
        masks[image.name] = ImageMask{"masks/" + image.name + ".png", Silhouette(image.cam_from_world)};
        ++id;
      }
    }
  }

  // 255 where the ray through the pixel's centre meets the sphere.
  static cv::Mat Silhouette(const Rigid3d& cam_from_world) {
    const Rigid3d world_from_cam = cam_from_world.Inverse();
    const Eigen::Vector3d eye = world_from_cam.translation;
    cv::Mat mask(kHeight, kWidth, CV_8UC1, cv::Scalar(0));
    for (int r = 0; r < kHeight; ++r) {
      for (int c = 0; c < kWidth; ++c) {
        const Eigen::Vector3d pixel_ray((c + 0.5 - kWidth / 2.0) / kFocal, (r + 0.5 - kHeight / 2.0) / kFocal, 1.0);
        const Eigen::Vector3d ray = (world_from_cam.rotation * pixel_ray).normalized();
        const double t = -eye.dot(ray);
        if (t > 0.0 && (eye + t * ray).norm() <= kRadius) mask.at<uint8_t>(r, c) = 255;
      }
    }
    return mask;
  }

  // Pixel of `x` in image `id`; nullopt behind the camera.
  std::optional<Eigen::Vector2d> Project(image_id_t id, const Eigen::Vector3d& x) const {
    const Eigen::Vector3d x_cam = model.images.at(id).cam_from_world * x;
    if (x_cam.z() <= 0.0) return std::nullopt;
    return Eigen::Vector2d(kFocal * x_cam.head<2>() / x_cam.z() + Eigen::Vector2d(kWidth / 2.0, kHeight / 2.0));
  }
};

// Object points on the sphere; background on the table around it (1.5 to 5
// radii from its axis) and in the air around it (beyond 2 radii).
struct MaskCloud {
  std::vector<Eigen::Vector3d> points;
  std::vector<char> object;
  MaskCloud() {
    std::mt19937 rng(21);
    std::normal_distribution<double> gauss(0.0, 1.0);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    const double r = MaskScene::kRadius;
    while (points.size() < 6000) {
      points.push_back(r * Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng)).normalized());
      object.push_back(1);
    }
    while (points.size() < 9000) {
      const Eigen::Vector3d x(1.5 * u(rng), 1.5 * u(rng), -r);
      const double radial = x.head<2>().norm();
      if (radial < 1.5 * r || radial > 5.0 * r) continue;
      points.push_back(x);
      object.push_back(0);
    }
    while (points.size() < 10000) {
      const Eigen::Vector3d x = 1.2 * Eigen::Vector3d(u(rng), u(rng), u(rng));
      if (x.norm() < 2.0 * r) continue;
      points.push_back(x);
      object.push_back(0);
    }
  }
  size_t Count(bool of_object) const { return std::count(object.begin(), object.end(), of_object ? 1 : 0); }
  // Object and background points among `kept`.
  std::pair<size_t, size_t> KeptCounts(const std::vector<size_t>& kept) const {
    size_t on_object = 0;
    for (size_t i : kept) on_object += object[i];
    return {on_object, kept.size() - on_object};
  }
};

TEST(MaskEdit, RemovesTheBackgroundAndKeepsTheObject) {
  const MaskScene scene;
  const MaskCloud input;
  EditContext context;
  context.model = &scene.model;
  context.masks = &scene.masks;
  std::vector<std::string> said;
  context.progress = [&](const std::string& line) { said.push_back(line); };
  SessionMasks before;
  for (const auto& [name, mask] : scene.masks) before[name] = ImageMask{mask.path, mask.mask.clone()};
  CloudEditor editor(CloudOf(input.points));
  const auto start = std::chrono::steady_clock::now();
  auto removed = editor.Apply(MaskEdit(), context);
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  ASSERT_TRUE(removed.ok()) << removed.status().ToString();
  const auto [object_kept, background_kept] = input.KeptCounts(editor.KeptIndices());
  std::fprintf(stderr, "keep_masks: kept %zu of %zu object points, %zu of %zu background points (%zu points x %zu "
               "views in %.1f ms)\n", object_kept, input.Count(true), background_kept, input.Count(false),
               input.points.size(), scene.masks.size(), ms);
  EXPECT_GE(object_kept, 0.99 * input.Count(true));
  EXPECT_LE(background_kept, 0.02 * input.Count(false));
  ASSERT_EQ(said.size(), 1u);
  EXPECT_NE(said[0].find("18 masks"), std::string::npos) << said[0];

  // A point no masked view sees in its image is kept.
  std::vector<Eigen::Vector3d> unseen = {Eigen::Vector3d(0.0, 0.0, 30.0)};
  for (size_t i = 0; i < 10; ++i) unseen.push_back(input.points[i]);
  for (image_id_t id = 1; id <= 18; ++id) {
    const std::optional<Eigen::Vector2d> p = scene.Project(id, unseen[0]);
    ASSERT_FALSE(p && p->x() >= 0 && p->x() < MaskScene::kWidth && p->y() >= 0 && p->y() < MaskScene::kHeight) << id;
  }
  CloudEditor unseen_editor(CloudOf(unseen));
  MaskEdit strict;
  strict.max_background_fraction = 0.0;
  strict.min_background_views = 1;
  ASSERT_TRUE(unseen_editor.Apply(strict, context).ok());
  EXPECT_EQ(unseen_editor.KeptIndices().front(), 0u);
  // The dilation works on copies: the context's masks are as they were.
  for (const auto& [name, mask] : scene.masks)
    EXPECT_EQ(cv::norm(mask.mask, before.at(name).mask, cv::NORM_INF), 0.0) << name;
}

TEST(MaskEdit, AFewViewsOfManyOnBackgroundKeepThePoint) {
  MaskScene scene;
  const MaskCloud input;
  // Holes in the masks of views 1 and 2 (neighbours on the lower ring) around
  // where the sphere's point between them projects: as wrong masks would be.
  const double elevation = 25.0 * M_PI / 180.0, azimuth = M_PI / 12.0;
  const Eigen::Vector3d facing = MaskScene::kRadius * Eigen::Vector3d(std::cos(elevation) * std::cos(azimuth),
                                                                       std::cos(elevation) * std::sin(azimuth),
                                                                       std::sin(elevation));
  std::map<image_id_t, cv::Rect> holes;
  for (image_id_t id : {1, 2}) {
    const Eigen::Vector2d centre = *scene.Project(id, facing);
    holes[id] = cv::Rect(static_cast<int>(centre.x()) - 10, static_cast<int>(centre.y()) - 10, 21, 21);
    ImageMask& mask = scene.masks.at("view" + std::to_string(id) + ".jpg");
    mask.mask = mask.mask.clone();
    mask.mask(holes[id]).setTo(0);
  }
  // Inside a hole by more than the dilation and a pixel (margin 3), or
  // outside it by as much (margin -3).
  const auto in_hole = [&](image_id_t id, const Eigen::Vector3d& x, int margin) {
    const std::optional<Eigen::Vector2d> p = scene.Project(id, x);
    const cv::Rect& h = holes.at(id);
    return p && p->x() > h.x + margin && p->x() < h.x + h.width - margin && p->y() > h.y + margin &&
           p->y() < h.y + h.height - margin;
  };
  std::vector<size_t> in_one, in_both;
  for (size_t i = 0; i < input.points.size(); ++i) {
    if (!input.object[i]) continue;
    const Eigen::Vector3d& x = input.points[i];
    if (in_hole(1, x, 3) && in_hole(2, x, 3)) in_both.push_back(i);
    if ((in_hole(1, x, 3) && !in_hole(2, x, -3)) || (in_hole(2, x, 3) && !in_hole(1, x, -3))) in_one.push_back(i);
  }
  ASSERT_GT(in_one.size(), 20u);
  ASSERT_GT(in_both.size(), 20u);
  EditContext context;
  context.model = &scene.model;
  context.masks = &scene.masks;
  const auto kept_after = [&](const MaskEdit& edit) {
    CloudEditor editor(CloudOf(input.points));
    EXPECT_TRUE(editor.Apply(edit, context).ok());
    const std::vector<size_t> kept = editor.KeptIndices();
    const auto is_kept = [&](size_t i) { return std::binary_search(kept.begin(), kept.end(), i); };
    return std::make_pair(std::count_if(in_one.begin(), in_one.end(), is_kept),
                          std::count_if(in_both.begin(), in_both.end(), is_kept));
  };
  // The defaults: 1 or 2 background views of the ~18 that see a point keep it.
  auto [one, both] = kept_after(MaskEdit());
  EXPECT_EQ(one, static_cast<long>(in_one.size()));
  EXPECT_EQ(both, static_cast<long>(in_both.size()));
  // A lower fraction removes the points 2 views call background (2 > 0.1 x 18),
  // min_background_views still keeps those of 1 view.
  MaskEdit low_fraction;
  low_fraction.max_background_fraction = 0.1;
  std::tie(one, both) = kept_after(low_fraction);
  EXPECT_EQ(one, static_cast<long>(in_one.size()));
  EXPECT_EQ(both, 0);
  // And one view suffices with min_background_views 1 and no fraction.
  MaskEdit one_view;
  one_view.max_background_fraction = 0.0;
  one_view.min_background_views = 1;
  std::tie(one, both) = kept_after(one_view);
  EXPECT_EQ(one, 0);
  EXPECT_EQ(both, 0);
  // With view 1's mask alone, its hole is all the background a point gets
  // (1 of 1 views): min_background_views keeps it, 1 removes it.
  const SessionMasks only_view1 = {{"view1.jpg", scene.masks.at("view1.jpg")}};
  context.masks = &only_view1;
  std::tie(one, both) = kept_after(MaskEdit());
  EXPECT_EQ(one, static_cast<long>(in_one.size()));
  EXPECT_EQ(both, static_cast<long>(in_both.size()));
  MaskEdit single;
  single.min_background_views = 1;
  std::tie(one, both) = kept_after(single);
  EXPECT_LT(one, static_cast<long>(in_one.size()));  // those in view 1's hole
  EXPECT_EQ(both, 0);
}

TEST(MaskEdit, DilationToleratesTightMasks) {
  MaskScene scene;
  const MaskCloud input;
  // Masks 2 px tight: every view calls the sphere's rim background.
  const cv::Mat kernel = cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(5, 5));
  for (auto& [name, mask] : scene.masks) cv::erode(mask.mask, mask.mask, kernel);
  EditContext context;
  context.model = &scene.model;
  context.masks = &scene.masks;
  MaskEdit edit;
  edit.max_background_fraction = 0.0;
  edit.min_background_views = 1;
  edit.dilate_px = 0;
  CloudEditor tight(CloudOf(input.points));
  ASSERT_TRUE(tight.Apply(edit, context).ok());
  const size_t tight_object = input.KeptCounts(tight.KeptIndices()).first;
  edit.dilate_px = 4;
  CloudEditor tolerant(CloudOf(input.points));
  ASSERT_TRUE(tolerant.Apply(edit, context).ok());
  const size_t tolerant_object = input.KeptCounts(tolerant.KeptIndices()).first;
  std::fprintf(stderr, "tight masks, any background view removes: object kept %zu (0 px), %zu (4 px) of %zu\n",
               tight_object, tolerant_object, input.Count(true));
  EXPECT_LT(tight_object, 0.9 * input.Count(true));
  EXPECT_EQ(tolerant_object, input.Count(true));
}

TEST(MaskEdit, MissingMasksAndWrongSizesAreClearErrors) {
  MaskScene scene;
  const MaskCloud input;
  CloudEditor editor(CloudOf(input.points));
  EditContext context;
  context.model = &scene.model;
  auto none = editor.Apply(MaskEdit(), context);
  ASSERT_FALSE(none.ok());
  EXPECT_EQ(none.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(none.status().message().find("viewsphere segment SESSION"), std::string::npos) << none.status().message();
  const SessionMasks empty;
  context.masks = &empty;
  EXPECT_EQ(editor.Apply(MaskEdit(), context).status().code(), StatusCode::kFailedPrecondition);

  scene.masks.at("view7.jpg").mask = cv::Mat(80, 100, CV_8UC1, cv::Scalar(255));
  context.masks = &scene.masks;
  auto wrong = editor.Apply(MaskEdit(), context);
  ASSERT_FALSE(wrong.ok());
  EXPECT_EQ(wrong.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(wrong.status().message().find("masks/view7.jpg.png"), std::string::npos) << wrong.status().message();
  EXPECT_NE(wrong.status().message().find("100x80"), std::string::npos) << wrong.status().message();
  EXPECT_NE(wrong.status().message().find("320x240"), std::string::npos) << wrong.status().message();
  EXPECT_EQ(editor.applied().size(), 0u);  // failed edits change nothing
  EXPECT_EQ(editor.num_points(), input.points.size());

  MaskEdit bad;
  bad.dilate_px = -1;
  EXPECT_EQ(editor.Apply(bad, context).status().code(), StatusCode::kInvalidArgument);
}

TEST(MaskEdit, SessionMasksAreReadForTheModelImages) {
  const std::string dir = (fs::temp_directory_path() / ("vs_masks_" + std::to_string(::getpid()))).string();
  fs::remove_all(dir);
  const SparseModel model = OneCameraModel(Rigid3d());
  auto no_folder = ReadSessionMasks(dir, model);
  ASSERT_TRUE(no_folder.ok()) << no_folder.status().ToString();
  EXPECT_TRUE(no_folder->empty());
  fs::create_directories(dir + "/masks");
  cv::Mat mask(480, 640, CV_8UC1, cv::Scalar(0));
  mask(cv::Rect(100, 100, 50, 40)).setTo(255);
  ASSERT_TRUE(cv::imwrite(dir + "/masks/0001.jpg.png", mask));
  ASSERT_TRUE(cv::imwrite(dir + "/masks/other.jpg.png", mask));  // no such model image
  auto read = ReadSessionMasks(dir, model);
  ASSERT_TRUE(read.ok()) << read.status().ToString();
  ASSERT_EQ(read->size(), 1u);
  const ImageMask& only = read->at("0001.jpg");
  EXPECT_EQ(only.path, dir + "/masks/0001.jpg.png");
  EXPECT_EQ(only.mask.type(), CV_8UC1);
  EXPECT_EQ(cv::countNonZero(only.mask), 50 * 40);
  std::ofstream(dir + "/masks/0001.jpg.png") << "not a png";
  auto broken = ReadSessionMasks(dir, model);
  fs::remove_all(dir);
  ASSERT_FALSE(broken.ok());
  EXPECT_EQ(broken.status().code(), StatusCode::kCorrupt);
  EXPECT_NE(broken.status().message().find(dir + "/masks/0001.jpg.png"), std::string::npos)
      << broken.status().message();
}

TEST(MaskEdit, JsonRoundTripsAndBadFieldsAreNamed) {
  MaskEdit edit;
  edit.max_background_fraction = 0.3125;
  edit.min_background_views = 3;
  edit.dilate_px = 5;
  const std::string json = EditListToJson({edit, AutomaticEdit()});
  EXPECT_NE(json.find("\"keep_masks\""), std::string::npos) << json;
  auto parsed = ParseEditList(json, "e.json");
  ASSERT_TRUE(parsed.ok()) << parsed.status().ToString();
  ASSERT_EQ(parsed->size(), 2u);
  const MaskEdit* back = std::get_if<MaskEdit>(&parsed->front());
  ASSERT_NE(back, nullptr);
  EXPECT_EQ(back->max_background_fraction, 0.3125);
  EXPECT_EQ(back->min_background_views, 3);
  EXPECT_EQ(back->dilate_px, 5);
  EXPECT_EQ(EditName(parsed->front()), "keep_masks");
  EXPECT_EQ(EditListToJson(*parsed), json);
  // Fields left out take their defaults.
  auto defaults = ParseEditList(R"({"edits": [{"op": "keep_masks"}]})", "e.json");
  ASSERT_TRUE(defaults.ok()) << defaults.status().ToString();
  EXPECT_EQ(EditListToJson(*defaults), EditListToJson({MaskEdit()}));

  for (const auto& [text, field] : std::vector<std::pair<std::string, std::string>>{
           {R"({"op": "keep_masks", "dilate_px": "two"})", "edits[0].dilate_px"},
           {R"({"op": "keep_masks", "dilate_px": -1})", "dilate_px"},
           {R"({"op": "keep_masks", "max_background_fraction": 1.5})", "max_background_fraction"},
           {R"({"op": "keep_masks", "min_background_views": 0})", "min_background_views"},
           {R"({"op": "keep_masks", "min_background_views": 1.5})", "edits[0].min_background_views"},
           {R"({"op": "keep_masks", "dilate": 3})", "edits[0].dilate"}}) {
    auto bad = ParseEditList(R"({"edits": [)" + text + "]}", "e.json");
    ASSERT_FALSE(bad.ok()) << text;
    EXPECT_EQ(bad.status().code(), StatusCode::kCorrupt) << text;
    EXPECT_NE(bad.status().message().find(field), std::string::npos) << text << ": " << bad.status().message();
    EXPECT_NE(bad.status().message().find("e.json"), std::string::npos) << bad.status().message();
  }
}

TEST(EditList, JsonRoundTripsAndReplaysToTheSameCloud) {
  const Rigid3d cam_from_world = LookAt(Eigen::Vector3d(0, -3, 1), Eigen::Vector3d(0, 0, 0), Eigen::Vector3d::UnitZ());
  const SparseModel model = OneCameraModel(cam_from_world);
  std::mt19937 rng(8);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < 5000; ++i) points.emplace_back(u(rng), u(rng), u(rng));
  auto cloud = CloudOf(points);
  EditContext context;
  context.model = &model;
  CloudEditor editor(cloud);
  AutomaticEdit automatic;
  automatic.options.crop_to_volume = false;
  automatic.options.remove_plane = false;
  automatic.options.outlier_std_ratio = 1.7;
  DeleteBoxEdit box;
  box.center = Eigen::Vector3d(0.1234567890123, -0.3, 0.2);
  box.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()));
  box.half_size = Eigen::Vector3d(0.3, 0.2, 0.1);
  PolygonEdit polygon;
  polygon.image_name = "0001.jpg";
  polygon.polygon_px = {{100.5, 100.25}, {500, 120}, {420, 400}, {90, 380}};
  polygon.keep_inside = true;
  DeletePlaneEdit plane;
  plane.plane = Eigen::Vector4d(0.0, 0.3, 1.0, 0.1);
  plane.distance = 0.05;
  ASSERT_TRUE(editor.Apply(automatic, context).ok());
  ASSERT_TRUE(editor.Apply(box, context).ok());
  ASSERT_TRUE(editor.Apply(polygon, context).ok());
  ASSERT_TRUE(editor.Apply(plane, context).ok());
  for (const AppliedEdit& applied : editor.applied()) EXPECT_GT(applied.removed.size(), 0u) << EditName(applied.edit);

  const std::string json = EditListToJson(editor.Edits());
  auto parsed = ParseEditList(json, "edits.json");
  ASSERT_TRUE(parsed.ok()) << parsed.status().ToString();
  ASSERT_EQ(parsed->size(), 4u);
  EXPECT_EQ(EditListToJson(*parsed), json);

  const std::string path = (fs::temp_directory_path() / ("vs_edits_" + std::to_string(::getpid()) + ".json")).string();
  ASSERT_TRUE(WriteEditList(path, editor.Edits()).ok());
  auto read = ReadEditList(path);
  fs::remove(path);
  ASSERT_TRUE(read.ok()) << read.status().ToString();
  CloudEditor replay(cloud);
  for (const CloudEdit& edit : *read) ASSERT_TRUE(replay.Apply(edit, context).ok());
  EXPECT_EQ(replay.KeptIndices(), editor.KeptIndices());
}

TEST(EditList, ErrorsNameTheLineOrTheField) {
  auto syntax = ParseEditList("{\n  \"version\": 1,\n  \"edits\": [\n    {\"op\": \"delete_box\",]\n}", "e.json");
  ASSERT_FALSE(syntax.ok());
  EXPECT_EQ(syntax.status().code(), StatusCode::kCorrupt);
  EXPECT_NE(syntax.status().message().find("e.json:4:"), std::string::npos) << syntax.status().message();

  auto field = ParseEditList(R"({"version": 1, "edits": [
      {"op": "delete_box", "center": [0, 0, 0], "half_size": [1, 1, 1]},
      {"op": "delete_box", "center": [0, 0, 0], "half_size": [1, "a", 1]}]})",
                             "e.json");
  ASSERT_FALSE(field.ok());
  EXPECT_NE(field.status().message().find("edits[1].half_size"), std::string::npos) << field.status().message();

  auto op = ParseEditList(R"({"edits": [{"op": "explode"}]})", "e.json");
  ASSERT_FALSE(op.ok());
  EXPECT_NE(op.status().message().find("edits[0].op"), std::string::npos) << op.status().message();

  auto polygon = ParseEditList(R"({"edits": [{"op": "keep_polygon", "image": "a.jpg", "polygon_px": [[0, 0], [1, 1]]}]})",
                               "e.json");
  ASSERT_FALSE(polygon.ok());
  EXPECT_NE(polygon.status().message().find("at least 3"), std::string::npos) << polygon.status().message();

  auto option = ParseEditList(R"({"edits": [{"op": "automatic", "options": {"cluster_eps": 2}}]})", "e.json");
  ASSERT_FALSE(option.ok());
  EXPECT_NE(option.status().message().find("edits[0].options.cluster_eps"), std::string::npos);

  auto version = ParseEditList(R"({"version": 2, "edits": []})", "e.json");
  EXPECT_FALSE(version.ok());
  EXPECT_EQ(ReadEditList("/nonexistent/edits.json").status().code(), StatusCode::kNotFound);

  // A number beyond double's range makes nlohmann throw out_of_range, not a
  // parse error (tests/fuzz/edits_fuzz; fixtures/fuzz/edits/regressions/).
  auto overflow = ParseEditList(R"({"edits": [{"op": "delete_plane", "distance": 1e999}]})", "e.json");
  ASSERT_FALSE(overflow.ok());
  EXPECT_EQ(overflow.status().code(), StatusCode::kCorrupt);
  EXPECT_NE(overflow.status().message().find("e.json: not valid JSON"), std::string::npos) << overflow.status().message();
  EXPECT_NE(overflow.status().message().find("number overflow"), std::string::npos) << overflow.status().message();
}

TEST(CloudPly, WritesFloatBinaryAndReadsBack) {
  std::vector<Eigen::Vector3d> points = {{0.1, 0.2, 0.3}, {-1.5, 2.25, 1e3}, {0, 0, 0}};
  auto cloud = CloudOf(points);
  const std::string path = (fs::temp_directory_path() / ("vs_ply_" + std::to_string(::getpid()) + ".ply")).string();
  ASSERT_TRUE(WriteCloudPly(path, *cloud).ok());
  std::ifstream in(path, std::ios::binary);
  std::string header, line;
  while (std::getline(in, line) && line != "end_header") header += line + "\n";
  EXPECT_NE(header.find("format binary_little_endian 1.0"), std::string::npos);
  EXPECT_NE(header.find("property float x"), std::string::npos);
  EXPECT_NE(header.find("property float nz"), std::string::npos);
  EXPECT_NE(header.find("property uchar red"), std::string::npos);
  auto read = ReadCloudPly(path);
  ASSERT_TRUE(read.ok()) << read.status().ToString();
  ASSERT_EQ(read->points_.size(), 3u);
  for (size_t i = 0; i < 3; ++i) {
    EXPECT_LT((read->points_[i] - points[i]).norm(), 1e-4 * (1.0 + points[i].norm()));
    EXPECT_LT((read->colors_[i] - cloud->colors_[i]).norm(), 0.01);
  }
  // An empty cloud is a valid file and reads back empty.
  ASSERT_TRUE(WriteCloudPly(path, PointCloud()).ok());
  auto empty = ReadCloudPly(path);
  ASSERT_TRUE(empty.ok()) << empty.status().ToString();
  EXPECT_TRUE(empty->points_.empty());
  // Garbage is kCorrupt, a missing file kNotFound.
  std::ofstream(path) << "not a ply";
  EXPECT_EQ(ReadCloudPly(path).status().code(), StatusCode::kCorrupt);
  fs::remove(path);
  EXPECT_EQ(ReadCloudPly(path).status().code(), StatusCode::kNotFound);
}

// Faces Open3D's mesh reader would crash on (it ear-clips every face that is
// not a triangle and indexes vertices unchecked; found by tests/fuzz/ply_fuzz,
// fixtures/fuzz/ply/regressions/): fewer than three indices, or an index
// outside the vertices, are kCorrupt naming the file and the face; quads and
// ascii/big-endian triangles still read.
TEST(CloudPly, FacesOpen3dCannotReadAreRefusedNamingTheFace) {
  const fs::path dir = fs::temp_directory_path() / ("vs_ply_faces_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string header = "ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\n"
                             "property float y\nproperty float z\nelement face 2\n"
                             "property list uchar int vertex_indices\nend_header\n";
  std::string vertices;  // a unit square in z = 0
  for (float xyz : {0.f, 0.f, 0.f, 1.f, 0.f, 0.f, 1.f, 1.f, 0.f, 0.f, 1.f, 0.f})
    vertices.append(reinterpret_cast<const char*>(&xyz), 4);
  auto face = [](std::vector<int32_t> indices) {
    std::string row(1, static_cast<char>(indices.size()));
    for (int32_t i : indices) row.append(reinterpret_cast<const char*>(&i), 4);
    return row;
  };
  auto write = [&](const std::string& name, const std::string& text) {
    const std::string path = (dir / name).string();
    std::ofstream(path, std::ios::binary) << text;
    return path;
  };
  struct Case {
    std::string name, body, expect;
  };
  const std::vector<Case> cases = {
      {"empty_face.ply", face({0, 1, 2}) + face({}), "face 1 has 0 vertex indices"},
      {"segment.ply", face({0, 1}) + face({0, 1, 2}), "face 0 has 2 vertex indices"},
      {"index_out_of_range.ply", face({0, 1, 2}) + face({0, 1, 4}), "face 1 names vertex 4 of 4"},
      {"negative_index.ply", face({0, -1, 2}) + face({0, 1, 2}), "face 0 names vertex -1 of 4"},
  };
  for (const Case& c : cases) {
    const std::string path = write(c.name, header + vertices + c.body);
    EXPECT_TRUE(CheckPlyHeader(path).ok()) << c.name;
    const Status s = ReadMeshPly(path).status();
    EXPECT_EQ(s.code(), StatusCode::kCorrupt) << c.name << ": " << s.ToString();
    EXPECT_NE(s.message().find(path), std::string::npos) << s.message();
    EXPECT_NE(s.message().find(c.expect), std::string::npos) << c.name << ": " << s.message();
  }
  auto quad = ReadMeshPly(write("quad.ply", header + vertices + face({0, 1, 2, 3}) + face({0, 1, 2})));
  ASSERT_TRUE(quad.ok()) << quad.status().ToString();
  EXPECT_EQ(quad->triangles_.size(), 3u);
  auto ascii = ReadMeshPly(write("ascii.ply",
                                 "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                                 "property float z\nelement face 1\nproperty list uchar int vertex_indices\n"
                                 "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"));
  ASSERT_TRUE(ascii.ok()) << ascii.status().ToString();
  EXPECT_EQ(ascii->triangles_.size(), 1u);
  const Status ascii_bad = ReadMeshPly(write("ascii_bad.ply",
                                             "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                                             "property float y\nproperty float z\nelement face 1\n"
                                             "property list uchar int vertex_indices\nend_header\n"
                                             "0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n"))
                                 .status();
  EXPECT_EQ(ascii_bad.code(), StatusCode::kCorrupt) << ascii_bad.ToString();
  EXPECT_NE(ascii_bad.message().find("face 0 names vertex 7 of 3"), std::string::npos) << ascii_bad.message();
  fs::remove_all(dir);
}

// A header that claims more elements than the file can hold is refused
// before Open3D allocates them (4e9 vertices would be 96 GB of points).
TEST(CloudPly, HeaderCountsBeyondTheFileAreRefusedBeforeReading) {
  const fs::path dir = fs::temp_directory_path() / ("vs_ply_header_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  auto write = [&](const std::string& name, const std::string& header, size_t body_bytes) {
    const std::string path = (dir / name).string();
    std::ofstream out(path, std::ios::binary);
    out << header << std::string(body_bytes, '\0');
    return path;
  };
  const std::string xyz = "property float x\nproperty float y\nproperty float z\n";
  struct Case {
    std::string name, header;
    size_t body;
    std::string expect;  // in the message
    bool mesh;
  };
  const std::vector<Case> cases = {
      {"huge_binary.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\n" + xyz + "end_header\n", 36,
       "4000000000 vertex", false},
      // Open3D 0.16 reads the count as an int: 4e9 wraps negative, 2e9 is allocated (48 GB).
      {"two_billion.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 2000000000\n" + xyz + "end_header\n", 36,
       "2000000000 vertex", false},
      {"huge_big_endian.ply", "ply\r\nformat binary_big_endian 1.0\r\nelement vertex 4000000000\r\n" + xyz + "end_header\r\n",
       36, "4000000000 vertex", false},
      {"huge_ascii.ply", "ply\nformat ascii 1.0\nelement vertex 4000000000\n" + xyz + "end_header\n0 0 0\n", 0,
       "4000000000 vertex", false},
      {"huge_faces.ply",
       "ply\nformat binary_little_endian 1.0\nelement vertex 3\n" + xyz +
           "element face 4000000000\nproperty list uchar int vertex_indices\nend_header\n",
       36 + 13, "4000000000 face", true},
      // Rows without properties take no bytes, yet the reader walks each one (found by ply_fuzz).
      {"empty_rows.ply", "ply\nformat binary_little_endian 1.0\nelement face 1909405557\nend_header\n", 0,
       "1909405557 face elements (rows without properties)", true},
      // A face element behind a carriage return inside a line, and a second vertex element (found by ply_fuzz:
      // Open3D read the hidden faces and crashed in its ear clipping).
      {"hidden_element.ply",
       "ply\nformat binary_little_endian 1.0\nelement vertex 3\n" + xyz +
           "property uchar blue\relement face 1\nproperty list uchar int vertex_indices\nend_header\n",
       39 + 13, "header line 7 has a control character in it", true},
      {"words_after_element.ply",
       "ply\nformat binary_little_endian 1.0\nelement vertex 3\n" + xyz +
           "element face 1\tproperty list uchar int vertex_indices\nend_header\n",
       36 + 13, "header line 7 has other words than a 'element' line takes", true},
      {"float_list_length.ply",
       "ply\nformat binary_little_endian 1.0\nelement vertex 3\n" + xyz +
           "element face 1\nproperty list float int vertex_indices\nend_header\n",
       36 + 16, "gives a list a float length", true},
      {"two_vertex_elements.ply",
       "ply\nformat binary_little_endian 1.0\nelement vertex 3\n" + xyz + "element vertex 3\n" + xyz +
           "end_header\n",
       72, "declares the element 'vertex' a second time", false},
      {"count_overflow.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 99999999999999999999999\n" + xyz +
                                 "end_header\n", 36, "element count", false},
      {"no_end_header.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 3\n" + xyz, 36, "end_header", false},
      {"bad_type.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty quad x\nend_header\n", 36,
       "property type", false},
  };
  for (const Case& c : cases) {
    const std::string path = write(c.name, c.header, c.body);
    const Status s = c.mesh ? ReadMeshPly(path).status() : ReadCloudPly(path).status();
    EXPECT_EQ(s.code(), StatusCode::kCorrupt) << c.name << ": " << s.ToString();
    EXPECT_NE(s.message().find(path), std::string::npos) << s.message();
    EXPECT_NE(s.message().find(c.expect), std::string::npos) << c.name << ": " << s.message();
    EXPECT_EQ(CheckPlyHeader(path).code(), StatusCode::kCorrupt) << c.name;
  }
  // Files whose counts fit read as before: binary, ascii (CRLF too), a mesh.
  const std::string binary =
      write("ok_binary.ply", "ply\nformat binary_little_endian 1.0\ncomment x\nelement vertex 3\n" + xyz + "end_header\n", 36);
  EXPECT_TRUE(CheckPlyHeader(binary).ok()) << CheckPlyHeader(binary).ToString();
  auto cloud = ReadCloudPly(binary);
  ASSERT_TRUE(cloud.ok()) << cloud.status().ToString();
  EXPECT_EQ(cloud->points_.size(), 3u);
  const std::string ascii = write("ok_ascii.ply",
                                  "ply\r\nformat ascii 1.0\r\nelement vertex 2\r\n" + xyz + "end_header\r\n1 2 3\r\n4 5 6\r\n", 0);
  auto ascii_cloud = ReadCloudPly(ascii);
  ASSERT_TRUE(ascii_cloud.ok()) << ascii_cloud.status().ToString();
  EXPECT_EQ(ascii_cloud->points_.size(), 2u);
  open3d::geometry::TriangleMesh triangle;
  triangle.vertices_ = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  triangle.triangles_ = {{0, 1, 2}};
  const std::string mesh_path = (dir / "ok_mesh.ply").string();
  ASSERT_TRUE(WriteMeshPly(mesh_path, triangle).ok());
  auto mesh = ReadMeshPly(mesh_path);
  ASSERT_TRUE(mesh.ok()) << mesh.status().ToString();
  EXPECT_EQ(mesh->triangles_.size(), 1u);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace viewsphere
