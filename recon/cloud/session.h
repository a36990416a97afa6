// The `clean` step on a session: SESSION/dense/fused.ply -> SESSION/dense/cleaned.ply.
// Without an edit list it runs the automatic cleanup, after removing what the
// object masks (SESSION/masks/<image name>.png, `viewsphere segment`) call
// background when the session has masks; with one it replays the list exactly
// (the GUI saves "automatic" as the first edit when it ran it). The edits
// applied are recorded in SESSION/dense/clean_edits.json so that the result
// can be reproduced and edited further.
#pragma once

#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "capture/status.h"
#include "recon/cloud/cleanup.h"
#include "recon/cloud/edits.h"

namespace viewsphere {

struct CleanSessionOptions {
  // Automatic cleanup options (used when no edit list is given).
  CleanupOptions automatic;
  // Edit list to replay instead of the automatic cleanup ("" = none).
  std::string edits_path;
  // Without an edit list: when the session has object masks, remove the
  // points they call background first (a keep_masks edit before the
  // automatic one, both recorded in clean_edits.json).
  bool use_masks = true;
  // Refuse to write a cleaned cloud with fewer points than this (the
  // existing cleaned.ply is kept).
  int min_output_points = 10;
  Status Check() const;
};

struct CleanSessionReport {
  std::string input_path;   // SESSION/dense/fused.ply
  std::string output_path;  // SESSION/dense/cleaned.ply
  std::string edits_path;   // SESSION/dense/clean_edits.json
  size_t input_points = 0;
  size_t output_points = 0;
  // Per edit (and per automatic stage, as "automatic/crop"): name and points removed.
  std::vector<std::pair<std::string, size_t>> removed;
};

// The object masks of the model's images: SESSION/masks/<name>.png for every
// model image that has one (none: an empty map). kCorrupt naming the file for
// a mask that does not decode as an image.
StatusOr<SessionMasks> ReadSessionMasks(const std::string& session_dir, const SparseModel& model);

// kNotFound when fused.ply is missing (run `viewsphere dense`), kFailedPrecondition
// for an empty or tiny cloud or a result below min_output_points, kCorrupt for a
// bad edit list or object.json. Nothing is written unless every edit succeeded.
StatusOr<CleanSessionReport> CleanSession(const std::string& session_dir, const CleanSessionOptions& options,
                                          const std::function<void(const std::string&)>& progress = {});

}  // namespace viewsphere
