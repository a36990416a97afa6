// `viewsphere demo`: the synthetic world and a simulated person following the
// hints, end to end on the real SfM and session store: the README's first
// command, needing no camera and no data.
#include <cstdio>
#include <filesystem>
#include <memory>

#include "ui/cli/commands.h"
#include "ui/session/operator_run.h"

namespace viewsphere {
namespace {
namespace fs = std::filesystem;

// ./viewsphere-demo, or the first of -2, -3, ... that does not exist yet.
std::string FreshDemoDir() {
  std::error_code ec;
  std::string dir = "viewsphere-demo";
  for (int n = 2; fs::exists(dir, ec); ++n) dir = "viewsphere-demo-" + std::to_string(n);
  return dir;
}

int Report(const StatusOr<OperatorRunResult>& result, const std::string& dir, bool json) {
  if (!result.ok()) return ReportError(result.status());
  if (!json)
    std::printf("demo: %d shots, %d registered, %s; session in %s (next: viewsphere dense %s)\n", result->shots,
                result->registered, result->complete ? "complete" : "not complete", dir.c_str(), dir.c_str());
  return result->complete ? 0 : 1;
}

}  // namespace

void AddDemoCommand(CLI::App* app, CommandContext* context) {
  auto options = std::make_shared<OperatorRunOptions>();
  auto session = std::make_shared<SessionLoopOptions>();
  auto dir = std::make_shared<std::string>();
  auto object = std::make_shared<std::string>("textured");
  auto ring = std::make_shared<bool>(false);
  CLI::App* cmd = app->add_subcommand(
      "demo",
      "The whole guided capture without a camera: a synthetic object on a table is rendered where a simulated\n"
      "person stands; the person follows each hint (with realistic aim errors and the odd slip), every shot is\n"
      "saved to the session and goes through the real SfM, examinations and triage. Prints the hint per shot and\n"
      "the final coverage; the model goes to DIR/model. Exit 0 when the object is completely covered.");
  cmd->add_option("--session", *dir, "session folder (default: ./viewsphere-demo, or -2, -3 ... if taken)");
  cmd->add_option("--object", *object, "synthetic object: textured or weak-top")->capture_default_str();
  cmd->add_option("--seed", options->scene.seed, "world seed")->capture_default_str();
  cmd->add_option("--person-seed", options->person.seed, "seed of the person's aim errors and slips")->capture_default_str();
  cmd->add_option("--max-shots", options->max_shots, "shot budget")->capture_default_str();
  cmd->add_option("--width", options->width, "image width")->capture_default_str();
  cmd->add_option("--height", options->height, "image height")->capture_default_str();
  cmd->add_option("--focal", options->focal_px, "focal length, pixels")->capture_default_str();
  cmd->add_flag("--ring", *ring, "baseline: walk a 10° ring at one elevation and ignore the hints");
  cmd->add_flag("--json", session->json, "one JSON object per shot and a summary line on stdout");
  cmd->add_flag("--no-colmap{false}", session->loop.final_colmap_adjust, "skip COLMAP's bundle_adjuster at the end");
  cmd->callback([context, options, session, dir, object, ring] {
    if (*object != "textured" && *object != "weak-top") {
      context->exit_code = ReportError(Status(StatusCode::kInvalidArgument, "--object must be textured or weak-top"));
      return;
    }
    options->scene.object =
        *object == "weak-top" ? SyntheticSceneOptions::Object::kWeakTop : SyntheticSceneOptions::Object::kTextured;
    options->guided = !*ring;
    const std::string session_dir = dir->empty() ? FreshDemoDir() : *dir;
    if (SessionStore::Exists(session_dir)) {
      context->exit_code = ReportError(Status(StatusCode::kFailedPrecondition,
                                              session_dir + " already holds a session; continue it with `viewsphere "
                                                            "resume " + session_dir + "` or choose a new folder"));
      return;
    }
    if (!session->json) std::printf("demo session: %s\n", session_dir.c_str());
    context->exit_code = Report(RunSimulatedOperator(session_dir, *options, *session, false), session_dir, session->json);
  });
}

int ResumeDemo(CommandContext* context, const std::string& session_dir, const SessionLoopOptions& session) {
  (void)context;
  const SessionSnapshot snapshot = VerifySession(session_dir);
  const nlohmann::json app = snapshot.header.options.value("app", nlohmann::json::object());
  OperatorRunOptions options;
  options.scene.seed = app.value("seed", options.scene.seed);
  options.person.seed = app.value("person_seed", options.person.seed);
  options.scene.object = app.value("object", std::string("textured")) == "weak-top"
                             ? SyntheticSceneOptions::Object::kWeakTop
                             : SyntheticSceneOptions::Object::kTextured;
  options.guided = app.value("guided", true);
  options.max_shots = app.value("max_shots", options.max_shots);
  options.width = app.value("width", options.width);
  options.height = app.value("height", options.height);
  options.focal_px = app.value("focal_px", options.focal_px);
  return Report(RunSimulatedOperator(session_dir, options, session, true), session_dir, session.json);
}

}  // namespace viewsphere
