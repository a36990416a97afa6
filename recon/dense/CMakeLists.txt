# recon/dense/: multi-view stereo SESSION/model -> SESSION/dense/fused.ply.
# CPU PatchMatch (or COLMAP's CUDA patch_match_stereo when available),
# geometric consistency, fusion, COLMAP dense workspace. See docs/dense.md.
# May include: capture/, recon/sfm/, recon/cloud/ (PLY output).
add_library(viewsphere_recon_dense STATIC
  depth_map_io.cc
  fusion.cc
  patch_match.cc
  reconstruction.cc
  view_selection.cc)
target_link_libraries(viewsphere_recon_dense
  PUBLIC viewsphere_recon_sfm viewsphere_recon_cloud
  PRIVATE Open3D::Open3D)
# The PatchMatch inner loop is the dense step's time: optimise it fully
# whatever the build type (no -ffast-math: the NaN/range checks must hold).
set_source_files_properties(patch_match.cc PROPERTIES COMPILE_OPTIONS "-O3")

# COLMAP array and PLY I/O, view selection, PatchMatch depth against the
# renderer's ground truth, fusion accuracy on the synthetic world.
viewsphere_add_test(dense_test
  SOURCES steps_test.cc
  LIBS viewsphere_recon_dense viewsphere_fixtures_session
  TIMEOUT 120
  LABELS dense)
# The whole step on a session: `viewsphere dense` end to end, the real
# `colmap stereo_fusion` on our workspace, the CUDA path with a fake colmap,
# and bad inputs.
viewsphere_add_test(dense_session_test
  SOURCES session_test.cc
  LIBS viewsphere_recon_dense viewsphere_fixtures_session
  TIMEOUT 120
  LABELS dense
  CLI)
