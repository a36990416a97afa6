// The `mesh` step: a watertight surface from the (cleaned) dense cloud by
// screened Poisson reconstruction (Open3D CreateFromPointCloudPoisson), with
// normals estimated and oriented toward the cameras when the cloud has none,
// low-density vertices trimmed, the result cropped to the object volume, and
// vertex colours sampled from the images (the views that face each vertex
// best and see it unoccluded; Open3D ray casting checks occlusion).
//
// SESSION/dense/filled.ply, cleaned.ply or fused.ply (else the hull) -> SESSION/mesh/mesh.ply.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "capture/geometry.h"
#include "capture/intrinsics.h"
#include "capture/status.h"
#include "recon/sfm/object_volume.h"

namespace open3d::geometry {
class PointCloud;
class TriangleMesh;
}  // namespace open3d::geometry

namespace viewsphere {

struct MeshOptions {
  // Screened Poisson: octree depth (cell = 1.1 x cloud size / 2^depth), the
  // reconstruction cube's size relative to the cloud's bounding cube, and
  // threads (0 = all cores).
  int poisson_depth = 8;
  double poisson_scale = 1.1;
  int threads = 0;
  // Normals for clouds without them: PCA on this many nearest neighbours.
  int normal_neighbors = 20;
  // Vertices whose Poisson density (how many samples support them) is below
  // this quantile of all vertex densities are removed: the membranes Poisson
  // extrapolates across unobserved regions. 0 keeps the closed surface.
  // 0.01: on the benchmark it cut the farthest vertex from 10 mm to 2.3 mm
  // with no loss of coverage; 0.02 and 0.05 lost 0.7 % and 2.2 % of the
  // true surface without better accuracy (docs/cleanup.md).
  double density_trim_quantile = 0.01;
  // Keep vertices inside the object box grown by this fraction per side
  // (needs a volume).
  bool crop_to_volume = true;
  double crop_margin = 0.05;
  // Vertex colours: blend the `color_views` best-facing unoccluded views,
  // weighted by cos^2 of the angle between the vertex normal and the view
  // ray; views more oblique than `min_view_cos` are not used. Vertices no
  // view sees get the colour of the nearest cloud point.
  bool color_from_images = true;
  int color_views = 3;
  double min_view_cos = 0.2;
  // Clouds with fewer points are refused.
  int min_points = 100;
  Status Check() const;
};

// A view used to colour the mesh.
struct ColorView {
  Rigid3d cam_from_world;
  CameraIntrinsics intrinsics;
  std::string image_path;
};

struct MeshReport {
  size_t input_points = 0;
  bool normals_estimated = false;
  size_t poisson_vertices = 0;
  size_t trimmed_vertices = 0;  // removed by the density trim
  size_t cropped_vertices = 0;  // removed by the volume crop
  size_t vertices = 0;
  size_t triangles = 0;
  size_t colored_from_images = 0;
  size_t colored_from_cloud = 0;
  double poisson_seconds = 0.0;
  double color_seconds = 0.0;
};

// Estimates normals (PCA on `neighbors` nearest points), orients them
// consistently by propagation over the 10-nearest-neighbour graph (most
// parallel neighbours first) and gives each connected part the sign most of
// its points agree with: toward the nearest camera, or away from
// `fallback_center` without cameras.
void EstimateNormalsTowardCameras(open3d::geometry::PointCloud* cloud, const std::vector<Eigen::Vector3d>& camera_centers,
                                  const Eigen::Vector3d& fallback_center, int neighbors);

// Poisson + trim + crop; vertex colours from the nearest cloud point (when
// the cloud has colours) and vertex normals. `volume` may be null.
// kFailedPrecondition for an empty or tiny cloud or an empty result.
StatusOr<open3d::geometry::TriangleMesh> ReconstructSurface(const open3d::geometry::PointCloud& cloud,
                                                            const ObjectVolume* volume,
                                                            const std::vector<Eigen::Vector3d>& camera_centers,
                                                            const MeshOptions& options, MeshReport* report);

// Overwrites vertex colours with image samples where some view sees the
// vertex. kNotFound / kCorrupt naming an image that cannot be read.
Status ColorMeshFromViews(open3d::geometry::TriangleMesh* mesh, const std::vector<ColorView>& views,
                          const MeshOptions& options, MeshReport* report,
                          const std::function<void(const std::string&)>& progress = {});

struct MeshSessionReport {
  std::string input_path;
  std::string output_path;
  // No dense cloud: the mesh is SESSION/hull/hull.ply as it is (no Poisson).
  bool from_hull = false;
  MeshReport mesh;
};

// Reads SESSION/dense/filled.ply (the cloud with the hull's plausible points),
// else cleaned.ply, else fused.ply, the model and volume when present, and
// writes SESSION/mesh/mesh.ply (atomically; an existing mesh is kept on any
// failure). Without any dense cloud, the hull's mesh (SESSION/hull/hull.ply)
// becomes the mesh.
StatusOr<MeshSessionReport> MeshSession(const std::string& session_dir, const MeshOptions& options,
                                        const std::function<void(const std::string&)>& progress = {});

}  // namespace viewsphere
