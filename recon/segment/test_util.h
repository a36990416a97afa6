// The segment tests' and benchmark's set-up: a rendered session of the
// plain (textureless) object with its true masks, and strokes a user could
// draw, made from a shot's true mask (the stand-in for the person at the
// screen, seeded).
#pragma once

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "fixtures/synthetic_session.h"
#include "recon/segment/strokes.h"

namespace viewsphere::segment_test {

// The true masks of a session's shots, by model image name, shot order.
struct TruthMasks {
  std::vector<std::string> names;
  std::vector<cv::Mat> masks;  // CV_8UC1, 255 = object
  Eigen::Vector3d object_dimensions_mm = Eigen::Vector3d::Zero();  // the truth's width, depth, height
};

// Renders a session of the plain object into `dir` with `options` (masks
// written), reads the renderer's masks into memory and removes SESSION/masks:
// the session then looks like one the capture loop left.
inline StatusOr<TruthMasks> MakePlainSession(const std::string& dir, SyntheticSessionOptions options) {
  options.write_masks = true;
  SyntheticSceneOptions scene;
  scene.object = SyntheticSceneOptions::Object::kPlain;
  const SyntheticWorld world(scene);
  StatusOr<std::unique_ptr<Renderer>> renderer = Renderer::Create();
  if (!renderer.ok()) return renderer.status();
  StatusOr<SyntheticSessionTruth> truth = MakeSyntheticSession(dir, world, renderer->get(), options);
  if (!truth.ok()) return truth.status();
  TruthMasks out;
  out.object_dimensions_mm = truth->object_dimensions_mm;
  for (const std::string& name : truth->image_names) {
    const std::string path = dir + "/masks/" + name + ".png";
    cv::Mat mask = cv::imread(path, cv::IMREAD_GRAYSCALE);
    if (mask.empty()) return Status(StatusCode::kCorrupt, path + " does not decode");
    out.names.push_back(name);
    out.masks.push_back(mask);
  }
  std::filesystem::remove_all(dir + "/masks");
  return out;
}

struct StrokeSynthesis {
  double object_width_px = 7.0;
  double background_width_px = 9.0;
  // Object strokes stay this far inside the true outline, background strokes
  // this far outside it (pixels, beyond half the pen's width).
  double inside_px = 6.0;
  double outside_px = 10.0;
};

// The longest run of non-zero pixels of `region` along row `r` (horizontal)
// or column `r` (vertical), as a two-point stroke; false when under 3 pixels.
inline bool LongestRun(const cv::Mat& region, int r, bool horizontal, std::vector<Eigen::Vector2d>* points) {
  const int length = horizontal ? region.cols : region.rows;
  int best_start = 0, best_length = 0;
  for (int i = 0, start = -1; i <= length; ++i) {
    const bool on = i < length && (horizontal ? region.at<uint8_t>(r, i) : region.at<uint8_t>(i, r)) != 0;
    if (on && start < 0) start = i;
    if (!on && start >= 0) {
      if (i - start > best_length) best_start = start, best_length = i - start;
      start = -1;
    }
  }
  if (best_length < 3) return false;
  const double a = best_start + 0.5, b = best_start + best_length - 0.5, at = r + 0.5;
  *points = horizontal ? std::vector<Eigen::Vector2d>{{a, at}, {b, at}} : std::vector<Eigen::Vector2d>{{at, a}, {at, b}};
  return true;
}

// On `image` with true mask `truth` (255 = object): object strokes across the
// eroded object (three rows and the middle column of its inner part, rows
// jittered by `seed`), background strokes along a loop outside the object
// and across the background's top and bottom rows.
inline std::vector<Stroke> StrokesFromMask(const cv::Mat& truth, const std::string& image, uint64_t seed,
                                           const StrokeSynthesis& synthesis = {}) {
  std::mt19937_64 random(seed);
  std::uniform_real_distribution<double> jitter(-0.08, 0.08);
  std::vector<Stroke> strokes;
  cv::Mat to_background, to_object;
  cv::distanceTransform(truth != 0, to_background, cv::DIST_L2, 5);
  cv::distanceTransform(truth == 0, to_object, cv::DIST_L2, 5);
  const cv::Mat inner = to_background > synthesis.inside_px + 0.5 * synthesis.object_width_px;
  const cv::Mat outer = to_object > synthesis.outside_px + 0.5 * synthesis.background_width_px;
  auto add = [&](StrokeLabel label, double width, std::vector<Eigen::Vector2d> points) {
    Stroke stroke;
    stroke.image = image;
    stroke.label = label;
    stroke.width_px = width;
    stroke.points = std::move(points);
    strokes.push_back(std::move(stroke));
  };
  std::vector<Eigen::Vector2d> points;
  const cv::Rect inside = cv::boundingRect(inner);
  if (inside.area() > 0) {
    for (double f : {0.3, 0.5, 0.7}) {
      const int r = std::clamp(inside.y + static_cast<int>((f + jitter(random)) * inside.height), inside.y,
                               inside.y + inside.height - 1);
      if (LongestRun(inner, r, true, &points)) add(StrokeLabel::kObject, synthesis.object_width_px, points);
    }
    if (LongestRun(inner, inside.x + inside.width / 2, false, &points))
      add(StrokeLabel::kObject, synthesis.object_width_px, points);
  }
  // A loop around the object: the outline of the grown object, split where it
  // comes nearer the object than the margin (along the image border).
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(outer == 0, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE);
  const double keep = synthesis.outside_px + 0.5 * synthesis.background_width_px - 1.0;
  for (const std::vector<cv::Point>& contour : contours) {
    std::vector<cv::Point> simple;
    cv::approxPolyDP(contour, simple, 2.0, true);
    if (!simple.empty()) simple.push_back(simple.front());
    points.clear();
    for (const cv::Point& p : simple) {
      if (to_object.at<float>(p) >= keep) {
        points.emplace_back(p.x + 0.5, p.y + 0.5);
        continue;
      }
      if (points.size() >= 2) add(StrokeLabel::kBackground, synthesis.background_width_px, points);
      points.clear();
    }
    if (points.size() >= 2) add(StrokeLabel::kBackground, synthesis.background_width_px, points);
  }
  for (double f : {0.08, 0.92}) {
    const int r = std::clamp(static_cast<int>((f + 0.5 * jitter(random)) * truth.rows), 0, truth.rows - 1);
    if (LongestRun(outer, r, true, &points)) add(StrokeLabel::kBackground, synthesis.background_width_px, points);
  }
  return strokes;
}

}  // namespace viewsphere::segment_test
