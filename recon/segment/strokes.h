// The user's strokes for the interactive co-segmentation (seed 004's
// scribbles): polylines of a width on some shots, each marking object or
// background. The file (`viewsphere segment --scribbles FILE`, docs/segment.md):
//
//   {"strokes": [{"image": "0003.jpg", "label": "object", "width_px": 9,
//                 "points": [[x, y], ...]}, ...]}
//
// `image` is a registered shot's model image name, `label` "object" or
// "background", `width_px` (optional, default 9) the pen's width, `points`
// one or more pixel positions in COLMAP's convention (pixel (c, r) covers
// [c, c + 1) x [r, r + 1)), joined in order; a single point is a dot.
#pragma once

#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "capture/status.h"

namespace viewsphere {

enum class StrokeLabel { kObject, kBackground };
// "object", "background".
const char* StrokeLabelName(StrokeLabel label);

struct Stroke {
  std::string image;  // model image name of the shot
  StrokeLabel label = StrokeLabel::kObject;
  double width_px = 9.0;
  std::vector<Eigen::Vector2d> points;  // pixels, COLMAP convention
};

// The strokes of a JSON text; `source` names the text in messages (the file).
// kInvalidArgument naming `source` (and the stroke's index) for malformed JSON,
// a missing field, an unknown label, a width outside (0, 1000] or a stroke
// without points.
StatusOr<std::vector<Stroke>> ParseStrokes(const std::string& json_text, const std::string& source);
// ParseStrokes of a file; kNotFound naming it when it cannot be read.
StatusOr<std::vector<Stroke>> ReadStrokes(const std::string& path);
// The JSON text ParseStrokes reads.
std::string StrokesToJson(const std::vector<Stroke>& strokes);

// kInvalidArgument naming `source`, the stroke and its image when a stroke
// names an image not in `image_sizes` (the registered shots) or has a point
// outside its image.
Status CheckStrokes(const std::vector<Stroke>& strokes, const std::map<std::string, cv::Size>& image_sizes,
                    const std::string& source);

// Pixel labels of image `image`'s strokes (CV_8UC1 of `size`): 0 = no stroke,
// 1 = object, 2 = background; a later stroke paints over an earlier one.
constexpr uint8_t kStrokeNone = 0, kStrokeObject = 1, kStrokeBackground = 2;
cv::Mat RasterizeStrokes(const std::vector<Stroke>& strokes, const std::string& image, cv::Size size);

}  // namespace viewsphere
