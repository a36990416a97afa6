// Checks of `viewsphere export` output by the readers its users run, shared
// by recon/measure/export_test.cc (synthetic sessions) and
// tests/temple_chain_e2e_test.cc (a model made from real images):
//
//   glTF / GLB   the Khronos glTF validator (tests/gltf/validate.js; 0 errors, 0 warnings)
//   COLMAP       `colmap model_converter` bin -> TXT, txt -> BIN, TXT -> BIN again, and
//                `colmap model_analyzer` on each: the cameras, images and points it reports
//                equal the model's
//   PLY / OBJ    Open3D (the library the project links) reads the counts written, with colours
//   nerfstudio   transforms.json as nerfstudio's dataparser reads it: intrinsics and distortion
//                keys, file paths relative to the json, and each camera-to-world matrix
//                (OpenGL axes) checked by projecting the model's points through it onto their
//                observations
//
// Every check is an EXPECT/ADD_FAILURE: a missing reader is a failure, never a skip.
#pragma once

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <open3d/geometry/PointCloud.h>
#include <open3d/geometry/TriangleMesh.h>
#include <open3d/io/PointCloudIO.h>
#include <open3d/io/TriangleMeshIO.h>
#include <opencv2/imgcodecs.hpp>

#include "recon/measure/export.h"
#include "recon/sfm/colmap_model.h"
#include "recon/sfm/colmap_runner.h"
#include "tests/e2e_util.h"

