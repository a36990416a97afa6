# viewsphere: guided capture assistant for image-based 3D modeling.
# Layer order (a lower layer never includes a higher one):
#   capture -> recon -> guidance -> ui
# fixtures/ (the synthetic world) sits beside the product chain: it depends on
# capture only and is linked by tests, benchmarks and the built-in demo.
cmake_minimum_required(VERSION 3.25)
project(viewsphere VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(VIEWSPHERE_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(VIEWSPHERE_TSAN "Build with ThreadSanitizer (not together with VIEWSPHERE_SANITIZE)" OFF)
option(VIEWSPHERE_BUILD_TESTS "Build the test suite" ON)
option(VIEWSPHERE_BUILD_BENCH "Build the benchmarks" ON)
# libFuzzer harnesses of tests/fuzz (clang only; build just those targets).
option(VIEWSPHERE_FUZZ "Build the libraries for libFuzzer (ASan + UBSan) and the fuzz harnesses as fuzzers" OFF)

add_compile_options(-Wall -Wextra)
if(VIEWSPHERE_SANITIZE AND VIEWSPHERE_TSAN)
  message(FATAL_ERROR "VIEWSPHERE_SANITIZE (ASan+UBSan) and VIEWSPHERE_TSAN cannot be combined: use two build folders")
endif()
if(VIEWSPHERE_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
if(VIEWSPHERE_TSAN)
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()
# Sanitized code runs several times slower: test timeouts scale with it.
if(VIEWSPHERE_SANITIZE OR VIEWSPHERE_TSAN)
  set(VIEWSPHERE_TEST_TIMEOUT_FACTOR 6)
else()
  set(VIEWSPHERE_TEST_TIMEOUT_FACTOR 1)
endif()
if(VIEWSPHERE_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "VIEWSPHERE_FUZZ needs clang (libFuzzer): configure with CC=clang-14 CXX=clang++-14")
  endif()
  if(VIEWSPHERE_SANITIZE OR VIEWSPHERE_TSAN)
    message(FATAL_ERROR "VIEWSPHERE_FUZZ brings its own sanitizers: use a build folder of its own")
  endif()
  # Every library gets coverage and sanitizer instrumentation; only the
  # harnesses link libFuzzer's main (tests/fuzz/CMakeLists.txt).
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(PkgConfig REQUIRED)
find_package(Threads REQUIRED)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs videoio calib3d features2d aruco)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(SQLite3 REQUIRED)
# Point clouds: outliers, RANSAC planes, clustering, Poisson meshing, mesh I/O.
find_package(Open3D REQUIRED)
pkg_check_modules(EXIV2 REQUIRED IMPORTED_TARGET exiv2)
pkg_check_modules(LIBV4L2 REQUIRED IMPORTED_TARGET libv4l2)
pkg_check_modules(ARAVIS REQUIRED IMPORTED_TARGET aravis-0.8)
pkg_check_modules(LIBCAMERA REQUIRED IMPORTED_TARGET libcamera)
pkg_check_modules(EGL REQUIRED IMPORTED_TARGET egl)
pkg_check_modules(OPENGL REQUIRED IMPORTED_TARGET opengl)
# Dear ImGui 1.86 (libimgui-dev; its static library holds the GLFW and OpenGL 3 backends).
pkg_check_modules(IMGUI REQUIRED IMPORTED_TARGET imgui)
pkg_check_modules(GLFW REQUIRED IMPORTED_TARGET glfw3)

if(VIEWSPHERE_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()

# Adds a GoogleTest executable NAME from the listed sources, linked to LIBS,
# and registers each of its tests with ctest. CLI: the tests run the built
# `viewsphere` (VIEWSPHERE_EXE), so it is built first.
function(viewsphere_add_test name)
  cmake_parse_arguments(ARG "CLI" "TIMEOUT" "SOURCES;LIBS;LABELS" ${ARGN})
  if(NOT VIEWSPHERE_BUILD_TESTS)
    return()
  endif()
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main GTest::gmock)
  if(VIEWSPHERE_TSAN)
    target_link_libraries(${name} PRIVATE viewsphere_tsan_serial_opencv)
  endif()
  target_compile_definitions(${name} PRIVATE
    VIEWSPHERE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    VIEWSPHERE_BINARY_DIR="${PROJECT_BINARY_DIR}"
    VIEWSPHERE_EXE="$<TARGET_FILE:viewsphere>")
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  math(EXPR ARG_TIMEOUT "${ARG_TIMEOUT} * ${VIEWSPHERE_TEST_TIMEOUT_FACTOR}")
  if(ARG_CLI)
    add_dependencies(${name} viewsphere)
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60
    PROPERTIES TIMEOUT ${ARG_TIMEOUT} LABELS "${ARG_LABELS}")
endfunction()

if(VIEWSPHERE_TSAN)
  # OpenCV's parallel_for_ runs on TBB workers TSan cannot see synchronise (libtbb is not
  # instrumented): under TSan every test and viewsphere run OpenCV on the calling thread.
  add_library(viewsphere_tsan_serial_opencv OBJECT tests/sanitizers/opencv_serial.cc)
  target_link_libraries(viewsphere_tsan_serial_opencv PUBLIC opencv_core)
endif()

add_subdirectory(capture)
add_subdirectory(fixtures)
add_subdirectory(recon)
add_subdirectory(guidance)
add_subdirectory(ui)
if(VIEWSPHERE_TSAN)
  target_link_libraries(viewsphere PRIVATE viewsphere_tsan_serial_opencv)
endif()
add_subdirectory(tests)
if(VIEWSPHERE_BUILD_BENCH)
  add_subdirectory(bench)
endif()
