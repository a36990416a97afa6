#include "ui/cli/bench/guidance_bench.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>

namespace viewsphere {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

ReconstructionView ToView(const SimSnapshot& snapshot) {
  ReconstructionView view;
  view.cameras.reserve(snapshot.cameras.size());
  for (const SimCamera& camera : snapshot.cameras)
    view.cameras.push_back({camera.image_id, camera.cam_from_gauge, camera.registered});
  view.points.reserve(snapshot.points.size());
  for (const SimPoint& point : snapshot.points) {
    ScenePoint p;
    p.xyz = point.xyz_gauge;
    p.track.assign(point.track.begin(), point.track.end());
    p.triangulation_angle_deg = point.triangulation_angle_deg;
    view.points.push_back(std::move(p));
  }
  return view;
}

// What happened in one run of one strategy.
struct RunOutcome {
  bool completed = false;
  int shots_to_complete = 0;
  int shots_taken = 0;
  int registered = 0;
  std::map<std::string, int> rejected, failed, hints;
  std::vector<FaceCertainty> faces;
};

// One run's world and everything that acts in it.
class Run {
 public:
  Run(const GuidanceBenchOptions& options, const SyntheticWorld& world, uint64_t seed,
      const std::function<void(const std::string&)>& trace)
      : options_(options), world_(world), seed_(seed), trace_(trace) {
    const Eigen::AlignedBox3d bounds = world.ObjectBounds();
    center_ = bounds.center();
    radius_ = 0.5 * bounds.diagonal().norm();
    start_ = Position(0.0, options.start_elevation_deg, options.start_distance * radius_);
  }

  RunOutcome Guided() const {
    RunOutcome outcome;
    RegistrationModel model(world_, Registration());
    SimulatedOperator person(Person());
    GuidanceState state;
    std::vector<image_id_t> taken;
    Eigen::Vector3d here = start_;
    GuidanceReport report;
    for (int shot = 0; shot < options_.max_shots; ++shot) {
      const ReconstructionView view = ToView(model.Snapshot());
      report = Analyze(view, options_.guidance, &state);
      if (report.has_frame && report.verdict.complete) break;
      if (report.hint.kind == HintKind::kComplete) break;  // finished with gaps: nothing left to hint
      const Hint& hint = report.hint;
      ++outcome.hints[HintKindName(hint.kind)];
      Eigen::Vector3d target = start_, look_at = center_;
      if (hint.has_target) {
        target = model.gauge_from_world().ApplyInverse(hint.target_center_sfm);
        look_at = model.gauge_from_world().ApplyInverse(hint.look_at_sfm);
      } else if (shot > 0) {
        // No frame yet: the person steps around the object they can see.
        target = RotateAroundObject(here, hint.azimuth_step_deg);
      }
      const OperatorShot taken_shot = person.Shoot(here, target, look_at);
      here = CameraCenter(taken_shot.cam_from_world);
      const image_id_t id = static_cast<image_id_t>(model.num_shots() + 1);
      NoteShotTaken(id, hint, &state);
      const auto pairs = SelectPairsForShot(id, taken, report, state, options_.guidance);
      std::vector<uint32_t> candidates;
      for (const auto& pair : pairs) candidates.push_back(pair.second);
      const SimShotOutcome result = model.AddShot(taken_shot.cam_from_world, &candidates);
      taken.push_back(id);
      const std::string verdict = Judge(result, view, report, &model, &state, &outcome);
      if (trace_) {
        // How far the estimated frame is from the truth (the bench knows the world).
        double center_error = 0.0, up_error = 0.0;
        if (report.has_frame) {
          const Sim3d& gauge = model.gauge_from_world();
          center_error = (gauge.ApplyInverse(report.frame.center) - center_).norm() / radius_;
          const Eigen::Vector3d up = gauge.rotation.conjugate() * report.frame.Axis(2);
          up_error = std::acos(std::clamp(up.z(), -1.0, 1.0)) / kDeg;
        }
        char line[400];
        std::snprintf(line, sizeof(line),
                      "  shot %d: %s hint (azimuth %.0f, elevation %.0f, distance %.1f, scale %.2f), slip %s, %zu pairs: %s"
                      " (inliers %d, 2D-3D %d); frame: %s, centre off %.2f radii, up off %.1f°",
                      shot + 1, HintKindName(hint.kind), hint.target.azimuth_deg, hint.target.elevation_deg,
                      hint.target.distance, hint.step_scale, OperatorSlipName(taken_shot.slip), pairs.size(),
                      verdict.c_str(), result.best_inlier_matches, result.correspondences_2d3d,
                      report.has_frame ? UpSourceName(report.frame.up_source) : "none", center_error, up_error);
        trace_(line);
      }
    }
    Finish(model, &state, &outcome);
    return outcome;
  }

