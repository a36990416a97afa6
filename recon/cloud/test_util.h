// Test and benchmark helper: a labelled "dense" cloud of the synthetic world
// in a synthetic session's model gauge (surface samples with noise, plus
// uniform outliers), the labels being the ground truth for cleanup.
#pragma once

#include <cstdint>
#include <random>
#include <vector>

#include <Eigen/Core>
#include <open3d/geometry/PointCloud.h>

#include "fixtures/synthetic_session.h"
#include "fixtures/synthetic_world.h"

namespace viewsphere::testing_util {

// Ground-truth class of a cloud point.
enum class PointLabel : uint8_t { kObject = 0, kTable = 1, kBackground = 2, kOutlier = 3 };

struct LabelledCloudOptions {
  size_t object_samples = 30000;  // on the object alone
  size_t scene_samples = 60000;   // on the whole scene (its object samples are dropped)
  double noise_m = 0.0005;        // Gaussian noise along a random direction, world metres
  double outlier_fraction = 0.02; // uniform in a cube of `outlier_extent_m` around the object
  double outlier_extent_m = 0.5;
  uint64_t seed = 3;
};

struct LabelledCloud {
  open3d::geometry::PointCloud cloud;  // model gauge, with normals and label colours
  std::vector<PointLabel> labels;
};

inline LabelledCloud MakeLabelledCloud(const SyntheticWorld& world, const Sim3d& model_from_world,
                                       const LabelledCloudOptions& options) {
  LabelledCloud out;
  std::mt19937_64 rng(options.seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  const auto add = [&](const SurfaceSample& s, PointLabel label) {
    const Eigen::Vector3d noise = options.noise_m * Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng));
    out.cloud.points_.push_back(model_from_world.Apply(s.position + noise));
    out.cloud.normals_.push_back(model_from_world.rotation * s.normal);
    out.cloud.colors_.push_back(label == PointLabel::kObject ? Eigen::Vector3d(0.8, 0.3, 0.2)
                                                             : Eigen::Vector3d(0.4, 0.4, 0.5));
    out.labels.push_back(label);
  };
  for (const SurfaceSample& s : world.SampleSurface(options.object_samples, options.seed, true)) {
    add(s, PointLabel::kObject);
  }
  for (const SurfaceSample& s : world.SampleSurface(options.scene_samples, options.seed + 1, false)) {
    if (s.label == SceneMesh::kObject) continue;
    add(s, s.label == SceneMesh::kTable ? PointLabel::kTable : PointLabel::kBackground);
  }
  const Eigen::Vector3d center = world.ObjectBounds().center();
  std::uniform_real_distribution<double> uniform(-0.5, 0.5);
  const size_t outliers = static_cast<size_t>(options.outlier_fraction * static_cast<double>(out.labels.size()));
  for (size_t i = 0; i < outliers; ++i) {
    SurfaceSample s;
    s.position = center + options.outlier_extent_m * Eigen::Vector3d(uniform(rng), uniform(rng), uniform(rng));
    s.normal = Eigen::Vector3d::UnitZ();
    add(s, PointLabel::kOutlier);
  }
  return out;
}

// Share of points of each label that `kept` (indices) retains.
inline std::vector<double> KeptShareByLabel(const std::vector<PointLabel>& labels, const std::vector<size_t>& kept) {
  std::vector<double> total(4, 0.0), retained(4, 0.0);
  for (PointLabel label : labels) total[static_cast<int>(label)] += 1.0;
  for (size_t i : kept) retained[static_cast<int>(labels[i])] += 1.0;
  std::vector<double> share(4, 0.0);
  for (int k = 0; k < 4; ++k) share[k] = total[k] > 0.0 ? retained[k] / total[k] : 0.0;
  return share;
}

}  // namespace viewsphere::testing_util
