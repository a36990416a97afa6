#include "ui/cli/bench/gui_bench.h"

#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <mutex>
#include <optional>
#include <random>
#include <thread>
#include <unistd.h>

#include <open3d/geometry/PointCloud.h>
#include <opencv2/imgproc.hpp>

#include "capture/stats.h"
#include "fixtures/renderer.h"
#include "fixtures/synthetic_world.h"
#include "fixtures/synthetic_session.h"
#include "fixtures/synthetic_source.h"
#include "recon/cloud/ply.h"
#include "ui/gui/capture_screen.h"
#include "ui/gui/model_screen.h"
#include "ui/gui/figures.h"
#include "ui/gui/gui_context.h"
#include "ui/gui/live_app.h"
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

// Key to shot saved over a live camera: the real path of `capture --gui`. The
// key goes into the screen's input on the screen thread, the screen's Shoot
// reaches the loop through its mailbox, the recorder takes the next frame
// through the quality gate and the store saves it (file and journal, durably);
// timed from the start of the frame whose input carried the key to the saved
// hook. One shot at a time, `shot_spacing_s` apart, so the SfM of the previous
// shot runs beside the next one as it does for a person.
StatusOr<GuiBenchRow> MeasureKeyToShotSaved(const GuiBenchOptions& options) {
  std::string scratch = "/tmp/bench_gui_shots_XXXXXX";
  if (::mkdtemp(scratch.data()) == nullptr)
    return Status(StatusCode::kIoError, "bench gui: cannot create a folder under /tmp");
  SourceRegistry registry;
  registry.Register(MakeSyntheticBackend());
  LiveCaptureOptions capture;
  capture.record.camera_uri = options.latency_camera;
  capture.record.session_dir = scratch + "/session";
  capture.session.loop.final_colmap_adjust = false;
  LiveScreensOptions screens;
  screens.width = options.width;
  screens.height = options.height;

  std::mutex mutex;  // the screen thread types, the loop's thread saves
  std::vector<double> ms;
  int typed = 0;
  bool awaiting_save = false;
  Clock::time_point keyed_at{};
  std::optional<Clock::time_point> first_preview_at;
  const auto started = Clock::now();
  // Generous: a 2-core machine with the SfM beside it still ends.
  const auto deadline = started + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(
                                      30.0 + options.latency_shots * (options.shot_spacing_s + 3.0)));
  screens.before_frame = [&](const CaptureScreenData& data, GuiInput* input) {
    std::lock_guard<std::mutex> lock(mutex);
    const auto now = Clock::now();
    // The first key a spacing after the camera's first frame (the session and the camera are up by then).
    if (data.preview.empty() || awaiting_save || typed >= options.latency_shots) return;
    if (!first_preview_at) first_preview_at = now;
    const auto spacing = std::chrono::duration<double>(options.shot_spacing_s);
    if (now - (typed > 0 ? keyed_at : *first_preview_at) < spacing) return;
    input->keys += ' ';
    keyed_at = now;
    awaiting_save = true;
    ++typed;
  };
  screens.on_saved = [&](const ShotRecord&) {
    const auto now = Clock::now();
    std::lock_guard<std::mutex> lock(mutex);
    if (!awaiting_save) return;
    ms.push_back(1000.0 * std::chrono::duration<double>(now - keyed_at).count());
    awaiting_save = false;
  };
  auto done = [&] {
    std::lock_guard<std::mutex> lock(mutex);
    return static_cast<int>(ms.size()) >= options.latency_shots || Clock::now() > deadline;
  };
  StatusOr<std::unique_ptr<GlContext>> headless = CreateHeadlessGlContext();
  VS_RETURN_IF_ERROR(headless.status());
  StatusOr<LiveScreensResult> result =
      RunLiveScreens(capture, registry, screens, nullptr, std::move(*headless), done);
  std::error_code ec;
  std::filesystem::remove_all(scratch, ec);
  VS_RETURN_IF_ERROR(result.status());
  std::lock_guard<std::mutex> lock(mutex);
  // Shots of one static spot make no model, so the session's end says so; only a capture that saved nothing fails.
  if (ms.empty() && !result->capture.summary.status.ok()) return result->capture.summary.status;
  GuiBenchRow row = Summarize("key to shot saved, live " + options.latency_camera, ms, 0.0);
  if (static_cast<int>(ms.size()) < options.latency_shots)
    row.what += " (" + std::to_string(ms.size()) + " of " + std::to_string(options.latency_shots) + " saved)";
  if (row.what.size() > 78) row.what = row.what.substr(0, 75) + "...";  // the table's first column
  return row;
}

}  // namespace

