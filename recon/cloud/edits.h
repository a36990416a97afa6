// Manual point-cloud edits (the interactive tools of seed 003/004 as a
// library the GUI calls) and their reproducible JSON edit list:
//
//   delete plane      points within `distance` of a plane (and, optionally,
//                     everything on the side opposite its normal)
//   delete polygon    points that project inside a polygon drawn in a view
//   keep polygon      points that project outside it (or behind the camera)
//   delete box        points inside an oriented box
//   automatic         the automatic cleanup (recon/cloud/cleanup.h)
//   keep masks        points that project onto the background of the
//                     session's object masks (SESSION/masks/) in most views
//
// A polygon selects through the whole depth (like a lasso in MeshLab): it
// uses the camera of a model image from the session's SparseModel, with its
// distortion, or a free pinhole view (the GUI's viewer, where the lasso is
// drawn), and pixel coordinates in COLMAP's convention (the image's
// top-left corner is (0, 0), the centre of the first pixel (0.5, 0.5)).
//
// CloudEditor keeps the input cloud and an edit stack (apply / undo / redo);
// undo restores exactly the points an edit removed. The edit list file is
//   {"version": 1, "edits": [{"op": "delete_box", ...}, ...]}
// and replaying it on the same input gives the same cloud.
#pragma once

#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "capture/geometry.h"
#include "capture/status.h"
#include "recon/cloud/cleanup.h"
#include "recon/sfm/colmap_model.h"
#include "recon/sfm/object_volume.h"

namespace open3d::geometry {
class PointCloud;
}  // namespace open3d::geometry

namespace viewsphere {

struct DeletePlaneEdit {
  // n.x + d = 0 in model coordinates (normalised when applied).
  Eigen::Vector4d plane = Eigen::Vector4d(0.0, 0.0, 1.0, 0.0);
  // Points with |n.x + d| <= distance are removed (model units).
  double distance = 0.0;
  // Also remove every point with n.x + d < 0 (under the table).
  bool below = false;
  Status Check() const;
};

// A distortion-free pinhole camera in model coordinates: the view a polygon
// was drawn in when it was not a model image (the GUI's viewer).
struct PolygonView {
  Rigid3d cam_from_model;
  double focal_px = 1.0;  // square pixels
  Eigen::Vector2d principal_px = Eigen::Vector2d::Zero();
  Status Check() const;
};

struct PolygonEdit {
  // Model image whose camera projects the points ("0001.jpg"); empty when
  // `view` is given (exactly one of the two).
  std::string image_name;
  std::optional<PolygonView> view;
  // Polygon vertices in that image, pixels (COLMAP convention); >= 3, any winding.
  std::vector<Eigen::Vector2d> polygon_px;
  // false: delete the points inside; true: keep only those inside.
  bool keep_inside = false;
  Status Check() const;
};

struct DeleteBoxEdit {
  // Box centre, model coordinates.
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  // model_from_box rotation (the box's axes in model coordinates).
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  // Half side lengths along the box axes, model units (> 0).
  Eigen::Vector3d half_size = Eigen::Vector3d::Constant(0.5);
  Status Check() const;
};

struct AutomaticEdit {
  CleanupOptions options;
};

// Removes the points the object masks call background. The masks are
// silhouettes, so occlusion does not matter: a point on the object falls
// inside the mask of every view that sees it in its image. A view counts for
// a point when the point is in front of its camera and projects inside its
// image (the model image's camera, with its distortion); points no masked
// view counts are kept.
struct MaskEdit {
  // A point is removed when it falls on background (mask 0 after dilation) in
  // more than this fraction of the views that count for it, in [0, 1) ...
  double max_background_fraction = 0.5;
  // ... and in at least this many of them (>= 1): one bad mask removes nothing.
  int min_background_views = 2;
  // The masks are dilated by this many pixels first (>= 0): the border
  // tolerance for masks that are a little tight and for the cloud's noise.
  int dilate_px = 2;
  Status Check() const;
};

using CloudEdit = std::variant<DeletePlaneEdit, PolygonEdit, DeleteBoxEdit, AutomaticEdit, MaskEdit>;

// "delete_plane", "delete_polygon" / "keep_polygon", "delete_box", "automatic", "keep_masks".
std::string EditName(const CloudEdit& edit);

// One object mask: SESSION/masks/<image name>.png.
struct ImageMask {
  std::string path;  // the file it was read from (for messages)
  cv::Mat mask;      // CV_8UC1, 255 = object, 0 = background
};
// By model image name ("0001.jpg").
using SessionMasks = std::map<std::string, ImageMask>;

// What the edit needs besides the cloud: the model for polygons and masks,
// the volume for the automatic cleanup, the masks for keep_masks (each may be
// null when unused).
struct EditContext {
  const SparseModel* model = nullptr;
  const ObjectVolume* volume = nullptr;
  const SessionMasks* masks = nullptr;
  std::function<void(const std::string&)> progress;
};

// Indices (into `points`, ascending) among `candidates` that the edit removes.
// kNotFound for a polygon naming an image the model does not have,
// kFailedPrecondition for a polygon without a model or keep_masks without
// masks (or a model), kInvalidArgument naming the file for a mask whose size
// is not its camera's.
StatusOr<std::vector<size_t>> SelectRemovedPoints(const CloudEdit& edit, const open3d::geometry::PointCloud& cloud,
                                                  const std::vector<size_t>& candidates, const EditContext& context);

// One applied edit: what it removed.
struct AppliedEdit {
  CloudEdit edit;
  std::vector<size_t> removed;  // indices into the input cloud, ascending
  // Per stage of an automatic edit: name and count removed ("crop", 1234).
  std::vector<std::pair<std::string, size_t>> stages;
  // Automatic edits: the support plane (table) removed, n.x + d = 0 with n
  // toward the object, model coordinates (measure takes the table height from it).
  std::optional<Eigen::Vector4d> support_plane;
};

class CloudEditor {
 public:
  explicit CloudEditor(std::shared_ptr<const open3d::geometry::PointCloud> input);

