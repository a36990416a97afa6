// `viewsphere export`: a session's reconstruction in the formats other tools
// open, in SESSION/export/<format>/ (or a folder of the caller's choice):
//
//   colmap      bin/ and txt/ {cameras,images,points3D} (COLMAP 3.8; colmap model_converter reads both)
//   ply         cloud.ply (dense/cleaned.ply, else dense/fused.ply, else the sparse points, with colours)
//               and mesh.ply when SESSION/mesh/mesh.ply exists (binary little-endian)
//   obj         mesh.obj (+ mesh.mtl) of SESSION/mesh/mesh.ply
//   gltf        mesh.gltf (buffer embedded as a data: URI) and mesh.glb of
//               SESSION/mesh/mesh.ply: positions, unit normals, vertex colours,
//               uint32 indices (ours; the tests run the Khronos glTF validator)
//   nerfstudio  transforms.json (nerfstudio's format: fl_x, fl_y, cx, cy, w, h,
//               camera_model OPENCV with k1, k2, p1, p2, frames with file_path and
//               a camera-to-world transform_matrix in the OpenGL convention:
//               x right, y up, z back), images/ (copies or symbolic links),
//               sparse_pc.ply (the sparse points; ply_file_path), for nerfstudio
//               and 3D Gaussian Splatting trainers.
//
// Every format is metric (metres) when SESSION/measure.json has a scale and
// `metric` is set; the transform applied to the model is recorded in
// export.json next to the files. Open3D writes PLY and OBJ. PLY input goes
// through recon/cloud/ply.h's header check. nerfstudio refuses cameras it
// cannot describe (CheckSessionCameras); every format refuses model image
// names that lead outside the session (ReadSparseModel).
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "capture/status.h"
#include "recon/sfm/colmap_model.h"
#include "recon/sfm/colmap_runner.h"

namespace viewsphere {

enum class ExportFormat { kColmap, kPly, kObj, kGltf, kNerfstudio };
const char* ExportFormatName(ExportFormat format);  // "colmap", "ply", "obj", "gltf", "nerfstudio"
StatusOr<ExportFormat> ParseExportFormat(const std::string& name);

// x_export = scale * rotation * x_model + translation.
struct ExportTransform {
  double scale = 1.0;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Eigen::Vector3d Apply(const Eigen::Vector3d& x) const { return scale * (rotation * x) + translation; }
  // The same camera in the exported frame (rigid; the scale moves its centre).
  Rigid3d CamFromExport(const Rigid3d& cam_from_model) const;
};

// The whole sparse model (cameras unchanged, poses and points transformed).
SparseModel TransformModel(const SparseModel& model, const ExportTransform& transform);

struct ExportOptions {
  ExportFormat format = ExportFormat::kColmap;
  // Output folder; empty = SESSION/export/<format>. Created if missing; files
  // of the same names are replaced, nothing else is touched.
  std::string out_dir;
  // Scale to metres with SESSION/measure.json's scale when it has one.
  bool metric = true;
  // Express everything in the object frame of SESSION/model/object.json
  // (origin at the object centre, z up; nerfstudio's world convention) when it exists.
  bool object_frame = false;
  // nerfstudio: symbolic links to the shots instead of copies.
  bool link_images = false;
  // colmap: run `colmap model_analyzer` on the export (kUnavailable when colmap is missing).
  bool verify_with_colmap = false;
  ColmapRunnerOptions colmap;
  // One line per file written; may be empty.
  std::function<void(const std::string&)> on_progress;
  Status Check() const;
};

struct ExportResult {
  std::string out_dir;
  std::vector<std::string> files;  // written, relative to out_dir
  ExportTransform transform;       // model -> export
  bool metric = false;             // the export is in metres
  std::string scale_source;        // measure.json's source when metric
  std::vector<std::string> notes;
};

// Exports SESSION in `options.format`. kNotFound names what is missing (no
// model: run capture/replay; no mesh: run `viewsphere mesh`); kFailedPrecondition
// for an empty model; kIoError for unwritable output; kCorrupt for a damaged
// model, mesh or measure.json; kUnsupported for a camera model nerfstudio's
// fields cannot carry.
StatusOr<ExportResult> ExportSession(const std::string& session_dir, const ExportOptions& options);

}  // namespace viewsphere
