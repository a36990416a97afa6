#include "recon/hull/photo_hull.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <mutex>
#include <unordered_set>

#include <opencv2/core.hpp>

#include "recon/hull/hull_camera.h"

namespace viewsphere {
namespace {

const Eigen::Vector3i kFaces[6] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};

// The colours one surface cell won over all views.
struct CellColors {
  double pixels = 0.0;
  double sum[3] = {0, 0, 0};
  double sum_sq[3] = {0, 0, 0};
  int views = 0;
  bool needed_by_silhouette = false;
};

// The sphere around a cube of side 1 has radius sqrt(3) / 2: a footprint of
// that half size covers all of the cell's projection (perspective aside).
constexpr double kCoverHalf = 0.8660254037844386;

// Where a cell projects in one view.
struct Projected {
  cv::Rect cover;     // pixels whose centres lie within the cell's bounding circle's square
  Eigen::Vector2f at;  // projection of the centre
  float inner = 0.0f;  // half the projected cell side, pixels
  float depth = 0.0f;
};

// The pixels (whose centres fall in the square of half size `half` around
// the projection) of a cell of side `cell` centred at `x`; false when it
// misses the image or is behind the camera.
bool Footprint(const HullCamera& camera, const Eigen::Vector3d& x, double cell, Projected* out) {
  Eigen::Vector2d pixel;
  double z = 0.0;
  if (!camera.Project(x, &pixel, &z)) return false;
  const double side = cell * camera.mean_focal() / z;
  const double half = kCoverHalf * side;
  if (!(pixel.x() + half >= 0.0 && pixel.y() + half >= 0.0 && pixel.x() - half <= camera.width() &&
        pixel.y() - half <= camera.height()))
    return false;
  int c0 = static_cast<int>(std::ceil(pixel.x() - half - 0.5)), c1 = static_cast<int>(std::floor(pixel.x() + half - 0.5));
  int r0 = static_cast<int>(std::ceil(pixel.y() - half - 0.5)), r1 = static_cast<int>(std::floor(pixel.y() + half - 0.5));
  // Smaller than a pixel: the pixel holding the centre.
  if (c1 < c0) c0 = c1 = static_cast<int>(std::floor(pixel.x()));
  if (r1 < r0) r0 = r1 = static_cast<int>(std::floor(pixel.y()));
  c0 = std::max(c0, 0), r0 = std::max(r0, 0);
  c1 = std::min(c1, camera.width() - 1), r1 = std::min(r1, camera.height() - 1);
  if (c0 > c1 || r0 > r1) return false;
  out->cover = cv::Rect(c0, r0, c1 - c0 + 1, r1 - r0 + 1);
  out->at = pixel.cast<float>();
  // At least the pixel holding the centre counts for the colours.
  out->inner = static_cast<float>(std::max(0.5 * side, 0.5));
  out->depth = static_cast<float>(z);
  return true;
}

}  // namespace

Status PhotoHullOptions::Check() const {
  if (!(max_color_stddev > 0.0 && max_color_stddev < 255.0))
    return Status(StatusCode::kInvalidArgument, "the photo hull's colour threshold must be in (0, 255)");
  if (min_views < 2) return Status(StatusCode::kInvalidArgument, "the photo hull needs min_views >= 2");
  if (max_sweeps < 1) return Status(StatusCode::kInvalidArgument, "the photo hull needs max_sweeps >= 1");
  return Status::Ok();
}

