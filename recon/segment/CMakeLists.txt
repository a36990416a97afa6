# recon/segment/: object masks for every registered shot (SESSION/masks/, the
# folder `hull` and `dense` read). An automatic first guess (the object
# volume and the sparse points projected into the shot seed OpenCV's GrabCut)
# and seed 004's interactive co-segmentation: strokes on some shots, SLIC
# superpixels, one colour model learnt from the strokes of all shots, one
# Boost.Graph max-flow per shot. See docs/segment.md.
# May include: capture/, recon/sfm/.
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs ml ximgproc)
# Boost.Graph's boykov_kolmogorov_max_flow (header-only).
find_package(Boost 1.74 REQUIRED)
add_library(viewsphere_recon_segment STATIC
  auto_segment.cc
  co_segment.cc
  mask_iou.cc
  session.cc
  strokes.cc
  support.cc)
target_link_libraries(viewsphere_recon_segment
  PUBLIC viewsphere_recon_sfm opencv_core opencv_imgproc
  PRIVATE Boost::boost nlohmann_json::nlohmann_json opencv_imgcodecs opencv_ml opencv_ximgproc)

# On a rendered session of the plain object with the renderer's masks: the
# automatic masks' IoU, strokes on one shot raising the IoU of the others,
# the session step's output and its bad inputs.
viewsphere_add_test(segment_test
  SOURCES segment_test.cc
  LIBS viewsphere_recon_segment viewsphere_fixtures_session nlohmann_json::nlohmann_json opencv_imgcodecs
  TIMEOUT 300
  LABELS segment)
# `viewsphere segment` end to end, then `viewsphere hull` on its masks.
viewsphere_add_test(segment_session_test
  SOURCES session_test.cc
  LIBS viewsphere_recon_segment viewsphere_fixtures_session nlohmann_json::nlohmann_json opencv_imgcodecs
  TIMEOUT 300
  LABELS segment
  CLI)
