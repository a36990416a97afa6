// Time of the octree visual hull and its mesh against the number of views,
// the image size and the depth, on analytic masks of a sphere (no renderer:
// the figures are the carving's own). Issue 14's goal: 50 shots at ~1 MP,
// depth 8, in <= 30 s on 2 cores.
//   build/bench/bench_hull [--views 50] [--width 1152] [--height 864] [--depths 6,7,8]
#include <chrono>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <open3d/geometry/TriangleMesh.h>

#include "recon/hull/test_util.h"
#include "recon/hull/visual_hull.h"

namespace viewsphere {
namespace {

// Views on three rings (-30°, 10°, 50°) 4 radii from a unit sphere, masks of
// the sphere's rays through every pixel centre.
std::vector<HullView> SphereViews(int count, int width, int height) {
  std::vector<HullView> views;
  const double elevations[] = {-30.0, 10.0, 50.0};
  for (int i = 0; i < count; ++i) {
    const double az = i * 2.0 * M_PI * 0.381966, el = elevations[i % 3] * M_PI / 180.0;  // golden-angle azimuths
    const Eigen::Vector3d eye = 4.0 * Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
    views.push_back(hull_test::AnalyticView("view" + std::to_string(i), eye, width, height, 0.9 * width,
                                            hull_test::HitsUnitSphere));
  }
  return views;
}

int Main(int argc, char** argv) {
  CLI::App app("Visual hull time: carve + mesh vs views, image size, depth");
  int views = 50, width = 1152, height = 864;
  std::string depths_text = "6,7,8";
  app.add_option("--views", views, "views")->capture_default_str();
  app.add_option("--width", width, "mask width")->capture_default_str();
  app.add_option("--height", height, "mask height")->capture_default_str();
  app.add_option("--depths", depths_text, "octree depths, comma-separated")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  std::vector<int> depths;
  std::stringstream list(depths_text);
  for (std::string item; std::getline(list, item, ',');) depths.push_back(std::stoi(item));

  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<HullView> hull_views = SphereViews(views, width, height);
  std::printf("%d views %dx%d (%.2f MP), masks made in %.1f s\n", views, width, height, width * height / 1e6,
              std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  std::printf("%6s %12s %10s %10s %10s %10s %12s %10s\n", "depth", "cells", "carve s", "gray", "volume", "sphere",
              "triangles", "mesh s");
  HullBox box;
  box.half_size = Eigen::Vector3d::Constant(1.3);
  for (int depth : depths) {
    VisualHullOptions options;
    options.max_depth = depth;
    StatusOr<VisualHull> hull = CarveVisualHull(hull_views, box, options);
    if (!hull.ok()) {
      std::fprintf(stderr, "bench_hull: %s\n", hull.status().ToString().c_str());
      return 1;
    }
    StatusOr<HullMesh> mesh = MeshVisualHull(*hull, hull_views, HullMeshOptions());
    if (!mesh.ok()) {
      std::fprintf(stderr, "bench_hull: %s\n", mesh.status().ToString().c_str());
      return 1;
    }
    std::printf("%6d %12lld %10.2f %10zu %10.4f %10.4f %12zu %10.2f%s\n", depth,
                static_cast<long long>(hull->stats().cells_labelled), hull->stats().seconds, hull->GrayCells().size(),
                hull->Volume(), 4.0 / 3.0 * M_PI, mesh->mesh->triangles_.size(), mesh->seconds,
                mesh->watertight ? "" : "  (mesh NOT watertight)");
  }
  return 0;
}

}  // namespace
}  // namespace viewsphere

int main(int argc, char** argv) { return viewsphere::Main(argc, argv); }
