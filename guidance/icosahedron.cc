#include "guidance/icosahedron.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <unordered_map>

#include "capture/stats.h"

namespace viewsphere {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

}  // namespace

const char* FaceBandName(FaceBand band) {
  switch (band) {
    case FaceBand::kTop: return "top";
    case FaceBand::kBand: return "band";
    case FaceBand::kBottom: return "bottom";
  }
  return "unknown";
}

Icosahedron::Icosahedron() {
  // Vertex 0 on +z, 1-5 the upper ring (elevation atan(1/2), azimuth 72 i),
  // 6-10 the lower ring (elevation -atan(1/2), azimuth 36 + 72 i), 11 on -z.
  const double ring_elevation = std::atan(0.5) / kDeg;
  vertices_.push_back(Eigen::Vector3d::UnitZ());
  for (int i = 0; i < 5; ++i) vertices_.push_back(DirectionFromAngles(72.0 * i, ring_elevation));
  for (int i = 0; i < 5; ++i) vertices_.push_back(DirectionFromAngles(36.0 + 72.0 * i, -ring_elevation));
  vertices_.push_back(-Eigen::Vector3d::UnitZ());
  auto upper = [](int i) { return 1 + (i % 5); };
  auto lower = [](int i) { return 6 + (i % 5); };
  std::vector<std::array<int, 3>> triangles;
  for (int i = 0; i < 5; ++i) triangles.push_back({0, upper(i), upper(i + 1)});
  for (int i = 0; i < 5; ++i) {
    triangles.push_back({upper(i), lower(i), upper(i + 1)});      // up-pointing band face
    triangles.push_back({lower(i), lower(i + 1), upper(i + 1)});  // down-pointing band face
  }
  for (int i = 0; i < 5; ++i) triangles.push_back({11, lower(i + 1), lower(i)});

  for (size_t f = 0; f < triangles.size(); ++f) {
    IcosahedronFace face;
    face.vertices = triangles[f];
    const Eigen::Vector3d& a = vertices_[face.vertices[0]];
    const Eigen::Vector3d& b = vertices_[face.vertices[1]];
    const Eigen::Vector3d& c = vertices_[face.vertices[2]];
    face.normal = (a + b + c).normalized();
    if ((b - a).cross(c - a).dot(face.normal) < 0.0) std::swap(face.vertices[1], face.vertices[2]);
    const SphericalPose pose = SphericalFromPosition(face.normal);
    face.azimuth_deg = pose.azimuth_deg;
    face.elevation_deg = pose.elevation_deg;
    face.band = f < 5 ? FaceBand::kTop : (f < 15 ? FaceBand::kBand : FaceBand::kBottom);
    faces_.push_back(face);
  }
  for (size_t f = 0; f < faces_.size(); ++f) {
    int found = 0;
    for (size_t g = 0; g < faces_.size(); ++g) {
      if (g == f) continue;
      int shared = 0;
      for (int u : faces_[f].vertices)
        for (int v : faces_[g].vertices) shared += u == v ? 1 : 0;
      if (shared == 2) {
        VS_CHECK(found < 3);
        faces_[f].neighbours[found++] = static_cast<int>(g);
      }
    }
    VS_CHECK(found == 3);
  }
  face_radius_deg_ = AngleBetweenDeg(faces_[0].normal, vertices_[faces_[0].vertices[0]]);
}

const IcosahedronFace& Icosahedron::face(int index) const {
  VS_CHECK(index >= 0 && index < kNumFaces);
  return faces_[static_cast<size_t>(index)];
}

int Icosahedron::FaceContaining(const Eigen::Vector3d& direction) const {
  int best = 0;
  double best_dot = -2.0;
  for (int f = 0; f < kNumFaces; ++f) {
    const double dot = faces_[static_cast<size_t>(f)].normal.dot(direction);
    if (dot > best_dot) {
      best_dot = dot;
      best = f;
    }
  }
  return best;
}

std::vector<Eigen::Vector3d> Icosahedron::SampleDirections(int index, int subdivision) const {
  VS_CHECK(subdivision >= 1);
  const IcosahedronFace& f = face(index);
  const Eigen::Vector3d& a = vertices_[f.vertices[0]];
  const Eigen::Vector3d& b = vertices_[f.vertices[1]];
  const Eigen::Vector3d& c = vertices_[f.vertices[2]];
  const double l = subdivision;
  std::vector<Eigen::Vector3d> samples;
  for (int i = 0; i < subdivision; ++i) {
    for (int j = 0; i + j < subdivision; ++j) {
      samples.push_back((a + ((i + 1.0 / 3.0) / l) * (b - a) + ((j + 1.0 / 3.0) / l) * (c - a)).normalized());
      if (i + j <= subdivision - 2)
        samples.push_back((a + ((i + 2.0 / 3.0) / l) * (b - a) + ((j + 2.0 / 3.0) / l) * (c - a)).normalized());
    }
  }
  return samples;
}