  // Applies `edit` to the points still present and pushes it on the stack
  // (the redo stack is dropped). Returns the number of points removed; a
  // failing edit changes nothing.
  StatusOr<size_t> Apply(const CloudEdit& edit, const EditContext& context);
  // Undo the last applied edit / redo the last undone one; false when there is none.
  bool Undo();
  bool Redo();
  bool CanUndo() const { return !applied_.empty(); }
  bool CanRedo() const { return !undone_.empty(); }

  // The edits in effect, in order (what the edit list file records).
  std::vector<CloudEdit> Edits() const;
  const std::vector<AppliedEdit>& applied() const { return applied_; }
  size_t num_input_points() const;
  size_t num_points() const { return num_alive_; }
  // Indices into the input of the points still present, ascending.
  std::vector<size_t> KeptIndices() const;
  // The points still present (positions, normals, colours).
  std::shared_ptr<open3d::geometry::PointCloud> Result() const;
  const open3d::geometry::PointCloud& input() const { return *input_; }

 private:
  void MarkRemoved(const std::vector<size_t>& indices, bool removed);

  std::shared_ptr<const open3d::geometry::PointCloud> input_;
  std::vector<char> removed_;  // per input point
  size_t num_alive_ = 0;
  std::vector<AppliedEdit> applied_;
  std::vector<AppliedEdit> undone_;  // most recently undone last
};

// Edit list JSON. Parse errors name the file, and the line/column for
// syntax errors or the edit index and field ("edits[2].polygon_px") for
// content errors (kCorrupt).
std::string EditListToJson(const std::vector<CloudEdit>& edits);
StatusOr<std::vector<CloudEdit>> ParseEditList(const std::string& text, const std::string& source_name);
StatusOr<std::vector<CloudEdit>> ReadEditList(const std::string& path);
// Atomic (temp file + rename).
Status WriteEditList(const std::string& path, const std::vector<CloudEdit>& edits);

}  // namespace viewsphere
