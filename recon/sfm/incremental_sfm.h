// Incremental structure-from-motion, one shot at a time, driven step by step
// by the caller (COLMAP's incremental mapper split into calls, so the live
// loop stays in control and decides what to match):
//
//   IncrementalSfm sfm(options);
//   sfm.Begin();                              // workspace + COLMAP database
//   per shot:
//     sfm.AddImage(path);                     // SIFT of this shot only
//     sfm.Match(name, partners);              // only the pairs the caller picks
//     r = sfm.RegisterNext(name);             // initialize or register (PnP)
//     if registered: sfm.Triangulate(); sfm.Adjust(AdjustScope::kLocal);
//     every k registered shots: sfm.Adjust(AdjustScope::kGlobal);
//   sfm.WriteModel(dir, ModelFormat::kBinary);
//
// Per-shot work runs in process (OpenCV SIFT, matching, essential-matrix and
// PnP RANSAC, DLT triangulation, Ceres bundle adjustment): the COLMAP command
// line costs ~1.6 s per shot before any bundle adjustment (docs/sfm.md).
// Features, matches and verified pairs are written into a COLMAP database
// (workspace/database.db) as they arrive, and the model is COLMAP's
// (cameras, images named as the input files, points3D with tracks), so
// COLMAP's tools read both. COLMAP itself runs only for Adjust(kColmap).
//
// Not thread-safe: call from one thread.
#pragma once

#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "capture/intrinsics.h"
#include "capture/status.h"
#include "recon/sfm/colmap_model.h"
#include "recon/sfm/colmap_runner.h"
#include "recon/sfm/bundle.h"
#include "recon/sfm/database.h"
#include "recon/sfm/features.h"
#include "recon/sfm/geometry.h"
#include "recon/sfm/known_poses.h"
#include "recon/sfm/model_quality.h"
#include "recon/sfm/retrieval.h"

namespace viewsphere {

// Self-calibration as COLMAP's mapper does it: intrinsics from EXIF or no
// prior become one focal (fx = fy) and radial distortion, the principal point
// at the image centre and never refined. COLMAP refines focal and distortion
// in every bundle adjustment from the first pair on (its local adjustment
// freezes them once the model holds images outside the local bundle); here
// they move only in global adjustments, and only once the views constrain
// them: a focal fitted to a few shots from nearly one direction trades off
// with depth (issue 11's drift).
struct SelfCalibrationOptions {
  // SIMPLE_RADIAL (f, cx, cy, k) or RADIAL (f, cx, cy, k1, k2).
  std::string model = "SIMPLE_RADIAL";
  // Refined only once at least this many shots are registered ...
  int min_registered = 5;
  // ... and two of them look in directions at least this far apart (degrees).
  double min_view_spread_deg = 20.0;
  Status Check() const;
};

struct IncrementalSfmOptions {
  // Folder for database.db, colmap/ (logs, bundle_adjuster input and
  // output). Created if missing; must not hold a database yet.
  std::string workspace_dir;
  // Image names are the paths relative to this folder; empty: the file name.
  std::string image_root;
  // How colmap runs for Adjust(kColmap) (binary, timeout, log folder; an
  // empty log_dir means workspace/colmap/logs).
  ColmapRunnerOptions colmap;
  // Shots with known cameras, by image name (recon/sfm/known_poses.h): such a
  // shot is placed by RegisterNext at its pose with its intrinsics, both held
  // fixed through every adjustment (only points move), with no initial pair,
  // PnP or self-calibration; its size must be its camera's. Other shots
  // register by PnP against the points triangulated from the known ones.
  std::map<std::string, KnownPose> known_poses;
  // A pair of two shots with known poses is verified by their epipolar
  // geometry (matches within two_view.max_error_px of each other's epipolar
  // lines, in front of both cameras) instead of essential-matrix RANSAC:
  // nothing is estimated that is already known. Matching them guided by the
  // poses as well (only keypoints near the epipolar lines compared, the ratio
  // test among those) finds more matches but more wrong ones along the lines:
  // synthetic ring 5225 points, 99th percentile 1.3 m off the surface, vs 3987
  // and 21 mm with full matching; dino 731 points, 97.4 % on the object, vs
  // 589 and 100 %. Off by default.
  bool known_pose_pairs_guided = false;
  // Known intrinsics (calibration, user): kept fixed. Scaled when the shots
  // have another size with the same aspect ratio. Unset: EXIF focal prior,
  // else a guess of 1.2 x the larger side (COLMAP's), refined in global BA.
  std::optional<CameraIntrinsics> known_intrinsics;
  // Refine unknown intrinsics (focal and distortion, not the principal
  // point) in global bundle adjustment.
  bool refine_unknown_intrinsics = true;
  // The model of unknown intrinsics and when they are refined.
  SelfCalibrationOptions self_calibration;
  // A global adjustment is due after this many registrations (see
  // GlobalAdjustDue()); 0 = never due.
  int global_ba_every = 10;

