# guidance/: object frame, certainty icosahedron, hints, examinations, triage,
# pair selection: pure geometry on capture/ types. The capture loop
# (capture_loop, shot_worker) drives recon/'s SfM engine with it. Never
# includes ui/ or fixtures/.
add_library(viewsphere_guidance STATIC
  object_frame.cc
  icosahedron.cc
  hints.cc
  examination.cc
  triage.cc
  pair_selection.cc
  guidance.cc
  auto_shoot.cc
  live_feedback.cc
  capture_loop.cc
  shot_worker.cc
)
target_link_libraries(viewsphere_guidance PUBLIC viewsphere_capture viewsphere_recon_sfm Eigen3::Eigen)

viewsphere_add_test(guidance_test
  SOURCES
    test_layouts.cc
    object_frame_test.cc
    icosahedron_test.cc
    hints_test.cc
    examination_test.cc
    triage_test.cc
    pair_selection_test.cc
    guidance_test.cc
    auto_shoot_test.cc
  LIBS viewsphere_guidance
  TIMEOUT 60)

# The capture screen's live feedback on synthesized frames and poses (fast).
viewsphere_add_test(live_feedback_test
  SOURCES live_feedback_test.cc
  LIBS viewsphere_guidance
  TIMEOUT 60)

# The capture loop on rendered shots through the real SfM engine.
viewsphere_add_test(capture_loop_test
  SOURCES capture_loop_test.cc
  LIBS viewsphere_guidance viewsphere_fixtures
  TIMEOUT 180)

# Replays of templeSparseRing shuffled and with every second file removed, and
# of half of snowmiku (retrieval partners, COLMAP-style initial pair search),
# against the reference poses (minutes on a loaded machine).
viewsphere_add_test(unordered_replay_test
  SOURCES unordered_replay_test.cc
  LIBS viewsphere_guidance
  TIMEOUT 900)
