#include "recon/dense/patch_match.h"

#include <algorithm>
#include <array>
#include <cmath>

#include <Eigen/Geometry>

namespace viewsphere {
namespace {

constexpr float kNoCost = 2.0f;  // 1 - NCC of the worst match; also "not evaluated"
constexpr int kMaxSources = 32;

// xorshift64*: fast, deterministic, good enough for PatchMatch sampling.
class Rng {
 public:
  explicit Rng(uint64_t seed) : state_(seed * 0x9E3779B97F4A7C15ull + 0x2545F4914F6CDD1Dull) {
    if (state_ == 0) state_ = 1;
  }
  uint64_t Next() {
    state_ ^= state_ >> 12;
    state_ ^= state_ << 25;
    state_ ^= state_ >> 27;
    return state_ * 0x2545F4914F6CDD1Dull;
  }
  // Uniform in [0, 1).
  float Uniform() { return static_cast<float>(Next() >> 40) * (1.0f / 16777216.0f); }
  // Uniform in [-1, 1).
  float Symmetric() { return 2.0f * Uniform() - 1.0f; }

 private:
  uint64_t state_;
};

struct SourceView {
  const float* pixels = nullptr;
  int width = 0, height = 0;
  // Array-convention pixel of a reference plane point: A q + b (m . q) with m
  // from the plane (see Cost).
  Eigen::Matrix3f A;
  Eigen::Vector3f b;
};

class PatchMatcher {
 public:
  PatchMatcher(const DenseView& ref, const std::vector<const DenseView*>& sources, const PatchMatchOptions& options)
      : ref_(ref), options_(options), width_(ref.width()), height_(ref.height()), rng_(options.seed + ref.image_id) {
    VS_CHECK(!sources.empty());
    VS_CHECK(ref.gray.type() == CV_32F && ref.gray.isContinuous());
    // Array convention internally: pixel (col, row) has its centre at (col, row).
    Kinv_ << 1.0f / float(ref.fx), 0.0f, -float(ref.cx - 0.5) / float(ref.fx), 0.0f, 1.0f / float(ref.fy),
        -float(ref.cy - 0.5) / float(ref.fy), 0.0f, 0.0f, 1.0f;
    const Eigen::Matrix3d R_ref = ref.cam_from_world.rotation.toRotationMatrix();
    for (const DenseView* src : sources) {
      if (static_cast<int>(sources_.size()) == kMaxSources) break;
      VS_CHECK(src->gray.type() == CV_32F && src->gray.isContinuous());
      SourceView s;
      s.pixels = src->gray.ptr<float>();
      s.width = src->width();
      s.height = src->height();
      const Eigen::Matrix3d R_src = src->cam_from_world.rotation.toRotationMatrix();
      const Eigen::Matrix3d R_rel = R_src * R_ref.transpose();
      const Eigen::Vector3d t_rel = src->cam_from_world.translation - R_rel * ref.cam_from_world.translation;
      Eigen::Matrix3d K_src;
      K_src << src->fx, 0.0, src->cx - 0.5, 0.0, src->fy, src->cy - 0.5, 0.0, 0.0, 1.0;
      s.A = (K_src * R_rel).cast<float>() * Kinv_;
      s.b = (K_src * t_rel).cast<float>();
      sources_.push_back(s);
    }
    num_best_ = std::clamp(options.num_best_sources, 1, static_cast<int>(sources_.size()));
    min_depth_ = static_cast<float>(ref.min_depth);
    max_depth_ = static_cast<float>(ref.max_depth);
    for (int o = -options.window_radius; o <= options.window_radius; o += options.window_step) offsets_.push_back(o);
    num_samples_ = static_cast<int>(offsets_.size() * offsets_.size());
  }

