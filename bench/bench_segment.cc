// Mask IoU of `segment` against reference masks (issue 14, benchmark 1): the
// automatic guess, then the co-segmentation after strokes on 1, 2 and 4
// shots (strokes made from the reference masks, seeded), on the synthetic
// plain object (the renderer's masks are the truth) and, when its session
// exists, on Middlebury's dinoSparseRing (reference: the dino cut from its
// black backdrop by Otsu's threshold, or --dino-reference DIR of masks).
//   build/bench/bench_segment [--views 24] [--width 640] [--height 480] [--dino-session DIR]
//                             [--superpixel-size 16] [--smoothness 1.5] [--prior-weight 1]
#include <chrono>
#include <cstdlib>
#include <map>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "bench/bench_stats.h"
#include "capture/session_store.h"
#include "fixtures/renderer.h"
#include "fixtures/simulated_operator.h"
#include "recon/segment/auto_segment.h"
#include "recon/segment/co_segment.h"
#include "recon/segment/mask_iou.h"
#include "recon/segment/session.h"
#include "recon/segment/test_util.h"

namespace viewsphere {
namespace {
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
double SecondsSince(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

// Mean and minimum IoU over the shots not in `skip`.
struct IouFigures {
  double mean = 0.0, min = 1.0;
  int shots = 0;
};
IouFigures Iou(const std::vector<cv::Mat>& masks, const std::vector<cv::Mat>& reference, const std::vector<int>& skip) {
  IouFigures out;
  double sum = 0.0;
  for (size_t v = 0; v < masks.size(); ++v) {
    if (std::find(skip.begin(), skip.end(), static_cast<int>(v)) != skip.end()) continue;
    const double iou = MaskIou(masks[v], reference[v]);
    sum += iou;
    out.min = std::min(out.min, iou);
    ++out.shots;
  }
  out.mean = out.shots > 0 ? sum / out.shots : 0.0;
  return out;
}

void PrintRow(const std::string& data, const std::string& method, const IouFigures& all, const IouFigures& others,
              double seconds) {
  std::printf("| %s | %s | %.3f | %.3f | %.3f | %.3f | %.2f |\n", data.c_str(), method.c_str(), all.mean, all.min,
              others.mean, others.min, seconds);
}

// Every figure of one data set: the guess, then strokes on 1, 2 and 4 shots
// spread over the shots.
int Run(const std::string& data, const SegmentInput& input, const std::vector<cv::Mat>& reference,
        const CoSegmentOptions& options) {
  const auto auto_start = Clock::now();
  StatusOr<AutoSegmentResult> guess =
      AutoSegmentShots(input.views, input.volume, input.support_plane, AutoSegmentOptions());
  if (!guess.ok()) {
    std::fprintf(stderr, "bench_segment: %s\n", guess.status().ToString().c_str());
    return 1;
  }
  const std::vector<cv::Mat> automatic = guess->masks;
  const double auto_seconds = SecondsSince(auto_start);
  const IouFigures auto_all = Iou(automatic, reference, {});
  PrintRow(data, "automatic (GrabCut)", auto_all, auto_all, auto_seconds);
  StatusOr<CoSegmentation> prepared = CoSegmentation::Prepare(input.views, automatic, options);
  if (!prepared.ok()) {
    std::fprintf(stderr, "bench_segment: %s\n", prepared.status().ToString().c_str());
    return 1;
  }
  const int n = static_cast<int>(input.views.size());
  StatusOr<CoSegmentResult> none = prepared->Segment({});
  if (none.ok())
    PrintRow(data, "co-segmentation, no strokes", Iou(none->masks, reference, {}), Iou(none->masks, reference, {}),
             prepared->prepare_seconds() + none->model_seconds + none->cut_seconds);
  for (int stroked_count : {1, 2, 4}) {
    std::vector<int> stroked;
    std::vector<Stroke> strokes;
    for (int k = 0; k < stroked_count; ++k) {
      const int v = k * n / stroked_count;
      stroked.push_back(v);
      for (const Stroke& s : segment_test::StrokesFromMask(reference[v], input.views[v].name, 100 + v))
        strokes.push_back(s);
    }
    StatusOr<CoSegmentResult> result = prepared->Segment(strokes);
    if (!result.ok()) {
      std::fprintf(stderr, "bench_segment: %s\n", result.status().ToString().c_str());
      return 1;
    }
    PrintRow(data,
             "strokes on " + std::to_string(stroked_count) + " shot" + (stroked_count > 1 ? "s" : "") + " (" +
                 std::to_string(strokes.size()) + " strokes)",
             Iou(result->masks, reference, {}), Iou(result->masks, reference, stroked),
             prepared->prepare_seconds() + result->model_seconds + result->cut_seconds);
  }
  std::printf("  (%s: %d shots; automatic %.2f s/shot; superpixels %.2f s/shot; the co-segmentation's time is "
              "superpixels + model + cuts, the guess not included)\n",
              data.c_str(), n, auto_seconds / n, prepared->prepare_seconds() / n);
  return 0;
}

// The dino cut from Middlebury's black backdrop: Otsu on grey, the largest
// component, holes filled (an approximate reference; the paper's figure is visual).
cv::Mat BackdropReference(const cv::Mat& image) {
  cv::Mat grey, mask;
  cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  cv::threshold(grey, mask, 0, 255, cv::THRESH_BINARY | cv::THRESH_OTSU);
  return KeepLargestComponent(mask, 1.0);
}

// The true masks of a `viewsphere demo` session: the world its header names
// (seed, object) rendered from each shot's true pose (demo_poses.jsonl) with
// the session's intrinsics. Not the synthetic session's true volume: the
// segmentation starts from what the capture loop found (object.json).
StatusOr<std::vector<cv::Mat>> DemoReference(const std::string& session_dir, const SegmentInput& input) {
  const SessionSnapshot snapshot = VerifySession(session_dir);
  VS_RETURN_IF_ERROR(snapshot.status());
  const nlohmann::json app = snapshot.header.options.value("app", nlohmann::json::object());
  if (app.value("command", std::string()) != "demo" || !snapshot.header.intrinsics)
    return Status(StatusCode::kInvalidArgument, session_dir + " is not a `viewsphere demo` session with intrinsics");
  SyntheticSceneOptions scene;
  scene.seed = app.value("seed", scene.seed);
  scene.object = ParseSyntheticObject(app.value("object", std::string("textured"))).value_or(scene.object);
  const SyntheticWorld world(scene);
  StatusOr<std::unique_ptr<Renderer>> renderer = Renderer::Create();
  VS_RETURN_IF_ERROR(renderer.status());
  const std::map<int, Rigid3d> poses = ReadDemoPoses((fs::path(session_dir) / "demo_poses.jsonl").string());
  RenderOptions render;
  render.msaa_samples = 1;
  std::vector<cv::Mat> reference;
  for (const SegmentView& view : input.views) {
    const int shot = std::atoi(view.name.c_str());  // demo shots are 0001.jpg, ...
    const auto pose = poses.find(shot);
    if (pose == poses.end()) return Status(StatusCode::kNotFound, view.name + ": no true pose in demo_poses.jsonl");
    StatusOr<RenderResult> rendered = (*renderer)->Render(world, *snapshot.header.intrinsics, pose->second, render);
    VS_RETURN_IF_ERROR(rendered.status());
    reference.push_back(rendered->mask);
  }
  return reference;
}

int Main(int argc, char** argv) {
  CLI::App app("Mask IoU of the automatic guess and the co-segmentation after strokes on 1, 2, 4 shots");
  int views = 24, width = 640, height = 480;
  std::string work = (fs::temp_directory_path() / "vs_bench_segment").string();
  std::string dino_session, dino_reference, demo_session;
  app.add_option("--views", views, "synthetic shots (3/5 on the lower ring)")->capture_default_str();
  app.add_option("--width", width, "synthetic image width")->capture_default_str();
  app.add_option("--height", height, "synthetic image height")->capture_default_str();
  app.add_option("--work", work, "folder for the synthetic session (replaced)")->capture_default_str();
  app.add_option("--dino-session", dino_session, "a session of middlebury_dinoSparseRing (model + object.json)");
  app.add_option("--dino-reference", dino_reference,
                 "reference masks <image name>.png of the dino (default: Otsu on the black backdrop)");
  app.add_option("--demo-session", demo_session,
                 "a `viewsphere demo` session (segmented from its own object.json; truth rendered from its true poses)");
  CoSegmentOptions options;
  app.add_option("--superpixel-size", options.superpixel_size, "SLIC superpixel size")->capture_default_str();
  app.add_option("--smoothness", options.smoothness, "Potts weight")->capture_default_str();
  app.add_option("--prior-weight", options.prior_weight, "weight of the automatic guess")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  if (Status check = options.Check(); !check.ok()) {
    std::fprintf(stderr, "bench_segment: %s\n", check.ToString().c_str());
    return 2;
  }

  std::printf("load average %s\n", bench::LoadAverage().c_str());
  std::printf("| data | masks | IoU mean (all) | IoU min (all) | IoU mean (unstroked) | IoU min (unstroked) | s |\n");
  std::printf("|---|---|---|---|---|---|---|\n");
  fs::remove_all(work);
  const std::string dir = work + "/plain";
  const int ring = views * 3 / 5;
  StatusOr<segment_test::TruthMasks> truth = segment_test::MakePlainSession(
      dir, SmallSessionOptions(width, height, 900.0 * width / 1024.0, ring, views - ring, 4000));
  if (!truth.ok()) {
    std::fprintf(stderr, "bench_segment: %s\n", truth.status().ToString().c_str());
    return 1;
  }
  StatusOr<SegmentInput> input = LoadSegmentInput(dir);
  if (!input.ok()) {
    std::fprintf(stderr, "bench_segment: %s\n", input.status().ToString().c_str());
    return 1;
  }
  const std::string data =
      "synthetic plain, " + std::to_string(views) + " shots " + std::to_string(width) + "x" + std::to_string(height);
  if (Run(data, *input, truth->masks, options) != 0) return 1;
  fs::remove_all(work);

  std::error_code ec;
  if (!demo_session.empty()) {
    StatusOr<SegmentInput> demo = LoadSegmentInput(demo_session);
    StatusOr<std::vector<cv::Mat>> reference =
        demo.ok() ? DemoReference(demo_session, *demo) : StatusOr<std::vector<cv::Mat>>(demo.status());
    if (!reference.ok()) {
      std::printf("| demo session | skipped: %s | | | | | |\n", reference.status().ToString().c_str());
    } else if (Run("demo " + demo_session + " (its own object volume)", *demo, *reference, options) != 0) {
      return 1;
    }
  }
  if (dino_session.empty() || !fs::is_directory(fs::path(dino_session) / "model", ec)) {
    std::printf("| dinoSparseRing | skipped: %s | | | | | |\n",
                dino_session.empty() ? "no session given (--dino-session DIR; the lead builds it from "
                                       "/work/shared/datasets/middlebury_dinoSparseRing)"
                                     : ("no model in " + dino_session).c_str());
    return 0;
  }
  StatusOr<SegmentInput> dino = LoadSegmentInput(dino_session);
  if (!dino.ok()) {
    std::printf("| dinoSparseRing | skipped: %s | | | | | |\n", dino.status().ToString().c_str());
    return 0;
  }
  std::vector<cv::Mat> reference;
  for (const SegmentView& view : dino->views) {
    if (dino_reference.empty()) {
      reference.push_back(BackdropReference(view.image));
      continue;
    }
    const std::string path = dino_reference + "/" + view.name + ".png";
    reference.push_back(cv::imread(path, cv::IMREAD_GRAYSCALE));
    if (reference.back().size() != view.image.size()) {
      std::printf("| dinoSparseRing | skipped: %s is missing or not the shot's size | | | | | |\n", path.c_str());
      return 0;
    }
  }
  return Run(std::string("dinoSparseRing (reference: ") + (dino_reference.empty() ? "Otsu on the backdrop" : "given") +
                 ")",
             *dino, reference, options);
}

}  // namespace
}  // namespace viewsphere

int main(int argc, char** argv) { return viewsphere::Main(argc, argv); }
