# recon/hull/: shape from silhouettes. The octree visual hull of seed 004 from
# object masks and the model's cameras, and its watertight mesh (Open3D's
# marching cubes). See docs/hull.md.
# May include: capture/, recon/sfm/, recon/cloud/ (PLY output).
add_library(viewsphere_recon_hull STATIC
  visual_hull.cc
  session.cc)
target_link_libraries(viewsphere_recon_hull
  PUBLIC viewsphere_recon_sfm viewsphere_recon_cloud opencv_core opencv_imgproc
  PRIVATE Open3D::Open3D nlohmann_json::nlohmann_json opencv_imgcodecs)

# Known answers: a sphere and a cube seen by 28 synthetic cameras, against
# the analytic hull of their silhouettes.
viewsphere_add_test(hull_test
  SOURCES visual_hull_test.cc
  LIBS viewsphere_recon_hull
  TIMEOUT 120
  LABELS hull)
# `viewsphere hull` on a rendered session with the renderer's masks, and its
# bad inputs.
viewsphere_add_test(hull_session_test
  SOURCES session_test.cc
  LIBS viewsphere_recon_hull viewsphere_fixtures_session
  TIMEOUT 300
  LABELS hull
  CLI)