  SiftOptions sift;           // extraction (max_image_size, max_num_features, thresholds)
  SiftMatchOptions matching;  // ratio test, distance, cross check
  TwoViewOptions two_view;    // essential-matrix verification of each pair
  // Matching::kGuidedByPoses: largest distance of a keypoint from the
  // epipolar line of its candidate, pixels (the poses are still refined).
  double guided_max_epipolar_error_px = 4.0;

  // Initialization from two shots: at least this many verified inliers ...
  int init_min_num_inliers = 100;
  // ... a median triangulation angle of the two-view points at least this
  // (degrees; a sideways step of ~15 degrees around the object gives ~15) ...
  double init_min_tri_angle_deg = 8.0;
  // ... and at most this fraction of the inliers explained by a homography
  // (planar scene or rotation about the camera centre).
  double init_max_homography_ratio = 0.9;
  // When the new shot's own pairs cannot start the model, every verified pair
  // among the unregistered shots is searched, ranked as COLMAP's mapper ranks
  // them (first the shot with the most inlier matches to the others, then its
  // partners by inliers). When no pair qualifies and at least
  // init_relax_min_shots shots wait, the inlier and angle thresholds are
  // halved up to this many times (COLMAP's mapper controller relaxes twice).
  int init_relaxations = 2;
  // ... (a live person gets the "move sideways" hint for the first shots
  // instead of a model from a narrow pair).
  int init_relax_min_shots = 4;
  // Halve the inlier threshold with the angle, as COLMAP does (false: only the
  // angle). A trade-off measured on templeSparseRing: shuffled (seed 11), the
  // halved inliers start the model early from a weak pair and the walk then
  // registers 16/16 (angle only: the model starts later from a strong pair
  // but stalls at 4/16); with every second file removed, the halved inliers
  // start from a 50-inlier pair that carries nothing else (2/8), the angle
  // only from the one strong pair (3/8; COLMAP keeps no model there).
  bool init_relax_inliers = true;
  // Image retrieval over the shots' SIFT descriptors (Retrieve()).
  RetrievalOptions retrieval;

  // Registration: at least this many 2D-3D correspondences to try PnP ...
  int min_correspondences = 20;
  // ... and this many PnP inliers to accept the pose (COLMAP: 30; a shot
  // bridging into a new part of the object often has fewer) ...
  int min_inliers_to_register = 20;
  // ... that are at least this fraction of the correspondences.
  double min_inlier_ratio = 0.25;
  AbsolutePoseOptions absolute_pose;  // PnP RANSAC threshold and iterations
  // When PnP cannot place a shot (too few of its features see model points,
  // typically the first shot into a part of the object the model has not
  // reached), it is placed from its verified two-view geometry with a
  // registered shot: the relative rotation and baseline direction of that
  // pair, with only the baseline's length taken from the model's points.
  // The pair needs at least this many inliers (0 = off) ...
  int pair_extension_min_inliers = 50;
  // ... and at least this many 2D-3D correspondences must agree on the
  // length (one number, so a handful fixes it) ...
  int pair_extension_min_points = 4;
  // ... and the pair's relative rotation is at most this (degrees): across
  // wider angles few, mostly background matches carry the essential matrix,
  // and the pose came out 2-5 degrees off (bench_live_pose's truth check).
  double pair_extension_max_rotation_deg = 45.0;

  // Triangulation and filtering: smallest angle of a new point, degrees ...
  double min_tri_angle_deg = 1.5;
  // ... largest reprojection error of an observation, pixels ...
  double max_reprojection_error_px = 4.0;