  DepthNormalMap Run() {
    const size_t n = static_cast<size_t>(width_) * height_;
    depth_.assign(n, 0.0f);
    normal_.assign(n, Eigen::Vector3f::Zero());
    cost_.assign(n, kNoCost);
    active_.assign(n, 0);
    PrecomputeReference();
    Initialise();
    for (int iteration = 0; iteration < options_.num_iterations; ++iteration)
      for (int color = 0; color < 2; ++color) Sweep(iteration, color);

    DepthNormalMap out;
    out.depth = cv::Mat::zeros(height_, width_, CV_32F);
    out.normal = cv::Mat::zeros(height_, width_, CV_32FC3);
    out.cost = cv::Mat(height_, width_, CV_32F, cv::Scalar(kNoCost));
    for (int row = 0; row < height_; ++row)
      for (int col = 0; col < width_; ++col) {
        const size_t i = Index(col, row);
        if (!active_[i]) continue;
        out.cost.at<float>(row, col) = cost_[i];
        if (cost_[i] > options_.max_cost) continue;
        out.depth.at<float>(row, col) = depth_[i];
        out.normal.at<cv::Vec3f>(row, col) = cv::Vec3f(normal_[i].x(), normal_[i].y(), normal_[i].z());
      }
    return out;
  }

 private:
  size_t Index(int col, int row) const { return static_cast<size_t>(row) * width_ + col; }
  Eigen::Vector3f Ray(int col, int row) const { return Kinv_ * Eigen::Vector3f(float(col), float(row), 1.0f); }

  // Mean and standard deviation of the reference window; pixels whose window
  // leaves the image, lies outside the ROI or has no texture stay inactive.
  void PrecomputeReference() {
    ref_mean_.assign(active_.size(), 0.0f);
    ref_inv_std_.assign(active_.size(), 0.0f);
    const float* img = ref_.gray.ptr<float>();
    const int r = options_.window_radius;
    const float min_std = static_cast<float>(options_.min_texture_stddev);
    for (int row = r; row < height_ - r; ++row)
      for (int col = r; col < width_ - r; ++col) {
        if (!ref_.roi.empty() && ref_.roi.at<uint8_t>(row, col) == 0) continue;
        float sum = 0.0f, sum_sq = 0.0f;
        for (int dy : offsets_)
          for (int dx : offsets_) {
            const float v = img[Index(col + dx, row + dy)];
            sum += v;
            sum_sq += v * v;
          }
        const float mean = sum / num_samples_;
        const float var = sum_sq / num_samples_ - mean * mean;
        if (!(var > min_std * min_std)) continue;
        const size_t i = Index(col, row);
        ref_mean_[i] = mean;
        ref_inv_std_[i] = 1.0f / std::sqrt(var);
        active_[i] = 1;
      }
  }

  Eigen::Vector3f RandomNormal(const Eigen::Vector3f& ray) {
    const Eigen::Vector3f view = ray.normalized();
    for (int attempt = 0; attempt < 8; ++attempt) {
      const float z = rng_.Symmetric();
      const float phi = 6.2831853f * rng_.Uniform();
      const float s = std::sqrt(std::max(0.0f, 1.0f - z * z));
      Eigen::Vector3f n(s * std::cos(phi), s * std::sin(phi), z);
      if (n.dot(view) > 0.0f) n = -n;
      // Nearly grazing planes are implausible and numerically poor.
      if (n.dot(view) < -0.2f) return n;
    }
    return -view;
  }

  float RandomDepth() {
    // Uniform in inverse depth: uniform in disparity, as the images sample it.
    const float inv = 1.0f / max_depth_ + rng_.Uniform() * (1.0f / min_depth_ - 1.0f / max_depth_);
    return 1.0f / inv;
  }

  void Initialise() {
    for (int row = 0; row < height_; ++row)
      for (int col = 0; col < width_; ++col) {
        const size_t i = Index(col, row);
        if (!active_[i]) continue;
        depth_[i] = RandomDepth();
        normal_[i] = RandomNormal(Ray(col, row));
        cost_[i] = Cost(col, row, depth_[i], normal_[i]);
      }
  }

  // Tries (depth, normal) at pixel i; keeps it when cheaper.
  void Try(int col, int row, size_t i, float depth, const Eigen::Vector3f& normal) {
    if (!(depth >= min_depth_ && depth <= max_depth_)) return;
    const float c = Cost(col, row, depth, normal);
    if (c < cost_[i]) {
      cost_[i] = c;
      depth_[i] = depth;
      normal_[i] = normal;
    }
  }

