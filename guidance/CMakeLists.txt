# guidance/: object frame, certainty icosahedron, hints, examinations, triage,
# pair selection. Pure geometry: depends on capture/ types only (no recon/,
# ui/, fixtures/, COLMAP or UI).
add_library(viewsphere_guidance STATIC
  object_frame.cc
  icosahedron.cc
  hints.cc
  examination.cc
  triage.cc
  pair_selection.cc
  guidance.cc
)
target_link_libraries(viewsphere_guidance PUBLIC viewsphere_capture Eigen3::Eigen)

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
  LIBS viewsphere_guidance
  TIMEOUT 60)