  // Local bundle adjustment: the newest shot and up to this many others that
  // share the most points with it.
  int local_ba_num_images = 6;
  // Points refined by the local adjustment: those the newest shot sees (false)
  // or those any of the local shots see (true, COLMAP's choice). The newest
  // shot's points are what it changed; the others' points wait for the global
  // adjustment, which keeps the local cost from growing with the track lengths.
  bool local_ba_all_points = false;
  // Local: few iterations and a robust loss (a fresh shot may carry outliers).
  BundleAdjustmentOptions local_ba{.max_iterations = 25, .loss_scale_px = 1.0, .function_tolerance = 1e-4};
  // Global: plain least squares on the filtered model (intrinsics refinement is
  // decided by known_intrinsics / refine_unknown_intrinsics).
  BundleAdjustmentOptions global_ba{.max_iterations = 50, .loss_scale_px = 0.0, .function_tolerance = 1e-6};

  // One line per step (e.g. "registered img_012.jpg: 412 inliers"); may be empty.
  std::function<void(const std::string& line)> on_progress;

  Status Check() const;
};

// What the engine knows about one shot: for failure triage ("too far from
// earlier shots" vs "too little existing geometry") and progress display.
struct ShotMatchStatistics {
  struct Partner {
    std::string name;
    image_id_t image_id = 0;
    int num_matches = 0;      // raw descriptor matches
    int num_inliers = 0;      // verified by the essential matrix
    bool registered = false;  // the partner is in the model
  };
  std::string name;
  image_id_t image_id = 0;
  int num_keypoints = 0;
  std::vector<Partner> partners;       // every shot it was matched with, in match order
  int best_inlier_matches = 0;         // inliers to the best-matching registered shot (any shot before a model)
  std::string best_match_name;         // that shot ("" when none matched)
  image_id_t best_match_image_id = 0;  // 0 when none (guidance uses kInvalidImageId)
  int correspondences_2d3d = 0;        // its features matched to existing 3D points (at the last attempt)
  int pose_inliers = 0;                // PnP inliers at the last attempt
  bool registered = false;
  int num_points3D = 0;  // its features in the model's points
};

enum class RegisterOutcome {
  kRegistered,          // added to the existing model
  kInitialized,         // the model was created from this and an earlier shot
  kWaitingForBaseline,  // no model yet, and no earlier shot with enough overlap and baseline
  kNotRegistered,       // a model exists, but this shot could not be placed in it
};
const char* RegisterOutcomeName(RegisterOutcome outcome);  // "registered", "initialized", ...

struct RegisterResult {
  RegisterOutcome outcome = RegisterOutcome::kNotRegistered;
  std::string name;
  image_id_t image_id = 0;
  // Plain words for the person: what happened and what to do.
  std::string message;
  // kInitialized: the earlier shot the model was started with.
  std::string partner_name;
  // kRegistered: PnP inliers; kInitialized: two-view inliers.
  int num_inliers = 0;
  // kInitialized / kWaitingForBaseline: median triangulation angle of the best pair, degrees.
  double triangulation_angle_deg = 0.0;
  ShotMatchStatistics stats;
  bool global_adjust_due = false;  // see IncrementalSfm::GlobalAdjustDue
  // Other shots that entered the model in this call: the initial pair's
  // partner, or both shots of an initial pair found among the waiting shots.
  std::vector<std::string> also_registered;
};

struct ImageAddResult {
  std::string name;
  image_id_t image_id = 0;
  int width = 0;
  int height = 0;
  int num_keypoints = 0;
  double extraction_s = 0.0;  // SIFT time
};

enum class AdjustScope {
  kLocal,   // the newest registered shot and its most co-visible neighbours (in process)
  kGlobal,  // every pose and point (in process)
  kColmap,  // COLMAP's bundle_adjuster over the whole model (the reference; seconds), e.g. at the end
};

// Step timings of the engine, cumulative since Begin (seconds).
struct SfmTimings {
  double extraction_s = 0.0;
  double matching_s = 0.0;
  double verification_s = 0.0;
  double registration_s = 0.0;
  double triangulation_s = 0.0;
  double local_ba_s = 0.0;
  double global_ba_s = 0.0;
  double database_s = 0.0;
};

class IncrementalSfm {
 public:
  explicit IncrementalSfm(IncrementalSfmOptions options);
  ~IncrementalSfm();
  IncrementalSfm(const IncrementalSfm&) = delete;
  IncrementalSfm& operator=(const IncrementalSfm&) = delete;

  // Creates the workspace and its COLMAP database. kFailedPrecondition when
  // called twice or the workspace already has a database.
  Status Begin();

  // Reads the shot and extracts its features into memory and the database.
  // kNotFound / kCorrupt for unreadable files, kInvalidArgument for a name
  // already added or a size that differs from the first shot's. The shot is
  // named `image_name` when given, else by its path (see image_root).
  StatusOr<ImageAddResult> AddImage(const std::string& image_path, const std::string& image_name = "");

