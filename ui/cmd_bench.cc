// `viewsphere bench <what>`: built-in benchmarks that need no camera or data.
#include <cstdio>
#include <iostream>

#include "ui/bench_guidance.h"
#include "ui/commands.h"

namespace viewsphere {
namespace {

struct BenchGuidanceArgs {
  GuidanceBenchOptions options;
  bool json = false;
  std::string object = "weak-top";
  bool quiet = false;
};

int RunBenchGuidance(BenchGuidanceArgs args) {
  if (args.object == "weak-top") {
    args.options.object = SyntheticSceneOptions::Object::kWeakTop;
  } else if (args.object == "textured") {
    args.options.object = SyntheticSceneOptions::Object::kTextured;
  } else {
    return ReportError(Status(StatusCode::kInvalidArgument,
                              "bench guidance: unknown --object '" + args.object + "'; use weak-top or textured"));
  }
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
}

}  // namespace viewsphere