  // Unguided: the person walks `next(shot, here)` targets; exhaustive matching.
  RunOutcome Unguided(const std::function<Eigen::Vector3d(int, const Eigen::Vector3d&, std::mt19937_64*)>& next) const {
    RunOutcome outcome;
    RegistrationModel model(world_, Registration());
    SimulatedOperator person(Person());
    std::mt19937_64 rng(seed_ * 7919 + 17);
    GuidanceState state;
    Eigen::Vector3d here = start_;
    for (int shot = 0; shot < options_.max_shots; ++shot) {
      const ReconstructionView view = ToView(model.Snapshot());
      const GuidanceReport report = Analyze(view, options_.guidance, &state);
      if (report.has_frame && report.verdict.complete) break;
      const Eigen::Vector3d target = shot == 0 ? start_ : next(shot, here, &rng);
      const OperatorShot taken_shot = person.Shoot(here, target, center_);
      here = CameraCenter(taken_shot.cam_from_world);
      const SimShotOutcome result = model.AddShot(taken_shot.cam_from_world, nullptr);
      state.pending_hint.reset();  // unguided: hints are not followed
      Judge(result, view, report, &model, &state, &outcome);
    }
    Finish(model, &state, &outcome);
    return outcome;
  }

  RunOutcome Ring() const {
    return Unguided([this](int shot, const Eigen::Vector3d&, std::mt19937_64*) {
      return Position(shot * options_.ring_step_deg, options_.start_elevation_deg, options_.start_distance * radius_);
    });
  }

  RunOutcome RandomWalk() const {
    return Unguided([this](int, const Eigen::Vector3d& here, std::mt19937_64* rng) {
      std::uniform_real_distribution<double> unit(-1.0, 1.0);
      const Eigen::Vector3d d = here - center_;
      const double distance = d.norm();
      const double azimuth = std::atan2(d.y(), d.x()) / kDeg + options_.walk_max_azimuth_step_deg * unit(*rng);
      const double elevation =
          std::clamp(std::asin(std::clamp(d.z() / distance, -1.0, 1.0)) / kDeg + options_.walk_max_elevation_step_deg * unit(*rng),
                     options_.walk_min_elevation_deg, options_.walk_max_elevation_deg);
      const double start_distance = options_.start_distance * radius_;
      const double new_distance = std::clamp(distance * (1.0 + options_.walk_max_distance_change * unit(*rng)),
                                             0.7 * start_distance, 1.5 * start_distance);
      return Position(azimuth, elevation, new_distance);
    });
  }

 private:
  Eigen::Vector3d Position(double azimuth_deg, double elevation_deg, double distance) const {
    const double az = azimuth_deg * kDeg, el = elevation_deg * kDeg;
    return center_ + distance * Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
  }
  Eigen::Vector3d RotateAroundObject(const Eigen::Vector3d& here, double azimuth_deg) const {
    return center_ + Eigen::AngleAxisd(azimuth_deg * kDeg, Eigen::Vector3d::UnitZ()) * (here - center_);
  }
  RegistrationModelOptions Registration() const {
    RegistrationModelOptions registration = options_.registration;
    registration.seed = seed_;
    return registration;
  }
  OperatorOptions Person() const {
    OperatorOptions person = options_.person;
    person.seed = seed_ * 1000003 + 11;
    return person;
  }