  void Sweep(int iteration, int color) {
    const int far = options_.far_neighbor_distance;
    const std::array<std::pair<int, int>, 8> neighbors = {
        std::pair{-1, 0}, {1, 0}, {0, -1}, {0, 1}, {-far, 0}, {far, 0}, {0, -far}, {0, far}};
    const float scale = std::ldexp(1.0f, -iteration);
    const float depth_step = static_cast<float>(options_.depth_perturbation) * scale * (max_depth_ - min_depth_);
    const float normal_step = static_cast<float>(options_.normal_perturbation_rad) * scale;
    for (int row = 0; row < height_; ++row)
      for (int col = (row + color) % 2; col < width_; col += 2) {
        const size_t i = Index(col, row);
        if (!active_[i]) continue;
        const Eigen::Vector3f ray = Ray(col, row);
        // Propagation: the neighbour's plane, intersected with this pixel's ray.
        for (const auto& [dx, dy] : neighbors) {
          const int nc = col + dx, nr = row + dy;
          if (nc < 0 || nr < 0 || nc >= width_ || nr >= height_) continue;
          const size_t j = Index(nc, nr);
          if (!active_[j] || cost_[j] >= kNoCost) continue;
          const Eigen::Vector3f& n = normal_[j];
          const float denom = n.dot(ray);
          if (denom >= -1e-6f) continue;
          const float plane = n.dot(depth_[j] * Ray(nc, nr));
          Try(col, row, i, plane / denom, n);
        }
        // Refinement: perturb depth, normal, both (finer), and one random guess
        // in the first sweeps to escape wrong basins.
        const float d = depth_[i];
        const Eigen::Vector3f n = normal_[i];
        Try(col, row, i, d + depth_step * rng_.Symmetric(), n);
        Try(col, row, i, d, Perturb(n, ray, normal_step));
        Try(col, row, i, d + 0.125f * depth_step * rng_.Symmetric(), Perturb(n, ray, 0.125f * normal_step));
        if (iteration < 2) Try(col, row, i, RandomDepth(), RandomNormal(ray));
      }
  }

  Eigen::Vector3f Perturb(const Eigen::Vector3f& n, const Eigen::Vector3f& ray, float step) {
    const Eigen::Vector3f p =
        (n + step * Eigen::Vector3f(rng_.Symmetric(), rng_.Symmetric(), rng_.Symmetric())).normalized();
    return p.dot(ray.normalized()) < -0.1f ? p : n;
  }

