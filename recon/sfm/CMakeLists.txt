# recon/sfm/: the incremental SfM engine. Per-shot work in process (OpenCV
# SIFT, matching, essential-matrix and PnP RANSAC, triangulation, Ceres bundle
# adjustment) into a COLMAP database and model; COLMAP's CLI for the reference
# BA; the live localizer; the session's model and object volume.
# May include: capture/. The first room of recon.
find_package(Ceres REQUIRED)

add_library(viewsphere_recon_sfm STATIC
  colmap_runner.cc
  colmap_database.cc
  colmap_model.cc
  known_poses.cc
  object_volume.cc
  session_model.cc
  incremental_sfm.cc
  bundle.cc
  camera.cc
  database.cc
  eval.cc
  features.cc
  geometry.cc
  live_localizer.cc
  retrieval.cc
  model_quality.cc)
target_link_libraries(viewsphere_recon_sfm
  PUBLIC viewsphere_capture Eigen3::Eigen
  PRIVATE Ceres::ceres SQLite::SQLite3 nlohmann_json::nlohmann_json)

# Runner outcomes with fake colmap scripts; the database reader and the EXIF
# focal prior against the real colmap 3.8.
viewsphere_add_test(recon_colmap_test
  SOURCES colmap_runner_test.cc colmap_database_test.cc
  LIBS viewsphere_recon_sfm SQLite::SQLite3
  TIMEOUT 120)
# COLMAP binary/text models, checked against the real `colmap model_converter`.
viewsphere_add_test(recon_colmap_model_test
  SOURCES colmap_model_test.cc
  LIBS viewsphere_recon_sfm
  TIMEOUT 120)
# Building blocks on synthetic data and one real image pair (seconds).
viewsphere_add_test(sfm_geometry_test
  SOURCES geometry_test.cc
  LIBS viewsphere_recon_sfm
  TIMEOUT 60)
# SIFT keypoint convention and bias, guided matching (one real image pair).
viewsphere_add_test(sfm_features_test
  SOURCES features_test.cc
  LIBS viewsphere_recon_sfm
  TIMEOUT 60)
# The engine on templeSparseRing with the ground truth, its outcomes and
# colmap failures (fake colmap scripts on PATH), and COLMAP reading its output.
viewsphere_add_test(incremental_sfm_test
  SOURCES incremental_sfm_test.cc
  LIBS viewsphere_recon_sfm
  TIMEOUT 240)
# Bag-of-words retrieval on templeSparseRing with the ground truth (true
# neighbours rank high, another object's views rank low).
viewsphere_add_test(retrieval_test
  SOURCES retrieval_test.cc
  LIBS viewsphere_recon_sfm
  TIMEOUT 120)
# Initial pair search and the lowered-angle fallback on a synthetic ring with
# 7.5° steps (consecutive pairs below the 8° initial angle).
viewsphere_add_test(sfm_initial_pair_test
  SOURCES initial_pair_test.cc
  LIBS viewsphere_recon_sfm viewsphere_fixtures
  TIMEOUT 240)
# Self-calibration on a ring of synthetic renders with an EXIF focal prior 10 %
# off, calibrated intrinsics kept bit-identical, and the model-quality check.
viewsphere_add_test(sfm_self_calibration_test
  SOURCES self_calibration_test.cc
  LIBS viewsphere_recon_sfm viewsphere_fixtures
  TIMEOUT 240)
# A ring of synthetic renders through the engine: a held-out frame localized
# like the engine registers it, negatives, Update racing Localize, bad input.
viewsphere_add_test(live_localizer_test
  SOURCES live_localizer_test.cc
  LIBS viewsphere_recon_sfm viewsphere_fixtures
  TIMEOUT 120)
# Known camera poses: the COLMAP model reader's checks (each naming the file),
# a synthetic ring placed at its true poses (bit-identical through every
# adjustment, points on the true surface), the Middlebury dino ring with its
# ground-truth cameras.
viewsphere_add_test(sfm_known_poses_test
  SOURCES known_poses_test.cc
  LIBS viewsphere_recon_sfm viewsphere_fixtures
  TIMEOUT 240)
