// `viewsphere bench <what>`: built-in benchmarks that need no camera or data.
#include <cstdio>
#include <algorithm>
#include <filesystem>
#include <iostream>
#include <optional>
#include <unistd.h>

#include "capture/stats.h"
#include "ui/cli/bench/guidance_bench.h"
#include "ui/cli/bench/gui_bench.h"
#include "ui/cli/commands.h"
#include "ui/session/operator_run.h"

namespace viewsphere {
namespace {

struct BenchGuidanceArgs {
  GuidanceBenchOptions options;
  bool json = false;
  std::string object = "weak-top";
  bool quiet = false;
};

int RunBenchGuidance(BenchGuidanceArgs args) {
  std::optional<SyntheticSceneOptions::Object> object = ParseSyntheticObject(args.object);
  if (!object) {
    return ReportError(Status(StatusCode::kInvalidArgument,
                              "bench guidance: unknown --object '" + args.object + "'; use weak-top, textured or plain"));
  }
  args.options.object = *object;
  auto progress = [&args](const std::string& line) {
    if (!args.quiet) std::fprintf(stderr, "%s\n", line.c_str());
  };
  StatusOr<GuidanceBenchResult> result = RunGuidanceBench(args.options, progress);
  if (!result.ok()) return ReportError(result.status());
  if (args.json) {
    std::cout << GuidanceBenchJson(*result).dump() << std::endl;
  } else {
    std::cout << GuidanceBenchText(*result);
  }
  return 0;
}

struct BenchOperatorArgs {
  OperatorRunOptions run;
  int runs = 3;
  std::string object = "textured";
  bool ring = true;  // also run the ring baseline
};

// The simulated operator on the real SfM engine, guided and on the ring
// baseline, for `runs` seeds: shots to completeness, share registered,
// failures by triage class, per-shot latency.
int RunBenchOperator(BenchOperatorArgs args) {
  std::optional<SyntheticSceneOptions::Object> object = ParseSyntheticObject(args.object);
  if (!object) {
    return ReportError(Status(StatusCode::kInvalidArgument,
                              "bench operator: unknown --object '" + args.object + "'; use textured, weak-top or plain"));
  }
  args.run.scene.object = *object;
  std::string scratch = "/tmp/bench_operator_XXXXXX";
  if (::mkdtemp(scratch.data()) == nullptr)
    return ReportError(Status(StatusCode::kIoError, "bench operator: cannot create a folder under /tmp"));
  SessionLoopOptions session;
  session.quiet = true;
  session.loop.final_colmap_adjust = false;
  std::printf("bench operator: %s object, %d runs, %dx%d, budget %d shots, real SfM (in-process engine)\n",
              args.object.c_str(), args.runs, args.run.width, args.run.height, args.run.max_shots);
  for (bool guided : {true, false}) {
    if (!guided && !args.ring) continue;
    int completed = 0, shots_to_complete = 0, shots = 0, registered = 0;
    std::map<std::string, int> failed, rejected;
    std::vector<double> latencies, live_ms;
    int tp = 0, fp = 0, fn = 0, tn = 0, moves = 0;
    for (int r = 0; r < args.runs; ++r) {
      OperatorRunOptions run = args.run;
      run.guided = guided;
      run.scene.seed = args.run.scene.seed + static_cast<uint64_t>(r);
      run.person.seed = args.run.person.seed + static_cast<uint64_t>(r);
      const std::string dir = scratch + "/" + (guided ? "guided" : "ring") + std::to_string(r);
      StatusOr<OperatorRunResult> result = RunSimulatedOperator(dir, run, session, false);
      if (!result.ok()) return ReportError(result.status());
      std::printf("  %s run %d: %d shots, %d registered, %s\n", guided ? "guided" : "ring", r + 1, result->shots,
                  result->registered,
                  result->complete ? ("complete at shot " + std::to_string(result->shots_to_complete)).c_str()
                                   : "not complete");
      std::fflush(stdout);
      completed += result->complete ? 1 : 0;
      shots_to_complete += result->complete ? result->shots_to_complete : 0;
      shots += result->shots;
      registered += result->registered;
      for (const auto& [k, n] : result->failed) failed[k] += n;
      for (const auto& [k, n] : result->rejected) rejected[k] += n;
      latencies.insert(latencies.end(), result->latencies_ms.begin(), result->latencies_ms.end());
      live_ms.insert(live_ms.end(), result->live_pose_ms.begin(), result->live_pose_ms.end());
      tp += result->predicted_and_registered;
      fp += result->predicted_not_registered;
      fn += result->unpredicted_registered;
      tn += result->unpredicted_not_registered;
      moves += result->live_pose_moves;
      std::error_code ec;
      std::filesystem::remove_all(dir, ec);
    }
    std::printf("%s: complete %d/%d, mean shots to complete %.1f, registered %.1f%% of %d shots, latency median %.0f ms\n",
                guided ? "guided" : "ring 10°", completed, args.runs,
                completed > 0 ? static_cast<double>(shots_to_complete) / completed : 0.0,
                shots > 0 ? 100.0 * registered / shots : 0.0, shots, latencies.empty() ? 0.0 : Median(latencies));
    std::printf("  failed by triage:");
    for (const auto& [k, n] : failed) std::printf(" %s %d", k.c_str(), n);
    std::printf("%s\n  rejected:", failed.empty() ? " none" : "");
    for (const auto& [k, n] : rejected) std::printf(" %s %d", k.c_str(), n);
    std::printf("%s\n", rejected.empty() ? " none" : "");
    // 0 for no samples, as printed before (Median gives NaN).
    const double live_median = live_ms.empty() ? 0.0 : Median(live_ms);
    if (tp + fp + fn + tn > 0)
      std::printf("  live pose: median %.0f ms per preview (%.1f Hz); prediction vs SfM: TP %d FP %d FN %d TN %d, "
                  "precision %.3f, recall %.3f; %d moves back on a \"would not register\"\n",
                  live_median, 1000.0 / std::max(1.0, live_median), tp, fp, fn, tn,
                  tp + fp > 0 ? static_cast<double>(tp) / (tp + fp) : 0.0,
                  tp + fn > 0 ? static_cast<double>(tp) / (tp + fn) : 0.0, moves);
  }
  std::error_code ec;
  std::filesystem::remove_all(scratch, ec);
  return 0;
}

}  // namespace

void AddBenchCommand(CLI::App* app, CommandContext* context) {
  CLI::App* bench = app->add_subcommand("bench", "Built-in benchmarks (no camera or data needed)");
  bench->require_subcommand(1);

  auto args = std::make_shared<BenchGuidanceArgs>();
  CLI::App* guidance = bench->add_subcommand(
      "guidance",
      "Guided capture vs a 10-degree ring and a random walk on the synthetic world, with a simulated person and a "
      "geometric registration model instead of SfM");
  guidance->add_flag("--json", args->json, "Print exactly one JSON object on stdout");
  guidance->add_option("--runs", args->options.runs, "Seeded runs averaged per strategy")->capture_default_str();
  guidance->add_option("--seed", args->options.seed, "Seed of the first run (run r uses seed + r)")->capture_default_str();
  guidance->add_option("--max-shots", args->options.max_shots, "Shot budget per run and strategy")->capture_default_str();
  guidance->add_option("--object", args->object, "Synthetic object: weak-top (weakly textured top) or textured")
      ->capture_default_str();
  guidance->add_flag("--quiet", args->quiet, "No progress lines on stderr");
  guidance->add_flag("--trace", args->options.trace, "Print every guided shot on stderr (hint, slip, outcome)");
  guidance->callback([args, context] { context->exit_code = RunBenchGuidance(*args); });

  auto op = std::make_shared<BenchOperatorArgs>();
  CLI::App* oper = bench->add_subcommand(
      "operator",
      "The simulated person on the real SfM engine: guided vs the 10-degree ring baseline (shots to completeness, "
      "% registered, failures by triage class)");
  oper->add_option("--runs", op->runs, "seeded runs per strategy")->capture_default_str();
  oper->add_option("--seed", op->run.scene.seed, "world seed of the first run")->capture_default_str();
  oper->add_option("--max-shots", op->run.max_shots, "shot budget per run")->capture_default_str();
  oper->add_option("--object", op->object, "textured, weak-top or plain")->capture_default_str();
  oper->add_flag("--no-ring{false}", op->ring, "guided runs only");
  oper->add_option("--live-pose-retries", op->run.live_pose_retries,
                   "moves back on a \"would not register\" before shooting anyway (0 = no live pose use)")
      ->capture_default_str();
  oper->callback([op, context] { context->exit_code = RunBenchOperator(*op); });

  auto gui = std::make_shared<GuiBenchOptions>();
  CLI::App* gui_cmd = bench->add_subcommand(
      "gui",
      "Frame times of the capture screen (camera-rate preview) idle and beside the demo's SfM, and of the model\n"
      "view drawing N points while it orbits; headless unless --window; then the time from the Shoot key typed\n"
      "into the live capture screen to the shot saved (a synthetic camera, headless)");
  gui_cmd->add_option("--seconds", gui->seconds, "seconds per capture-screen measurement")->capture_default_str();
  gui_cmd->add_flag("--window", gui->window, "draw in a GLFW window (needs a display: xvfb-run -a)");
  gui_cmd->add_flag("--no-sfm{false}", gui->with_sfm, "skip the measurement beside the demo's SfM");
  gui_cmd->add_option("--points", gui->cloud_points, "model view sizes (points)")->delimiter(',')->capture_default_str();
  gui_cmd->add_option("--cloud-frames", gui->cloud_frames, "frames per model screen size, orbiting and still")
      ->capture_default_str();
  gui_cmd->add_option("--moving-points", gui->moving_points,
                      "points the model screen draws while the view moves (level of detail)")
      ->capture_default_str();
  gui_cmd->add_option("--shots", gui->latency_shots,
                      "key to shot saved: shots typed into the live screen over a synthetic camera (0 = skip)")
      ->capture_default_str();
  gui_cmd->add_option("--shot-spacing", gui->shot_spacing_s, "seconds between those shots")->capture_default_str();
  gui_cmd->add_option("--latency-camera", gui->latency_camera, "the camera those shots are taken with")
      ->capture_default_str();
  gui_cmd->callback([gui, context] {
    StatusOr<std::vector<GuiBenchRow>> rows = RunGuiBench(*gui);
    if (!rows.ok()) {
      context->exit_code = ReportError(rows.status());
      return;
    }
    std::printf("%-78s %7s %7s %9s %8s %8s\n", "what", "frames", "fps", "median ms", "p95 ms", "max ms");
    for (const GuiBenchRow& row : *rows)
      std::printf("%-78s %7d %7.1f %9.1f %8.1f %8.1f\n", row.what.c_str(), row.frames, row.fps, row.median_ms,
                  row.p95_ms, row.max_ms);
    context->exit_code = 0;
  });
}

}  // namespace viewsphere
