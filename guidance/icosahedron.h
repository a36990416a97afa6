// The certainty icosahedron (after Pan et al.'s uncertainty icosahedron, seed
// 002 section 3.1) standing on the object frame's z-axis: one vertex on +z,
// so 5 top faces around it, 10 band faces around the horizon and 5 bottom
// faces. Each face gets a certainty in [0, 1] from the points and the
// directions they were seen from; low = the person must still visit it.
#pragma once

#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "capture/status.h"
#include "guidance/object_frame.h"
#include "guidance/reconstruction_view.h"

namespace viewsphere {

enum class FaceBand { kTop, kBand, kBottom };
const char* FaceBandName(FaceBand band);  // "top", "band", "bottom"

struct IcosahedronFace {
  std::array<int, 3> vertices{};    // indices into Icosahedron::vertices(), counter-clockwise seen from outside
  std::array<int, 3> neighbours{};  // faces sharing an edge
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  // outward unit normal (= centroid direction)
  double azimuth_deg = 0.0;         // of the normal, object frame
  double elevation_deg = 0.0;       // of the normal
  FaceBand band = FaceBand::kBand;
};

// A unit icosahedron in the object frame. Faces 0-4 are the top, 5-14 the band
// (alternating up- and down-pointing), 15-19 the bottom.
class Icosahedron {
 public:
  static constexpr int kNumFaces = 20;
  Icosahedron();
  const std::vector<Eigen::Vector3d>& vertices() const { return vertices_; }
  const std::vector<IcosahedronFace>& faces() const { return faces_; }
  const IcosahedronFace& face(int index) const;
  // The face whose spherical triangle contains `direction` (largest normal dot).
  int FaceContaining(const Eigen::Vector3d& direction) const;
  // Largest angle between a face normal and a point of its spherical triangle (its vertices), degrees.
  double FaceAngularRadiusDeg() const { return face_radius_deg_; }
  // Unit directions sampling face `index` area-evenly: the centroids of its
  // subdivision^2 sub-triangles, projected onto the sphere.
  std::vector<Eigen::Vector3d> SampleDirections(int index, int subdivision) const;
  // "top face 3 (azimuth 36°, elevation 53°)".
  std::string FaceName(int index) const;

 private:
  std::vector<Eigen::Vector3d> vertices_;
  std::vector<IcosahedronFace> faces_;
  double face_radius_deg_ = 0.0;
};

struct CertaintyOptions {
  // Points seen by fewer registered images are not trusted.
  int min_track_length = 2;
  // Points triangulated under a smaller angle are too uncertain to count.
  double min_triangulation_angle_deg = 2.0;
  // Points with a larger mean reprojection error are left out (0 = unknown, kept).
  double max_reprojection_error_px = 4.0;
  // Points farther than this from the object centre (object radii) are background.
  double max_point_radius = 1.6;
  // An observation (direction from a point toward a camera that sees it) covers
  // face samples within this angle, with a weight falling linearly to 0 there.
  double kernel_deg = 12.0;
  // Weighted observations that saturate one face sample (certainty 1 there).
  double observations_per_sample = 10.0;
  // Each face is sampled by subdivision^2 directions.
  int face_subdivision = 4;
  // With more points than this, every k-th point is used with k times the
  // weight: the certainty stays the same in expectation while its cost stops
  // growing with the model (it runs after every shot). 0 = all points.
  int max_points = 8000;
  // Faces whose normal is below this elevation point into the support plane
  // (the table) and are unreachable: the 5 bottom faces. For an object on a
  // stand that can be shot from below, set this and the next to -90.
  double support_elevation_deg = -30.0;
  // Samples below this elevation are not counted: with the object on a table
  // the camera stays above the object's centre, so directions from the points
  // toward it hardly ever point below the horizon.
  double min_sample_elevation_deg = -5.0;
  // Silhouette coverage, for an object without texture whose shape will come
  // from its masks and the visual hull (issue 14): every registered camera
  // whose optical axis passes within `silhouette_max_off_axis_deg` of the
  // object centre observes the object from its direction, as a point would,
  // whether or not SfM found points there. This many such views (weighted
  // within `silhouette_kernel_deg`) saturate a face sample. 0 = off: points
  // only, seed 002's rule.
  double silhouette_views_per_sample = 0.0;
  double silhouette_kernel_deg = 40.0;
  double silhouette_max_off_axis_deg = 25.0;
  Status Check() const;
};

struct FaceCertainty {
  int face = 0;
  double certainty = 0.0;     // mean saturated coverage of the face's reachable samples, [0, 1]
  bool reachable = true;      // false: points into the support plane
  int num_samples = 0;        // reachable samples of the face
  double observations = 0.0;  // weighted observations that reached the face
  // The face's least covered reachable sample (object frame) and its coverage:
  // where a replenish hint aims.
  Eigen::Vector3d weakest_direction = Eigen::Vector3d::UnitZ();
  double weakest_coverage = 0.0;
  // With silhouette coverage on: the face's certainty from the points alone
  // and from the views alone (`certainty` takes the better of the two per
  // sample); without it, point_certainty = certainty and silhouette_certainty = 0.
  double point_certainty = 0.0;
  double silhouette_certainty = 0.0;
};

// Whether `face` reaches `threshold` only thanks to the silhouettes (its
// points alone leave it below): the faces SfM could not confirm.
inline bool CoveredBySilhouettesOnly(const FaceCertainty& face, double threshold) {
  return face.certainty >= threshold && face.point_certainty < threshold &&
         face.silhouette_certainty > face.point_certainty;
}

// Certainty of every face (index = face index) of `icosahedron` in `frame`.
std::vector<FaceCertainty> ComputeFaceCertainty(const ReconstructionView& view, const ObjectFrame& frame,
                                                const Icosahedron& icosahedron, const CertaintyOptions& options);

}  // namespace viewsphere
