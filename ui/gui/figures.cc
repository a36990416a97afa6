#include "ui/gui/figures.h"

#include <algorithm>
#include <cmath>

#include <open3d/geometry/PointCloud.h>
#include <open3d/geometry/TriangleMesh.h>

namespace viewsphere {

Eigen::Vector3f CertaintyColor(double certainty) {
  const float c = static_cast<float>(std::clamp(std::isfinite(certainty) ? certainty : 0.0, 0.0, 1.0));
  const Eigen::Vector3f red(0.85f, 0.15f, 0.10f), amber(0.95f, 0.75f, 0.10f), green(0.15f, 0.70f, 0.25f);
  return c < 0.5f ? red + (amber - red) * (2.0f * c) : amber + (green - amber) * (2.0f * c - 1.0f);
}

Scene IcosahedronScene(const Icosahedron& icosahedron, const IcosahedronFigure& figure) {
  Scene scene;
  const auto& vertices = icosahedron.vertices();
  const Eigen::Vector3f edge(0.15f, 0.15f, 0.15f);
  for (int f = 0; f < Icosahedron::kNumFaces; ++f) {
    const IcosahedronFace& face = icosahedron.face(f);
    Eigen::Vector3f color = UnreachableColor();
    for (const FaceCertainty& c : figure.faces)
      if (c.face == f) color = c.reachable ? CertaintyColor(c.certainty) : UnreachableColor();
    const Eigen::Vector3d& a = vertices[face.vertices[0]];
    const Eigen::Vector3d& b = vertices[face.vertices[1]];
    const Eigen::Vector3d& c = vertices[face.vertices[2]];
    scene.AddTriangle(a, b, c, color);
    scene.AddLine(a, b, edge);
    scene.AddLine(b, c, edge);
    scene.AddLine(c, a, edge);
  }
  // Markers: a stalk from the surface out to a dot at 1.45 radii.
  scene.point_size_px = 9.0f;
  auto marker = [&scene](const std::optional<Eigen::Vector3d>& direction, const Eigen::Vector3f& color) {
    if (!direction || !(direction->norm() > 0.0) || !direction->allFinite()) return;
    const Eigen::Vector3d d = direction->normalized();
    scene.AddLine(d, 1.45 * d, color);
    scene.AddPoint(1.45 * d, color);
  };
  marker(figure.camera_direction, CameraMarkerColor());
  marker(figure.target_direction, TargetMarkerColor());
  return scene;
}

Scene CamerasScene(const std::vector<Eigen::Vector3d>& points, const std::vector<Eigen::Vector3f>& point_colors,
                   const std::vector<FigureCamera>& cameras, double frustum_depth) {
  Scene scene;
  const Eigen::Vector3f grey(0.35f, 0.35f, 0.35f);
  for (size_t i = 0; i < points.size(); ++i) scene.AddPoint(points[i], i < point_colors.size() ? point_colors[i] : grey);
  for (const FigureCamera& camera : cameras)
    scene.AddFrustum(camera.cam_from_world, frustum_depth, camera.width_over_height, camera.focal_over_height,
                     camera.color);
  return scene;
}

Scene CloudScene(const open3d::geometry::PointCloud& cloud, size_t max_points) {
  Scene scene;
  const size_t n = cloud.points_.size();
  const size_t step = max_points > 0 && n > max_points ? (n + max_points - 1) / max_points : 1;
  const bool colored = cloud.colors_.size() == n;
  for (size_t i = 0; i < n; i += step)
    scene.AddPoint(cloud.points_[i], colored ? cloud.colors_[i].cast<float>() : Eigen::Vector3f(0.4f, 0.4f, 0.4f));
  return scene;
}

Scene MeshScene(const open3d::geometry::TriangleMesh& mesh) {
  Scene scene;
  const bool colored = mesh.vertex_colors_.size() == mesh.vertices_.size();
  const Eigen::Vector3f grey(0.6f, 0.6f, 0.6f);
  scene.triangle_positions.reserve(mesh.triangles_.size() * 3);
  scene.triangle_colors.reserve(mesh.triangles_.size() * 3);
  for (const Eigen::Vector3i& t : mesh.triangles_)
    for (int k = 0; k < 3; ++k) {
      scene.triangle_positions.push_back(mesh.vertices_[t[k]].cast<float>());
      scene.triangle_colors.push_back(colored ? mesh.vertex_colors_[t[k]].cast<float>() : grey);
    }
  return scene;
}

}  // namespace viewsphere