std::string Icosahedron::FaceName(int index) const {
  const IcosahedronFace& f = face(index);
  char text[96];
  std::snprintf(text, sizeof(text), "%s face %d (azimuth %.0f°, elevation %.0f°)", FaceBandName(f.band), index,
                f.azimuth_deg, f.elevation_deg);
  return text;
}

Status CertaintyOptions::Check() const {
  if (min_track_length < 2) return Status(StatusCode::kInvalidArgument, "certainty: min_track_length must be >= 2");
  if (!(min_triangulation_angle_deg >= 0.0))
    return Status(StatusCode::kInvalidArgument, "certainty: min_triangulation_angle_deg must be >= 0");
  if (!(max_reprojection_error_px > 0.0))
    return Status(StatusCode::kInvalidArgument, "certainty: max_reprojection_error_px must be > 0");
  if (!(max_point_radius > 0.0)) return Status(StatusCode::kInvalidArgument, "certainty: max_point_radius must be > 0");
  if (!(kernel_deg > 0.0 && kernel_deg <= 90.0))
    return Status(StatusCode::kInvalidArgument, "certainty: kernel_deg must be in (0, 90]");
  if (!(observations_per_sample > 0.0))
    return Status(StatusCode::kInvalidArgument, "certainty: observations_per_sample must be > 0");
  if (face_subdivision < 1 || face_subdivision > 16)
    return Status(StatusCode::kInvalidArgument, "certainty: face_subdivision must be in [1, 16]");
  if (max_points < 0) return Status(StatusCode::kInvalidArgument, "certainty: max_points must be >= 0 (0 = all)");
  if (!(support_elevation_deg >= -90.0 && support_elevation_deg <= 90.0))
    return Status(StatusCode::kInvalidArgument, "certainty: support_elevation_deg must be in [-90, 90]");
  if (!(min_sample_elevation_deg >= -90.0 && min_sample_elevation_deg <= 90.0))
    return Status(StatusCode::kInvalidArgument, "certainty: min_sample_elevation_deg must be in [-90, 90]");
  if (!(silhouette_views_per_sample >= 0.0))
    return Status(StatusCode::kInvalidArgument, "certainty: silhouette_views_per_sample must be >= 0 (0 = off)");
  if (!(silhouette_kernel_deg > 0.0 && silhouette_kernel_deg <= 90.0))
    return Status(StatusCode::kInvalidArgument, "certainty: silhouette_kernel_deg must be in (0, 90]");
  if (!(silhouette_max_off_axis_deg > 0.0 && silhouette_max_off_axis_deg <= 90.0))
    return Status(StatusCode::kInvalidArgument, "certainty: silhouette_max_off_axis_deg must be in (0, 90]");
  return Status::Ok();
}

