// `viewsphere session info DIR [--json]`: what a session holds and whether it
// is intact (every shot present and decodable, journal and manifest agree).
#include <cstdio>
#include <memory>

#include "capture/session_store.h"
#include "ui/cli/commands.h"

namespace viewsphere {

namespace {

struct SessionInfoOptions {
  std::string dir;    // session folder
  bool json = false;  // one JSON object instead of text
};

std::string Fixed(double value, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, value);
  return buf;
}

nlohmann::json SnapshotToJson(const SessionSnapshot& snap) {
  nlohmann::json j = SessionHeaderToJson(snap.header);
  j["dir"] = EscapeNonUtf8(snap.dir);  // JSON text must be UTF-8; folder names need not be
  j["ok"] = snap.status().ok();
  j["schema_version"] = snap.schema_version;
  j["journal_seq"] = snap.journal_seq;
  j["shot_count"] = snap.shots.size();
  nlohmann::json shots = nlohmann::json::array();
  for (const ShotRecord& shot : snap.shots) shots.push_back(ShotRecordToJson(shot));
  j["shots"] = shots;
  nlohmann::json problems = nlohmann::json::array();
  for (const SessionProblem& p : snap.problems)
    problems.push_back(
        {{"kind", SessionProblemKindName(p.kind)}, {"file", p.file}, {"message", p.message}, {"fatal", p.fatal}});
  j["problems"] = problems;
  return j;
}

void PrintText(const SessionSnapshot& snap) {
  const SessionHeader& h = snap.header;
  std::printf("session %s\n", snap.dir.c_str());
  std::printf("  created     %s (schema %d)\n", h.created.c_str(), snap.schema_version);
  std::string camera = h.camera.uri;
  if (!h.camera.model.empty()) camera += ", model " + h.camera.model;
  if (!h.camera.serial.empty()) camera += ", serial " + h.camera.serial;
  if (h.camera.pixel_pitch_um > 0) camera += ", pixel pitch " + Fixed(h.camera.pixel_pitch_um, 2) + " um";
  std::printf("  camera      %s\n", camera.c_str());
  if (h.intrinsics)
    std::printf("  intrinsics  %s %s for %dx%d (%s)\n", h.intrinsics->model.c_str(),
                h.intrinsics->ParamsString().c_str(), h.intrinsics->width, h.intrinsics->height,
                h.intrinsics->source.c_str());
  else
    std::printf("  intrinsics  none (COLMAP will guess the focal length)\n");
  if (!h.locked_controls.empty()) {
    std::string locked;
    for (const auto& [name, value] : h.locked_controls)
      locked += (locked.empty() ? "" : ", ") + name + "=" + ControlValueToString(value);
    std::printf("  locked      %s\n", locked.c_str());
  }
  std::printf("  shots       %zu\n", snap.shots.size());
  for (const ShotRecord& s : snap.shots) {
    std::string line = "    " + s.file + "  " + std::to_string(s.width) + "x" + std::to_string(s.height) + "  " +
                       ShotStatusName(s.status) + "  sharpness " + Fixed(s.quality.relative_sharpness, 2);
    if (!s.reason.empty()) line += "  (" + s.reason + ")";
    if (!s.source_name.empty()) line += "  from " + s.source_name;
    if (s.subject_distance_m) line += "  at " + Fixed(*s.subject_distance_m, 2) + " m";
    std::printf("%s\n", line.c_str());
  }
  for (const SessionProblem& p : snap.problems)
    std::printf("  %s %s\n", p.fatal ? "PROBLEM" : "note   ", p.message.c_str());
}

}  // namespace

void AddSessionCommand(CLI::App* app, CommandContext* context) {
  CLI::App* cmd = app->add_subcommand("session", "Inspect recorded sessions");
  cmd->require_subcommand(1);
  auto options = std::make_shared<SessionInfoOptions>();
  CLI::App* info = cmd->add_subcommand(
      "info",
      "Print a session's camera, intrinsics and shots, and check it: every shot file present, a whole JPEG and\n"
      "unchanged, journal and manifest in agreement. Exits non-zero naming the problem if it is damaged.");
  info->add_option("dir", options->dir, "session folder")->required();
  info->add_flag("--json", options->json, "print one JSON object");
  info->callback([context, options] {
    SessionSnapshot snap = VerifySession(options->dir);
    Status status = snap.status();
    const bool readable = status.code() != StatusCode::kNotFound && snap.schema_version != 0;
    if (options->json) {
      std::printf("%s\n", SnapshotToJson(snap).dump(2).c_str());
    } else if (readable) {
      PrintText(snap);
    }
    std::fflush(stdout);
    context->exit_code = status.ok() ? 0 : ReportError(status);
  });
}

}  // namespace viewsphere
