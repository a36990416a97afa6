// Masks that disagree with the other views (issue 14): a wrong stroke, a shot
// where the segmentation took the table, or the object cut in half. The hull
// is the intersection of every view's cone, so one wrong mask carves away what
// every other view sees as object, silently. Before carving, each mask is
// compared with the hull of all the OTHER views, projected into its shot:
//   - `cut_fraction`: of the others' hull's inside (its black cells, which
//     every other view sees entirely as object), the share whose projection
//     this mask calls background: this mask would carve it away (an object
//     stroke missing, a background stroke on the object).
//   - `excess_fraction`: of the mask, the share no other view's hull explains
//     (background taken for object: it carves nothing, but says the mask is wrong).
// A view whose cut_fraction passes the limit is inconsistent: HullSession
// names it and, by default, leaves it out of the carve instead of letting it
// cut the hull (HullSessionOptions::drop_inconsistent_masks).
#pragma once

#include <string>
#include <vector>

#include "capture/status.h"
#include "recon/hull/visual_hull.h"

namespace viewsphere {

struct MaskConsistencyOptions {
  // Octree depth of the leave-one-out hulls (coarse: the check needs shares
  // of the volume, not its outline).
  int depth = 5;
  // Masks are compared at this fraction of the image size (faster; the share
  // figures hardly change).
  double image_scale = 0.25;
  // A view whose mask calls more than this share of the other views' hull
  // background is inconsistent.
  double max_cut_fraction = 0.25;
  // At least this many other views must see the object for the check to speak.
  int min_other_views = 3;
  Status Check() const;
};

struct MaskConsistency {
  std::string name;            // the view
  double cut_fraction = 0.0;   // of the others' hull projected here, what this mask calls background
  double excess_fraction = 0.0;  // of this mask, what the others' hull does not reach
  bool checked = false;        // false: too few other views, or the others' hull is empty here
  bool consistent = true;
};

// One entry per view, in order. kInvalidArgument as CarveVisualHull for bad
// views; at least `min_other_views + 1` views are needed for any check.
StatusOr<std::vector<MaskConsistency>> CheckMaskConsistency(const std::vector<HullView>& views, const HullBox& box,
                                                            const MaskConsistencyOptions& options);

}  // namespace viewsphere