std::vector<FaceCertainty> ComputeFaceCertainty(const ReconstructionView& view, const ObjectFrame& frame,
                                                const Icosahedron& icosahedron, const CertaintyOptions& options) {
  VS_CHECK(options.Check().ok());
  const double support_z = std::sin(options.support_elevation_deg * kDeg);
  const double sample_z = std::sin(options.min_sample_elevation_deg * kDeg);
  const double cos_kernel = std::cos(options.kernel_deg * kDeg);
  const double cos_reach = std::cos(std::min(180.0, icosahedron.FaceAngularRadiusDeg() + options.kernel_deg) * kDeg);

  struct FaceSamples {
    std::vector<Eigen::Vector3d> directions;
    std::vector<char> reachable;
    std::vector<double> accumulated;
    std::vector<double> silhouette;  // weighted views of the object centre (silhouette coverage)
  };
  std::vector<FaceSamples> samples(Icosahedron::kNumFaces);
  std::vector<FaceCertainty> result(Icosahedron::kNumFaces);
  for (int f = 0; f < Icosahedron::kNumFaces; ++f) {
    FaceSamples& s = samples[static_cast<size_t>(f)];
    s.directions = icosahedron.SampleDirections(f, options.face_subdivision);
    for (const Eigen::Vector3d& d : s.directions) s.reachable.push_back(d.z() >= sample_z ? 1 : 0);
    s.accumulated.assign(s.directions.size(), 0.0);
    s.silhouette.assign(s.directions.size(), 0.0);
    result[static_cast<size_t>(f)].face = f;
  }

  // Registered camera centres in the object frame, and their median distance.
  std::unordered_map<image_id_t, Eigen::Vector3d> centers;
  std::vector<double> distances;
  for (const CameraPose& camera : view.cameras) {
    if (!camera.registered) continue;
    const Eigen::Vector3d c = frame.ToObject(CameraCenter(camera.cam_from_world));
    centers[camera.image_id] = c;
    distances.push_back(c.norm());
  }
  const double median_distance = distances.empty() ? 1.0 : Median(std::move(distances));

  std::vector<Eigen::Vector3d> observers;
  const size_t stride = options.max_points > 0 && view.points.size() > static_cast<size_t>(options.max_points)
                            ? (view.points.size() + options.max_points - 1) / static_cast<size_t>(options.max_points)
                            : 1;
  for (size_t index = 0; index < view.points.size(); index += stride) {
    const ScenePoint& point = view.points[index];
    if (point.triangulation_angle_deg < options.min_triangulation_angle_deg) continue;
    if (point.reprojection_error_px > options.max_reprojection_error_px) continue;
    const Eigen::Vector3d p = frame.ToObject(point.xyz);
    if (p.norm() > options.max_point_radius) continue;
    observers.clear();
    for (image_id_t id : point.track) {
      auto it = centers.find(id);
      if (it != centers.end()) observers.push_back(it->second);
    }
    if (static_cast<int>(observers.size()) < options.min_track_length) continue;
    for (const Eigen::Vector3d& c : observers) {
      const Eigen::Vector3d ray = c - p;
      if (ray.norm() < 1e-12) continue;
      const Eigen::Vector3d d = ray.normalized();
      // Cameras closer than the median count fully, farther ones by distance.
      const double weight =
          static_cast<double>(stride) * std::min(1.0, median_distance / std::max(1e-12, c.norm()));
      result[static_cast<size_t>(icosahedron.FaceContaining(d))].observations += weight;
      for (int f = 0; f < Icosahedron::kNumFaces; ++f) {
        if (icosahedron.face(f).normal.dot(d) < cos_reach) continue;
        FaceSamples& s = samples[static_cast<size_t>(f)];
        for (size_t k = 0; k < s.directions.size(); ++k) {
          const double dot = s.directions[k].dot(d);
          if (dot < cos_kernel) continue;
          const double angle = std::acos(std::min(1.0, dot)) / kDeg;
          s.accumulated[k] += weight * (1.0 - angle / options.kernel_deg);
        }
      }
    }
  }

  // Silhouette coverage: each camera looking at the object sees its outline
  // from the camera's direction (the object centre stands for the object).
  const bool silhouettes = options.silhouette_views_per_sample > 0.0;
  if (silhouettes) {
    const double cos_silhouette_kernel = std::cos(options.silhouette_kernel_deg * kDeg);
    const double cos_off_axis = std::cos(options.silhouette_max_off_axis_deg * kDeg);
    for (const CameraPose& camera : view.cameras) {
      if (!camera.registered) continue;
      const Eigen::Vector3d center_in_camera = camera.cam_from_world * frame.center;
      if (center_in_camera.z() <= 0.0 || center_in_camera.normalized().z() < cos_off_axis) continue;
      const Eigen::Vector3d c = centers.at(camera.image_id);
      if (c.norm() < 1e-12) continue;
      const Eigen::Vector3d d = c.normalized();
      const double weight = std::min(1.0, median_distance / c.norm());
      for (int f = 0; f < Icosahedron::kNumFaces; ++f) {
        FaceSamples& s = samples[static_cast<size_t>(f)];
        for (size_t k = 0; k < s.directions.size(); ++k) {
          const double dot = s.directions[k].dot(d);
          if (dot < cos_silhouette_kernel) continue;
          const double angle = std::acos(std::min(1.0, dot)) / kDeg;
          s.silhouette[k] += weight * (1.0 - angle / options.silhouette_kernel_deg);
        }
      }
    }
  }

  for (int f = 0; f < Icosahedron::kNumFaces; ++f) {
    FaceCertainty& out = result[static_cast<size_t>(f)];
    const FaceSamples& s = samples[static_cast<size_t>(f)];
    const Eigen::Vector3d& normal = icosahedron.face(f).normal;
    double sum = 0.0, point_sum = 0.0, silhouette_sum = 0.0;
    double weakest = 2.0, weakest_alignment = -2.0;
    for (size_t k = 0; k < s.directions.size(); ++k) {
      if (!s.reachable[k]) continue;
      const double from_points = std::min(1.0, s.accumulated[k] / options.observations_per_sample);
      const double from_views =
          silhouettes ? std::min(1.0, s.silhouette[k] / options.silhouette_views_per_sample) : 0.0;
      const double coverage = std::max(from_points, from_views);
      point_sum += from_points;
      silhouette_sum += from_views;
      sum += coverage;
      ++out.num_samples;
      // Ties (typically all zero) go to the sample nearest the face centre.
      const double alignment = s.directions[k].dot(normal);
      if (coverage < weakest - 1e-12 || (coverage < weakest + 1e-12 && alignment > weakest_alignment)) {
        weakest = coverage;
        weakest_alignment = alignment;
        out.weakest_direction = s.directions[k];
      }
    }
    out.reachable = normal.z() >= support_z && out.num_samples > 0;
    out.certainty = out.num_samples > 0 ? sum / out.num_samples : 0.0;
    out.point_certainty = out.num_samples > 0 ? point_sum / out.num_samples : 0.0;
    out.silhouette_certainty = out.num_samples > 0 ? silhouette_sum / out.num_samples : 0.0;
    out.weakest_coverage = out.num_samples > 0 ? weakest : 0.0;
    if (out.num_samples == 0) out.weakest_direction = normal;
  }
  return result;
}

}  // namespace viewsphere
