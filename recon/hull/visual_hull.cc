#include "recon/hull/visual_hull.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <unordered_set>

#include <open3d/geometry/TriangleMesh.h>
#include <open3d/pipelines/integration/ScalableTSDFVolume.h>
#include <open3d/pipelines/integration/UniformTSDFVolume.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "recon/hull/hull_camera.h"

namespace viewsphere {
namespace {

// A view ready for projection: its camera, the mask's integral image.
struct PreparedView {
  HullCamera camera;
  int width = 0, height = 0;
  double mean_focal = 1.0;
  cv::Mat integral;  // CV_32S, (height + 1) x (width + 1): object pixels above-left (carving only)
};

// What one view says of a cell.
enum class ViewVerdict { kOutside, kInside, kMixed, kNotSeen };

constexpr double kMinTsdf = 0.02;

bool Project(const PreparedView& view, const Eigen::Vector3d& x_model, Eigen::Vector2d* pixel, double* depth) {
  return view.camera.Project(x_model, pixel, depth);
}

ViewVerdict Judge(const PreparedView& view, const std::array<Eigen::Vector3d, 8>& corners) {
  double u0 = std::numeric_limits<double>::infinity(), v0 = u0, u1 = -u0, v1 = -u0;
  for (const Eigen::Vector3d& corner : corners) {
    Eigen::Vector2d pixel;
    double depth = 0.0;
    // A corner behind the camera: the rectangle does not bound the cell.
    if (!Project(view, corner, &pixel, &depth)) return ViewVerdict::kNotSeen;
    u0 = std::min(u0, pixel.x()), u1 = std::max(u1, pixel.x());
    v0 = std::min(v0, pixel.y()), v1 = std::max(v1, pixel.y());
  }
  const double big = 1e9;  // keeps the floor() of far-away projections in int range
  const int c0 = static_cast<int>(std::floor(std::clamp(u0, -big, big)));
  const int c1 = static_cast<int>(std::floor(std::clamp(u1, -big, big)));
  const int r0 = static_cast<int>(std::floor(std::clamp(v0, -big, big)));
  const int r1 = static_cast<int>(std::floor(std::clamp(v1, -big, big)));
  const int cc0 = std::max(c0, 0), cc1 = std::min(c1, view.width - 1);
  const int rr0 = std::max(r0, 0), rr1 = std::min(r1, view.height - 1);
  if (cc0 > cc1 || rr0 > rr1) return ViewVerdict::kNotSeen;
  const bool partial = c0 < 0 || r0 < 0 || c1 > view.width - 1 || r1 > view.height - 1;
  const cv::Mat& s = view.integral;
  const int64_t count = static_cast<int64_t>(s.at<int>(rr1 + 1, cc1 + 1)) - s.at<int>(rr0, cc1 + 1) -
                        s.at<int>(rr1 + 1, cc0) + s.at<int>(rr0, cc0);
  const int64_t area = static_cast<int64_t>(cc1 - cc0 + 1) * (rr1 - rr0 + 1);
  // Part of the cell projects outside the image, where this view knows nothing.
  if (count == 0) return partial ? ViewVerdict::kMixed : ViewVerdict::kOutside;
  if (count == area && !partial) return ViewVerdict::kInside;
  return ViewVerdict::kMixed;
}

// Checks the views and sets up their projection; `with_integral` also counts
// the mask's object pixels (the carving needs them, the mesh does not).
StatusOr<std::vector<PreparedView>> Prepare(const std::vector<HullView>& views, bool with_integral) {
  if (views.empty()) return Status(StatusCode::kInvalidArgument, "the visual hull needs at least one view with a mask");
  std::vector<PreparedView> out;
  out.reserve(views.size());
  for (const HullView& view : views) {
    StatusOr<HullCamera> hull_camera = HullCamera::Make(view.camera, view.cam_from_world);
    if (!hull_camera.ok()) return hull_camera.status();
    const CameraIntrinsics& camera = view.camera;
    if (view.mask.empty() || view.mask.type() != CV_8UC1)
      return Status(StatusCode::kInvalidArgument, "the mask of " + view.name + " is not a one-channel 8-bit image");
    if (view.mask.cols != camera.width || view.mask.rows != camera.height)
      return Status(StatusCode::kInvalidArgument, "the mask of " + view.name + " is " + std::to_string(view.mask.cols) +
                                                      "x" + std::to_string(view.mask.rows) + " but its image is " +
                                                      std::to_string(camera.width) + "x" +
                                                      std::to_string(camera.height));
    PreparedView p;
    p.camera = *hull_camera;
    p.width = camera.width;
    p.height = camera.height;
    p.mean_focal = p.camera.mean_focal();
    if (with_integral) {
      cv::Mat binary;
      cv::threshold(view.mask, binary, 127, 1, cv::THRESH_BINARY);
      cv::integral(binary, p.integral, CV_32S);
    }
    out.push_back(std::move(p));
  }
  return out;
}

}  // namespace

Status HullBox::Check() const {
  if (!center.allFinite() || !half_size.allFinite() || (half_size.array() <= 0.0).any())
    return Status(StatusCode::kInvalidArgument, "the hull box needs a finite centre and positive half sizes");
  if (!((model_from_box.transpose() * model_from_box - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-6) ||
      model_from_box.determinant() < 0.0)
    return Status(StatusCode::kInvalidArgument, "the hull box's axes must be a rotation (orthonormal, right-handed)");
  return Status::Ok();
}

Status VisualHullOptions::Check() const {
  if (max_depth < 1 || max_depth > 10)
    return Status(StatusCode::kInvalidArgument, "the hull depth must be in [1, 10] (2 to 1024 cells per axis)");
  if (min_views_inside < 1) return Status(StatusCode::kInvalidArgument, "min_views_inside must be at least 1");
  return Status::Ok();
}

Status HullMeshOptions::Check() const {
  if (!(truncation_cells >= 2.0 && truncation_cells <= 100.0))
    return Status(StatusCode::kInvalidArgument, "the hull mesh truncation must be in [2, 100] cells");
  return Status::Ok();
}

const char* HullLabelName(HullLabel label) {
  switch (label) {
    case HullLabel::kWhite: return "white";
    case HullLabel::kBlack: return "black";
    case HullLabel::kGray: return "gray";
  }
  return "?";
}

StatusOr<VisualHull> CarveVisualHull(const std::vector<HullView>& views, const HullBox& box,
                                     const VisualHullOptions& options) {
  VS_RETURN_IF_ERROR(options.Check());
  VS_RETURN_IF_ERROR(box.Check());
  StatusOr<std::vector<PreparedView>> prepared = Prepare(views, /*with_integral=*/true);
  if (!prepared.ok()) return prepared.status();
  const auto start = std::chrono::steady_clock::now();

  VisualHull hull;
  hull.box_ = box;
  hull.root_half_size_ = box.half_size.maxCoeff();
  hull.max_depth_ = options.max_depth;
  hull.stats_.leaves_per_depth.assign(options.max_depth + 1, {0, 0, 0});

  auto label_of = [&](const Eigen::Vector3d& center, double half) {
    std::array<Eigen::Vector3d, 8> corners;
    for (int k = 0; k < 8; ++k) {
      const Eigen::Vector3d offset((k & 1) ? half : -half, (k & 2) ? half : -half, (k & 4) ? half : -half);
      corners[k] = box.center + box.model_from_box * (center + offset);
    }
    int inside = 0, mixed = 0;
    for (const PreparedView& view : *prepared) {
      switch (Judge(view, corners)) {
        case ViewVerdict::kOutside: return HullLabel::kWhite;
        case ViewVerdict::kInside: ++inside; break;
        case ViewVerdict::kMixed: ++mixed; break;
        case ViewVerdict::kNotSeen: break;
      }
    }
    if (inside + mixed == 0) return HullLabel::kWhite;  // no view says it is the object
    if (mixed == 0 && inside >= options.min_views_inside) return HullLabel::kBlack;
    return HullLabel::kGray;
  };

  struct Pending {
    int32_t node;
    int depth;
    Eigen::Vector3d center;  // box coordinates
  };
  hull.nodes_.push_back({label_of(Eigen::Vector3d::Zero(), hull.root_half_size_), -1});
  hull.stats_.cells_labelled = 1;
  std::vector<Pending> stack = {{0, 0, Eigen::Vector3d::Zero()}};
  while (!stack.empty()) {
    const Pending cell = stack.back();
    stack.pop_back();
    const HullLabel label = hull.nodes_[cell.node].label;
    if (label != HullLabel::kGray || cell.depth == options.max_depth) {
      ++hull.stats_.leaves_per_depth[cell.depth][static_cast<int>(label)];
      continue;
    }
    const double child_half = hull.root_half_size_ / (1 << (cell.depth + 1));
    const int32_t first = static_cast<int32_t>(hull.nodes_.size());
    hull.nodes_[cell.node].first_child = first;
    for (int k = 0; k < 8; ++k) {
      const Eigen::Vector3d center = cell.center + Eigen::Vector3d((k & 1) ? child_half : -child_half,
                                                                   (k & 2) ? child_half : -child_half,
                                                                   (k & 4) ? child_half : -child_half);
      hull.nodes_.push_back({label_of(center, child_half), -1});
      stack.push_back({first + k, cell.depth + 1, center});
    }
    hull.stats_.cells_labelled += 8;
  }
  hull.stats_.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return hull;
}

HullLabel VisualHull::LabelAt(const Eigen::Vector3d& x_model) const {
  const Eigen::Vector3d b = box_.model_from_box.transpose() * (x_model - box_.center);
  if (b.cwiseAbs().maxCoeff() > root_half_size_) return HullLabel::kWhite;
  int32_t node = 0;
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  double half = root_half_size_;
  while (nodes_[node].first_child >= 0) {
    half *= 0.5;
    int k = 0;
    for (int axis = 0; axis < 3; ++axis) {
      const bool upper = b[axis] >= center[axis];
      if (upper) k |= 1 << axis;
      center[axis] += upper ? half : -half;
    }
    node = nodes_[node].first_child + k;
  }
  return nodes_[node].label;
}

double VisualHull::Volume() const {
  double volume = 0.0;
  for (size_t depth = 0; depth < stats_.leaves_per_depth.size(); ++depth) {
    const double side = 2.0 * root_half_size_ / (1 << depth);
    const auto& leaves = stats_.leaves_per_depth[depth];
    volume += side * side * side *
              (static_cast<double>(leaves[static_cast<int>(HullLabel::kBlack)]) +
               0.5 * static_cast<double>(leaves[static_cast<int>(HullLabel::kGray)]));
  }
  return volume;
}

std::vector<Eigen::Vector3i> VisualHull::GrayCells() const {
  std::vector<Eigen::Vector3i> out;
  for (const Leaf& leaf : Leaves())
    if (leaf.label == HullLabel::kGray && leaf.size == 1) out.push_back(leaf.origin);
  return out;
}

Eigen::Vector3d VisualHull::GridToModel(const Eigen::Vector3d& grid) const {
  const Eigen::Vector3d b = Eigen::Vector3d::Constant(-root_half_size_) + grid * cell_size();
  return box_.center + box_.model_from_box * b;
}

HullLabel VisualHull::CellLabel(const Eigen::Vector3i& cell) const {
  const int n = 1 << max_depth_;
  if ((cell.array() < 0).any() || (cell.array() >= n).any()) return HullLabel::kWhite;
  int32_t node = 0;
  for (int level = max_depth_ - 1; nodes_[node].first_child >= 0; --level) {
    const int k = ((cell.x() >> level) & 1) | (((cell.y() >> level) & 1) << 1) | (((cell.z() >> level) & 1) << 2);
    node = nodes_[node].first_child + k;
  }
  return nodes_[node].label;
}

VisualHull::Leaf VisualHull::LeafAt(const Eigen::Vector3i& cell) const {
  int32_t node = 0;
  int level = max_depth_;
  Eigen::Vector3i origin = Eigen::Vector3i::Zero();
  while (nodes_[node].first_child >= 0) {
    --level;
    const Eigen::Vector3i bit((cell.x() >> level) & 1, (cell.y() >> level) & 1, (cell.z() >> level) & 1);
    origin += bit * (1 << level);
    node = nodes_[node].first_child + (bit.x() | (bit.y() << 1) | (bit.z() << 2));
  }
  return {origin, 1 << level, nodes_[node].label};
}

Eigen::Vector3d VisualHull::ModelToGrid(const Eigen::Vector3d& x_model) const {
  const Eigen::Vector3d b = box_.model_from_box.transpose() * (x_model - box_.center);
  return (b + Eigen::Vector3d::Constant(root_half_size_)) / cell_size();
}

std::vector<VisualHull::Leaf> VisualHull::Leaves() const {
  std::vector<Leaf> out;
  struct Pending {
    int32_t node;
    Eigen::Vector3i origin;
    int size;
  };
  std::vector<Pending> stack = {{0, Eigen::Vector3i::Zero(), 1 << max_depth_}};
  while (!stack.empty()) {
    const Pending cell = stack.back();
    stack.pop_back();
    const Node& node = nodes_[cell.node];
    if (node.first_child < 0) {
      out.push_back({cell.origin, cell.size, node.label});
      continue;
    }
    const int half = cell.size / 2;
    for (int k = 0; k < 8; ++k)
      stack.push_back({node.first_child + k,
                       cell.origin + Eigen::Vector3i((k & 1) ? half : 0, (k & 2) ? half : 0, (k & 4) ? half : 0), half});
  }
  return out;
}

void HullGrid::Carve(const Eigen::Vector3i& cell) {
  VS_CHECK(Occupied(cell));
  carved_.insert(Key(cell));
}

std::vector<Eigen::Vector3i> HullGrid::CarvedCells() const {
  std::vector<Eigen::Vector3i> out;
  out.reserve(carved_.size());
  const int64_t n = size();
  for (int64_t key : carved_)
    out.emplace_back(static_cast<int>(key / (n * n)), static_cast<int>((key / n) % n), static_cast<int>(key % n));
  std::sort(out.begin(), out.end(), [](const Eigen::Vector3i& a, const Eigen::Vector3i& b) {
    return std::lexicographical_compare(a.data(), a.data() + 3, b.data(), b.data() + 3);
  });
  return out;
}

std::vector<Eigen::Vector3i> HullGrid::SurfaceCells() const {
  static const Eigen::Vector3i kFaces[6] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  std::unordered_set<int64_t> seen;
  std::vector<Eigen::Vector3i> out;
  auto consider = [&](const Eigen::Vector3i& cell) {
    if (!Occupied(cell) || seen.count(Key(cell))) return;
    for (const Eigen::Vector3i& face : kFaces)
      if (!Occupied(cell + face)) {
        seen.insert(Key(cell));
        out.push_back(cell);
        return;
      }
  };
  // Only a leaf's boundary cells can touch another leaf (or the grid's
  // border); inside a leaf every face is on a cell of the same label.
  for (const VisualHull::Leaf& leaf : hull_->Leaves()) {
    if (leaf.label == HullLabel::kWhite) continue;
    const int s = leaf.size;
    for (int x = 0; x < s; ++x)
      for (int y = 0; y < s; ++y)
        for (int z = 0; z < s; ++z) {
          const bool boundary = x == 0 || y == 0 || z == 0 || x == s - 1 || y == s - 1 || z == s - 1;
          if (!boundary) {
            z = s - 2;  // skip to the far face of this column
            continue;
          }
          consider(leaf.origin + Eigen::Vector3i(x, y, z));
        }
  }
  // Cells uncovered by carving.
  for (int64_t key : carved_) {
    const int64_t n = size();
    const Eigen::Vector3i cell(static_cast<int>(key / (n * n)), static_cast<int>((key / n) % n),
                               static_cast<int>(key % n));
    for (const Eigen::Vector3i& face : kFaces) consider(cell + face);
  }
  std::sort(out.begin(), out.end(), [](const Eigen::Vector3i& a, const Eigen::Vector3i& b) {
    return std::lexicographical_compare(a.data(), a.data() + 3, b.data(), b.data() + 3);
  });
  return out;
}

double HullGrid::Volume() const {
  double volume = hull_->Volume();
  const double cell = hull_->cell_size();
  const int64_t n = size();
  for (int64_t key : carved_) {
    const Eigen::Vector3i g(static_cast<int>(key / (n * n)), static_cast<int>((key / n) % n), static_cast<int>(key % n));
    volume -= cell * cell * cell * (Label(g) == HullLabel::kGray ? 0.5 : 1.0);
  }
  return volume;
}

StatusOr<HullMesh> MeshVisualHull(const VisualHull& hull, const std::vector<HullView>& views,
                                  const HullMeshOptions& options) {
  return MeshHullGrid(HullGrid(hull), views, options);
}

StatusOr<HullMesh> MeshHullGrid(const HullGrid& grid, const std::vector<HullView>& views,
                                const HullMeshOptions& options) {
  VS_RETURN_IF_ERROR(options.Check());
  StatusOr<std::vector<PreparedView>> prepared = Prepare(views, /*with_integral=*/false);
  if (!prepared.ok()) return prepared.status();
  const auto start = std::chrono::steady_clock::now();
  const VisualHull& hull = grid.hull();
  const std::vector<Eigen::Vector3i> gray = hull.GrayCells();
  const std::vector<Eigen::Vector3i> carved = grid.CarvedCells();
  if (gray.empty())
    return Status(StatusCode::kFailedPrecondition,
                  "the visual hull has no surface cell: the masks carved everything away or nothing at all");

  // Signed distance to each silhouette's outline, pixels (+ outside, - inside;
  // the outline lies half a pixel beyond the last object pixel).
  std::vector<cv::Mat> signed_distance(views.size());
  for (size_t v = 0; v < views.size(); ++v) {
    cv::Mat object, background, to_object, to_background;
    cv::threshold(views[v].mask, object, 127, 255, cv::THRESH_BINARY);
    cv::bitwise_not(object, background);
    cv::distanceTransform(background, to_object, cv::DIST_L2, cv::DIST_MASK_PRECISE);
    cv::distanceTransform(object, to_background, cv::DIST_L2, cv::DIST_MASK_PRECISE);
    cv::Mat sd(object.size(), CV_32F);
    for (int r = 0; r < sd.rows; ++r)
      for (int c = 0; c < sd.cols; ++c)
        sd.at<float>(r, c) = object.at<uint8_t>(r, c) ? -(to_background.at<float>(r, c) - 0.5f)
                                                      : to_object.at<float>(r, c) - 0.5f;
    signed_distance[v] = sd;
  }

  // The finest cells sampled: the gray ones and their 26 neighbours, so that
  // every marching cube around a sign change has all eight corners. A
  // neighbour beyond the root cube (index -1 or n) is outside by definition:
  // where the hull reaches the carved region's border (under an object seen
  // only from above), the surface closes there instead of staying open.
  const int n = 1 << hull.max_depth();
  const int64_t span = n + 2;
  auto key = [span](const Eigen::Vector3i& g) {
    return ((static_cast<int64_t>(g.x()) + 1) * span + (g.y() + 1)) * span + (g.z() + 1);
  };
  std::unordered_set<int64_t> seen;
  std::vector<Eigen::Vector3i> voxels;
  auto add_around = [&](const Eigen::Vector3i& g) {
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          const Eigen::Vector3i q = g + Eigen::Vector3i(dx, dy, dz);
          if (seen.insert(key(q)).second) voxels.push_back(q);
        }
  };
  for (const Eigen::Vector3i& g : gray) add_around(g);
  // Around every carved cell: the surface runs between it and its occupied
  // neighbours.
  for (const Eigen::Vector3i& g : carved) add_around(g);
  // The cells of the root cube's faces that are not outside: the surface
  // crosses from them into the outside pad (the cap) too.
  for (int axis = 0; axis < 3; ++axis)
    for (int side : {0, n - 1})
      for (int a = 0; a < n; ++a)
        for (int b = 0; b < n; ++b) {
          Eigen::Vector3i g;
          g[axis] = side, g[(axis + 1) % 3] = a, g[(axis + 2) % 3] = b;
          if (hull.LabelAt(hull.GridToModel(g.cast<double>() + Eigen::Vector3d::Constant(0.5))) != HullLabel::kWhite)
            add_around(g);
        }

  const double cell = hull.cell_size();
  const double truncation = options.truncation_cells * cell;
  std::vector<float> tsdf(voxels.size());
  cv::parallel_for_(cv::Range(0, static_cast<int>(voxels.size())), [&](const cv::Range& range) {
    for (int i = range.start; i < range.end; ++i) {
      if ((voxels[i].array() < 0).any() || (voxels[i].array() >= n).any()) {
        tsdf[i] = 1.0f;
        continue;
      }
      const Eigen::Vector3d x = hull.GridToModel(voxels[i].cast<double>() + Eigen::Vector3d::Constant(0.5));
      double sdf = -std::numeric_limits<double>::infinity();
      bool any = false;
      for (size_t v = 0; v < prepared->size(); ++v) {
        const PreparedView& view = (*prepared)[v];
        Eigen::Vector2d pixel;
        double depth = 0.0;
        if (!Project(view, x, &pixel, &depth)) continue;
        // Inside the image (the pixels the labels read), bilinear on pixel
        // centres (u - 0.5, v - 0.5), held at the border half-pixel.
        if (!(pixel.x() >= 0.0 && pixel.y() >= 0.0 && pixel.x() < view.width && pixel.y() < view.height)) continue;
        const double fu = std::clamp(pixel.x() - 0.5, 0.0, view.width - 1.0);
        const double fv = std::clamp(pixel.y() - 0.5, 0.0, view.height - 1.0);
        const int c0 = std::min(static_cast<int>(fu), view.width - 2 < 0 ? 0 : view.width - 2);
        const int r0 = std::min(static_cast<int>(fv), view.height - 2 < 0 ? 0 : view.height - 2);
        const int c1 = std::min(c0 + 1, view.width - 1), r1 = std::min(r0 + 1, view.height - 1);
        const double a = fu - c0, b = fv - r0;
        const cv::Mat& sd = signed_distance[v];
        const double value = (1 - a) * (1 - b) * sd.at<float>(r0, c0) + a * (1 - b) * sd.at<float>(r0, c1) +
                             (1 - a) * b * sd.at<float>(r1, c0) + a * b * sd.at<float>(r1, c1);
        sdf = std::max(sdf, value * depth / view.mean_focal);
        any = true;
      }
      if (!any) sdf = truncation;  // seen by no view: outside
      double value = std::clamp(sdf / truncation, -1.0, 1.0);
      // The sign follows the cell's label where the label is certain, so that
      // the surface crosses only gray cells, all of whose neighbours are
      // sampled: no marching cube with a sign change misses a corner (the
      // interpolated distance can disagree within a pixel of an outline).
      // Kept a little away from 0 too: a value of 0 puts the surface on the
      // voxel centre, where the triangles of up to six cubes meet in slivers.
      const HullLabel label = hull.CellLabel(voxels[i]);
      // Carved by another test than the silhouettes: outside by half a cell
      // at least, and the occupied cells on its faces inside by half a cell
      // at most (the silhouettes may put them further out), so the surface
      // runs on the faces between them.
      const double half_cell = 0.5 * cell / truncation;
      const bool is_carved = grid.Carved(voxels[i]);
      if (is_carved) {
        value = std::max(value, half_cell);
      } else if (label != HullLabel::kWhite && !carved.empty()) {
        static const Eigen::Vector3i kFaces[6] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0},
                                                  {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
        for (const Eigen::Vector3i& face : kFaces)
          if (grid.Carved(voxels[i] + face)) {
            value = std::max(value, -half_cell);
            break;
          }
      }
      if (label == HullLabel::kWhite || is_carved) value = std::max(value, kMinTsdf);
      if (label == HullLabel::kBlack && !is_carved) value = std::min(value, -kMinTsdf);
      if (std::abs(value) < kMinTsdf) value = value < 0 ? -kMinTsdf : kMinTsdf;
      tsdf[i] = static_cast<float>(value);
    }
  });

  using open3d::pipelines::integration::ScalableTSDFVolume;
  using open3d::pipelines::integration::TSDFVolumeColorType;
  using open3d::pipelines::integration::UniformTSDFVolume;
  constexpr int kUnit = 16;
  ScalableTSDFVolume volume(cell, truncation, TSDFVolumeColorType::NoColor, kUnit);
  for (size_t i = 0; i < voxels.size(); ++i) {
    // Floor division: the pad at index -1 is in unit -1.
    auto unit_of = [](int g) { return g >= 0 ? g / kUnit : -((-g + kUnit - 1) / kUnit); };
    const Eigen::Vector3i unit_index(unit_of(voxels[i].x()), unit_of(voxels[i].y()), unit_of(voxels[i].z()));
    ScalableTSDFVolume::VolumeUnit& unit = volume.volume_units_[unit_index];
    if (!unit.volume_) {
      unit.volume_ = std::make_shared<UniformTSDFVolume>(volume.volume_unit_length_, kUnit, truncation,
                                                         TSDFVolumeColorType::NoColor,
                                                         unit_index.cast<double>() * volume.volume_unit_length_);
      unit.index_ = unit_index;
    }
    const Eigen::Vector3i local = voxels[i] - unit_index * kUnit;
    open3d::geometry::TSDFVoxel& voxel = unit.volume_->voxels_[unit.volume_->IndexOf(local)];
    voxel.tsdf_ = tsdf[i];
    voxel.weight_ = 1.0f;
  }
  HullMesh out;
  out.mesh = volume.ExtractTriangleMesh();
  // Open3D places voxel g at (g + 0.5) * cell: back to finest-grid units, then to the model.
  for (Eigen::Vector3d& vertex : out.mesh->vertices_) vertex = hull.GridToModel(vertex / cell);
  out.voxels_sampled = static_cast<int64_t>(voxels.size());
  // Closed and manifold. Open3D's IsWatertight() also runs its
  // self-intersection test, which compares every pair of triangles (minutes
  // at depth 8); the tests run it on their small meshes.
  out.watertight = out.mesh->IsEdgeManifold(/*allow_boundary_edges=*/false) && out.mesh->IsVertexManifold();
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return out;
}

}  // namespace viewsphere
