# recon/hull/: shape from silhouettes. The octree visual hull of seed 004 from
# object masks and the model's cameras, the photo hull of seed 003 (voxel
# colouring), the plausible points of seed 000 (holes of the dense cloud
# filled), and their watertight meshes (Open3D's marching cubes). See docs/hull.md.
# May include: capture/, recon/sfm/, recon/cloud/ (PLY output), recon/segment/
# (where the support is), recon/dense/ (the dense depth maps the plausible points read).
add_library(viewsphere_recon_hull STATIC
  hull_camera.cc
  mask_consistency.cc
  visual_hull.cc
  photo_hull.cc
  plausible_points.cc
  session.cc)
target_link_libraries(viewsphere_recon_hull
  PUBLIC viewsphere_recon_sfm viewsphere_recon_cloud viewsphere_recon_segment viewsphere_recon_dense opencv_core opencv_imgproc
  PRIVATE Open3D::Open3D nlohmann_json::nlohmann_json opencv_imgcodecs)

# Known answers: a sphere and a cube seen by 28 synthetic cameras, against
# the analytic hull of their silhouettes.
viewsphere_add_test(hull_test
  SOURCES visual_hull_test.cc
  LIBS viewsphere_recon_hull
  TIMEOUT 120
  LABELS hull)
# A wrong mask among right ones is named (leave-one-out hulls of a sphere).
viewsphere_add_test(mask_consistency_test
  SOURCES mask_consistency_test.cc
  LIBS viewsphere_recon_hull opencv_imgproc
  TIMEOUT 120
  LABELS hull)
# Known answers for the photo hull: a textured box with a pit the silhouettes
# cannot see, 24 rendered views.
viewsphere_add_test(photo_hull_test
  SOURCES photo_hull_test.cc
  LIBS viewsphere_recon_hull Open3D::Open3D opencv_imgproc
  TIMEOUT 300
  LABELS hull)
# Known answers for the plausible points: a textured sphere's dense cloud with
# a hole, 24 rendered views with depth maps.
viewsphere_add_test(plausible_points_test
  SOURCES plausible_points_test.cc
  LIBS viewsphere_recon_hull Open3D::Open3D opencv_imgproc
  TIMEOUT 300
  LABELS hull)
# `viewsphere hull` on a rendered session with the renderer's masks, and its
# bad inputs.
viewsphere_add_test(hull_session_test
  SOURCES session_test.cc
  LIBS viewsphere_recon_hull viewsphere_fixtures_session opencv_imgproc
  TIMEOUT 300
  LABELS hull
  CLI)