namespace viewsphere_test {

// Runs the Khronos glTF validator (tests/gltf/validate.js, installed by the
// gltf_validator target's `npm ci`) on `file`; returns its report (discarded
// JSON when it could not run, after a test failure).
inline nlohmann::json KhronosValidate(const std::string& file) {
  const std::string validator = std::string(VIEWSPHERE_BINARY_DIR) + "/tests/gltf/node_modules/gltf-validator";
  // Never skipped: a missing validator (npm ci failed) is a failure.
  EXPECT_TRUE(fs::is_regular_file(validator + "/package.json"))
      << "the Khronos glTF validator is not installed in " << validator << "; build the gltf_validator target (it "
      << "runs npm ci, log: " << VIEWSPHERE_BINARY_DIR << "/tests/gltf/npm.log)";
  const RunResult run =
      RunProcess({"node", std::string(VIEWSPHERE_SOURCE_DIR) + "/tests/gltf/validate.js", "--validator", validator, file},
                 WithTimeout(180));
  EXPECT_TRUE(run.exit_code == 0 || run.exit_code == 1) << "validate.js failed: " << Describe(run);
  const nlohmann::json report = nlohmann::json::parse(run.out, nullptr, /*allow_exceptions=*/false);
  EXPECT_FALSE(report.is_discarded()) << Describe(run);
  return report;
}

// The validator accepts `file` (0 errors, 0 warnings) and counts the triangles and vertices written.
inline void ExpectKhronosValid(const std::string& file, size_t triangles, size_t vertices) {
  SCOPED_TRACE("Khronos glTF validator on " + file);
  const nlohmann::json report = KhronosValidate(file);
  ASSERT_TRUE(report.is_object());
  const nlohmann::json& issues = report.at("issues");
  EXPECT_EQ(issues.at("numErrors").get<int>(), 0) << issues.dump(2);
  EXPECT_EQ(issues.at("numWarnings").get<int>(), 0) << issues.dump(2);
  EXPECT_EQ(report.at("info").at("totalTriangleCount").get<size_t>(), triangles);
  EXPECT_EQ(report.at("info").at("totalVertexCount").get<size_t>(), vertices);
}

// What `colmap model_analyzer` prints about a model.
struct ColmapAnalysis {
  int cameras = -1;
  int images = -1;
  int registered_images = -1;
  long points = -1;
};

// `colmap model_analyzer --path dir`, through the project's runner; a failed
// run or output without the counts is a test failure.
inline ColmapAnalysis ColmapModelAnalyzer(const std::string& dir) {
  viewsphere::ColmapRunnerOptions options;
  options.timeout = std::chrono::seconds(120);
  options.tail_lines = 200;
  const viewsphere::StatusOr<viewsphere::ColmapRunResult> run =
      viewsphere::ColmapRunner(options).Run({"model_analyzer", "--path", dir});
  ColmapAnalysis out;
  if (!run.ok()) {
    ADD_FAILURE() << "colmap model_analyzer refused " << dir << ": " << run.status().ToString();
    return out;
  }
  std::string text;
  for (const std::string& line : run->tail) text += line + "\n";
  // colmap 3.8 prints "Cameras: 1", "Images: 16", "Registered images: 16", "Points: 2990".
  const auto count = [&text](const char* key) -> long {
    std::smatch m;
    if (!std::regex_search(text, m, std::regex(std::string("(^|[\\s\\]])") + key + ": ([0-9]+)"))) return -1;
    return std::stol(m[2].str());
  };
  out.cameras = static_cast<int>(count("Cameras"));
  out.images = static_cast<int>(count("Images"));
  out.registered_images = static_cast<int>(count("Registered images"));
  out.points = count("Points");
  EXPECT_GE(out.points, 0) << "no counts in colmap model_analyzer's output for " << dir << ":\n" << text;
  return out;
}

// COLMAP reads the export in EXPORT_DIR/{bin,txt}: model_converter turns bin
// into TXT, txt into BIN, and its own TXT back into BIN (in `scratch`), and
// model_analyzer reports the model's counts on all five.
inline void ExpectColmapReadsExport(const std::string& export_dir, const viewsphere::SparseModel& model,
                                    const std::string& scratch) {
  viewsphere::ColmapRunnerOptions options;
  options.timeout = std::chrono::seconds(120);
  const viewsphere::ColmapRunner runner(options);
  struct Conversion {
    std::string input, output, type;
  };
  const std::vector<Conversion> conversions = {{export_dir + "/bin", scratch + "/from_bin_txt", "TXT"},
                                               {export_dir + "/txt", scratch + "/from_txt_bin", "BIN"},
                                               {scratch + "/from_bin_txt", scratch + "/round_trip_bin", "BIN"}};
  for (const Conversion& c : conversions) {
    fs::create_directories(c.output);
    const auto run = runner.Run({"model_converter", "--input_path", c.input, "--output_path", c.output,
                                 "--output_type", c.type});
    EXPECT_TRUE(run.ok()) << "colmap model_converter " << c.input << " -> " << c.type << ": "
                          << run.status().ToString();
  }
  for (const std::string& dir : {export_dir + "/bin", export_dir + "/txt", scratch + "/from_bin_txt",
                                 scratch + "/from_txt_bin", scratch + "/round_trip_bin"}) {
    SCOPED_TRACE("colmap model_analyzer --path " + dir);
    const ColmapAnalysis a = ColmapModelAnalyzer(dir);
    EXPECT_EQ(a.cameras, static_cast<int>(model.cameras.size()));
    EXPECT_EQ(a.images, static_cast<int>(model.images.size()));
    EXPECT_EQ(a.registered_images, static_cast<int>(model.images.size()));
    EXPECT_EQ(a.points, static_cast<long>(model.points3D.size()));
  }
}

// Open3D reads the point cloud with `points` points and colours.
inline void ExpectOpen3dReadsCloud(const std::string& file, size_t points) {
  SCOPED_TRACE("Open3D ReadPointCloud " + file);
  open3d::geometry::PointCloud cloud;
  ASSERT_TRUE(open3d::io::ReadPointCloud(file, cloud));
  EXPECT_EQ(cloud.points_.size(), points);
  EXPECT_TRUE(cloud.HasColors());
  EXPECT_EQ(cloud.colors_.size(), cloud.points_.size());
}

// Open3D reads the mesh (PLY or OBJ) with these counts and vertex colours.
inline void ExpectOpen3dReadsMesh(const std::string& file, size_t vertices, size_t triangles) {
  SCOPED_TRACE("Open3D ReadTriangleMesh " + file);
  open3d::geometry::TriangleMesh mesh;
  ASSERT_TRUE(open3d::io::ReadTriangleMesh(file, mesh));
  if (std::filesystem::path(file).extension() == ".obj") {
    // The file must hold every vertex; Open3D's OBJ reader may then merge
    // vertices at identical positions (a Poisson mesh has a few), so it reads
    // between the distinct positions and all of them.
    std::ifstream in(file);
    std::set<std::string> positions;
    size_t lines = 0;
    for (std::string line; std::getline(in, line);) {
      if (line.rfind("v ", 0) != 0) continue;
      ++lines;
      std::istringstream fields(line.substr(2));
      std::string x, y, z;
      fields >> x >> y >> z;
      positions.insert(x + " " + y + " " + z);
    }
    EXPECT_EQ(lines, vertices) << file << ": vertex lines";
    EXPECT_GE(mesh.vertices_.size(), positions.size());
    EXPECT_LE(mesh.vertices_.size(), lines);
  } else {
    EXPECT_EQ(mesh.vertices_.size(), vertices);
  }
  EXPECT_EQ(mesh.triangles_.size(), triangles);
  EXPECT_TRUE(mesh.HasVertexColors());
  EXPECT_EQ(mesh.vertex_colors_.size(), mesh.vertices_.size());
}

// A number nerfstudio reads from the frame, else from the top level (its
// dataparser's order); NaN (and a failure) when neither has it.
inline double NerfstudioNumber(const nlohmann::json& top, const nlohmann::json& frame, const char* key) {
  const nlohmann::json* where = frame.contains(key) ? &frame : top.contains(key) ? &top : nullptr;
  if (where == nullptr || !where->at(key).is_number()) {
    ADD_FAILURE() << "transforms.json: no number '" << key << "' for frame " << frame.value("file_path", "?");
    return std::nan("");
  }
  return where->at(key).get<double>();
}

// OUT_DIR/transforms.json describes `model` as nerfstudio's dataparser reads
// it, in the frame x_export = transform.Apply(x_model): the camera fields of
// each image's camera (distortion keys where its model has them), a file_path
// relative to the json naming an existing image of size w x h, and a 4x4
// camera-to-world matrix with OpenGL axes (x right, y up, looking down -z).
// The matrix is checked against cam_from_world (centre, viewing direction, up)
// and by projecting every model point an image observes, as nerfstudio casts
// its rays (pixel = c + f * (x / -z, -y / -z), then OpenCV distortion), onto
// its observation: median under 1 px (the model's reprojection errors).
inline void ExpectNerfstudioMatchesModel(const std::string& out_dir, const viewsphere::SparseModel& model,
                                         const viewsphere::ExportTransform& transform) {
  std::ifstream in(out_dir + "/transforms.json");
  ASSERT_TRUE(in) << out_dir << "/transforms.json missing";
  const nlohmann::json j = nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
  ASSERT_TRUE(j.is_object()) << out_dir << "/transforms.json is not JSON";
  ASSERT_TRUE(j.contains("frames") && j.at("frames").is_array());
  ASSERT_EQ(j.at("frames").size(), model.images.size());
  for (const nlohmann::json& frame : j.at("frames")) {
    const std::string file = frame.at("file_path").get<std::string>();
    SCOPED_TRACE("transforms.json frame " + file);
    EXPECT_TRUE(fs::path(file).is_relative()) << file;
    EXPECT_EQ(fs::path(file).lexically_normal().string().rfind("..", 0), std::string::npos) << file;
    const std::string image_path = out_dir + "/" + file;
    ASSERT_TRUE(fs::is_regular_file(image_path)) << image_path;
    const viewsphere::ModelImage* image = model.FindImageByName(fs::path(file).filename().string());
    ASSERT_NE(image, nullptr) << "no model image named like " << file;
    const viewsphere::CameraIntrinsics& k = model.cameras.at(image->camera_id).intrinsics;

    // Intrinsics as the dataparser reads them.
    const nlohmann::json* camera_model = frame.contains("camera_model") ? &frame : &j;
    ASSERT_TRUE(camera_model->contains("camera_model"));
    EXPECT_EQ(camera_model->at("camera_model").get<std::string>(), "OPENCV");
    const double fx = NerfstudioNumber(j, frame, "fl_x"), fy = NerfstudioNumber(j, frame, "fl_y");
    const double cx = NerfstudioNumber(j, frame, "cx"), cy = NerfstudioNumber(j, frame, "cy");
    const double w = NerfstudioNumber(j, frame, "w"), h = NerfstudioNumber(j, frame, "h");
    EXPECT_DOUBLE_EQ(fx, k.fx());
    EXPECT_DOUBLE_EQ(fy, k.fy());
    EXPECT_DOUBLE_EQ(cx, k.cx());
    EXPECT_DOUBLE_EQ(cy, k.cy());
    EXPECT_EQ(w, k.width);
    EXPECT_EQ(h, k.height);
    // COLMAP's k1, k2, p1, p2 (those the camera model has; 0 for the others).
    std::vector<double> distortion = k.DistortionCoeffs();
    distortion.resize(4, 0.0);
    const char* keys[4] = {"k1", "k2", "p1", "p2"};
    double d[4];
    for (int i = 0; i < 4; ++i) {
      d[i] = NerfstudioNumber(j, frame, keys[i]);
      EXPECT_DOUBLE_EQ(d[i], distortion[i]) << keys[i];
    }
    const cv::Mat pixels = cv::imread(image_path, cv::IMREAD_UNCHANGED);
    ASSERT_FALSE(pixels.empty()) << image_path << " does not decode";
    EXPECT_EQ(pixels.cols, k.width);
    EXPECT_EQ(pixels.rows, k.height);

    // The camera-to-world matrix: rigid, last row 0 0 0 1.
    const nlohmann::json& t = frame.at("transform_matrix");
    ASSERT_TRUE(t.is_array() && t.size() == 4);
    Eigen::Matrix4d c2w;
    for (int r = 0; r < 4; ++r) {
      ASSERT_TRUE(t.at(r).is_array() && t.at(r).size() == 4);
      for (int c = 0; c < 4; ++c) c2w(r, c) = t.at(r).at(c).get<double>();
    }
    EXPECT_NEAR((c2w.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).norm(), 0.0, 1e-12);
    const Eigen::Matrix3d R = c2w.topLeftCorner<3, 3>();
    EXPECT_NEAR((R.transpose() * R - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-9);
    EXPECT_NEAR(R.determinant(), 1.0, 1e-9);
    // Against cam_from_world (x_cam = Rc x + tc, OpenCV axes): centre -Rc^T tc,
    // viewing direction Rc^T z, image up -Rc^T y, all carried into the export frame.
    const Eigen::Matrix3d Rc = image->cam_from_world.rotation.toRotationMatrix();
    const Eigen::Vector3d centre = transform.Apply(-Rc.transpose() * image->cam_from_world.translation);
    const double length_scale = std::max(1e-12, transform.scale);
    EXPECT_NEAR((c2w.topRightCorner<3, 1>() - centre).norm() / length_scale, 0.0, 1e-9);
    EXPECT_NEAR((-c2w.block<3, 1>(0, 2) - transform.rotation * Rc.transpose().col(2)).norm(), 0.0, 1e-9);
    EXPECT_NEAR((c2w.block<3, 1>(0, 1) - transform.rotation * -Rc.transpose().col(1)).norm(), 0.0, 1e-9);

    // Rays: every observed model point projects onto its observation.
    const Eigen::Matrix4d w2c = c2w.inverse();
    std::vector<double> errors;
    for (const viewsphere::ModelPoint2D& p2 : image->points2D) {
      if (p2.point3D_id == viewsphere::kInvalidPoint3DId) continue;
      const auto it = model.points3D.find(p2.point3D_id);
      if (it == model.points3D.end()) continue;
      const Eigen::Vector4d x = w2c * transform.Apply(it->second.xyz).homogeneous();
      if (!(x.z() < 0.0)) {
        errors.push_back(1e9);  // behind the camera
        continue;
      }
      const double u = x.x() / -x.z(), v = -x.y() / -x.z();
      const double r2 = u * u + v * v, radial = 1.0 + d[0] * r2 + d[1] * r2 * r2;
      const double ud = u * radial + 2.0 * d[2] * u * v + d[3] * (r2 + 2.0 * u * u);
      const double vd = v * radial + d[2] * (r2 + 2.0 * v * v) + 2.0 * d[3] * u * v;
      errors.push_back((Eigen::Vector2d(cx + fx * ud, cy + fy * vd) - p2.xy).norm());
    }
    ASSERT_GE(errors.size(), 5u) << "too few observed points to check the rays";
    std::nth_element(errors.begin(), errors.begin() + errors.size() / 2, errors.end());
    EXPECT_LT(errors[errors.size() / 2], 1.0) << "median reprojection through transforms.json, px";
  }
}

}  // namespace viewsphere_test