StatusOr<PhotoHull> CarvePhotoHull(const VisualHull& hull, const std::vector<HullView>& views,
                                   const PhotoHullOptions& options,
                                   const std::function<void(const std::string&)>& progress) {
  VS_RETURN_IF_ERROR(options.Check());
  StatusOr<std::vector<HullCamera>> cameras = ColorViewCameras(views);
  if (!cameras.ok()) return cameras.status();
  const auto start = std::chrono::steady_clock::now();
  PhotoHull out{HullGrid(hull), {}};
  HullGrid& grid = out.grid;
  out.stats.volume_before = hull.Volume();

  std::vector<Eigen::Vector3i> surface = grid.SurfaceCells();
  if (surface.empty())
    return Status(StatusCode::kFailedPrecondition,
                  "the visual hull has no occupied cell: the masks carved everything away; check the masks");
  std::unordered_set<int64_t> on_surface;
  for (const Eigen::Vector3i& cell : surface) on_surface.insert(grid.Key(cell));
  out.stats.surface_cells_start = static_cast<int64_t>(surface.size());
  const double cell_size = hull.cell_size();

  for (int sweep = 0; sweep < options.max_sweeps; ++sweep) {
    const size_t n = surface.size();
    std::vector<Eigen::Vector3d> centers(n);
    for (size_t i = 0; i < n; ++i) centers[i] = grid.CellCenter(surface[i]);
    std::vector<CellColors> colors(n);
    std::mutex merge;
    cv::parallel_for_(cv::Range(0, static_cast<int>(views.size())), [&](const cv::Range& range) {
      for (int v = range.start; v < range.end; ++v) {
        const HullCamera& camera = (*cameras)[v];
        // Item buffer: the nearest surface cell per pixel, and how many
        // footprints cover it (1 or more than 1).
        cv::Mat owner(camera.height(), camera.width(), CV_32S, cv::Scalar(-1));
        cv::Mat nearest(camera.height(), camera.width(), CV_32F, cv::Scalar(std::numeric_limits<float>::infinity()));
        cv::Mat covered(camera.height(), camera.width(), CV_8U, cv::Scalar(0));
        std::vector<Projected> projected(n);
        for (size_t i = 0; i < n; ++i) {
          Projected& p = projected[i];
          if (!Footprint(camera, centers[i], cell_size, &p)) {
            p.depth = -1.0f;
            continue;
          }
          for (int r = p.cover.y; r < p.cover.y + p.cover.height; ++r) {
            int32_t* own = owner.ptr<int32_t>(r);
            float* near = nearest.ptr<float>(r);
            uint8_t* cover = covered.ptr<uint8_t>(r);
            for (int c = p.cover.x; c < p.cover.x + p.cover.width; ++c) {
              if (cover[c] < 2) ++cover[c];
              if (p.depth < near[c]) near[c] = p.depth, own[c] = static_cast<int32_t>(i);
            }
          }
        }
        // The colours each cell won in this view (object pixels only).
        std::vector<CellColors> local;
        std::vector<int32_t> touched;
        std::vector<int32_t> slot(n, -1);
        const cv::Mat& image = views[v].image;
        const cv::Mat& mask = views[v].mask;
        for (int r = 0; r < camera.height(); ++r) {
          const int32_t* own = owner.ptr<int32_t>(r);
          const uint8_t* cover = covered.ptr<uint8_t>(r);
          const uint8_t* object = mask.ptr<uint8_t>(r);
          const cv::Vec3b* bgr = image.ptr<cv::Vec3b>(r);
          for (int c = 0; c < camera.width(); ++c) {
            if (own[c] < 0 || object[c] <= 127) continue;
            // The silhouette needs the cell where it alone covers an object
            // pixel; the colours come from the pixels of its own projection
            // (the cover is wider, so that no pixel is left to a cell behind).
            const Projected& p = projected[own[c]];
            const bool alone = cover[c] == 1;
            const bool inner = std::abs(c + 0.5f - p.at.x()) <= p.inner && std::abs(r + 0.5f - p.at.y()) <= p.inner;
            if (!alone && !inner) continue;
            int32_t& k = slot[own[c]];
            if (k < 0) {
              k = static_cast<int32_t>(local.size());
              local.emplace_back();
              touched.push_back(own[c]);
            }
            CellColors& cc = local[k];
            if (alone) cc.needed_by_silhouette = true;
            if (!inner) continue;
            cc.pixels += 1.0;
            for (int ch = 0; ch < 3; ++ch) {
              const double value = bgr[c][ch];
              cc.sum[ch] += value;
              cc.sum_sq[ch] += value * value;
            }
          }
        }
        std::lock_guard<std::mutex> lock(merge);
        for (size_t k = 0; k < touched.size(); ++k) {
          CellColors& total = colors[touched[k]];
          total.needed_by_silhouette = total.needed_by_silhouette || local[k].needed_by_silhouette;
          if (local[k].pixels == 0.0) continue;
          total.pixels += local[k].pixels;
          // Sums of integers: exact in doubles, so the order of the views
          // does not change the verdicts.
          for (int ch = 0; ch < 3; ++ch) total.sum[ch] += local[k].sum[ch], total.sum_sq[ch] += local[k].sum_sq[ch];
          ++total.views;
        }
      }
    });

    std::vector<Eigen::Vector3i> carve;
    int64_t kept = 0;
    for (size_t i = 0; i < n; ++i) {
      const CellColors& cc = colors[i];
      if (cc.views < options.min_views) continue;
      double worst = 0.0;
      for (int ch = 0; ch < 3; ++ch) {
        const double mean = cc.sum[ch] / cc.pixels;
        worst = std::max(worst, cc.sum_sq[ch] / cc.pixels - mean * mean);
      }
      if (std::sqrt(std::max(worst, 0.0)) <= options.max_color_stddev) continue;
      if (options.keep_silhouettes && cc.needed_by_silhouette) {
        ++kept;
        continue;
      }
      carve.push_back(surface[i]);
    }
    out.stats.kept_by_silhouettes = kept;
    out.stats.carved_per_sweep.push_back(static_cast<int64_t>(carve.size()));
    out.stats.sweeps = sweep + 1;
    out.stats.carved += static_cast<int64_t>(carve.size());
    if (progress)
      progress("photo hull: sweep " + std::to_string(sweep + 1) + ": " + std::to_string(carve.size()) + " of " +
               std::to_string(n) + " surface cells carved");
    if (carve.empty()) break;

    // The new surface: the old one less the carved cells, plus the occupied
    // cells their removal uncovers.
    for (const Eigen::Vector3i& cell : carve) {
      grid.Carve(cell);
      on_surface.erase(grid.Key(cell));
    }
    std::vector<Eigen::Vector3i> next;
    next.reserve(surface.size() + carve.size());
    for (const Eigen::Vector3i& cell : surface)
      if (on_surface.count(grid.Key(cell))) next.push_back(cell);
    for (const Eigen::Vector3i& cell : carve)
      for (const Eigen::Vector3i& face : kFaces) {
        const Eigen::Vector3i neighbour = cell + face;
        if (grid.Occupied(neighbour) && on_surface.insert(grid.Key(neighbour)).second) next.push_back(neighbour);
      }
    surface = std::move(next);
    if (surface.empty()) break;
  }
  out.stats.volume_after = grid.Volume();
  out.stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return out;
}

}  // namespace viewsphere