  // Examines what registered (rejecting wrong positions) or triages the failure.
  // Returns what happened in words, for the trace.
  std::string Judge(const SimShotOutcome& result, const ReconstructionView& view_before, const GuidanceReport& report,
                    RegistrationModel* model, GuidanceState* state, RunOutcome* outcome) const {
    ++outcome->shots_taken;
    if (result.registered) {
      std::string verdict = "registered";
      for (uint32_t id : result.newly_registered) {
        if (!model->registered(id)) continue;
        const ExaminationResult exam = OnShotRegistered(ToView(model->Snapshot()), id, options_.guidance, state);
        if (exam.accepted) continue;
        model->Unregister(id);
        const char* finding = ExaminationFindingName(exam.findings.front().kind);
        ++outcome->rejected[finding];
        verdict = std::string("rejected ") + finding;
      }
      return verdict;
    }
    // The first shot waits for its partner of the initial pair.
    if (model->num_shots() == 1) return "waiting for the initial pair";
    MatchStatistics stats;
    stats.best_inlier_matches = result.best_inlier_matches;
    stats.best_match_image_id = result.best_match_image_id == 0 ? kInvalidImageId : result.best_match_image_id;
    stats.correspondences_2d3d = result.correspondences_2d3d;
    const TriageResult triage = OnShotFailed(view_before, report, result.image_id, stats, options_.guidance, state);
    ++outcome->failed[FailureReasonName(triage.reason)];
    return std::string("failed ") + FailureReasonName(triage.reason);
  }

  void Finish(const RegistrationModel& model, GuidanceState* state, RunOutcome* outcome) const {
    const GuidanceReport report = Analyze(ToView(model.Snapshot()), options_.guidance, state);
    outcome->registered = model.num_registered();
    outcome->completed = report.has_frame && report.verdict.complete;
    outcome->shots_to_complete = outcome->shots_taken;
    outcome->faces = report.faces;
  }

