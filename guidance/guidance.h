// The guidance loop without a controller: every call takes a plain
// reconstruction snapshot and the session's small GuidanceState, and returns
// plain data. A live loop (or the benchmark) calls, per shot:
//   report = Analyze(view, options, &state);   // frame -> faces -> next hint
//   NoteShotTaken(id, report.hint, &state);   // the person shoots for it
//   registered ? OnShotRegistered(...)        // examination (may reject)
//              : OnShotFailed(...);           // triage -> re-shoot hint
// No threads, no I/O.
#pragma once

#include <map>
#include <optional>
#include <vector>

#include "capture/status.h"
#include "guidance/examination.h"
#include "guidance/hints.h"
#include "guidance/icosahedron.h"
#include "guidance/object_frame.h"
#include "guidance/pair_selection.h"
#include "guidance/reconstruction_view.h"
#include "guidance/triage.h"

namespace viewsphere {

struct GuidanceOptions {
  ObjectFrameOptions frame;
  CertaintyOptions certainty;
  HintOptions hints;
  ExaminationOptions examination;
  TriageOptions triage;
  PairSelectionOptions pairs;
  // Silhouette coverage on (CertaintyOptions::silhouette_views_per_sample =
  // kSilhouetteViewsPerSample): for textureless objects whose shape comes
  // from masks and the hull (`--silhouettes`, `demo --object plain`).
  void UseSilhouettes() { certainty.silhouette_views_per_sample = kSilhouetteViewsPerSample; }
  bool UsesSilhouettes() const { return certainty.silhouette_views_per_sample > 0.0; }
  static constexpr double kSilhouetteViewsPerSample = 1.5;
  // Each part's Check(), plus: the azimuth and replenish steps stay below the
  // matching window, so a hinted shot is always matched with its neighbours.
  Status Check() const;
};

struct GuidanceState {
  // +1: walking toward increasing azimuth (to the right), -1: to the left;
  // 0 until two shots are registered (then taken from the second shot).
  int travel_direction = 0;
  int shots_taken = 0;
  int consecutive_failures = 0;
  // Set by triage or a rejection: replaces the next computed hint once.
  std::optional<Hint> pending_hint;
  // Accepted replenish shots aimed at each face (index = face).
  std::vector<int> face_attempts = std::vector<int>(Icosahedron::kNumFaces, 0);
  // The hint each shot was taken for (its expected pose for pair selection).
  std::map<image_id_t, Hint> hint_for_shot;
};

struct GuidanceReport {
  Status frame_status;  // why there is no frame yet (fewer than two registered shots)
  bool has_frame = false;
  ObjectFrame frame;
  std::vector<RegisteredShot> shots;  // registered shots in capture order
  int current = -1;                   // index in `shots` of the most recent one
  std::vector<FaceCertainty> faces;   // 20 when has_frame
  RingCoverage ring;
  CompletenessVerdict verdict;
  Hint hint;  // what to do next
};

// Frame, face certainties, ring coverage, verdict and the next hint.
// Updates `state->travel_direction` once it can be known.
GuidanceReport Analyze(const ReconstructionView& view, const GuidanceOptions& options, GuidanceState* state);

// Records that shot `image_id` was taken for `hint`.
void NoteShotTaken(image_id_t image_id, const Hint& hint, GuidanceState* state);

// Pairs to match for new shot `image_id` (already noted), from `report` (the
// analysis the shot was hinted from) and the shots taken before it.
std::vector<std::pair<image_id_t, image_id_t>> SelectPairsForShot(image_id_t image_id,
                                                                  const std::vector<image_id_t>& earlier_shots,
                                                                  const GuidanceReport& report,
                                                                  const GuidanceState& state,
                                                                  const GuidanceOptions& options);

// Examines registered shot `image_id` in the frame of `view` (which contains
// it). A rejected shot must be removed from the reconstruction by the caller;
// its hint is then repeated.
ExaminationResult OnShotRegistered(const ReconstructionView& view, image_id_t image_id, const GuidanceOptions& options,
                                   GuidanceState* state);

// Triage of shot `image_id` that did not register; `report` is the analysis it
// was hinted from. The returned hint becomes the next one.
TriageResult OnShotFailed(const ReconstructionView& view, const GuidanceReport& report, image_id_t image_id,
                          const MatchStatistics& stats, const GuidanceOptions& options, GuidanceState* state);

}  // namespace viewsphere