  // 1 - NCC averaged over the best sources for the plane through the point at
  // `depth` on pixel (col, row)'s ray with normal n.
  float Cost(int col, int row, float depth, const Eigen::Vector3f& n) const {
    const size_t i = Index(col, row);
    const float plane = depth * n.dot(Ray(col, row));  // n . X for X on the plane
    if (!(plane < -1e-9f)) return kNoCost;
    // Points q (homogeneous array pixel) of the plane: X = Kinv q * plane / (n . Kinv q),
    // so the source pixel is (A q + b m.q) with m = Kinv^T n / plane.
    const Eigen::Vector3f m = Kinv_.transpose() * n / plane;
    const float* ref = ref_.gray.ptr<float>();
    const float ref_mean = ref_mean_[i], ref_inv_std = ref_inv_std_[i];
    const int r = options_.window_radius, step = options_.window_step, count = static_cast<int>(offsets_.size());
    const float inv_samples = 1.0f / num_samples_;
    std::array<float, kMaxSources> costs;
    for (size_t s = 0; s < sources_.size(); ++s) {
      const SourceView& src = sources_[s];
      const Eigen::Matrix3f H = src.A + src.b * m.transpose();
      const Eigen::Vector3f h00 = H * Eigen::Vector3f(float(col - r), float(row - r), 1.0f);
      // Scalars in the inner loop: homogeneous source pixel, stepped along the window.
      const float hx0 = step * H(0, 0), hx1 = step * H(1, 0), hx2 = step * H(2, 0);
      const float hy0 = step * H(0, 1), hy1 = step * H(1, 1), hy2 = step * H(2, 1);
      const float max_x = float(src.width - 1), max_y = float(src.height - 1);
      const int src_width = src.width;
      const float* src_pixels = src.pixels;
      float sum = 0.0f, sum_sq = 0.0f, sum_cross = 0.0f;
      bool inside = true;
      for (int y = 0; y < count && inside; ++y) {
        float h0 = h00.x() + y * hy0, h1 = h00.y() + y * hy1, h2 = h00.z() + y * hy2;
        const float* ref_row = ref + Index(col - r, row - r + y * step);
        for (int x = 0; x < count; ++x, h0 += hx0, h1 += hx1, h2 += hx2) {
          if (!(h2 > 1e-9f)) {
            inside = false;
            break;
          }
          const float inv_z = 1.0f / h2;
          const float u = h0 * inv_z, v = h1 * inv_z;
          if (!(u >= 0.0f && v >= 0.0f && u < max_x && v < max_y)) {
            inside = false;
            break;
          }
          const int u0 = static_cast<int>(u), v0 = static_cast<int>(v);
          const float fu = u - u0, fv = v - v0;
          const float* p = src_pixels + v0 * src_width + u0;
          const float top = p[0] + fu * (p[1] - p[0]);
          const float bottom = p[src_width] + fu * (p[src_width + 1] - p[src_width]);
          const float value = top + fv * (bottom - top);
          sum += value;
          sum_sq += value * value;
          sum_cross += value * ref_row[x * step];
        }
      }
      float cost = kNoCost;
      if (inside) {
        const float mean = sum * inv_samples;
        const float var = sum_sq * inv_samples - mean * mean;
        if (var > 1e-10f) {
          const float cov = sum_cross * inv_samples - mean * ref_mean;
          const float ncc = cov * ref_inv_std / std::sqrt(var);
          cost = std::clamp(1.0f - ncc, 0.0f, kNoCost);
        }
      }
      costs[s] = cost;
    }
    const int num = static_cast<int>(sources_.size());
    std::partial_sort(costs.begin(), costs.begin() + num_best_, costs.begin() + num);
    float total = 0.0f;
    for (int k = 0; k < num_best_; ++k) total += costs[k];
    return total / num_best_;
  }

  const DenseView& ref_;
  const PatchMatchOptions& options_;
  const int width_, height_;
  Rng rng_;
  Eigen::Matrix3f Kinv_;
  std::vector<SourceView> sources_;
  int num_best_ = 1;
  float min_depth_ = 0.0f, max_depth_ = 0.0f;
  std::vector<int> offsets_;
  int num_samples_ = 0;
  std::vector<float> depth_, cost_, ref_mean_, ref_inv_std_;
  std::vector<Eigen::Vector3f> normal_;
  std::vector<uint8_t> active_;
};

}  // namespace

Status PatchMatchOptions::Check() const {
  if (window_radius < 1 || window_radius > 15 || window_step < 1 || window_step > window_radius)
    return Status(StatusCode::kInvalidArgument, "dense: window radius in [1, 15], window step in [1, radius]");
  if (num_iterations < 1 || num_iterations > 50)
    return Status(StatusCode::kInvalidArgument, "dense: --iterations must be in [1, 50]");
  if (num_best_sources < 1) return Status(StatusCode::kInvalidArgument, "dense: num_best_sources >= 1");
  if (far_neighbor_distance < 1 || far_neighbor_distance % 2 == 0)
    return Status(StatusCode::kInvalidArgument, "dense: far_neighbor_distance must be odd (checkerboard colours)");
  if (!(max_cost > 0.0 && max_cost <= 2.0))
    return Status(StatusCode::kInvalidArgument, "dense: --max-cost must be in (0, 2]");
  if (min_texture_stddev < 0.0 || depth_perturbation < 0.0 || normal_perturbation_rad < 0.0)
    return Status(StatusCode::kInvalidArgument, "dense: texture threshold and perturbations must be >= 0");
  return Status::Ok();
}

DepthNormalMap RunPatchMatch(const DenseView& ref, const std::vector<const DenseView*>& sources,
                             const PatchMatchOptions& options) {
  VS_CHECK(options.Check().ok());
  VS_CHECK(ref.min_depth > 0.0 && ref.max_depth > ref.min_depth);
  return PatchMatcher(ref, sources, options).Run();
}

}  // namespace viewsphere
