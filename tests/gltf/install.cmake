# Installs the Khronos glTF validator pinned in package.json/package-lock.json
# into INSTALL_DIR/node_modules with `npm ci` (the npm registry; the project's
# only npm dependency, used by model_export_test through validate.js):
#   cmake -DSOURCE_DIR=<repo>/tests/gltf -DINSTALL_DIR=<build>/tests/gltf -P install.cmake
# Never fails the build: when npm is missing or `npm ci` fails it says so,
# leaves INSTALL_DIR/npm.log and no install.stamp (so the next build tries
# again), and the export test that needs the validator fails, naming the log.
cmake_minimum_required(VERSION 3.25)
foreach(var SOURCE_DIR INSTALL_DIR)
  if(NOT ${var})
    message(FATAL_ERROR "install.cmake: pass -D${var}=...")
  endif()
endforeach()
file(MAKE_DIRECTORY "${INSTALL_DIR}")
file(REMOVE "${INSTALL_DIR}/install.stamp")
configure_file("${SOURCE_DIR}/package.json" "${INSTALL_DIR}/package.json" COPYONLY)
configure_file("${SOURCE_DIR}/package-lock.json" "${INSTALL_DIR}/package-lock.json" COPYONLY)
find_program(NPM npm)
if(NOT NPM)
  file(WRITE "${INSTALL_DIR}/npm.log" "npm not found on PATH: install Node.js with npm (scripts/packages.txt)\n")
  message(WARNING "gltf-validator: npm not found; the glTF export test will fail (see ${INSTALL_DIR}/npm.log)")
  return()
endif()
execute_process(
  COMMAND "${NPM}" ci --no-audit --no-fund --loglevel=error
  WORKING_DIRECTORY "${INSTALL_DIR}"
  RESULT_VARIABLE result
  OUTPUT_VARIABLE output
  ERROR_VARIABLE output
  TIMEOUT 600)
file(WRITE "${INSTALL_DIR}/npm.log" "$ npm ci --no-audit --no-fund (in ${INSTALL_DIR})\n${output}\nresult: ${result}\n")
if(NOT result EQUAL 0 OR NOT EXISTS "${INSTALL_DIR}/node_modules/gltf-validator/package.json")
  message(WARNING "gltf-validator: npm ci failed (${result}); the glTF export test will fail: see ${INSTALL_DIR}/npm.log")
  return()
endif()
file(WRITE "${INSTALL_DIR}/install.stamp" "gltf-validator installed by npm ci\n")
message(STATUS "gltf-validator: installed in ${INSTALL_DIR}/node_modules")
