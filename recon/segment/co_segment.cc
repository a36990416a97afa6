#include "recon/segment/co_segment.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <random>
#include <unordered_map>

// GCC 12 sees boost::optional inside Boost.Graph's edge iterator as maybe
// uninitialised (a known false positive); the headers are not ours to mend.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <boost/graph/adjacency_list.hpp>
#include <boost/graph/boykov_kolmogorov_max_flow.hpp>
#pragma GCC diagnostic pop
#include <opencv2/imgproc.hpp>
#include <opencv2/ml.hpp>
#include <opencv2/ximgproc/slic.hpp>

#include "recon/segment/mask_iou.h"

namespace viewsphere {
namespace {

using Clock = std::chrono::steady_clock;
double SecondsSince(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

// The s-t graph of one shot: superpixels + source (object) + sink (background).
using Traits = boost::adjacency_list_traits<boost::vecS, boost::vecS, boost::directedS>;
using Graph = boost::adjacency_list<
    boost::vecS, boost::vecS, boost::directedS,
    boost::property<boost::vertex_color_t, boost::default_color_type,
                    boost::property<boost::vertex_distance_t, long,
                                    boost::property<boost::vertex_predecessor_t, Traits::edge_descriptor>>>,
    boost::property<boost::edge_capacity_t, int64_t,
                    boost::property<boost::edge_residual_capacity_t, int64_t,
                                    boost::property<boost::edge_reverse_t, Traits::edge_descriptor>>>>;

// Costs enter the graph as integers (BK on exact arithmetic): 1/1000 nat.
constexpr double kCostScale = 1000.0;

void AddArcPair(Graph* graph, Graph::vertex_descriptor a, Graph::vertex_descriptor b, int64_t a_to_b, int64_t b_to_a) {
  auto capacity = boost::get(boost::edge_capacity, *graph);
  auto reverse = boost::get(boost::edge_reverse, *graph);
  const auto forward = boost::add_edge(a, b, *graph).first;
  const auto backward = boost::add_edge(b, a, *graph).first;
  capacity[forward] = a_to_b;
  capacity[backward] = b_to_a;
  reverse[forward] = backward;
  reverse[backward] = forward;
}

// One class's mixture from its superpixels' mean colours, each entered as
// `replicas` jittered samples.
StatusOr<cv::Ptr<cv::ml::EM>> FitColourModel(const std::vector<cv::Vec3f>& colours, const CoSegmentOptions& options,
                                             uint64_t seed, const char* label) {
  std::vector<cv::Vec3f> chosen = colours;
  std::mt19937_64 random(seed);
  const size_t max_superpixels =
      static_cast<size_t>(std::max(1, options.max_samples_per_class / std::max(1, options.sample_replicas)));
  if (chosen.size() > max_superpixels) {
    std::shuffle(chosen.begin(), chosen.end(), random);
    chosen.resize(max_superpixels);
  }
  const int replicas = std::max(1, options.sample_replicas);
  cv::Mat samples(static_cast<int>(chosen.size()) * replicas, 3, CV_64F);
  std::normal_distribution<double> jitter(0.0, options.color_jitter);
  for (size_t i = 0; i < chosen.size(); ++i)
    for (int r = 0; r < replicas; ++r)
      for (int c = 0; c < 3; ++c)
        samples.at<double>(static_cast<int>(i) * replicas + r, c) =
            chosen[i][c] + (options.color_jitter > 0.0 ? jitter(random) : 0.0);
  const int components =
      std::max(1, std::min(options.gmm_components, static_cast<int>(chosen.size()) / 4));
  cv::Ptr<cv::ml::EM> model = cv::ml::EM::create();
  model->setClustersNumber(components);
  model->setCovarianceMatrixType(cv::ml::EM::COV_MAT_GENERIC);
  model->setTermCriteria(cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100, 1e-4));
  // EM starts from k-means on OpenCV's thread-local generator: seed it so
  // that the same strokes give the same masks.
  cv::theRNG() = cv::RNG(seed);
  try {
    if (!model->trainEM(samples))
      return Status(StatusCode::kInternal, std::string("the ") + label + " colour model did not converge");
  } catch (const cv::Exception& e) {
    return Status(StatusCode::kInternal, std::string("the ") + label + " colour model failed (" + e.what() + ")");
  }
  return model;
}

}  // namespace

Status CoSegmentOptions::Check() const {
  if (superpixel_size < 4 || superpixel_size > 200)
    return Status(StatusCode::kInvalidArgument, "the superpixel size must be in [4, 200] pixels");
  if (!(superpixel_ruler > 0.0 && superpixel_ruler <= 1000.0))
    return Status(StatusCode::kInvalidArgument, "the superpixel ruler (compactness) must be in (0, 1000]");
  if (superpixel_iterations < 1 || superpixel_iterations > 100)
    return Status(StatusCode::kInvalidArgument, "the superpixel iterations must be in [1, 100]");
  if (gmm_components < 1 || gmm_components > 20)
    return Status(StatusCode::kInvalidArgument, "the colour model's components must be in [1, 20]");
  if (sample_replicas < 1 || sample_replicas > 100 || !(color_jitter >= 0.0 && color_jitter <= 50.0))
    return Status(StatusCode::kInvalidArgument, "sample replicas must be in [1, 100] and the jitter in [0, 50]");
  if (max_samples_per_class < 10)
    return Status(StatusCode::kInvalidArgument, "the colour model needs at least 10 samples per class");
  if (min_stroked_superpixels < 0)
    return Status(StatusCode::kInvalidArgument, "the stroked superpixels per class must not be negative");
  if (!(prior_weight >= 0.0 && prior_weight <= 100.0) || !(smoothness >= 0.0 && smoothness <= 100.0))
    return Status(StatusCode::kInvalidArgument, "the prior weight and the smoothness must be in [0, 100]");
  if (!(max_hole_fraction >= 0.0 && max_hole_fraction <= 1.0))
    return Status(StatusCode::kInvalidArgument, "the largest hole filled must be a fraction in [0, 1]");
  if (!(min_posterior > 0.0 && min_posterior < 0.5))
    return Status(StatusCode::kInvalidArgument, "the posterior floor must be in (0, 0.5)");
  return Status::Ok();
}

StatusOr<CoSegmentation> CoSegmentation::Prepare(const std::vector<SegmentView>& views,
                                                 const std::vector<cv::Mat>& priors, const CoSegmentOptions& options,
                                                 const std::function<void(const std::string&)>& progress) {
  VS_RETURN_IF_ERROR(options.Check());
  VS_CHECK(views.size() == priors.size());
  const auto start = Clock::now();
  CoSegmentation out;
  out.options_ = options;
  for (size_t v = 0; v < views.size(); ++v) {
    const SegmentView& view = views[v];
    if (view.image.type() != CV_8UC3 || view.image.empty())
      return Status(StatusCode::kInvalidArgument, view.name + ": the co-segmentation needs a colour (BGR) image");
    if (priors[v].type() != CV_8UC1 || priors[v].size() != view.image.size())
      return Status(StatusCode::kInvalidArgument,
                    view.name + ": the automatic mask is not a CV_8UC1 mask of the image's size");
    const auto shot_start = Clock::now();
    Shot shot;
    shot.name = view.name;
    shot.size = view.image.size();
    cv::Mat lab8, image_f, lab;
    cv::cvtColor(view.image, lab8, cv::COLOR_BGR2Lab);
    view.image.convertTo(image_f, CV_32F, 1.0 / 255.0);
    cv::cvtColor(image_f, lab, cv::COLOR_BGR2Lab);  // L in [0, 100], a and b about [-127, 127]
    try {
      cv::Ptr<cv::ximgproc::SuperpixelSLIC> slic = cv::ximgproc::createSuperpixelSLIC(
          lab8, cv::ximgproc::SLIC, options.superpixel_size, static_cast<float>(options.superpixel_ruler));
      slic->iterate(options.superpixel_iterations);
      slic->enforceLabelConnectivity(25);
      slic->getLabels(shot.labels);
    } catch (const cv::Exception& e) {
      return Status(StatusCode::kInternal, view.name + ": SLIC superpixels failed (" + e.what() + ")");
    }
    double max_label = 0.0;
    cv::minMaxLoc(shot.labels, nullptr, &max_label);
    shot.count = static_cast<int>(max_label) + 1;
    std::vector<cv::Vec3d> sums(shot.count, cv::Vec3d(0, 0, 0));
    std::vector<int> object_pixels(shot.count, 0);
    shot.area.assign(shot.count, 0);
    // Shared boundary length of each adjacent pair (4-neighbour pixel pairs).
    std::unordered_map<int64_t, int> boundary;
    for (int r = 0; r < shot.size.height; ++r) {
      const int* row = shot.labels.ptr<int>(r);
      const int* below = r + 1 < shot.size.height ? shot.labels.ptr<int>(r + 1) : nullptr;
      const cv::Vec3f* colour = lab.ptr<cv::Vec3f>(r);
      const uint8_t* prior = priors[v].ptr<uint8_t>(r);
      for (int c = 0; c < shot.size.width; ++c) {
        const int s = row[c];
        sums[s] += cv::Vec3d(colour[c][0], colour[c][1], colour[c][2]);
        ++shot.area[s];
        object_pixels[s] += prior[c] != 0;
        if (c + 1 < shot.size.width && row[c + 1] != s)
          ++boundary[static_cast<int64_t>(std::min(s, row[c + 1])) * shot.count + std::max(s, row[c + 1])];
        if (below && below[c] != s)
          ++boundary[static_cast<int64_t>(std::min(s, below[c])) * shot.count + std::max(s, below[c])];
      }
    }
    shot.mean_lab = cv::Mat::zeros(shot.count, 3, CV_32F);
    shot.prior.assign(shot.count, 0.0f);
    for (int s = 0; s < shot.count; ++s) {
      if (shot.area[s] == 0) continue;
      for (int c = 0; c < 3; ++c) shot.mean_lab.at<float>(s, c) = static_cast<float>(sums[s][c] / shot.area[s]);
      shot.prior[s] = static_cast<float>(object_pixels[s]) / static_cast<float>(shot.area[s]);
    }
    // Contrast-sensitive Potts weights: beta from the mean squared colour difference.
    double sum_d2 = 0.0, sum_length = 0.0;
    std::vector<std::pair<int64_t, int>> pairs(boundary.begin(), boundary.end());
    std::sort(pairs.begin(), pairs.end());  // deterministic edge order
    std::vector<double> d2(pairs.size());
    for (size_t e = 0; e < pairs.size(); ++e) {
      const int a = static_cast<int>(pairs[e].first / shot.count), b = static_cast<int>(pairs[e].first % shot.count);
      const cv::Mat diff = shot.mean_lab.row(a) - shot.mean_lab.row(b);
      d2[e] = diff.dot(diff);
      sum_d2 += d2[e];
      sum_length += pairs[e].second;
    }
    const double beta = sum_d2 > 0.0 ? 1.0 / (2.0 * sum_d2 / static_cast<double>(pairs.size())) : 0.0;
    const double mean_length = pairs.empty() ? 1.0 : sum_length / static_cast<double>(pairs.size());
    for (size_t e = 0; e < pairs.size(); ++e) {
      Shot::Edge edge;
      edge.a = static_cast<int>(pairs[e].first / shot.count);
      edge.b = static_cast<int>(pairs[e].first % shot.count);
      edge.weight =
          static_cast<float>(options.smoothness * (pairs[e].second / mean_length) * std::exp(-beta * d2[e]));
      shot.edges.push_back(edge);
    }
    if (progress)
      progress("superpixels " + std::to_string(v + 1) + "/" + std::to_string(views.size()) + " " + view.name + ": " +
               std::to_string(shot.count) + " superpixels, " + std::to_string(shot.edges.size()) + " edges (" +
               std::to_string(SecondsSince(shot_start)).substr(0, 4) + " s)");
    out.shots_.push_back(std::move(shot));
  }
  out.prepare_seconds_ = SecondsSince(start);
  return out;
}

StatusOr<CoSegmentResult> CoSegmentation::Segment(const std::vector<Stroke>& strokes,
                                                  const std::function<void(const std::string&)>& progress) const {
  const auto start = Clock::now();
  CoSegmentResult result;
  // Hard labels of the stroked superpixels: 0 none, 1 object, 2 background
  // (the label with more stroked pixels in the superpixel).
  std::vector<std::vector<uint8_t>> hard(shots_.size());
  std::vector<cv::Vec3f> object_colours, background_colours;
  result.shots.resize(shots_.size());
  for (size_t v = 0; v < shots_.size(); ++v) {
    const Shot& shot = shots_[v];
    CoSegmentShotStats& stats = result.shots[v];
    stats.name = shot.name;
    stats.superpixels = shot.count;
    hard[v].assign(shot.count, 0);
    const bool any = std::any_of(strokes.begin(), strokes.end(), [&](const Stroke& s) { return s.image == shot.name; });
    if (!any) continue;
    const cv::Mat painted = RasterizeStrokes(strokes, shot.name, shot.size);
    std::vector<int> object_count(shot.count, 0), background_count(shot.count, 0);
    for (int r = 0; r < shot.size.height; ++r) {
      const uint8_t* p = painted.ptr<uint8_t>(r);
      const int* label = shot.labels.ptr<int>(r);
      for (int c = 0; c < shot.size.width; ++c) {
        if (p[c] == kStrokeObject) ++object_count[label[c]];
        if (p[c] == kStrokeBackground) ++background_count[label[c]];
      }
    }
    for (int s = 0; s < shot.count; ++s) {
      if (object_count[s] == 0 && background_count[s] == 0) continue;
      hard[v][s] = object_count[s] > background_count[s] ? 1 : 2;
      const cv::Vec3f colour(shot.mean_lab.ptr<float>(s));
      if (hard[v][s] == 1) {
        object_colours.push_back(colour);
        ++stats.stroked_object;
      } else {
        background_colours.push_back(colour);
        ++stats.stroked_background;
      }
    }
  }
  // A class the strokes barely touch is complemented by the automatic guess.
  auto complement = [&](std::vector<cv::Vec3f>* colours, bool object) {
    if (static_cast<int>(colours->size()) >= options_.min_stroked_superpixels) return false;
    for (size_t v = 0; v < shots_.size(); ++v)
      for (int s = 0; s < shots_[v].count; ++s) {
        if (shots_[v].area[s] == 0 || hard[v][s] != 0) continue;
        const float prior = shots_[v].prior[s];
        if (object ? prior >= 0.99f : prior <= 0.01f) colours->push_back(cv::Vec3f(shots_[v].mean_lab.ptr<float>(s)));
      }
    return true;
  };
  result.object_from_prior = complement(&object_colours, true);
  result.background_from_prior = complement(&background_colours, false);
  result.object_superpixels = static_cast<int>(object_colours.size());
  result.background_superpixels = static_cast<int>(background_colours.size());
  if (object_colours.empty() || background_colours.empty())
    return Status(StatusCode::kFailedPrecondition,
                  std::string("the co-segmentation has no ") + (object_colours.empty() ? "object" : "background") +
                      " colours: neither the strokes nor the automatic guess mark any; add a stroke of that label");
  StatusOr<cv::Ptr<cv::ml::EM>> object_model = FitColourModel(object_colours, options_, options_.seed, "object");
  if (!object_model.ok()) return object_model.status();
  StatusOr<cv::Ptr<cv::ml::EM>> background_model =
      FitColourModel(background_colours, options_, options_.seed + 1, "background");
  if (!background_model.ok()) return background_model.status();
  result.model_seconds = SecondsSince(start);
  if (progress)
    progress("colour model: " + std::to_string(result.object_superpixels) + " object and " +
             std::to_string(result.background_superpixels) + " background superpixels" +
             (result.object_from_prior || result.background_from_prior ? " (complemented by the automatic guess)" : "") +
             " (" + std::to_string(result.model_seconds).substr(0, 4) + " s)");

  const auto cut_start = Clock::now();
  const double max_cost = -std::log(options_.min_posterior);
  for (size_t v = 0; v < shots_.size(); ++v) {
    const auto shot_start = Clock::now();
    const Shot& shot = shots_[v];
    // A hard constraint costs more than every other term of the shot together.
    double total = 0.0;
    for (const Shot::Edge& edge : shot.edges) total += edge.weight;
    const int64_t hard_cost =
        static_cast<int64_t>(kCostScale * (total + shot.count * (max_cost + options_.prior_weight))) + 1;
    Graph graph(shot.count + 2);
    const auto source = static_cast<Graph::vertex_descriptor>(shot.count);
    const auto sink = static_cast<Graph::vertex_descriptor>(shot.count + 1);
    cv::Mat sample(1, 3, CV_64F);
    for (int s = 0; s < shot.count; ++s) {
      double object_cost = 0.0, background_cost = 0.0;
      if (hard[v][s] == 1) {
        AddArcPair(&graph, source, s, hard_cost, 0);
        continue;
      }
      if (hard[v][s] == 2) {
        AddArcPair(&graph, s, sink, hard_cost, 0);
        continue;
      }
      if (shot.area[s] == 0) continue;
      for (int c = 0; c < 3; ++c) sample.at<double>(0, c) = shot.mean_lab.at<float>(s, c);
      const double log_object = (*object_model)->predict2(sample, cv::noArray())[0];
      const double log_background = (*background_model)->predict2(sample, cv::noArray())[0];
      // Posterior of object with equal class priors, from the log-likelihoods.
      const double p_object = 1.0 / (1.0 + std::exp(std::clamp(log_background - log_object, -50.0, 50.0)));
      object_cost = -std::log(std::max(p_object, options_.min_posterior));
      background_cost = -std::log(std::max(1.0 - p_object, options_.min_posterior));
      object_cost += options_.prior_weight * (1.0 - shot.prior[s]);
      background_cost += options_.prior_weight * shot.prior[s];
      const double common = std::min(object_cost, background_cost);
      // Cutting source->s labels s background, s->sink labels it object.
      const int64_t to_background = std::llround(kCostScale * (background_cost - common));
      const int64_t to_object = std::llround(kCostScale * (object_cost - common));
      if (to_background > 0) AddArcPair(&graph, source, s, to_background, 0);
      if (to_object > 0) AddArcPair(&graph, s, sink, to_object, 0);
    }
    for (const Shot::Edge& edge : shot.edges) {
      const int64_t w = std::llround(kCostScale * edge.weight);
      if (w > 0) AddArcPair(&graph, edge.a, edge.b, w, w);
    }
    boost::boykov_kolmogorov_max_flow(graph, source, sink);
    // The source's side of the cut (BK's source tree, coloured black) is the object.
    auto colour = boost::get(boost::vertex_color, graph);
    std::vector<uint8_t> object(shot.count, 0);
    for (int s = 0; s < shot.count; ++s)
      object[s] = colour[s] == boost::color_traits<boost::default_color_type>::black() ? 255 : 0;
    cv::Mat mask(shot.size, CV_8UC1);
    for (int r = 0; r < shot.size.height; ++r) {
      const int* label = shot.labels.ptr<int>(r);
      uint8_t* m = mask.ptr<uint8_t>(r);
      for (int c = 0; c < shot.size.width; ++c) m[c] = object[label[c]];
    }
    if (options_.keep_largest_component) mask = KeepLargestComponent(mask, options_.max_hole_fraction);
    CoSegmentShotStats& stats = result.shots[v];
    stats.object_fraction = ObjectFraction(mask);
    stats.cut_seconds = SecondsSince(shot_start);
    result.masks.push_back(std::move(mask));
    if (progress)
      progress("cut " + std::to_string(v + 1) + "/" + std::to_string(shots_.size()) + " " + shot.name + ": " +
               std::to_string(static_cast<int>(std::lround(100.0 * stats.object_fraction))) + " % object" +
               (stats.stroked_object + stats.stroked_background > 0
                    ? ", " + std::to_string(stats.stroked_object + stats.stroked_background) + " stroked superpixels"
                    : std::string()));
  }
  result.cut_seconds = SecondsSince(cut_start);
  return result;
}

StatusOr<CoSegmentResult> CoSegment(const std::vector<SegmentView>& views, const std::vector<cv::Mat>& priors,
                                    const std::vector<Stroke>& strokes, const CoSegmentOptions& options,
                                    const std::function<void(const std::string&)>& progress) {
  StatusOr<CoSegmentation> prepared = CoSegmentation::Prepare(views, priors, options, progress);
  if (!prepared.ok()) return prepared.status();
  return prepared->Segment(strokes, progress);
}

}  // namespace viewsphere
