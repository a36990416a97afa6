// The post-SfM chain on a model the engine made from real images: `replay`
// of Middlebury's templeSparseRing (16 real 640x480 shots) -> `dense` ->
// `clean` -> `mesh` -> `measure --reference-mm` -> `export` in every format,
// each export read by the tool its users run (tests/export_readers_test_util.h).
// The dataset's ground truth (templeSR_par.txt: K, R, t in metres; the tight
// object box of its README) judges the model: the engine's camera centres
// are aligned to the true ones (similarity, Umeyama), which carries the true
// box into the model and checks the reference scale `measure` derived.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>

#include <Eigen/Geometry>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <open3d/geometry/PointCloud.h>
#include <open3d/geometry/TriangleMesh.h>
#include <open3d/io/PointCloudIO.h>
#include <open3d/io/TriangleMeshIO.h>

#include "capture/geometry.h"
#include "capture/stats.h"
#include "recon/cloud/ply.h"
#include "recon/measure/export.h"
#include "recon/sfm/colmap_model.h"
#include "tests/e2e_util.h"
#include "tests/export_readers_test_util.h"

namespace viewsphere {
namespace {

namespace fs = std::filesystem;
using viewsphere_test::Describe;
using viewsphere_test::RunResult;
using viewsphere_test::TempDir;
using viewsphere_test::WithTimeout;

const std::string kTemple = std::string(VIEWSPHERE_SOURCE_DIR) + "/../shared/datasets/middlebury_templeSparseRing";
// README_middlebury.txt: "The (tight) bounding box for the templeSparseRing model", metres.
const Eigen::Vector3d kBoxMin(-0.073568, 0.021728, -0.012445);
const Eigen::Vector3d kBoxMax(0.028855, 0.181892, 0.062736);
// The reference: the two cameras farthest apart on the ring (1125 mm).
const char* kReferenceA = "templeSR0002.png";
const char* kReferenceB = "templeSR0016.png";

// Camera centres C = -R^T t of templeSR_par.txt, by image name.
std::map<std::string, Eigen::Vector3d> TrueCentres() {
  std::map<std::string, Eigen::Vector3d> centres;
  std::ifstream in(kTemple + "/templeSR_par.txt");
  int count = 0;
  in >> count;
  for (int i = 0; i < count; ++i) {
    std::string name;
    double v[21];
    in >> name;
    for (double& x : v) in >> x;
    if (!in) break;
    Eigen::Matrix3d R;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) R(r, c) = v[9 + 3 * r + c];
    centres[name] = -R.transpose() * Eigen::Vector3d(v[18], v[19], v[20]);
  }
  return centres;
}

size_t CloudSize(const std::string& path) {
  open3d::geometry::PointCloud cloud;
  EXPECT_TRUE(open3d::io::ReadPointCloud(path, cloud)) << path;
  return cloud.points_.size();
}

// Points of `cloud` (model frame) in the true frame.
std::vector<Eigen::Vector3d> InTrueFrame(const std::string& path, const Eigen::Matrix4d& true_from_model) {
  open3d::geometry::PointCloud cloud;
  EXPECT_TRUE(open3d::io::ReadPointCloud(path, cloud)) << path;
  std::vector<Eigen::Vector3d> out;
  for (const Eigen::Vector3d& p : cloud.points_) out.push_back((true_from_model * p.homogeneous()).head<3>());
  return out;
}

bool InBox(const Eigen::Vector3d& p, double margin) {
  return (p.array() >= kBoxMin.array() - margin).all() && (p.array() <= kBoxMax.array() + margin).all();
}

class Stopwatch {
 public:
  double Lap() {
    const auto now = std::chrono::steady_clock::now();
    const double s = std::chrono::duration<double>(now - last_).count();
    last_ = now;
    return s;
  }