  const GuidanceBenchOptions& options_;
  const SyntheticWorld& world_;
  uint64_t seed_;
  std::function<void(const std::string&)> trace_;
  Eigen::Vector3d center_;
  double radius_ = 0.1;
  Eigen::Vector3d start_;
};

void Accumulate(const RunOutcome& run, StrategyFigures* figures) {
  ++figures->runs;
  if (run.completed) {
    figures->fewest_shots_to_complete = figures->completed_runs == 0
                                            ? run.shots_to_complete
                                            : std::min(figures->fewest_shots_to_complete, run.shots_to_complete);
    figures->most_shots_to_complete = std::max(figures->most_shots_to_complete, run.shots_to_complete);
    ++figures->completed_runs;
    figures->shots_to_complete += run.shots_to_complete;
  }
  figures->shots_taken += run.shots_taken;
  figures->registered_fraction += run.shots_taken > 0 ? static_cast<double>(run.registered) / run.shots_taken : 0.0;
  for (const auto& [reason, n] : run.rejected) figures->rejected[reason] += n;
  for (const auto& [reason, n] : run.failed) figures->failed[reason] += n;
  for (const auto& [kind, n] : run.hints) figures->hints[kind] += n;
  for (size_t f = 0; f < run.faces.size() && f < 20; ++f) {
    figures->face_certainty[f] += run.faces[f].certainty;
    figures->face_reachable[f] = run.faces[f].reachable;
  }
}

void Average(StrategyFigures* figures) {
  if (figures->runs == 0) return;
  const double runs = figures->runs;
  if (figures->completed_runs > 0) figures->shots_to_complete /= figures->completed_runs;
  figures->shots_taken /= runs;
  figures->registered_fraction /= runs;
  for (auto* table : {&figures->rejected, &figures->failed, &figures->hints})
    for (auto& [key, value] : *table) value /= runs;
  for (double& c : figures->face_certainty) c /= runs;
}

std::string Summary(const char* name, const RunOutcome& run) {
  char line[200];
  if (run.completed) {
    std::snprintf(line, sizeof(line), "%s: complete after %d shots (%d registered)", name, run.shots_to_complete,
                  run.registered);
  } else {
    std::snprintf(line, sizeof(line), "%s: not complete after %d shots (%d registered)", name, run.shots_taken,
                  run.registered);
  }
  return line;
}

nlohmann::json FiguresJson(const StrategyFigures& figures) {
  nlohmann::json j;
  j["completed_runs"] = figures.completed_runs;
  j["shots_to_complete"] = figures.completed_runs > 0 ? nlohmann::json(figures.shots_to_complete) : nlohmann::json(nullptr);
  j["shots_to_complete_range"] = figures.completed_runs > 0 ? nlohmann::json::array({figures.fewest_shots_to_complete,
                                                                                    figures.most_shots_to_complete})
                                                            : nlohmann::json(nullptr);
  j["shots_taken"] = figures.shots_taken;
  j["registered_fraction"] = figures.registered_fraction;
  nlohmann::json rejected = nlohmann::json::object();
  for (ExaminationFinding f : {ExaminationFinding::kFacingAway, ExaminationFinding::kUpsideDown, ExaminationFinding::kOffHint}) {
    auto it = figures.rejected.find(ExaminationFindingName(f));
    rejected[ExaminationFindingName(f)] = it == figures.rejected.end() ? 0.0 : it->second;
  }
  nlohmann::json failed = nlohmann::json::object();
  for (FailureReason r : {FailureReason::kFarDistance, FailureReason::kLackOfGeometry, FailureReason::kUnknown}) {
    auto it = figures.failed.find(FailureReasonName(r));
    failed[FailureReasonName(r)] = it == figures.failed.end() ? 0.0 : it->second;
  }
  j["rejected"] = rejected;
  j["failed"] = failed;
  j["face_certainty"] = std::vector<double>(figures.face_certainty.begin(), figures.face_certainty.end());
  j["face_reachable"] = std::vector<bool>(figures.face_reachable.begin(), figures.face_reachable.end());
  if (!figures.hints.empty()) j["hints"] = figures.hints;
  return j;
}

}  // namespace

Status GuidanceBenchOptions::Check() const {
  if (runs < 1 || runs > 1000) return Status(StatusCode::kInvalidArgument, "bench guidance: --runs must be in [1, 1000]");
  if (max_shots < 2 || max_shots > 1000)
    return Status(StatusCode::kInvalidArgument, "bench guidance: --max-shots must be in [2, 1000]");
  if (!(start_distance > 1.0)) return Status(StatusCode::kInvalidArgument, "bench guidance: start_distance must be > 1");
  if (!(ring_step_deg > 0.0 && ring_step_deg < 90.0))
    return Status(StatusCode::kInvalidArgument, "bench guidance: ring_step_deg must be in (0, 90)");
  if (!(walk_min_elevation_deg < walk_max_elevation_deg))
    return Status(StatusCode::kInvalidArgument, "bench guidance: walk elevation range is empty");
  VS_RETURN_IF_ERROR(person.Check());
  VS_RETURN_IF_ERROR(registration.Check());
  VS_RETURN_IF_ERROR(guidance.Check());
  return Status::Ok();
}

