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
# Exports read back by colmap model_converter, Open3D, the Khronos glTF validator
# (node, gltf_validator below) and a JSON parser; bad inputs; the CLI end to end.
viewsphere_add_test(model_export_test
  SOURCES export_test.cc
  LIBS viewsphere_recon_measure viewsphere_fixtures_session Open3D::Open3D
  TIMEOUT 120
  CLI)
# The Khronos glTF validator that model_export_test runs on the .gltf and .glb:
# `npm ci` of tests/gltf's pinned package-lock.json into BUILD/tests/gltf
# (tests/gltf/install.cmake; a failed install fails the test, never skips it).
if(VIEWSPHERE_BUILD_TESTS)
  set(gltf_tools "${PROJECT_SOURCE_DIR}/tests/gltf")
  set(gltf_install "${PROJECT_BINARY_DIR}/tests/gltf")
  add_custom_command(
    OUTPUT "${gltf_install}/install.stamp"
    COMMAND "${CMAKE_COMMAND}" "-DSOURCE_DIR=${gltf_tools}" "-DINSTALL_DIR=${gltf_install}" -P "${gltf_tools}/install.cmake"
    DEPENDS "${gltf_tools}/package.json" "${gltf_tools}/package-lock.json" "${gltf_tools}/install.cmake"
    COMMENT "npm ci: the Khronos glTF validator into ${gltf_install}"
    VERBATIM)
  add_custom_target(gltf_validator DEPENDS "${gltf_install}/install.stamp")
  add_dependencies(model_export_test gltf_validator)
endif()
