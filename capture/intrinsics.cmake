# intrinsics: camera models, EXIF focal priors, calibration files, and board
# calibration (chessboard / ChArUco) for `viewsphere calibrate`.
target_sources(viewsphere_capture PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/intrinsics.cc
  ${CMAKE_CURRENT_LIST_DIR}/calibration.cc)

viewsphere_add_test(intrinsics_test
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/intrinsics_test.cc
  LIBS viewsphere_capture
  TIMEOUT 60)
viewsphere_add_test(calibration_test
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/calibration_test.cc
  LIBS viewsphere_capture
  TIMEOUT 120)
# End to end: `viewsphere calibrate --camera folder:DIR` on rendered boards.
viewsphere_add_test(calibrate_cli_test
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/calibrate_cli_test.cc
  LIBS viewsphere_capture
  TIMEOUT 120
  CLI)
