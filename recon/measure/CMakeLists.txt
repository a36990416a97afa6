# recon/measure/: the model's metric scale (EXIF eq. 1 of seed 002, ArUco
# markers, a reference length), the object's dimensions, and exports (COLMAP,
# PLY, OBJ, glTF, nerfstudio). See docs/measure.md.
# May include: capture/, recon/sfm/, recon/cloud/, recon/dense/.
add_library(viewsphere_recon_measure STATIC
  scale.cc
  measure.cc
  export.cc)
target_link_libraries(viewsphere_recon_measure
  PUBLIC viewsphere_recon_sfm viewsphere_recon_cloud
  PRIVATE Open3D::Open3D nlohmann_json::nlohmann_json)

# Eq. 1 by hand, markers on a synthetic session, reference lengths, dimensions
# against the synthetic truth, bad inputs.
viewsphere_add_test(measure_test
  SOURCES scale_test.cc measure_test.cc
  LIBS viewsphere_recon_measure viewsphere_fixtures_session Open3D::Open3D
  TIMEOUT 120)
# Exports read back by colmap model_converter, Open3D and a JSON parser; the CLI end to end.
viewsphere_add_test(model_export_test
  SOURCES export_test.cc
  LIBS viewsphere_recon_measure viewsphere_fixtures_session Open3D::Open3D
  TIMEOUT 120
  CLI)
