// Scenes for what the window and the report show, from plain data: the
// certainty icosahedron, cameras around the object, clouds and meshes. No GL
// here: a Scene is drawn by SceneRenderer.
#pragma once

#include <optional>
#include <vector>

#include <Eigen/Core>

#include "capture/geometry.h"
#include "guidance/icosahedron.h"
#include "guidance/object_frame.h"
#include "ui/gui/scene.h"

namespace open3d::geometry {
class PointCloud;
class TriangleMesh;
}  // namespace open3d::geometry

namespace viewsphere {

// The unit direction of a spherical pose (object frame), for markers.
inline Eigen::Vector3d DirectionOf(const SphericalPose& pose) {
  return DirectionFromAngles(pose.azimuth_deg, pose.elevation_deg);
}

// Certainty in [0, 1] as a colour: red (0) through amber (0.5) to green (1),
// so "still to visit" reads at a glance. Values outside are clamped.
Eigen::Vector3f CertaintyColor(double certainty);
// Faces that point into the support plane.
inline Eigen::Vector3f UnreachableColor() { return Eigen::Vector3f(0.72f, 0.72f, 0.72f); }

struct IcosahedronFigure {
  std::vector<FaceCertainty> faces;  // one per face (index = face), as guidance reports them
  // Directions from the object centre (object frame, any length): where the
  // current camera is and where the hint wants it. Drawn as markers outside.
  std::optional<Eigen::Vector3d> camera_direction;
  std::optional<Eigen::Vector3d> target_direction;
};

inline Eigen::Vector3f CameraMarkerColor() { return Eigen::Vector3f(0.10f, 0.25f, 0.95f); }
inline Eigen::Vector3f TargetMarkerColor() { return Eigen::Vector3f(0.85f, 0.10f, 0.80f); }

// The unit icosahedron in the object frame (z up), each face filled with its
// certainty colour (grey when unreachable), dark edges, and the markers.
Scene IcosahedronScene(const Icosahedron& icosahedron, const IcosahedronFigure& figure);

struct FigureCamera {
  Rigid3d cam_from_world;
  double width_over_height = 4.0 / 3.0;
  double focal_over_height = 1.0;
  Eigen::Vector3f color = Eigen::Vector3f(0.1f, 0.6f, 0.2f);
};

// Sparse or dense points and camera frusta (depth `frustum_depth`, world units).
Scene CamerasScene(const std::vector<Eigen::Vector3d>& points, const std::vector<Eigen::Vector3f>& point_colors,
                   const std::vector<FigureCamera>& cameras, double frustum_depth);

// An Open3D cloud (its colours, or grey) or mesh (its vertex colours, or grey).
Scene CloudScene(const open3d::geometry::PointCloud& cloud, size_t max_points);
Scene MeshScene(const open3d::geometry::TriangleMesh& mesh);

}  // namespace viewsphere
