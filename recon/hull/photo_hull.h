// The photo hull (seed 003, generalized voxel colouring): the visual hull's
// finest cells, carved further where the shots' colours disagree.
//
//   StatusOr<VisualHull> hull = CarveVisualHull(views, box, VisualHullOptions());
//   StatusOr<PhotoHull> photo = CarvePhotoHull(*hull, views, PhotoHullOptions());
//   StatusOr<HullMesh> mesh = MeshHullGrid(photo->grid, views, HullMeshOptions());
//
// Each sweep renders an item buffer per view from the current solid's
// surface cells (every cell's footprint, the square of side cell * focal /
// depth around its centre's projection; the nearest cell wins a pixel), then
// judges every surface cell by the colours of the object pixels (mask > 127)
// it won: seen by at least `min_views` views and the pooled per-channel
// standard deviation above `max_color_stddev`, it is carved. The sweeps
// repeat, with visibility from the carved solid, until one carves nothing.
// A cell is never carved where the silhouettes need it: when, in some view,
// it is the only surface cell whose footprint covers one of its object
// pixels, carving it would leave that pixel of the silhouette empty. The
// photo hull only ever removes cells of the visual hull. See docs/hull.md.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "capture/status.h"
#include "recon/hull/visual_hull.h"

namespace viewsphere {

struct PhotoHullOptions {
  // A surface cell is carved when the largest per-channel standard deviation
  // (8-bit RGB) of the object pixels it wins, over all the views that see
  // it, is above this.
  double max_color_stddev = 18.0;
  // A cell seen by fewer views (winning at least one object pixel in each)
  // is kept: one view cannot disagree with itself.
  int min_views = 3;
  // Stop after this many sweeps even if the last one carved something.
  int max_sweeps = 100;
  // Keep a cell that is, in some view, the only surface cell over one of its
  // object pixels (carving it would leave the silhouette's pixel empty).
  bool keep_silhouettes = true;
  Status Check() const;
};

struct PhotoHullStats {
  std::vector<int64_t> carved_per_sweep;  // one entry per sweep (the last carves 0 unless max_sweeps stopped it)
  int sweeps = 0;
  int64_t carved = 0;                 // cells carved in all
  int64_t surface_cells_start = 0;    // the visual hull's surface cells
  int64_t kept_by_silhouettes = 0;    // inconsistent cells kept since a silhouette needs them (last sweep)
  double volume_before = 0.0;         // model units cubed, VisualHull::Volume
  double volume_after = 0.0;          // HullGrid::Volume
  double seconds = 0.0;
};

struct PhotoHull {
  HullGrid grid;  // refers to the visual hull passed in, which must outlive it
  PhotoHullStats stats;
};

// kInvalidArgument naming the view for an image that is not CV_8UC3 of the
// camera's size (or a mask that is not CV_8UC1 of it), no views, or bad
// options; kFailedPrecondition when the hull has no occupied cell.
StatusOr<PhotoHull> CarvePhotoHull(const VisualHull& hull, const std::vector<HullView>& views,
                                   const PhotoHullOptions& options,
                                   const std::function<void(const std::string&)>& progress = {});

}  // namespace viewsphere
