# tests/fuzz/: libFuzzer harnesses of the parsers of user-visible inputs, one
# <name>_fuzz.cc each (docs/testing.md, section Fuzzing).
#   - With VIEWSPHERE_FUZZ (clang; scripts/fuzz.sh builds build-fuzz/): the
#     harness links libFuzzer's main, target <name>_fuzz.
#   - In every other build: it links replay_main.cc and ctest
#     fuzz.replay.<name> replays fixtures/fuzz/<name>/ (the seed corpus and
#     its regressions/ folder, every crash ever found).

# viewsphere_add_fuzzer(NAME LIBS ...): tests/fuzz/NAME_fuzz.cc.
function(viewsphere_add_fuzzer name)
  cmake_parse_arguments(ARG "" "" "LIBS;DEFINITIONS" ${ARGN})
  if(VIEWSPHERE_FUZZ)
    add_executable(${name}_fuzz ${name}_fuzz.cc)
    target_link_options(${name}_fuzz PRIVATE -fsanitize=fuzzer)
    target_compile_definitions(${name}_fuzz PRIVATE ${ARG_DEFINITIONS})
  elseif(VIEWSPHERE_BUILD_TESTS)
    add_executable(${name}_fuzz ${name}_fuzz.cc replay_main.cc)
    add_test(NAME fuzz.replay.${name}
      COMMAND ${name}_fuzz ${PROJECT_SOURCE_DIR}/fixtures/fuzz/${name})
    set_tests_properties(fuzz.replay.${name} PROPERTIES TIMEOUT 120 LABELS fuzz)
  else()
    return()
  endif()
  target_link_libraries(${name}_fuzz PRIVATE ${ARG_LIBS})
endfunction()

# The reader catches std::exception around Exiv2. To look for inputs that
# make Exiv2 throw something other than an Exiv2::AnyError, a fuzz build with
# this option has exif_fuzz abort on one (leave the known one,
# fixtures/fuzz/exif/regressions/, out of its corpus).
option(VIEWSPHERE_FUZZ_EXIV2_HUNT "exif_fuzz aborts on a non-Exiv2::AnyError exception (with VIEWSPHERE_FUZZ)" OFF)
set(_vs_exif_definitions "")
if(VIEWSPHERE_FUZZ_EXIV2_HUNT)
  set(_vs_exif_definitions VIEWSPHERE_FUZZ_EXIV2_HUNT)
endif()
viewsphere_add_fuzzer(exif LIBS viewsphere_capture PkgConfig::EXIV2 DEFINITIONS ${_vs_exif_definitions})
viewsphere_add_fuzzer(image_header LIBS viewsphere_capture)
viewsphere_add_fuzzer(session_json LIBS viewsphere_capture)
viewsphere_add_fuzzer(journal LIBS viewsphere_capture)
viewsphere_add_fuzzer(edits LIBS viewsphere_recon_cloud)
viewsphere_add_fuzzer(colmap_model LIBS viewsphere_recon_sfm)
viewsphere_add_fuzzer(ply LIBS viewsphere_recon_cloud Open3D::Open3D)

# Writes the seed corpora of fixtures/fuzz/ with the project's own writers
# (fixtures/fuzz/make_seeds.sh builds and runs it).
if(VIEWSPHERE_BUILD_TESTS AND NOT VIEWSPHERE_FUZZ)
  add_executable(fuzz_make_seeds make_seeds.cc)
  target_link_libraries(fuzz_make_seeds PRIVATE viewsphere_capture viewsphere_recon_cloud Open3D::Open3D
    PkgConfig::EXIV2)
endif()
