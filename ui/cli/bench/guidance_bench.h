// `viewsphere bench guidance`: guided capture against two unguided baselines
// (a 10°-step ring at one elevation, a random walk) on the synthetic world,
// with the simulated operator and the geometric registration model standing
// in for the person and for SfM. Completeness is judged for every strategy by
// the same guidance verdict.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <map>
#include <string>

#include <nlohmann/json.hpp>

#include "capture/status.h"
#include "fixtures/simulated_operator.h"
#include "fixtures/synthetic_world.h"
#include "guidance/guidance.h"

namespace viewsphere {

struct GuidanceBenchOptions {
  // Seeded runs averaged per strategy; run r uses seed + r for the world, the person and the model.
  int runs = 5;
  uint64_t seed = 1;
  // Shot budget per run and strategy.
  int max_shots = 60;
  SyntheticSceneOptions::Object object = SyntheticSceneOptions::Object::kWeakTop;
  // First shot of every strategy (and the ring baseline's elevation).
  double start_elevation_deg = 20.0;
  // First shot distance from the object centre, in object bounding radii.
  double start_distance = 2.6;
  // Ring baseline: azimuth step.
  double ring_step_deg = 10.0;
  // Random walk: each shot moves up to these amounts (uniform) from the last one.
  double walk_max_azimuth_step_deg = 40.0;
  double walk_max_elevation_step_deg = 15.0;
  double walk_max_distance_change = 0.15;  // relative
  // Random walk: elevation range the person stays in.
  double walk_min_elevation_deg = 5.0;
  double walk_max_elevation_deg = 75.0;
  // Report every guided shot (hint, slip, outcome) through the progress callback.
  bool trace = false;
  OperatorOptions person;
  RegistrationModelOptions registration;
  GuidanceOptions guidance;
  Status Check() const;
};

// Figures of one strategy, averaged over the runs.
struct StrategyFigures {
  int runs = 0;
  int completed_runs = 0;
  double shots_to_complete = 0.0;  // mean over the completed runs (meaningless when none completed)
  int fewest_shots_to_complete = 0;  // range over the completed runs
  int most_shots_to_complete = 0;
  double shots_taken = 0.0;
  double registered_fraction = 0.0;           // shots registered and kept / shots taken
  std::map<std::string, double> rejected;     // per run, by examination finding
  std::map<std::string, double> failed;       // per run, by triage reason
  std::map<std::string, double> hints;        // per run, by hint kind (guided only)
  std::array<double, 20> face_certainty{};    // at the end of each run
  std::array<bool, 20> face_reachable{};
};

struct GuidanceBenchResult {
  GuidanceBenchOptions options;
  StrategyFigures guided;
  StrategyFigures ring;
  StrategyFigures random_walk;
  double seconds = 0.0;
};

// Runs the benchmark; `progress` (may be empty) gets one line per run and strategy.
StatusOr<GuidanceBenchResult> RunGuidanceBench(const GuidanceBenchOptions& options,
                                               const std::function<void(const std::string&)>& progress);

// {"runs": N, "guided": {...}, "ring": {...}, "random_walk": {...}, ...}
nlohmann::json GuidanceBenchJson(const GuidanceBenchResult& result);
std::string GuidanceBenchText(const GuidanceBenchResult& result);

}  // namespace viewsphere
