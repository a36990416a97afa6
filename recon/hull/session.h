// `viewsphere hull SESSION`: the visual hull of a session's registered shots
// from SESSION/masks/<image name>.png (255 = object, the folder `dense` reads)
// inside the object volume (SESSION/model/object.json), written as
// SESSION/hull/hull.ply (a watertight mesh, model coordinates, vertex colours
// from the best-facing unoccluded shots as `mesh` colours its surface) and
// SESSION/hull/hull.json (what was carved, for the record and the report).
#pragma once

#include <functional>
#include <string>

#include "capture/status.h"
#include "recon/hull/visual_hull.h"

namespace viewsphere {

struct HullSessionOptions {
  VisualHullOptions hull;
  HullMeshOptions mesh;
  // The object volume's box grown by this fraction of its size per side, so
  // that the hull never touches the carved region's border.
  double box_margin = 0.1;
  // Vertex colours from the shots (recon/cloud/surface_mesh.h's
  // ColorMeshFromViews: the best-facing views that see the vertex unoccluded).
  bool color_from_images = true;
  Status Check() const;
};

struct HullSessionReport {
  std::string mesh_path;    // SESSION/hull/hull.ply
  std::string report_path;  // SESSION/hull/hull.json
  int views = 0;
  VisualHullStats stats;
  double cell_size = 0.0;  // model units
  double volume = 0.0;     // model units cubed (black + half the gray cells)
  size_t vertices = 0;
  size_t triangles = 0;
  bool watertight = false;
  double mesh_seconds = 0.0;
  size_t colored_from_images = 0;  // vertices some shot sees (the rest stay grey)
  double color_seconds = 0.0;
};

// kNotFound naming the first missing mask (every registered shot needs one)
// or a missing object volume, kCorrupt naming an unreadable mask,
// kInvalidArgument naming a mask of the wrong size; nothing is written then.
StatusOr<HullSessionReport> HullSession(const std::string& session_dir, const HullSessionOptions& options,
                                        const std::function<void(const std::string&)>& progress = {});

}  // namespace viewsphere
