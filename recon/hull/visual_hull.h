// Shape from silhouettes (seed 004, iModel): an octree visual hull carved
// from object masks and registered cameras, and a watertight mesh of it.
//
//   std::vector<HullView> views = ...;              // camera, pose, mask per shot
//   StatusOr<VisualHull> hull = CarveVisualHull(views, box, VisualHullOptions());
//   StatusOr<HullMesh> mesh = MeshVisualHull(*hull, views, HullMeshOptions());
//
// Octree cells carry seed 004's labels: white (empty, outside the hull: some view
// sees only background where the cell projects), black (occupied: every view
// that sees the cell sees only object there), gray (both, or not known yet:
// subdivided down to `max_depth`). A cell's projection is bounded by the
// rectangle around its eight projected corners, and a rectangle's object pixel
// count comes from an integral image of the mask, so a label costs O(1) per
// view and is conservative: a white cell holds no hull point, a black one no
// point outside it.
//
// The mesh is the zero level of the hull's signed distance, sampled at the
// centres of the finest cells around the gray ones: per view, the signed
// distance of the projection to the silhouette's outline (OpenCV distance
// transforms, pixels scaled to model units by depth / focal), and the
// maximum over the views (the hull is the intersection of the views' cones).
// Open3D's marching cubes (ScalableTSDFVolume) extracts it; no marching cubes
// of our own. See docs/hull.md.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <unordered_set>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "capture/geometry.h"
#include "capture/intrinsics.h"
#include "capture/status.h"

namespace open3d::geometry {
class TriangleMesh;
}

namespace viewsphere {

// One view: where the camera was and what of the image is the object.
struct HullView {
  std::string name;  // for messages
  CameraIntrinsics camera;
  Rigid3d cam_from_world;  // model coordinates
  cv::Mat mask;            // CV_8UC1, camera.width x camera.height; > 127 = object
  // CV_8UC3 BGR, the shot itself, camera.width x camera.height: the colours the
  // photo hull and the plausible points compare. The visual hull ignores it
  // (it may be empty there).
  cv::Mat image;
};

// The region carved: a box in model coordinates, `model_from_box` its axes
// (columns, orthonormal), centred at `center`, `half_size` along each axis.
// The octree's root is the cube around it (cells must be cubes for the mesh).
struct HullBox {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Matrix3d model_from_box = Eigen::Matrix3d::Identity();
  Eigen::Vector3d half_size = Eigen::Vector3d::Ones();
  Status Check() const;
};

struct VisualHullOptions {
  // Finest level: the root cube is split into 2^max_depth cells per axis.
  int max_depth = 7;
  // A cell is black only when at least this many views see all of it (with
  // fewer, a region seen by one view alone would be a cone to infinity).
  int min_views_inside = 2;
  Status Check() const;
};

enum class HullLabel : uint8_t { kWhite, kBlack, kGray };
const char* HullLabelName(HullLabel label);  // "white", "black", "gray"

struct VisualHullStats {
  // Leaves per depth (index = depth, 0 = root) and label.
  std::vector<std::array<int64_t, 3>> leaves_per_depth;
  int64_t cells_labelled = 0;  // cells whose label was computed (leaves and split ones)
  double seconds = 0.0;
};

class VisualHull {
 public:
  // The cube the octree splits, in box coordinates: [-half, half]^3 around
  // the box centre, half = the box's largest half size.
  double root_half_size() const { return root_half_size_; }
  const HullBox& box() const { return box_; }
  int max_depth() const { return max_depth_; }
  // Side of a finest cell, model units.
  double cell_size() const { return 2.0 * root_half_size_ / (1 << max_depth_); }
  // The label of the leaf holding the model point (kWhite outside the root cube).
  HullLabel LabelAt(const Eigen::Vector3d& x_model) const;
  // Volume, model units cubed: black leaves plus half the gray ones.
  double Volume() const;
  // Finest-grid indices (0 .. 2^max_depth - 1 per axis) of the gray leaves.
  std::vector<Eigen::Vector3i> GrayCells() const;
  // The label of the finest cell `cell` (kWhite outside the grid).
  HullLabel CellLabel(const Eigen::Vector3i& cell) const;
  // Every leaf: its lower corner on the finest grid, its side in finest
  // cells, its label.
  struct Leaf {
    Eigen::Vector3i origin;
    int size = 1;
    HullLabel label = HullLabel::kWhite;
  };
  std::vector<Leaf> Leaves() const;
  // The leaf holding the finest cell `cell` (inside the grid).
  Leaf LeafAt(const Eigen::Vector3i& cell) const;
  // Finest-grid position of a model point (the inverse of GridToModel).
  Eigen::Vector3d ModelToGrid(const Eigen::Vector3d& x_model) const;
  // Model point of a finest-grid position (i + 0.5 = a cell centre).
  Eigen::Vector3d GridToModel(const Eigen::Vector3d& grid) const;
  const VisualHullStats& stats() const { return stats_; }