Status GuiBenchOptions::Check() const {
  if (width < 640 || height < 480) return Status(StatusCode::kInvalidArgument, "bench gui: at least 640x480");
  if (!(seconds > 0.0)) return Status(StatusCode::kInvalidArgument, "bench gui: --seconds must be > 0");
  if (cloud_frames < 1) return Status(StatusCode::kInvalidArgument, "bench gui: --cloud-frames must be >= 1");
  for (int n : cloud_points)
    if (n < 1) return Status(StatusCode::kInvalidArgument, "bench gui: --points must be >= 1");
  if (latency_shots < 0) return Status(StatusCode::kInvalidArgument, "bench gui: --shots must be >= 0");
  if (!(shot_spacing_s >= 0.0)) return Status(StatusCode::kInvalidArgument, "bench gui: --shot-spacing must be >= 0");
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
  // The small 3D view: as many points as it is given at most (ModelViewOf's cap) and a ring of 20 cameras.
  {
    auto model = std::make_shared<CaptureModelView>();
    std::mt19937 rng(3);
    std::normal_distribution<double> gauss(0.0, 0.4);
    for (int i = 0; i < 20000; ++i) {
      model->points.emplace_back(gauss(rng), gauss(rng), std::abs(gauss(rng)));
      model->colors.emplace_back(0.6f, 0.5f, 0.4f);
    }
    for (int i = 0; i < 20; ++i) {
      const double a = i * 2.0 * 3.14159265358979 / 20;
      FigureCamera camera;
      camera.cam_from_world =
          LookAt(Eigen::Vector3d(4 * std::cos(a), 4 * std::sin(a), 1), Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ());
      model->cameras.push_back(camera);
    }
    data.model = model;
    data.model_revision = 1;
  }
  CaptureScreen screen((*gui)->layer.get(), (*gui)->renderer.get());

  auto measure_screen = [&](const std::string& what) -> StatusOr<GuiBenchRow> {
    std::vector<double> ms;
    const auto start = Clock::now();
    auto next_preview = start, next_pose = start;
    size_t index = 0, poses = 0;
    while (std::chrono::duration<double>(Clock::now() - start).count() < options.seconds) {
      // The camera delivers at 30 fps: the preview changes every 33 ms.
      if (Clock::now() >= next_preview) {
        data.preview = previews[index++ % previews.size()];
        next_preview += std::chrono::milliseconds(33);
      }
      // The live pose is localized at 5 Hz: the model view is redrawn that often.
      if (Clock::now() >= next_pose) {
        const double a = 0.02 * static_cast<double>(poses++ % 50);
        data.live->cam_from_world = LookAt(Eigen::Vector3d(4 * std::cos(a), 4 * std::sin(a), 1),
                                           Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ());
        next_pose += std::chrono::milliseconds(200);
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

  // The model screen over a session whose dense cloud has N points: frames
  // while the person orbits (left drag every frame: the level of detail
  // draws ModelScreenOptions::moving_points), then still (every point).
  for (int n : options.cloud_points) {
    const std::string session = (std::filesystem::temp_directory_path() /
                                 ("vs_bench_model_" + std::to_string(::getpid()) + "_" + std::to_string(n)))
                                    .string();
    std::error_code ec;
    std::filesystem::remove_all(session, ec);
    StatusOr<SyntheticSession> made = MakeDefaultSyntheticSession(session, SmallSessionOptions(320, 240, 300.0, 8, 0, 500));
    VS_RETURN_IF_ERROR(made.status());
    {
      open3d::geometry::PointCloud cloud;
      std::mt19937 rng(7);
      std::normal_distribution<double> gauss(0.0, 0.05 * made->truth.model_from_world.scale);
      const Eigen::Vector3d center = made->truth.model_from_world.Apply(made->world->ObjectBounds().center());
      cloud.points_.reserve(n);
      cloud.colors_.reserve(n);
      for (int i = 0; i < n; ++i) {
        cloud.points_.push_back(center + Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng)));
        cloud.colors_.emplace_back(0.5, 0.4, 0.3);
      }
      VS_RETURN_IF_ERROR(WriteCloudPly(session + "/dense/fused.ply", cloud));
    }
    ModelScreenOptions screen_options;
    screen_options.moving_points = options.moving_points;
    StatusOr<std::unique_ptr<ModelScreen>> screen =
        ModelScreen::Open(session, screen_options, (*gui)->layer.get(), (*gui)->renderer.get());
    VS_RETURN_IF_ERROR(screen.status());
    const std::string what = "model screen, " + std::to_string(n) + " points, ";
    for (const bool orbiting : {true, false}) {
      std::vector<double> ms;
      GuiInput input;
      input.mouse_x = 300.0f;
      input.mouse_y = 300.0f;
      size_t drawn = 0;
      // Orbiting: the button is already down when the timing starts; still:
      // the frames after the view stopped (the first rebuilds the full scene).
      if (orbiting) {
        input.mouse_down[0] = true;
        VS_RETURN_IF_ERROR((*screen)->Draw(input, options.width, options.height).status());
      } else {
        input.mouse_down[0] = false;
        const int settle = static_cast<int>(std::ceil(screen_options.still_after_s / input.dt_s)) + 1;
        for (int frame = 0; frame < settle; ++frame)
          VS_RETURN_IF_ERROR((*screen)->Draw(input, options.width, options.height).status());
      }
      const auto start = Clock::now();
      for (int frame = 0; frame < options.cloud_frames; ++frame) {
        if (orbiting) {
          input.mouse_x = 306.0f + 6.0f * frame;
        } else {
          input.mouse_down[0] = false;
        }
        const auto t0 = Clock::now();
        StatusOr<ModelScreen::Frame> drawn_frame = (*screen)->Draw(input, options.width, options.height);
        VS_RETURN_IF_ERROR(drawn_frame.status());
        if (window) VS_RETURN_IF_ERROR(window->Present(drawn_frame->image));
        ms.push_back(1000.0 * std::chrono::duration<double>(Clock::now() - t0).count());
        drawn = (*screen)->points_drawn();
      }
      rows.push_back(Summarize(what + (orbiting ? "orbiting" : "still") + " (" + std::to_string(drawn) +
                                   " drawn), " + where,
                               ms, std::chrono::duration<double>(Clock::now() - start).count()));
    }
    screen->reset();
    std::filesystem::remove_all(session, ec);
  }

  if (options.latency_shots > 0) {
    gui->reset();  // the live screens make their own context (and the camera its own)
    StatusOr<GuiBenchRow> latency = MeasureKeyToShotSaved(options);
    VS_RETURN_IF_ERROR(latency.status());
    rows.push_back(*latency);
  }
  return rows;
}

}  // namespace viewsphere
