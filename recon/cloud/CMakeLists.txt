# recon/cloud/: point clouds and surfaces. PLY I/O, the automatic cleanup and
# the manual edit list of the dense cloud, the cleaned cloud of a session, and
# the surface (screened Poisson, density trim, image colours). Open3D does the
# neighbour searches, outliers, RANSAC, clustering and Poisson; Embree the ray casts.
# May include: capture/, recon/sfm/.
# GLOBAL: the imported target must be visible wherever these rooms are linked
# (ui/, tests/, bench/), not only in this directory.
find_package(Open3D REQUIRED GLOBAL)
# Ray casts (occlusion of the mesh's colours) through Embree itself: Open3D's
# RaycastingScene hits nothing with Debian's Embree (recon/cloud/raycaster.h).
find_package(embree 3 REQUIRED)

add_library(viewsphere_recon_cloud STATIC
  ply.cc
  cleanup.cc
  edits.cc
  raycaster.cc
  session.cc
  surface_mesh.cc)
target_link_libraries(viewsphere_recon_cloud
  PUBLIC viewsphere_recon_sfm Open3D::Open3D opencv_core
  PRIVATE embree nlohmann_json::nlohmann_json opencv_imgproc opencv_imgcodecs)

# Segment queries on meshes (the colours' occlusion test), and the Open3D
# defect it replaces.
viewsphere_add_test(cloud_raycaster_test
  SOURCES raycaster_test.cc
  LIBS viewsphere_recon_cloud opencv_imgcodecs
  TIMEOUT 60)
# Automatic cleanup on a labelled synthetic-world cloud in a session's gauge.
viewsphere_add_test(cloud_cleanup_test
  SOURCES cleanup_test.cc
  LIBS viewsphere_fixtures_session viewsphere_recon_cloud
  TIMEOUT 120)
# Manual edits on constructed clouds (and masks), the edit-list JSON and the PLY writer.
viewsphere_add_test(cloud_edits_test
  SOURCES edits_test.cc
  LIBS viewsphere_recon_cloud opencv_imgcodecs
  TIMEOUT 60)
# Poisson surfaces of a sphere and the synthetic object against the truth.
viewsphere_add_test(surface_mesh_test
  SOURCES surface_mesh_test.cc
  LIBS viewsphere_recon_cloud viewsphere_fixtures
  TIMEOUT 120)
# `viewsphere clean` / `mesh` end to end on a synthetic session, bad inputs.
viewsphere_add_test(cloud_e2e_test
  SOURCES e2e_test.cc
  LIBS viewsphere_fixtures_session viewsphere_recon_cloud opencv_imgcodecs
  TIMEOUT 180
  CLI)