 private:
  friend StatusOr<VisualHull> CarveVisualHull(const std::vector<HullView>&, const HullBox&,
                                              const VisualHullOptions&);
  struct Node {
    HullLabel label = HullLabel::kGray;
    int32_t first_child = -1;  // index of 8 consecutive children, -1 for a leaf
  };
  HullBox box_;
  double root_half_size_ = 1.0;
  int max_depth_ = 0;
  std::vector<Node> nodes_;  // nodes_[0] = root
  VisualHullStats stats_;
};

// Carves the hull. kInvalidArgument naming the view for a mask that is not
// CV_8UC1 of the camera's size, a camera the engine cannot project, or no
// views at all.
StatusOr<VisualHull> CarveVisualHull(const std::vector<HullView>& views, const HullBox& box,
                                     const VisualHullOptions& options);

// Occupancy on a visual hull's finest grid (2^max_depth cells per axis): the
// hull's own labels minus the cells carved away since by another test than
// the silhouettes (the photo hull's colours). Sparse: the octree plus the set
// of carved cells, so a deep grid costs what its surface costs. The hull must
// outlive the grid.
class HullGrid {
 public:
  explicit HullGrid(const VisualHull& hull) : hull_(&hull) {}
  const VisualHull& hull() const { return *hull_; }
  int size() const { return 1 << hull_->max_depth(); }
  bool InGrid(const Eigen::Vector3i& cell) const {
    return (cell.array() >= 0).all() && (cell.array() < size()).all();
  }
  // The visual hull's label of the cell (kWhite outside the grid).
  HullLabel Label(const Eigen::Vector3i& cell) const { return hull_->CellLabel(cell); }
  bool Carved(const Eigen::Vector3i& cell) const { return InGrid(cell) && carved_.count(Key(cell)) > 0; }
  // Part of the solid: not white and not carved.
  bool Occupied(const Eigen::Vector3i& cell) const {
    return Label(cell) != HullLabel::kWhite && !Carved(cell);
  }
  // Removes an occupied cell from the solid (VS_CHECK: it is occupied).
  void Carve(const Eigen::Vector3i& cell);
  size_t carved_count() const { return carved_.size(); }
  std::vector<Eigen::Vector3i> CarvedCells() const;
  // The occupied cells with a face on a cell that is not (carved, white, or
  // beyond the grid).
  std::vector<Eigen::Vector3i> SurfaceCells() const;
  // The visual hull's volume less the carved cells (black ones count 1, gray
  // ones half, as in VisualHull::Volume).
  double Volume() const;
  // Model point of a finest-grid position (i + 0.5 = a cell centre).
  Eigen::Vector3d CellCenter(const Eigen::Vector3i& cell) const {
    return hull_->GridToModel(cell.cast<double>() + Eigen::Vector3d::Constant(0.5));
  }
  int64_t Key(const Eigen::Vector3i& cell) const {
    const int64_t n = size();
    return (static_cast<int64_t>(cell.x()) * n + cell.y()) * n + cell.z();
  }

 private:
  const VisualHull* hull_;
  std::unordered_set<int64_t> carved_;
};

struct HullMeshOptions {
  // Truncation of the signed distance, in finest cells (marching cubes reads
  // only the sign and the ratio of two neighbours, so it must not clip them).
  double truncation_cells = 3.0;
  Status Check() const;
};

struct HullMesh {
  std::shared_ptr<open3d::geometry::TriangleMesh> mesh;  // model coordinates
  int64_t voxels_sampled = 0;  // finest cells whose signed distance was computed
  bool watertight = false;  // every edge in exactly two triangles, every vertex manifold
  double seconds = 0.0;
};

// The hull's surface. kFailedPrecondition when the hull has no gray cell
// (nothing carved, or everything).
StatusOr<HullMesh> MeshVisualHull(const VisualHull& hull, const std::vector<HullView>& views,
                                  const HullMeshOptions& options);

// The surface of an occupancy grid: MeshVisualHull of the grid's hull where
// nothing else was carved; a carved cell is outside (its field at least half
// a cell), an occupied cell on a carved one's face inside (at most half a
// cell less, so the surface runs on the faces between them), each no
// further in than the silhouettes say. MeshVisualHull(hull, ...) is
// MeshHullGrid(HullGrid(hull), ...). kFailedPrecondition when the grid has
// no surface.
StatusOr<HullMesh> MeshHullGrid(const HullGrid& grid, const std::vector<HullView>& views,
                                const HullMeshOptions& options);

}  // namespace viewsphere
