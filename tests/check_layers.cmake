# The include rules of docs/architecture.md, checked on every source file:
#   cmake -DSOURCE_DIR=<repo> [-DMIN_FILES=N] -P tests/check_layers.cmake
# Fails (non-zero exit) naming each file and include that breaks a rule.
# Each room lists the rooms its code may include (besides itself); test code
# (*_test.cc, *test_util.h, test_layouts.*) may also include fixtures/ and tests/.
cmake_minimum_required(VERSION 3.25)
if(NOT SOURCE_DIR)
  message(FATAL_ERROR "check_layers: pass -DSOURCE_DIR=<repository root>")
endif()

# room -> rooms it may include. Listed most specific first.
set(rooms
  capture
  fixtures_session
  fixtures
  recon/sfm
  recon/cloud
  recon/segment
  recon/dense
  recon/hull
  recon/measure
  guidance
  ui/session
  ui/cli
  ui/gui
  bench
  tests)
set(allow_capture          capture)
# The synthetic sessions write recon's model, and fixtures' tests check the
# synthetic world against COLMAP; the rest of fixtures is capture only.
set(allow_fixtures_session capture fixtures recon/sfm)
set(allow_fixtures         capture fixtures)
set(allow_recon/sfm        capture recon/sfm)
set(allow_recon/cloud      capture recon/sfm recon/cloud)
set(allow_recon/segment    capture recon/sfm recon/segment)
set(allow_recon/dense      capture recon/sfm recon/cloud recon/segment recon/dense)
set(allow_recon/hull       capture recon/sfm recon/cloud recon/segment recon/dense recon/hull)
set(allow_recon/measure    capture recon/sfm recon/cloud recon/segment recon/dense recon/hull recon/measure)
set(allow_guidance         capture recon/sfm guidance)
set(allow_ui/session       capture recon fixtures guidance ui/session)
set(allow_ui/cli           capture recon fixtures guidance ui/session ui/gui ui/cli)
set(allow_ui/gui           capture recon fixtures guidance ui/session ui/gui)
set(allow_bench            capture recon fixtures guidance bench)
set(allow_tests            capture recon fixtures guidance ui/session tests)

file(GLOB_RECURSE sources RELATIVE "${SOURCE_DIR}"
  "${SOURCE_DIR}/capture/*.h" "${SOURCE_DIR}/capture/*.cc"
  "${SOURCE_DIR}/fixtures/*.h" "${SOURCE_DIR}/fixtures/*.cc"
  "${SOURCE_DIR}/recon/*.h" "${SOURCE_DIR}/recon/*.cc"
  "${SOURCE_DIR}/guidance/*.h" "${SOURCE_DIR}/guidance/*.cc"
  "${SOURCE_DIR}/ui/*.h" "${SOURCE_DIR}/ui/*.cc"
  "${SOURCE_DIR}/bench/*.h" "${SOURCE_DIR}/bench/*.cc"
  "${SOURCE_DIR}/tests/*.h" "${SOURCE_DIR}/tests/*.cc")

set(violations 0)
set(checked 0)
foreach(source IN LISTS sources)
  # The room of the file.
  set(room "")
  if(source MATCHES "^fixtures/(synthetic_(session|sfm_check)|.*_test\\.cc$)")
    set(room fixtures_session)
  else()
    foreach(candidate IN LISTS rooms)
      if(source MATCHES "^${candidate}/")
        set(room ${candidate})
        break()
      endif()
    endforeach()
  endif()
  if(room STREQUAL "")
    message(NOTICE "check_layers: ${source} is in no room of docs/architecture.md; add it to tests/check_layers.cmake")
    math(EXPR violations "${violations} + 1")
    continue()
  endif()
  set(allowed ${allow_${room}})
  if(source MATCHES "(_test\\.cc|test_util\\.h|test_layouts\\.(h|cc))$")
    list(APPEND allowed fixtures tests)
  endif()

  file(STRINGS "${SOURCE_DIR}/${source}" includes REGEX "^[ \t]*#[ \t]*include[ \t]+\"")
  foreach(line IN LISTS includes)
    string(REGEX REPLACE "^[ \t]*#[ \t]*include[ \t]+\"([^\"]+)\".*$" "\\1" header "${line}")
    if(NOT header MATCHES "/")
      message(NOTICE "check_layers: ${source}: #include \"${header}\" has no room prefix (write \"<room>/${header}\")")
      math(EXPR violations "${violations} + 1")
      continue()
    endif()
    set(ok FALSE)
    foreach(prefix IN LISTS allowed)
      if(header MATCHES "^${prefix}/")
        set(ok TRUE)
        break()
      endif()
    endforeach()
    if(NOT ok)
      message(NOTICE "check_layers: ${source} (room ${room}) includes \"${header}\"; it may include only: ${allowed}")
      math(EXPR violations "${violations} + 1")
    endif()
  endforeach()
  math(EXPR checked "${checked} + 1")
endforeach()

if(NOT MIN_FILES)
  set(MIN_FILES 100)
endif()
if(checked LESS MIN_FILES)
  message(FATAL_ERROR "check_layers: only ${checked} source files found under ${SOURCE_DIR}: wrong SOURCE_DIR?")
endif()
if(violations GREATER 0)
  message(FATAL_ERROR "check_layers: ${violations} include(s) break the layer rules (docs/architecture.md)")
endif()
message(STATUS "check_layers: ${checked} files follow the layer rules")