StatusOr<GuidanceBenchResult> RunGuidanceBench(const GuidanceBenchOptions& options,
                                               const std::function<void(const std::string&)>& progress) {
  VS_RETURN_IF_ERROR(options.Check());
  const auto start = std::chrono::steady_clock::now();
  GuidanceBenchResult result;
  result.options = options;
  for (int r = 0; r < options.runs; ++r) {
    const uint64_t seed = options.seed + static_cast<uint64_t>(r);
    SyntheticSceneOptions scene;
    scene.object = options.object;
    scene.seed = seed;
    VS_RETURN_IF_ERROR(scene.Check());
    const SyntheticWorld world(scene);
    std::function<void(const std::string&)> trace;
    if (options.trace && progress) trace = progress;
    const Run run(options, world, seed, trace);
    const RunOutcome guided = run.Guided();
    const RunOutcome ring = run.Ring();
    const RunOutcome walk = run.RandomWalk();
    Accumulate(guided, &result.guided);
    Accumulate(ring, &result.ring);
    Accumulate(walk, &result.random_walk);
    if (progress) {
      char head[64];
      std::snprintf(head, sizeof(head), "run %d/%d (seed %llu): ", r + 1, options.runs, static_cast<unsigned long long>(seed));
      progress(head + Summary("guided", guided) + "; " + Summary("ring", ring) + "; " + Summary("random walk", walk));
    }
  }
  Average(&result.guided);
  Average(&result.ring);
  Average(&result.random_walk);
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

nlohmann::json GuidanceBenchJson(const GuidanceBenchResult& result) {
  nlohmann::json j;
  j["runs"] = result.options.runs;
  j["seed"] = result.options.seed;
  j["max_shots"] = result.options.max_shots;
  j["object"] = SyntheticObjectName(result.options.object);
  j["guided"] = FiguresJson(result.guided);
  j["ring"] = FiguresJson(result.ring);
  j["random_walk"] = FiguresJson(result.random_walk);
  j["seconds"] = result.seconds;
  return j;
}

std::string GuidanceBenchText(const GuidanceBenchResult& result) {
  std::string text;
  char line[256];
  std::snprintf(line, sizeof(line), "guidance benchmark: %d runs from seed %llu, %s object, at most %d shots each (%.1f s)\n",
                result.options.runs, static_cast<unsigned long long>(result.options.seed),
                SyntheticObjectName(result.options.object),
                result.options.max_shots, result.seconds);
  text += line;
  const std::pair<const char*, const StrategyFigures*> strategies[] = {
      {"guided", &result.guided}, {"ring (10° steps)", &result.ring}, {"random walk", &result.random_walk}};
  for (const auto& [name, figures] : strategies) {
    text += std::string("\n") + name + "\n";
    if (figures->completed_runs > 0) {
      std::snprintf(line, sizeof(line), "  complete in %d/%d runs, after %.1f shots on average (%d to %d)\n",
                    figures->completed_runs, figures->runs, figures->shots_to_complete, figures->fewest_shots_to_complete,
                    figures->most_shots_to_complete);
    } else {
      std::snprintf(line, sizeof(line), "  complete in 0/%d runs (%.1f shots taken on average)\n", figures->runs,
                    figures->shots_taken);
    }
    text += line;
    std::snprintf(line, sizeof(line), "  registered fraction %.2f\n", figures->registered_fraction);
    text += line;
    auto table = [&](const char* title, const std::map<std::string, double>& values) {
      text += std::string("  ") + title + " per run:";
      if (values.empty()) text += " none";
      for (const auto& [key, value] : values) {
        std::snprintf(line, sizeof(line), " %s %.1f", key.c_str(), value);
        text += line;
      }
      text += "\n";
    };
    table("rejected", figures->rejected);
    table("failed", figures->failed);
    if (!figures->hints.empty()) table("hints", figures->hints);
    text += "  face certainty (top 0-4 | band 5-14 | bottom 15-19, * unreachable):\n   ";
    for (int f = 0; f < 20; ++f) {
      std::snprintf(line, sizeof(line), " %.2f%s", figures->face_certainty[static_cast<size_t>(f)],
                    figures->face_reachable[static_cast<size_t>(f)] ? "" : "*");
      text += line;
      if (f == 4 || f == 14) text += " |";
    }
    text += "\n";
  }
  return text;
}

}  // namespace viewsphere
