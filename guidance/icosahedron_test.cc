#include "guidance/icosahedron.h"

#include <cmath>
#include <random>
#include <set>

#include <gtest/gtest.h>

#include "guidance/hints.h"
#include "guidance/test_layouts.h"

namespace viewsphere {
namespace {

using testing_layouts::CameraAt;
using testing_layouts::CylinderPoints;
using testing_layouts::MakeView;
using testing_layouts::RandomSimilarity;
using testing_layouts::Ring;
using testing_layouts::ShotSpec;
using testing_layouts::Similarity;

TEST(IcosahedronTest, StandsOnZWithFiveTenFiveFaces) {
  const Icosahedron ico;
  ASSERT_EQ(ico.vertices().size(), 12u);
  ASSERT_EQ(ico.faces().size(), 20u);
  EXPECT_NEAR((ico.vertices()[0] - Eigen::Vector3d::UnitZ()).norm(), 0.0, 1e-12);
  int top = 0, band = 0, bottom = 0;
  for (int f = 0; f < Icosahedron::kNumFaces; ++f) {
    const IcosahedronFace& face = ico.face(f);
    EXPECT_NEAR(face.normal.norm(), 1.0, 1e-12);
    // Outward and perpendicular to the face's plane.
    const Eigen::Vector3d& a = ico.vertices()[face.vertices[0]];
    const Eigen::Vector3d& b = ico.vertices()[face.vertices[1]];
    const Eigen::Vector3d& c = ico.vertices()[face.vertices[2]];
    EXPECT_GT((b - a).cross(c - a).normalized().dot(face.normal), 1.0 - 1e-12);
    EXPECT_NEAR(face.normal.dot(a), face.normal.dot(b), 1e-12);
    // Regular: all edges equal.
    EXPECT_NEAR((b - a).norm(), (c - b).norm(), 1e-12);
    EXPECT_NEAR((a - c).norm(), (c - b).norm(), 1e-12);
    switch (face.band) {
      case FaceBand::kTop: ++top; EXPECT_NEAR(face.elevation_deg, 52.62, 0.05); break;
      case FaceBand::kBand: ++band; EXPECT_NEAR(std::abs(face.elevation_deg), 10.81, 0.05); break;
      case FaceBand::kBottom: ++bottom; EXPECT_NEAR(face.elevation_deg, -52.62, 0.05); break;
    }
  }
  EXPECT_EQ(top, 5);
  EXPECT_EQ(band, 10);
  EXPECT_EQ(bottom, 5);
  EXPECT_NEAR(ico.FaceAngularRadiusDeg(), 37.38, 0.01);
}

TEST(IcosahedronTest, AdjacencyIsSymmetricAndSharesEdges) {
  const Icosahedron ico;
  std::vector<int> faces_per_vertex(12, 0);
  for (int f = 0; f < Icosahedron::kNumFaces; ++f) {
    const IcosahedronFace& face = ico.face(f);
    for (int v : face.vertices) ++faces_per_vertex[static_cast<size_t>(v)];
    std::set<int> distinct(face.neighbours.begin(), face.neighbours.end());
    EXPECT_EQ(distinct.size(), 3u);
    for (int g : face.neighbours) {
      const IcosahedronFace& other = ico.face(g);
      EXPECT_NE(g, f);
      EXPECT_TRUE(std::find(other.neighbours.begin(), other.neighbours.end(), f) != other.neighbours.end());
      int shared = 0;
      for (int u : face.vertices)
        for (int v : other.vertices) shared += u == v;
      EXPECT_EQ(shared, 2);
      // Neighbouring normals are 41.81° apart (dihedral angle 138.19°).
      EXPECT_NEAR(AngleBetweenDeg(face.normal, other.normal), 41.81, 0.01);
    }
  }
  for (int count : faces_per_vertex) EXPECT_EQ(count, 5);
  // The top faces neighbour two top faces and one band face.
  for (int f = 0; f < 5; ++f) {
    int band_neighbours = 0;
    for (int g : ico.face(f).neighbours) band_neighbours += ico.face(g).band == FaceBand::kBand;
    EXPECT_EQ(band_neighbours, 1);
  }
}

TEST(IcosahedronTest, SamplesLieInTheirFace) {
  const Icosahedron ico;
  for (int f = 0; f < Icosahedron::kNumFaces; ++f) {
    EXPECT_EQ(ico.FaceContaining(ico.face(f).normal), f);
    const auto samples = ico.SampleDirections(f, 4);
    ASSERT_EQ(samples.size(), 16u);
    for (const Eigen::Vector3d& s : samples) {
      EXPECT_NEAR(s.norm(), 1.0, 1e-12);
      EXPECT_EQ(ico.FaceContaining(s), f);
    }
  }
  EXPECT_EQ(ico.SampleDirections(3, 1).size(), 1u);
  EXPECT_NEAR((ico.SampleDirections(3, 1)[0] - ico.face(3).normal).norm(), 0.0, 1e-12);
}

// A ring at 20° plus optional high shots, seen through a random gauge.
struct Scene {
  std::vector<ShotSpec> shots;
  std::vector<testing_layouts::SurfacePoint> points;
  Similarity gauge;
};

Scene MakeScene(uint64_t seed, bool with_top) {
  std::mt19937_64 rng(seed);
  Scene scene;
  scene.gauge = RandomSimilarity(&rng);
  scene.shots = Ring(12, 30.0, 20.0);
  if (with_top) {
    for (const ShotSpec& s : Ring(5, 72.0, 55.0, 4.0, 36.0)) scene.shots.push_back(s);
    for (const ShotSpec& s : Ring(3, 120.0, 75.0, 4.0, 0.0)) scene.shots.push_back(s);
  }
  scene.points = CylinderPoints(3000, &rng);
  return scene;
}

ObjectFrame TrueFrame(const Similarity& gauge) {
  ObjectFrame frame;
  frame.center = gauge.Apply(Eigen::Vector3d::Zero());
  frame.sfm_from_object = gauge.rotation.toRotationMatrix();
  frame.radius = gauge.scale;
  return frame;
}

std::vector<Rigid3d> Cameras(const std::vector<ShotSpec>& shots) {
  std::vector<Rigid3d> cameras;
  for (const ShotSpec& s : shots) cameras.push_back(CameraAt(s));
  return cameras;
}

TEST(CertaintyTest, RingCoversTheBandButNotTheTop) {
  const Icosahedron ico;
  const Scene scene = MakeScene(21, /*with_top=*/false);
  const ReconstructionView view = MakeView(Cameras(scene.shots), scene.points, scene.gauge);
  const auto faces = ComputeFaceCertainty(view, TrueFrame(scene.gauge), ico, CertaintyOptions());
  ASSERT_EQ(faces.size(), 20u);
  for (const FaceCertainty& face : faces) {
    EXPECT_GE(face.certainty, 0.0);
    EXPECT_LE(face.certainty, 1.0);
    switch (ico.face(face.face).band) {
      case FaceBand::kTop: EXPECT_LT(face.certainty, 0.6) << face.face; EXPECT_TRUE(face.reachable); break;
      case FaceBand::kBand: EXPECT_GT(face.certainty, 0.6) << face.face; EXPECT_TRUE(face.reachable); break;
      case FaceBand::kBottom: EXPECT_FALSE(face.reachable) << face.face; break;
    }
  }
}

TEST(CertaintyTest, GrowsMonotonicallyAsCamerasAreAdded) {
  const Icosahedron ico;
  const Scene scene = MakeScene(22, /*with_top=*/true);
  const ObjectFrame frame = TrueFrame(scene.gauge);
  const std::vector<Rigid3d> all = Cameras(scene.shots);
  std::vector<double> previous(20, 0.0);
  double previous_total = 0.0;
  for (size_t n = 2; n <= all.size(); ++n) {
    const std::vector<Rigid3d> some(all.begin(), all.begin() + static_cast<std::ptrdiff_t>(n));
    const auto faces = ComputeFaceCertainty(MakeView(some, scene.points, scene.gauge), frame, ico, CertaintyOptions());
    double total = 0.0;
    for (const FaceCertainty& face : faces) {
      EXPECT_GE(face.certainty, previous[static_cast<size_t>(face.face)] - 1e-12) << "face " << face.face << ", " << n << " cameras";
      previous[static_cast<size_t>(face.face)] = face.certainty;
      total += face.certainty;
    }
    // Every ring shot adds a new direction.
    if (n <= 12) {
      EXPECT_GT(total, previous_total) << n << " cameras added nothing";
    }
    previous_total = total;
  }
  // With the high shots every reachable face is covered.
  const auto faces = ComputeFaceCertainty(MakeView(all, scene.points, scene.gauge), frame, ico, CertaintyOptions());
  for (const FaceCertainty& face : faces) {
    if (face.reachable) {
      EXPECT_GE(face.certainty, 0.6) << ico.FaceName(face.face);
    }
  }
}

TEST(CertaintyTest, BackgroundAndWeakPointsAreIgnored) {
  const Icosahedron ico;
  Scene scene = MakeScene(23, /*with_top=*/false);
  const ObjectFrame frame = TrueFrame(scene.gauge);
  ReconstructionView view = MakeView(Cameras(scene.shots), scene.points, scene.gauge);
  const auto before = ComputeFaceCertainty(view, frame, ico, CertaintyOptions());
  ReconstructionView cluttered = view;
  ScenePoint far_point;
  far_point.track = {1, 2, 3};
  far_point.triangulation_angle_deg = 10.0;
  ScenePoint weak_point = far_point;
  weak_point.triangulation_angle_deg = 0.5;  // below the minimum
  weak_point.xyz = scene.gauge.Apply(Eigen::Vector3d(0, 0, 1));
  for (int i = 0; i < 500; ++i) {
    far_point.xyz = scene.gauge.Apply(Eigen::Vector3d(0.0, 0.0, 2.0 + 0.01 * i));  // above the object, > 1.6 radii
    cluttered.points.push_back(far_point);
    cluttered.points.push_back(weak_point);
  }
  const auto after = ComputeFaceCertainty(cluttered, frame, ico, CertaintyOptions());
  for (int f = 0; f < 20; ++f) EXPECT_DOUBLE_EQ(after[static_cast<size_t>(f)].certainty, before[static_cast<size_t>(f)].certainty);
}

// A textureless object: the cameras walk the band and the top, but SfM found
// no point on the object. Points alone cover nothing; with silhouette
// coverage the views cover every reachable face, and the faces covered that
// way are told apart (point_certainty stays 0). A ring alone still leaves the
// top uncovered: the silhouettes see only what the cameras face.
TEST(CertaintyTest, SilhouettesCoverWhatTheViewsSeeWherePointsAreMissing) {
  const Icosahedron ico;
  Scene scene = MakeScene(24, /*with_top=*/true);
  scene.points.clear();
  const ObjectFrame frame = TrueFrame(scene.gauge);
  const ReconstructionView view = MakeView(Cameras(scene.shots), scene.points, scene.gauge);
  const auto points_only = ComputeFaceCertainty(view, frame, ico, CertaintyOptions());
  CertaintyOptions options;
  options.silhouette_views_per_sample = 1.5;
  const auto with_silhouettes = ComputeFaceCertainty(view, frame, ico, options);
  for (int f = 0; f < 20; ++f) {
    const FaceCertainty& p = points_only[static_cast<size_t>(f)];
    const FaceCertainty& s = with_silhouettes[static_cast<size_t>(f)];
    EXPECT_EQ(p.certainty, 0.0) << f;
    EXPECT_EQ(p.silhouette_certainty, 0.0) << f;
    EXPECT_EQ(s.point_certainty, 0.0) << f;
    EXPECT_DOUBLE_EQ(s.certainty, s.silhouette_certainty) << f;
    if (s.reachable) {
      EXPECT_GE(s.certainty, 0.6) << ico.FaceName(f) << " is seen by the shots";
    }
  }
  // The verdict: complete, and every reachable face is named as covered by the silhouettes only.
  HintOptions hints;
  const std::vector<int> attempts(20, 0);
  const CompletenessVerdict verdict = JudgeCompleteness(with_silhouettes, attempts, ico, hints);
  EXPECT_TRUE(verdict.complete) << verdict.message;
  EXPECT_EQ(verdict.silhouette_only_faces.size(), 15u);
  EXPECT_NE(verdict.message.find("SfM found too few points there"), std::string::npos) << verdict.message;
  EXPECT_NE(verdict.message.find("viewsphere hull"), std::string::npos) << verdict.message;
  const CompletenessVerdict without = JudgeCompleteness(points_only, attempts, ico, hints);
  EXPECT_FALSE(without.complete);
  EXPECT_TRUE(without.silhouette_only_faces.empty());
  // The ring alone (the first 12 shots, 20° up): band covered, top not.
  const std::vector<Rigid3d> all = Cameras(scene.shots);
  const ReconstructionView ring = MakeView({all.begin(), all.begin() + 12}, scene.points, scene.gauge);
  for (const FaceCertainty& face : ComputeFaceCertainty(ring, frame, ico, options)) {
    if (ico.face(face.face).band == FaceBand::kTop) {
      EXPECT_LT(face.certainty, 0.6) << ico.FaceName(face.face);
    } else if (ico.face(face.face).band == FaceBand::kBand) {
      EXPECT_GE(face.certainty, 0.6) << ico.FaceName(face.face);
    }
  }
  // Cameras that look away from the object observe nothing of it.
  ReconstructionView away = view;
  for (CameraPose& camera : away.cameras) {
    camera.cam_from_world =
        Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitY())), Eigen::Vector3d::Zero()) *
        camera.cam_from_world;
  }
  for (const FaceCertainty& face : ComputeFaceCertainty(away, frame, ico, options))
    EXPECT_EQ(face.silhouette_certainty, 0.0) << face.face;
}

TEST(CertaintyTest, SupportElevationDecidesReachability) {
  const Icosahedron ico;
  const Scene scene = MakeScene(24, /*with_top=*/false);
  const ReconstructionView view = MakeView(Cameras(scene.shots), scene.points, scene.gauge);
  CertaintyOptions on_stand;
  on_stand.support_elevation_deg = -90.0;
  on_stand.min_sample_elevation_deg = -90.0;
  for (const FaceCertainty& face : ComputeFaceCertainty(view, TrueFrame(scene.gauge), ico, on_stand)) {
    EXPECT_TRUE(face.reachable);
    EXPECT_EQ(face.num_samples, 16);
  }
  CertaintyOptions bad;
  bad.kernel_deg = 0.0;
  EXPECT_EQ(bad.Check().code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace viewsphere
