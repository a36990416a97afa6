// `viewsphere hull SESSION`: the visual hull of a session's registered shots
// from SESSION/masks/<image name>.png (255 = object, the folder `dense` reads)
// inside the object volume (SESSION/model/object.json), written as
// SESSION/hull/hull.ply (a watertight mesh, model coordinates, vertex colours
// from the best-facing unoccluded shots as `mesh` colours its surface) and
// SESSION/hull/hull.json (what was carved, for the record and the report).
#pragma once

#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "capture/status.h"
#include "recon/hull/mask_consistency.h"
#include "recon/hull/photo_hull.h"
#include "recon/hull/plausible_points.h"
#include "recon/hull/visual_hull.h"

namespace viewsphere {

struct HullSessionOptions {
  VisualHullOptions hull;
  HullMeshOptions mesh;
  // The object volume's box grown by this fraction of its size per side, so
  // that the hull never touches the carved region's border.
  double box_margin = 0.1;
  // The object stands on its support (the table): nothing under it is
  // object, and no view from below can carve there, so an uncut hull reaches
  // under the base as a cone. When the support is known (ResolveSupportPlane:
  // object.json, `clean`'s plane, the sparse points' table sheet) the carved
  // box (in a frame whose z is the table's normal) ends there and the hull's
  // base is flat on the table.
  bool cut_at_support = true;
  // Vertex colours from the shots (recon/cloud/surface_mesh.h's
  // ColorMeshFromViews: the best-facing views that see the vertex unoccluded).
  bool color_from_images = true;
  // Carve the photo hull (voxel colouring, recon/hull/photo_hull.h) from the
  // visual hull and write its mesh as SESSION/hull/hull.ply, the visual
  // hull's as SESSION/hull/visual_hull.ply.
  bool photo = false;
  PhotoHullOptions photo_hull;
  // Fill the holes of the dense cloud (SESSION/dense/cleaned.ply, else
  // fused.ply) with plausible points in the hull's shell (the photo hull's
  // with `photo`) -> SESSION/dense/filled.ply. Occlusion by the dense depth
  // maps (SESSION/dense/stereo/depth_maps) where they have depth.
  bool fill = false;
  PlausiblePointsOptions plausible;
  // Compare every mask with the hull of the other views before carving
  // (recon/hull/mask_consistency.h); a contradicted mask is named in the
  // progress and hull.json, and left out of the carve unless
  // `drop_inconsistent_masks` is false.
  bool check_masks = true;
  bool drop_inconsistent_masks = true;
  MaskConsistencyOptions mask_check;
  Status Check() const;
};

// A mask the other views contradicted, and whether it was left out.
struct InconsistentMask {
  MaskConsistency check;
  bool left_out = true;
};

struct HullSessionReport {
  std::string mesh_path;    // SESSION/hull/hull.ply
  std::string report_path;  // SESSION/hull/hull.json
  int views = 0;
  VisualHullStats stats;
  double cell_size = 0.0;  // model units
  // With cut_at_support and a known support: the plane (n.x + d = 0, model
  // coordinates, n toward the object), its height along n from the object
  // volume's centre (negative: below it), where it came from
  // (SupportPlane::source); empty source when uncut.
  Eigen::Vector4d support_plane = Eigen::Vector4d::Zero();
  double support_z = 0.0;
  std::string support_source;
  double volume = 0.0;     // model units cubed (black + half the gray cells)
  size_t vertices = 0;
  size_t triangles = 0;
  bool watertight = false;
  double mesh_seconds = 0.0;
  size_t colored_from_images = 0;  // vertices some shot sees (the rest stay grey)
  double color_seconds = 0.0;
  // With `photo`: what the colours carved, and where the visual hull went.
  bool photo = false;
  PhotoHullStats photo_stats;
  std::string visual_hull_path;  // SESSION/hull/visual_hull.ply
  // With `fill`.
  bool fill = false;
  std::string dense_path;   // the cloud filled (cleaned.ply or fused.ply)
  std::string filled_path;  // SESSION/dense/filled.ply
  PlausiblePointsStats fill_stats;
  std::vector<InconsistentMask> inconsistent_masks;
};

// kNotFound naming the first missing mask (every registered shot needs one)
// or a missing object volume, kCorrupt naming an unreadable mask,
// kInvalidArgument naming a mask of the wrong size; with `photo` or `fill`
// the same for the shots' images; with `fill`, kNotFound naming
// SESSION/dense/fused.ply when there is no dense cloud (run `viewsphere
// dense` first). Nothing is written then.
StatusOr<HullSessionReport> HullSession(const std::string& session_dir, const HullSessionOptions& options,
                                        const std::function<void(const std::string&)>& progress = {});

}  // namespace viewsphere
