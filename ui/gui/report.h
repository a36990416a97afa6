// `viewsphere report SESSION`: what a person looks at instead of JSON. Writes
// SESSION/report.html and its pictures in SESSION/report/, drawn offscreen
// (headless GL, no display): the certainty icosahedron from two sides, the
// cameras around the object from two views, the model (mesh, else cleaned,
// fused, hull or sparse cloud), every rejected, failed or removed shot with its
// reason and a thumbnail, and the object's size from measure.json.
// Reads the session without changing it; only report.html and report/ are
// (re)written, each file durably (temp + rename).
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "capture/gl_context.h"
#include "capture/status.h"
#include "guidance/guidance.h"
#include "ui/gui/scene.h"

namespace viewsphere {

struct ReportOptions {
  // Size of each picture, pixels.
  int image_width = 800;
  int image_height = 600;
  // Longer side of a shot's thumbnail, pixels.
  int thumbnail_px = 240;
  // Clouds with more points are drawn subsampled (every k-th point).
  size_t max_cloud_points = 400000;
  // The options the coverage is judged with (the capture loop's defaults).
  GuidanceOptions guidance;
  Status Check() const;
};

struct ReportFigure {
  std::string file;   // relative to the session: "report/coverage_side.png"
  std::string title;
  ViewCamera view;    // how it was drawn (world = the model's gauge, or the object frame for the icosahedron)
};

struct ReportResult {
  std::string html_path;
  std::vector<ReportFigure> figures;
  int shots = 0, registered = 0, rejected = 0, failed = 0, unprocessed = 0, removed = 0;
  bool has_model = false;
  bool has_coverage = false;
  GuidanceReport coverage;     // valid when has_coverage
  std::string model_surface;   // "mesh/mesh.ply", ..., "sparse model", or empty without a model
  bool measured = false;       // measure.json was found and read
};

// kNotFound / kCorrupt naming the session when it is not a readable session;
// a session without a model yet still gets a report (shots and reasons).
// `context` must be current-able on this thread; `progress` gets a line per step.
StatusOr<ReportResult> WriteSessionReport(const std::string& session_dir, const ReportOptions& options,
                                          GlContext* context,
                                          const std::function<void(const std::string&)>& progress = {});

}  // namespace viewsphere