 private:
  std::chrono::steady_clock::time_point last_ = std::chrono::steady_clock::now();
};

RunResult RunStep(const std::vector<std::string>& args, double timeout_s, Stopwatch* watch, const char* label) {
  watch->Lap();
  const RunResult r = viewsphere_test::RunViewsphere(args, WithTimeout(timeout_s));
  std::printf("[temple chain] %-18s %6.1f s\n", label, watch->Lap());
  return r;
}

TEST(TempleChainE2eTest, ReplayDenseCleanMeshMeasureExportOnRealImages) {
  ASSERT_TRUE(fs::exists(kTemple + "/templeSR0001.png")) << "dataset missing: " << kTemple;
  const std::map<std::string, Eigen::Vector3d> truth = TrueCentres();
  ASSERT_EQ(truth.size(), 16u) << kTemple << "/templeSR_par.txt";
  TempDir tmp;
  // Only the images: the dataset folder also holds the parameter files.
  fs::create_directories(tmp.Sub("temple"));
  for (const auto& [name, centre] : truth) fs::create_symlink(kTemple + "/" + name, tmp.Sub("temple/") + name);
  const std::string s = tmp.Sub("s");
  Stopwatch watch, total;

  // templeSR_par.txt's K in COLMAP's pixel convention (+0.5 on the principal point).
  RunResult r = RunStep({"replay", tmp.Sub("temple"), "--session", s, "--camera-params",
                         "PINHOLE 1520.4,1525.9,302.82,247.37"},
                        300, &watch, "replay");
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  const StatusOr<SparseModel> model = ReadSparseModel(s + "/model");
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  // loop_e2e_test pins the registration (16/16); here the chain needs most of the ring and both reference cameras.
  ASSERT_GE(model->images.size(), 12u);
  ASSERT_NE(model->FindImageByName(kReferenceA), nullptr);
  ASSERT_NE(model->FindImageByName(kReferenceB), nullptr);

  // Working size 320 px (half the shots'), two threads: the chain stays within
  // about 3 minutes on two cores.
  r = RunStep({"dense", s, "--max-image-size", "320", "--threads", "2"}, 400, &watch, "dense");
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  const size_t fused = CloudSize(s + "/dense/fused.ply");
  // 16 views of ~55 k object pixels at 320 px, about half with a consistent depth,
  // merged across the views that agree (36 k on this machine): an order of magnitude either way is broken.
  EXPECT_GE(fused, 12000u);
  EXPECT_LE(fused, 150000u);

  r = RunStep({"clean", s}, 120, &watch, "clean");
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  const size_t cleaned = CloudSize(s + "/dense/cleaned.ply");
  // Outliers, the support plane and stray components are a minority (32 k of 36 k kept here).
  EXPECT_GE(cleaned, fused * 6 / 10);
  EXPECT_LT(cleaned, fused);

  r = RunStep({"mesh", s, "--threads", "2"}, 400, &watch, "mesh");
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  open3d::geometry::TriangleMesh mesh;
  ASSERT_TRUE(open3d::io::ReadTriangleMesh(s + "/mesh/mesh.ply", mesh));
  // Poisson depth 8 (a 256^3 grid over the object box) closes the temple in ~160 k triangles;
  // fewer than 40 k is a blob, more than 500 k a grid-sized surface around noise.
  EXPECT_GE(mesh.triangles_.size(), 40000u);
  EXPECT_LE(mesh.triangles_.size(), 500000u);
  ASSERT_TRUE(mesh.HasVertexColors());

  // The reference length: the true distance of two camera centres, in mm.
  const double reference_mm = 1000.0 * (truth.at(kReferenceA) - truth.at(kReferenceB)).norm();
  char reference[32];
  std::snprintf(reference, sizeof(reference), "%.6f", reference_mm);
  r = RunStep({"measure", s, "--json", "--reference-mm", reference, "--between", kReferenceA, kReferenceB}, 120,
              &watch, "measure");
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  const nlohmann::json measured = nlohmann::json::parse(r.out, nullptr, /*allow_exceptions=*/false);
  ASSERT_TRUE(measured.is_object()) << Describe(r);
  ASSERT_EQ(measured.at("scale_source").get<std::string>().rfind("reference", 0), 0u) << measured.dump(2);
  const double m_per_unit = measured.at("scale_m_per_unit").get<double>();

  // The engine's camera centres against the true ones: a similarity.
  Eigen::Matrix3Xd from(3, model->images.size()), to(3, model->images.size());
  int column = 0;
  for (const auto& [id, image] : model->images) {
    ASSERT_EQ(truth.count(image.name), 1u) << image.name;
    from.col(column) = CameraCenter(image.cam_from_world);
    to.col(column++) = truth.at(image.name);
  }
  const Eigen::Matrix4d true_from_model = Eigen::umeyama(from, to, /*with_scaling=*/true);
  const double alignment_scale = true_from_model.topLeftCorner<3, 3>().col(0).norm();
  double worst_mm = 0.0;
  for (int i = 0; i < from.cols(); ++i)
    worst_mm = std::max(worst_mm, 1000.0 * ((true_from_model * from.col(i).homogeneous()).head<3>() - to.col(i)).norm());
  std::printf("[temple chain] scale %.6f m/unit from the reference, %.6f from all centres; worst centre %.2f mm\n",
              m_per_unit, alignment_scale, worst_mm);
  // The ring sits ~0.55 m from the object: the engine's poses put every centre within 5 mm of the truth.
  EXPECT_LT(worst_mm, 5.0);
  // Two centres against sixteen: the same scale within 1 %.
  EXPECT_NEAR(m_per_unit / alignment_scale, 1.0, 0.01);

  // The object survives cleanup: the cleaned cloud lies in the true box (5 mm
  // margin: the fused surface is ~1 px (0.7 mm at 320 px) noisy, plus the
  // alignment), keeps the fused points that were in it, and still spans the box.
  const std::vector<Eigen::Vector3d> fused_true = InTrueFrame(s + "/dense/fused.ply", true_from_model);
  const std::vector<Eigen::Vector3d> cleaned_true = InTrueFrame(s + "/dense/cleaned.ply", true_from_model);
  constexpr double kMargin = 0.005;
  size_t fused_in = 0, cleaned_in = 0;
  for (const Eigen::Vector3d& p : fused_true) fused_in += InBox(p, kMargin) ? 1 : 0;
  std::vector<double> axis[3];
  for (const Eigen::Vector3d& p : cleaned_true) {
    if (!InBox(p, kMargin)) continue;
    ++cleaned_in;
    for (int k = 0; k < 3; ++k) axis[k].push_back(p[k]);
  }
  std::printf("[temple chain] fused %zu (%zu in the true box), cleaned %zu (%zu in it), mesh %zu vertices %zu "
              "triangles\n",
              fused, fused_in, cleaned, cleaned_in, mesh.vertices_.size(), mesh.triangles_.size());
  EXPECT_GE(cleaned_in, cleaned * 9 / 10) << "cleaned points outside the true box";
  EXPECT_GE(cleaned_in, fused_in * 85 / 100) << "cleanup removed the object";
  ASSERT_GT(cleaned_in, 100u);
  const Eigen::Vector3d box = kBoxMax - kBoxMin;
  for (int k = 0; k < 3; ++k) {
    const double span = Quantile(axis[k], 0.99) - Quantile(axis[k], 0.01);
    std::printf("[temple chain] cleaned span along true axis %d: %.1f of %.1f mm\n", k, 1000.0 * span,
                1000.0 * box[k]);
    EXPECT_GE(span, 0.8 * box[k]) << "axis " << k;
  }

  // Height, width, depth against the true box: up is the truth's +y (the ring
  // circles it); width the longer, depth the shorter of its x and z sides.
  // Tolerance -15 % .. +5 %: measure takes 1-99 % quantiles of the points
  // (a few % under a tight box), the half-size dense misses thin tips (the
  // pediment, column edges) and the back side seen by few of the 16 views;
  // the reference scale itself is good to < 1 %, so a wrong scale, a lost
  // part or a wrong up axis fall outside.
  const nlohmann::json& mm = measured.at("dimensions_mm");
  const double true_height = 1000.0 * box.y(), true_width = 1000.0 * std::max(box.x(), box.z()),
               true_depth = 1000.0 * std::min(box.x(), box.z());
  std::printf("[temple chain] measure height %.1f (true %.1f) width %.1f (%.1f) depth %.1f (%.1f) mm\n",
              mm.at("height").get<double>(), true_height, mm.at("width").get<double>(), true_width,
              mm.at("depth").get<double>(), true_depth);
  for (const auto& [name, truth_mm] : std::vector<std::pair<const char*, double>>{
           {"height", true_height}, {"width", true_width}, {"depth", true_depth}}) {
    const double value = mm.at(name).get<double>();
    EXPECT_GE(value, 0.85 * truth_mm) << name;
    EXPECT_LE(value, 1.05 * truth_mm) << name;
  }

  // Every export format, then the reader its users run on it.
  for (const char* format : {"colmap", "ply", "obj", "gltf", "nerfstudio"}) {
    r = RunStep({"export", s, "--format", format}, 180, &watch, (std::string("export ") + format).c_str());
    ASSERT_EQ(r.exit_code, 0) << format << ": " << Describe(r);
  }
  const std::string e = s + "/export";
  fs::create_directories(tmp.Sub("colmap_scratch"));
  viewsphere_test::ExpectColmapReadsExport(e + "/colmap", *model, tmp.Sub("colmap_scratch"));
  viewsphere_test::ExpectOpen3dReadsCloud(e + "/ply/cloud.ply", cleaned);
  viewsphere_test::ExpectOpen3dReadsMesh(e + "/ply/mesh.ply", mesh.vertices_.size(), mesh.triangles_.size());
  viewsphere_test::ExpectOpen3dReadsMesh(e + "/obj/mesh.obj", mesh.vertices_.size(), mesh.triangles_.size());
  for (const char* file : {"/gltf/mesh.gltf", "/gltf/mesh.glb"})
    viewsphere_test::ExpectKhronosValid(e + file, mesh.triangles_.size(), mesh.vertices_.size());
  ExportTransform metric;
  metric.scale = m_per_unit;
  viewsphere_test::ExpectNerfstudioMatchesModel(e + "/nerfstudio", *model, metric);
  std::printf("[temple chain] %-18s %6.1f s\n", "readers", watch.Lap());

  // The window's model screen on this real session, headless and driven by a
  // script: the two-point measure between the cleaned cloud's leftmost and
  // rightmost points in its first view reads their true distance (the
  // dataset's frame) within 1 %, and a box deleted there and saved is what
  // `clean --edits` then writes.
  // A first run says how the view is drawn (its JSON); the clicks go where it projects the points.
  const std::string first = tmp.Sub("gui_first.json");
  std::ofstream(first) << "{\"steps\": [{\"screenshot\": \"start.png\"}]}";
  r = RunStep({"gui", "--session", s, "--offscreen", "--script", first, "--screenshots", tmp.Sub("gui")}, 300, &watch,
              "gui (view)");
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  const nlohmann::json start = nlohmann::json::parse(viewsphere_test::ReadText(tmp.Sub("gui/start.json")), nullptr, false);
  ASSERT_TRUE(start.contains("view")) << start.dump(2);
  auto vec = [](const nlohmann::json& j) { return Eigen::Vector3d(j[0].get<double>(), j[1].get<double>(), j[2].get<double>()); };
  const nlohmann::json& v = start["view"];
  const Rigid3d cam_from_model = LookAt(vec(v["eye"]), vec(v["target"]), vec(v["up"]));
  const double f = 0.5 * v["height"].get<double>() / std::tan(0.5 * v["vertical_fov_deg"].get<double>() * M_PI / 180.0);
  const Eigen::Vector2d principal(0.5 * v["width"].get<double>(), 0.5 * v["height"].get<double>());
  const Eigen::Vector2d viewport_min(start["viewport"][0].get<double>(), start["viewport"][1].get<double>());
  Eigen::Vector2d left(1e9, 0), right(-1e9, 0);
  StatusOr<open3d::geometry::PointCloud> shown = ReadCloudPly(s + "/dense/cleaned.ply");
  ASSERT_TRUE(shown.ok()) << shown.status().ToString();
  for (const Eigen::Vector3d& x : shown->points_) {
    const Eigen::Vector3d c = cam_from_model * x;
    if (c.z() <= 0.0) continue;
    const Eigen::Vector2d p = f * c.head<2>() / c.z() + principal + viewport_min;
    if (p.x() < left.x()) left = p;
    if (p.x() > right.x()) right = p;
  }
  const std::string script = tmp.Sub("gui.json");
  std::ofstream(script) << "{\"steps\": [{\"key\": \"m\"}, {\"click\": [" << left.x() + 2 << ", " << left.y()
                        << "]}, {\"click\": [" << right.x() - 2 << ", " << right.y()
                        << "]}, {\"screenshot\": \"measure.png\"}, {\"key\": \"b\"}, {\"key\": \"\\n\"},"
                           " {\"key\": \"s\"}, {\"wait\": \"steps\", \"at_least\": 1}, {\"wait\": \"idle\"},"
                           " {\"screenshot\": \"saved.png\"}]}";
  r = RunStep({"gui", "--session", s, "--offscreen", "--script", script, "--screenshots", tmp.Sub("gui")}, 300, &watch,
              "gui");
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  const nlohmann::json measure_shot =
      nlohmann::json::parse(viewsphere_test::ReadText(tmp.Sub("gui/measure.json")), nullptr, false);
  ASSERT_TRUE(measure_shot.contains("measurement")) << measure_shot.dump(2);
  const nlohmann::json& m = measure_shot["measurement"];
  ASSERT_EQ(m["picks"].size(), 2u);
  ASSERT_TRUE(m.contains("distance_mm")) << m.dump();
  Eigen::Vector3d picks[2];
  for (int i = 0; i < 2; ++i)
    picks[i] = Eigen::Vector3d(m["picks"][i][0].get<double>(), m["picks"][i][1].get<double>(),
                               m["picks"][i][2].get<double>());
  const double true_mm = 1000.0 * ((true_from_model * picks[0].homogeneous()).head<3>() -
                                   (true_from_model * picks[1].homogeneous()).head<3>())
                                      .norm();
  std::printf("[temple chain] gui two-point measure %.1f mm, true %.1f mm\n", m["distance_mm"].get<double>(), true_mm);
  EXPECT_GT(true_mm, 50.0) << "the picks should span the temple";
  EXPECT_NEAR(m["distance_mm"].get<double>(), true_mm, 0.01 * true_mm);
  const nlohmann::json saved_shot =
      nlohmann::json::parse(viewsphere_test::ReadText(tmp.Sub("gui/saved.json")), nullptr, false);
  ASSERT_EQ(saved_shot["step"]["outcome"], "ok") << saved_shot.dump(2);
  EXPECT_EQ(saved_shot["cloud"]["edits"], nlohmann::json({"automatic", "delete_box"}));
  EXPECT_LT(saved_shot["cloud"]["points"].get<size_t>(), cleaned);
  EXPECT_EQ(CloudSize(s + "/dense/cleaned.ply"), saved_shot["cloud"]["points"].get<size_t>());
  std::printf("[temple chain] %-18s %6.1f s\n", "total", total.Lap());
}

}  // namespace
}  // namespace viewsphere
