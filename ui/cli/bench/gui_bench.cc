#include "ui/cli/bench/gui_bench.h"

#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <random>
#include <thread>
#include <unistd.h>

#include <opencv2/imgproc.hpp>

#include "capture/stats.h"
#include "fixtures/renderer.h"
#include "fixtures/synthetic_world.h"
#include "ui/gui/capture_screen.h"
#include "ui/gui/figures.h"
#include "ui/gui/gui_context.h"
#include "ui/gui/window.h"
#include "ui/session/operator_run.h"

namespace viewsphere {
namespace {

using Clock = std::chrono::steady_clock;

GuiBenchRow Summarize(const std::string& what, std::vector<double> ms, double seconds) {
  GuiBenchRow row;
  row.what = what;
  row.frames = static_cast<int>(ms.size());
  row.fps = seconds > 0 ? ms.size() / seconds : 0.0;
  if (!ms.empty()) {
    row.median_ms = Quantile(ms, 0.5);
    row.p95_ms = Quantile(ms, 0.95);
    row.max_ms = *std::max_element(ms.begin(), ms.end());
  }
  return row;
}

}  // namespace

Status GuiBenchOptions::Check() const {
  if (width < 640 || height < 480) return Status(StatusCode::kInvalidArgument, "bench gui: at least 640x480");
  if (!(seconds > 0.0)) return Status(StatusCode::kInvalidArgument, "bench gui: --seconds must be > 0");
  if (cloud_frames < 1) return Status(StatusCode::kInvalidArgument, "bench gui: --cloud-frames must be >= 1");
  for (int n : cloud_points)
    if (n < 1) return Status(StatusCode::kInvalidArgument, "bench gui: --points must be >= 1");
  return Status::Ok();
}

StatusOr<std::vector<GuiBenchRow>> RunGuiBench(const GuiBenchOptions& options) {
  VS_RETURN_IF_ERROR(options.Check());
  GlfwWindow* window = nullptr;
  StatusOr<std::unique_ptr<GuiContext>> gui = Status(StatusCode::kInternal, "no context");
  if (options.window) {
    StatusOr<std::unique_ptr<GlfwWindow>> opened = GlfwWindow::Open(options.width, options.height, "viewsphere bench gui");
    VS_RETURN_IF_ERROR(opened.status());
    window = opened->get();
    gui = MakeGuiContext(std::unique_ptr<GlContext>(std::move(*opened)));
  } else {
    gui = MakeGuiContext(CreateHeadlessGlContext());
  }
  VS_RETURN_IF_ERROR(gui.status());

  // A camera-rate preview: renders of the synthetic world along a short arc.
  StatusOr<std::unique_ptr<Renderer>> world_renderer = Renderer::Create();
  VS_RETURN_IF_ERROR(world_renderer.status());
  const SyntheticWorld world{SyntheticSceneOptions()};
  CameraIntrinsics intrinsics;
  intrinsics.model = "PINHOLE";
  intrinsics.width = 1280;
  intrinsics.height = 720;
  intrinsics.params = {1000.0, 1000.0, 640.0, 360.0};
  const Eigen::Vector3d center = world.ObjectBounds().center();
  std::vector<cv::Mat> previews;
  for (int i = 0; i < 30; ++i) {
    const double a = i * 0.01;
    const Eigen::Vector3d eye = center + Eigen::Vector3d(0.7 * std::cos(a), 0.7 * std::sin(a), 0.25);
    StatusOr<RenderResult> frame =
        (*world_renderer)->Render(world, intrinsics, LookAt(eye, center, Eigen::Vector3d::UnitZ()), RenderOptions());
    VS_RETURN_IF_ERROR(frame.status());
    previews.push_back(frame->image);
  }
  CaptureScreenData data;
  data.has_frame = true;
  for (int f = 0; f < Icosahedron::kNumFaces; ++f) {
    FaceCertainty c;
    c.face = f;
    c.certainty = f / 19.0;
    c.reachable = f < 15;
    data.faces.push_back(c);
  }
  LivePose live;
  live.localized = true;
  live.would_register = true;
  live.cam_from_world = LookAt(Eigen::Vector3d(4, 0, 1), Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ());
  data.live = live;
  data.hint.kind = HintKind::kHorizontal;
  data.hint.from = {0.0, 14.0, 4.1};
  data.hint.target = {30.0, 14.0, 4.1};
  FinishHint(data.frame, data.hint_options, &data.hint);
  for (int id = 1; id <= 20; ++id) {
    ShotTile tile;
    tile.id = id;
    tile.status = id % 7 == 0 ? ShotStatus::kRejected : ShotStatus::kRegistered;
    cv::resize(previews[id % previews.size()], tile.thumbnail, cv::Size(160, 90));
    data.shots.push_back(tile);
  }
  CaptureScreen screen((*gui)->layer.get(), (*gui)->renderer.get());

  auto measure_screen = [&](const std::string& what) -> StatusOr<GuiBenchRow> {
    std::vector<double> ms;
    const auto start = Clock::now();
    auto next_preview = start;
    size_t index = 0;
    while (std::chrono::duration<double>(Clock::now() - start).count() < options.seconds) {
      // The camera delivers at 30 fps: the preview changes every 33 ms.
      if (Clock::now() >= next_preview) {
        data.preview = previews[index++ % previews.size()];
        next_preview += std::chrono::milliseconds(33);
      }
      const auto t0 = Clock::now();
      GuiInput input;
      if (window) window->Poll(&input);
      StatusOr<CaptureScreen::Frame> frame = screen.Draw(data, input, options.width, options.height);
      VS_RETURN_IF_ERROR(frame.status());
      if (window) VS_RETURN_IF_ERROR(window->Present(frame->image));
      ms.push_back(1000.0 * std::chrono::duration<double>(Clock::now() - t0).count());
    }
    return Summarize(what, ms, std::chrono::duration<double>(Clock::now() - start).count());
  };

  std::vector<GuiBenchRow> rows;
  const std::string where = window ? "window" : "headless";
  StatusOr<GuiBenchRow> idle = measure_screen("capture screen " + std::to_string(options.width) + "x" +
                                              std::to_string(options.height) + ", " + where + ", idle");
  VS_RETURN_IF_ERROR(idle.status());
  rows.push_back(*idle);

  if (options.with_sfm) {
    // The demo's walk on another thread: real SfM on every shot, as the
    // capture loop's worker runs it beside the window.
    std::string scratch = "/tmp/bench_gui_XXXXXX";
    if (::mkdtemp(scratch.data()) == nullptr)
      return Status(StatusCode::kIoError, "bench gui: cannot create a folder under /tmp");
    std::atomic<bool> walking{true};
    Status walk_status = Status::Ok();
    std::thread walk([&] {
      OperatorRunOptions run;
      run.max_shots = 60;
      SessionLoopOptions session;
      session.quiet = true;
      session.loop.final_colmap_adjust = false;
      const StatusOr<OperatorRunResult> result = RunSimulatedOperator(scratch + "/session", run, session, false);
      if (!result.ok()) walk_status = result.status();
      walking = false;
    });
    std::this_thread::sleep_for(std::chrono::seconds(2));  // past the set-up, into the shots
    StatusOr<GuiBenchRow> loaded = measure_screen("capture screen " + std::to_string(options.width) + "x" +
                                                  std::to_string(options.height) + ", " + where +
                                                  ", demo SfM running beside it");
    const bool overlapped = walking;
    walk.join();
    std::error_code ec;
    std::filesystem::remove_all(scratch, ec);
    VS_RETURN_IF_ERROR(loaded.status());
    VS_RETURN_IF_ERROR(walk_status);
    if (!overlapped) loaded->what += " (the walk ended before the measurement did)";
    rows.push_back(*loaded);
  }

  // The model view: N points orbiting (each frame uploads and draws them all).
  std::mt19937 rng(7);
  std::normal_distribution<double> gauss(0.0, 0.3);
  for (int n : options.cloud_points) {
    Scene scene;
    scene.point_size_px = 1.0f;
    scene.point_positions.reserve(n);
    scene.point_colors.reserve(n);
    for (int i = 0; i < n; ++i) scene.AddPoint(Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng)),
                                               Eigen::Vector3f(0.5f, 0.4f, 0.3f));
    std::vector<double> ms;
    const auto start = Clock::now();
    for (int frame = 0; frame < options.cloud_frames; ++frame) {
      const auto t0 = Clock::now();
      StatusOr<cv::Mat> image = (*gui)->renderer->Render(
          scene, ViewCamera::Orbit(Eigen::Vector3d::Zero(), 1.0, Eigen::Matrix3d::Identity(), frame * 3.0, 20.0,
                                   options.width, options.height));
      VS_RETURN_IF_ERROR(image.status());
      if (window) VS_RETURN_IF_ERROR(window->Present(*image));
      ms.push_back(1000.0 * std::chrono::duration<double>(Clock::now() - t0).count());
    }
    rows.push_back(Summarize("model view, " + std::to_string(n) + " points orbiting, " + where, ms,
                             std::chrono::duration<double>(Clock::now() - start).count()));
  }
  return rows;
}

}  // namespace viewsphere
