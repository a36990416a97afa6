#include "recon/segment/strokes.h"

#include <cmath>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

namespace viewsphere {
namespace {

Status Bad(const std::string& source, const std::string& what) {
  return Status(StatusCode::kInvalidArgument,
                source + ": " + what + "; fix the strokes file (format: docs/segment.md)");
}

}  // namespace

const char* StrokeLabelName(StrokeLabel label) {
  return label == StrokeLabel::kObject ? "object" : "background";
}

StatusOr<std::vector<Stroke>> ParseStrokes(const std::string& json_text, const std::string& source) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(json_text);
  } catch (const nlohmann::json::parse_error& e) {
    return Bad(source, std::string("is not valid JSON (") + e.what() + ")");
  }
  if (!j.is_object() || !j.contains("strokes") || !j["strokes"].is_array())
    return Bad(source, "has no \"strokes\" array at the top level");
  std::vector<Stroke> strokes;
  for (size_t i = 0; i < j["strokes"].size(); ++i) {
    const nlohmann::json& s = j["strokes"][i];
    const std::string where = "stroke " + std::to_string(i);
    if (!s.is_object()) return Bad(source, where + " is not an object");
    Stroke stroke;
    if (!s.contains("image") || !s["image"].is_string() || s["image"].get<std::string>().empty())
      return Bad(source, where + " has no \"image\" (the shot's name, e.g. \"0003.jpg\")");
    stroke.image = s["image"].get<std::string>();
    if (!s.contains("label") || !s["label"].is_string())
      return Bad(source, where + " (" + stroke.image + ") has no \"label\" (\"object\" or \"background\")");
    const std::string label = s["label"].get<std::string>();
    if (label == "object") {
      stroke.label = StrokeLabel::kObject;
    } else if (label == "background") {
      stroke.label = StrokeLabel::kBackground;
    } else {
      return Bad(source, where + " (" + stroke.image + ") has the unknown label \"" + label +
                             "\" (\"object\" or \"background\")");
    }
    if (s.contains("width_px")) {
      if (!s["width_px"].is_number())
        return Bad(source, where + " (" + stroke.image + "): \"width_px\" is not a number");
      stroke.width_px = s["width_px"].get<double>();
      if (!(stroke.width_px > 0.0 && stroke.width_px <= 1000.0))
        return Bad(source, where + " (" + stroke.image + "): \"width_px\" must be in (0, 1000]");
    }
    if (!s.contains("points") || !s["points"].is_array() || s["points"].empty())
      return Bad(source, where + " (" + stroke.image + ") has no \"points\" ([[x, y], ...])");
    for (const nlohmann::json& p : s["points"]) {
      if (!p.is_array() || p.size() != 2 || !p[0].is_number() || !p[1].is_number())
        return Bad(source, where + " (" + stroke.image + ") has a point that is not [x, y]");
      const Eigen::Vector2d xy(p[0].get<double>(), p[1].get<double>());
      if (!std::isfinite(xy.x()) || !std::isfinite(xy.y()))
        return Bad(source, where + " (" + stroke.image + ") has a point that is not finite");
      stroke.points.push_back(xy);
    }
    strokes.push_back(std::move(stroke));
  }
  return strokes;
}

StatusOr<std::vector<Stroke>> ReadStrokes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in)
    return Status(StatusCode::kNotFound, path + " cannot be read: give the strokes file (format: docs/segment.md)");
  std::stringstream text;
  text << in.rdbuf();
  return ParseStrokes(text.str(), path);
}

std::string StrokesToJson(const std::vector<Stroke>& strokes) {
  nlohmann::json list = nlohmann::json::array();
  for (const Stroke& stroke : strokes) {
    nlohmann::json points = nlohmann::json::array();
    for (const Eigen::Vector2d& p : stroke.points) points.push_back({p.x(), p.y()});
    list.push_back({{"image", stroke.image},
                    {"label", StrokeLabelName(stroke.label)},
                    {"width_px", stroke.width_px},
                    {"points", points}});
  }
  return nlohmann::json{{"strokes", list}}.dump(1) + "\n";
}

Status CheckStrokes(const std::vector<Stroke>& strokes, const std::map<std::string, cv::Size>& image_sizes,
                    const std::string& source) {
  for (size_t i = 0; i < strokes.size(); ++i) {
    const Stroke& stroke = strokes[i];
    const std::string where = "stroke " + std::to_string(i) + " (" + StrokeLabelName(stroke.label) + ")";
    const auto size = image_sizes.find(stroke.image);
    if (size == image_sizes.end())
      return Status(StatusCode::kInvalidArgument, source + ": " + where + " names the shot \"" + stroke.image +
                                                      "\", which is not a registered shot of the session; "
                                                      "name shots as the model does (e.g. \"" +
                                                      (image_sizes.empty() ? std::string("0001.jpg")
                                                                           : image_sizes.begin()->first) +
                                                      "\")");
    for (const Eigen::Vector2d& p : stroke.points)
      if (p.x() < 0.0 || p.y() < 0.0 || p.x() >= size->second.width || p.y() >= size->second.height) {
        std::ostringstream message;
        message << source << ": " << where << " on " << stroke.image << " has the point [" << p.x() << ", " << p.y()
                << "] outside the image (" << size->second.width << "x" << size->second.height
                << "); keep every point inside its shot";
        return Status(StatusCode::kInvalidArgument, message.str());
      }
  }
  return Status::Ok();
}

cv::Mat RasterizeStrokes(const std::vector<Stroke>& strokes, const std::string& image, cv::Size size) {
  cv::Mat labels(size, CV_8UC1, cv::Scalar(kStrokeNone));
  // Sub-pixel drawing: COLMAP's pixel (c, r) centre is (c + 0.5, r + 0.5),
  // OpenCV's is (c, r).
  constexpr int kShift = 4;
  const double scale = 1 << kShift;
  auto to_cv = [scale](const Eigen::Vector2d& p) {
    return cv::Point(static_cast<int>(std::lround((p.x() - 0.5) * scale)),
                     static_cast<int>(std::lround((p.y() - 0.5) * scale)));
  };
  for (const Stroke& stroke : strokes) {
    if (stroke.image != image) continue;
    const cv::Scalar value(stroke.label == StrokeLabel::kObject ? kStrokeObject : kStrokeBackground);
    const int thickness = std::max(1, static_cast<int>(std::lround(stroke.width_px)));
    if (stroke.points.size() == 1) {
      cv::circle(labels, to_cv(stroke.points[0]), static_cast<int>(std::lround(0.5 * stroke.width_px * scale)), value,
                 cv::FILLED, cv::LINE_8, kShift);
      continue;
    }
    for (size_t k = 1; k < stroke.points.size(); ++k)
      cv::line(labels, to_cv(stroke.points[k - 1]), to_cv(stroke.points[k]), value, thickness, cv::LINE_8, kShift);
  }
  return labels;
}

}  // namespace viewsphere
