// Seed 004's interactive co-segmentation (iModel, after Batra et al.'s
// iCoseg): every shot is cut into SLIC superpixels; ONE colour model (two
// Gaussian mixtures over the superpixels' mean Lab colours, object and
// background, cv::ml::EM) is learnt from the stroked superpixels of ALL shots;
// each shot is then labelled by one s-t max-flow (Boost.Graph's
// boykov_kolmogorov_max_flow) over its superpixel graph: the colour model's
// negative log posterior, the automatic guess as a weak prior, stroked
// superpixels hard-constrained, a contrast-sensitive Potts term between
// adjacent superpixels. New strokes on any shot change the model and so every
// mask. How this differs from the paper: docs/segment.md.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "capture/status.h"
#include "recon/segment/auto_segment.h"
#include "recon/segment/strokes.h"

namespace viewsphere {

struct CoSegmentOptions {
  // SLIC superpixel side in pixels (region_size); ~1200 superpixels per 640x480 shot at 16.
  int superpixel_size = 16;
  // SLIC compactness (ruler): larger = squarer superpixels, smaller = closer to colour edges.
  double superpixel_ruler = 10.0;
  // SLIC iterations.
  int superpixel_iterations = 10;
  // Gaussians per class in the colour model (fewer when a class has few samples).
  int gmm_components = 5;
  // Every labelled superpixel enters the colour model as this many samples
  // jittered by `color_jitter` (Lab units, seeded): a flat-coloured object's
  // superpixels are nearly one colour, and a mixture fitted to them alone
  // would call the slightest shading background.
  int sample_replicas = 4;
  double color_jitter = 2.0;
  // At most this many samples per class (seeded subset): EM's time.
  int max_samples_per_class = 6000;
  // A class with fewer stroked superpixels than this is complemented by the
  // superpixels the automatic guess puts wholly in that class (all shots), so
  // that strokes of one label only still give two colour models.
  int min_stroked_superpixels = 8;
  // Weight of the automatic guess (unary cost per superpixel, in the colour
  // term's units: nats) against the colour model where no stroke is.
  double prior_weight = 1.0;
  // Potts weight between adjacent superpixels: smoothness × (shared boundary /
  // the shot's mean shared boundary) × exp(-beta |c_i - c_j|^2), beta from the
  // shot's mean squared colour difference (as GrabCut's).
  double smoothness = 1.5;
  // Floor of the colour posterior: bounds the colour term at -log(floor).
  double min_posterior = 1e-4;
  // Keep the largest component of each mask and fill its holes below
  // `max_hole_fraction` of its area, as the automatic guess does (the object
  // is one piece; the paper keeps every superpixel the cut labels object).
  bool keep_largest_component = true;
  double max_hole_fraction = 0.02;
  // Seed of the jitter and the subsets.
  uint64_t seed = 1;
  Status Check() const;
};

struct CoSegmentShotStats {
  std::string name;
  int superpixels = 0;
  int stroked_object = 0;      // superpixels hard-constrained to object
  int stroked_background = 0;  // ... to background
  double object_fraction = 0.0;
  double cut_seconds = 0.0;
};

struct CoSegmentResult {
  std::vector<cv::Mat> masks;  // CV_8UC1, 255 = object, in the order of the views
  std::vector<CoSegmentShotStats> shots;
  // Colour model samples (superpixels) per class, and whether the class was
  // complemented from the automatic guess.
  int object_superpixels = 0, background_superpixels = 0;
  bool object_from_prior = false, background_from_prior = false;
  double model_seconds = 0.0;
  double cut_seconds = 0.0;
};

// The superpixel graphs of a set of shots, made once; Segment() runs for each
// set of strokes (an interactive session adds strokes and calls it again).
class CoSegmentation {
 public:
  // Superpixels, their mean colours, adjacency, and the automatic guess's
  // share per superpixel. `priors[i]` is view i's automatic mask (CV_8UC1,
  // 255 = object, the image's size). Progress per shot.
  static StatusOr<CoSegmentation> Prepare(const std::vector<SegmentView>& views, const std::vector<cv::Mat>& priors,
                                          const CoSegmentOptions& options,
                                          const std::function<void(const std::string&)>& progress = {});

  // The masks of every shot for `strokes` (checked with CheckStrokes against
  // the views: strokes on other images are ignored). kFailedPrecondition when
  // neither the strokes nor the guess give samples of both classes.
  StatusOr<CoSegmentResult> Segment(const std::vector<Stroke>& strokes,
                                    const std::function<void(const std::string&)>& progress = {}) const;

  double prepare_seconds() const { return prepare_seconds_; }
  int views() const { return static_cast<int>(shots_.size()); }

 private:
  struct Shot {
    std::string name;
    cv::Size size;
    cv::Mat labels;           // CV_32S superpixel index per pixel
    int count = 0;            // superpixels
    cv::Mat mean_lab;         // count x 3 CV_32F
    std::vector<float> prior; // share of the superpixel's pixels in the automatic mask
    std::vector<int> area;    // pixels per superpixel
    struct Edge {
      int a = 0, b = 0;
      float weight = 0.0f;    // Potts cost of cutting it
    };
    std::vector<Edge> edges;
  };
  CoSegmentOptions options_;
  std::vector<Shot> shots_;
  double prepare_seconds_ = 0.0;
};

// CoSegmentation::Prepare then Segment.
StatusOr<CoSegmentResult> CoSegment(const std::vector<SegmentView>& views, const std::vector<cv::Mat>& priors,
                                    const std::vector<Stroke>& strokes, const CoSegmentOptions& options,
                                    const std::function<void(const std::string&)>& progress = {});

}  // namespace viewsphere