  // Matches `name` with each partner (names of added shots) and verifies the
  // pairs; pairs matched before are skipped. kNotFound names an unknown shot.
  // kGuidedByPoses: a pair of two registered shots compares only keypoints
  // near each other's epipolar lines under their poses (far cheaper than the
  // full comparison; other pairs are matched in full).
  enum class Matching { kFull, kGuidedByPoses };
  Status Match(const std::string& name, const std::vector<std::string>& partner_names,
               Matching matching = Matching::kFull);

  // Places the shot: with no model yet, tries to start one from it and the
  // earlier shot it matched best with enough baseline; else registers it in
  // the model by PnP against the 3D points its matched partners see, or, with
  // too few of those, from its verified pair with a registered shot (see
  // pair_extension_min_inliers). A shot of options.known_poses is placed at
  // its known pose instead (kRegistered, "placed at its known pose"; it needs
  // no partner). An outcome that is not an error is a RegisterResult; errors are Status.
  StatusOr<RegisterResult> RegisterNext(const std::string& name);

  // Added shots most similar to `name` by image retrieval (retrieval.h) that
  // it was not matched with yet, best first, at most `max_results`; only
  // registered ones when `registered_only`. Empty for an unknown name.
  std::vector<std::string> Retrieve(const std::string& name, int max_results, bool registered_only) const;

  // Triangulates new points from the matches of recently registered shots
  // with registered partners (and pairs matched since), extends and merges tracks.
  Status Triangulate();

  // Bundle adjustment of the given scope, then filtering of observations
  // with large errors and of points with small triangulation angles. On
  // failure the model is unchanged (for kColmap: the command and the log
  // tail are in the Status, the workspace keeps the model from before).
  Status Adjust(AdjustScope scope);

  // Removes a shot (a rejected one) from the model, the database and all
  // later matching; its points lose its observations.
  Status Remove(const std::string& name);

  // Writes the model (registered shots only) as COLMAP cameras/images/points3D.
  Status WriteModel(const std::string& dir, ModelFormat format) const;

  // The current model: cameras, registered images (named as the input
  // files, ids as in the database), points3D with tracks.
  const SparseModel& model() const { return model_; }
  bool HasModel() const { return !model_.images.empty(); }
  int NumRegistered() const { return static_cast<int>(model_.images.size()); }
  // Statistics of an added shot (empty statistics for an unknown name).
  ShotMatchStatistics StatsFor(const std::string& name) const;
  // Features of an added shot by image id (nullptr when unknown): keypoints
  // and descriptors the model's points2D index into, for live localization.
  const SiftFeatures* FeaturesOf(image_id_t image_id) const;
  // Added shots that are not in the model, in the order they were added.
  std::vector<std::string> UnregisteredImages() const;
  // Registered shots, in the order they were added.
  std::vector<std::string> RegisteredImages() const;
  // True when options.global_ba_every registrations happened since the last
  // global adjustment.
  bool GlobalAdjustDue() const;
  // Path of the COLMAP database.
  std::string DatabasePath() const;
  const SfmTimings& timings() const { return timings_; }
  // The intrinsics the engine started with and has now, and how far the
  // focal moved (self-calibration).
  IntrinsicsReport Intrinsics() const;
  // Whether the current model can be trusted (track lengths, triangulation
  // angles, focal change; see recon/sfm/model_quality.h).
  ModelQuality Quality(const ModelQualityOptions& options = ModelQualityOptions()) const;
  const IncrementalSfmOptions& options() const { return options_; }

 private:
  struct Shot;
  struct Pair;

