// `viewsphere segment SESSION`: an object mask of every registered shot,
// SESSION/masks/<image name>.png (CV_8UC1, 255 = object, 0 = background: the
// folder `hull` and `dense` read), and SESSION/masks/segment.json (method,
// object share per shot, strokes used, times). Without strokes the masks are
// the automatic guess (auto_segment.h); with them, the co-segmentation
// (co_segment.h) seeded by that guess. See docs/segment.md.
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "capture/status.h"
#include "recon/segment/auto_segment.h"
#include "recon/segment/co_segment.h"
#include "recon/sfm/session_model.h"

namespace viewsphere {

struct SegmentSessionOptions {
  AutoSegmentOptions automatic;
  CoSegmentOptions co_segment;
  // The strokes file (strokes.h's format); empty = the automatic guess only.
  std::string strokes_path;
  Status Check() const;
};

// A session's shots ready to segment, in the model's image order.
struct SegmentInput {
  SessionModel session;
  ObjectVolume volume;
  // The table (n.x + d = 0, model coordinates, n toward the object):
  // ResolveSupportPlane's (object.json, `clean`'s plane, the sparse points');
  // nullopt when none says.
  std::optional<Eigen::Vector4d> support_plane;
  std::vector<SegmentView> views;
};

// Loads the model, the object volume, the support plane and every registered
// shot with the sparse points it observes. kNotFound for no model (what to run first) or no
// object.json, kCorrupt naming a shot that does not decode, kInvalidArgument
// naming a shot whose size is not its camera's.
StatusOr<SegmentInput> LoadSegmentInput(const std::string& session_dir);

// The shots' sizes by model image name (what CheckStrokes checks against).
std::map<std::string, cv::Size> ShotSizes(const SegmentInput& input);

struct SegmentShotReport {
  std::string name;
  std::string mask_path;
  double object_fraction = 0.0;       // of the written mask
  double auto_object_fraction = 0.0;  // of the automatic guess
  int seed_points = 0;                // sparse points seeding GrabCut
  int strokes = 0;                    // strokes on this shot
  int stroked_superpixels = 0;
  double auto_seconds = 0.0;
  double cut_seconds = 0.0;
};

struct SegmentSessionReport {
  std::string method;  // "automatic" or "co-segmentation"
  // The box the automatic guess came from: the one the first round's masks
  // agree on (box_from_masks), else object.json's (AutoSegmentShots).
  ObjectVolume guess_volume;
  bool box_from_masks = false;
  std::string report_path;
  std::vector<SegmentShotReport> shots;
  int strokes = 0, object_strokes = 0, background_strokes = 0, stroked_shots = 0;
  double load_seconds = 0.0, auto_seconds = 0.0, superpixel_seconds = 0.0, model_seconds = 0.0, cut_seconds = 0.0,
         write_seconds = 0.0, total_seconds = 0.0;
};

// Segments every registered shot and writes the masks and segment.json. All
// masks are computed before the first is written (each durably), so a bad
// input or a failure leaves the masks already there untouched. Besides
// LoadSegmentInput's outcomes: ReadStrokes' and CheckStrokes' (naming the
// strokes file), checked before any shot is segmented.
StatusOr<SegmentSessionReport> SegmentSession(const std::string& session_dir, const SegmentSessionOptions& options,
                                              const std::function<void(const std::string&)>& progress = {});

}  // namespace viewsphere