  Shot* FindShot(const std::string& name);
  const Shot* FindShot(const std::string& name) const;
  Pair* FindPair(image_id_t a, image_id_t b);
  const Pair* FindPair(image_id_t a, image_id_t b) const;
  // The matches of a pair oriented from `from` to the other image.
  std::vector<FeatureMatch> OrientedInliers(const Pair& pair, image_id_t from) const;
  ShotMatchStatistics ComputeStats(const Shot& shot) const;
  Status SetCamera(int width, int height, const std::string& image_path);
  // The camera of a shot with a known pose: camera 1 when it is the first
  // camera, else an existing known camera with the same intrinsics, else a new one.
  StatusOr<camera_id_t> KnownCamera(const CameraIntrinsics& intrinsics);
  const CameraIntrinsics& CameraOf(const Shot& shot) const;
  // The pose of a shot when it is known before registration or registered.
  std::optional<Rigid3d> PoseOf(const Shot& shot) const;
  int NumKnownRegistered() const;
  void UpdateNormalized(Shot* shot) const;
  StatusOr<RegisterResult> TryInitialize(Shot* shot);
  // Median triangulation angle, homography ratio and well-placed points of a
  // verified pair (cached in the pair; the lower id is the reference).
  struct InitStats;
  const InitStats& InitStatsOf(Pair* pair) const;
  bool InitQualifies(const InitStats& stats, int min_inliers, double min_angle_deg) const;
  // COLMAP's initial pair search among the unregistered shots (nullptr when none qualifies).
  Pair* FindInitialPair(int min_inliers, double min_angle_deg);
  // Starts the model from a pair: its lower id at the origin, unit baseline.
  Status StartModel(Pair* pair);
  StatusOr<RegisterResult> TryRegister(Shot* shot);
  // The pose of `shot` from its best verified pair with a registered shot and
  // the baseline length that most `correspondences` (feature, point) agree
  // with; nullopt when no pair qualifies. `agreeing` gets those correspondences.
  std::optional<Rigid3d> PoseFromPair(const Shot& shot,
                                      const std::vector<std::pair<uint32_t, point3D_id_t>>& correspondences,
                                      std::vector<int>* agreeing, std::string* partner_name) const;
  void AddToModel(Shot* shot, const Rigid3d& cam_from_world);
  // AddToModel, then one observation per feature for the `inliers` of `correspondences`.
  void AddWithObservations(Shot* shot, const Rigid3d& cam_from_world,
                           const std::vector<std::pair<uint32_t, point3D_id_t>>& correspondences,
                           const std::vector<int>& inliers);
  point3D_id_t AddPoint(const Eigen::Vector3d& xyz, const std::vector<TrackElement>& track);
  void AddObservation(point3D_id_t point_id, image_id_t image_id, uint32_t point2D_idx);
  void DeleteObservation(image_id_t image_id, uint32_t point2D_idx);
  void DeletePoint(point3D_id_t point_id);
  bool ImageObserves(image_id_t image_id, point3D_id_t point_id) const;
  bool TryMergePoints(point3D_id_t keep, point3D_id_t merge);
  void TriangulatePair(image_id_t image_id1, image_id_t image_id2);
  double ObservationError(image_id_t image_id, uint32_t point2D_idx, const Eigen::Vector3d& xyz) const;
  // Filters observations and points of `points` (all when empty and `all`).
  int FilterPoints(const std::set<point3D_id_t>& points, bool all);
  void UpdatePointError(point3D_id_t point_id);
  Status AdjustInProcess(AdjustScope scope);
  Status AdjustWithColmap();
  void ChooseGauge();
  // True once the registered shots constrain unknown intrinsics (see SelfCalibrationOptions).
  bool SelfCalibrationDue();
  void Progress(const std::string& line) const;

  IncrementalSfmOptions options_;
  bool begun_ = false;
  std::unique_ptr<SfmDatabase> database_;
  // Added shots by image id (ids in adding order, as in the database).
  std::map<image_id_t, std::unique_ptr<Shot>> shots_;
  std::map<std::string, image_id_t> ids_by_name_;
  std::map<std::pair<image_id_t, image_id_t>, std::unique_ptr<Pair>> pairs_;
  SparseModel model_;
  CameraIntrinsics camera_;
  bool camera_known_ = false;  // set from options or the first shot
  // Cameras of known poses: never refined. Camera 1 is among them when the first shot had a known pose.
  std::set<camera_id_t> fixed_cameras_;
  camera_id_t next_camera_id_ = 2;
  CameraIntrinsics prior_camera_;   // camera_ as first set (the prior of self-calibration)
  bool intrinsics_refined_ = false;  // self-calibrated in at least one global adjustment
  bool self_calibration_due_ = false;  // sticky: the views have constrained the intrinsics once
  image_id_t next_image_id_ = 1;
  point3D_id_t next_point3D_id_ = 1;
  // Pairs of registered shots not triangulated yet.
  std::set<std::pair<image_id_t, image_id_t>> pending_pairs_;
  image_id_t last_registered_ = 0;
  int registrations_since_global_ = 0;
  image_id_t gauge_pose_image_ = 0;
  image_id_t gauge_scale_image_ = 0;
  SfmTimings timings_;
  std::unique_ptr<ImageRetrieval> retrieval_;
};

}  // namespace viewsphere
