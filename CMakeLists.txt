cmake_minimum_required(VERSION 3.20)
project(smoe VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")

option(SMOE_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(SMOE_BUILD_TESTS "Build the GoogleTest suite" ON)
option(SMOE_BUILD_BENCH "Build the Google Benchmark micro benchmarks" ON)
# libFuzzer targets of every reader (tests/fuzz/README.md, `make fuzz`): clang only, and the
# whole library is then instrumented for coverage and built with ASan + UBSan.
option(SMOE_FUZZ "Build tests/fuzz as libFuzzer targets (clang; make fuzz)" OFF)
set(SMOE_ASSETS_DIR "${CMAKE_SOURCE_DIR}/../shared/assets" CACHE PATH "Real glTF models and data sets used by asset tests")

add_compile_options(-Wall -Wextra -Wno-unused-parameter)
# No errno from math functions: std::sqrt then compiles to the sqrt instruction, so loops that
# normalise vectors (ray directions, preprocess) vectorise. Results are unchanged (sqrt is
# correctly rounded either way); nothing in smoe reads errno after a math call.
add_compile_options(-fno-math-errno)
if(SMOE_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

if(SMOE_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "smoe: SMOE_FUZZ needs clang (libFuzzer): configure with CXX=clang++ (make fuzz does)")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(embree 3.13 REQUIRED)
find_package(OpenImageIO REQUIRED)
# Debian's OpenImageIO config lists /usr/include/opencv4 although smoe never needs OpenCV;
# drop include folders that do not exist instead of pulling in libopencv-dev.
get_target_property(_oiio_inc OpenImageIO::OpenImageIO INTERFACE_INCLUDE_DIRECTORIES)
set(_oiio_kept)
foreach(_d ${_oiio_inc})
  if(EXISTS "${_d}")
    list(APPEND _oiio_kept "${_d}")
  endif()
endforeach()
set_target_properties(OpenImageIO::OpenImageIO PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_oiio_kept}")
find_package(TBB REQUIRED)
find_package(TinyGLTF REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)
find_package(fmt REQUIRED)
find_package(OpenMesh REQUIRED)
find_package(PNG REQUIRED)  # libpng-dev: decodes PNG views faster than OpenImageIO (src/io/png.h)

# One static library per stage (PIPELINE.md layout); a stage links only the stages below it.
function(smoe_stage name)
  cmake_parse_arguments(S "" "" "DEPS;PRIVATE_DEPS" ${ARGN})
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/src/${name}/*.cpp)
  add_library(smoe_${name} STATIC ${srcs})
  target_include_directories(smoe_${name} PUBLIC ${CMAKE_SOURCE_DIR}/include)
  target_link_libraries(smoe_${name} PUBLIC ${S_DEPS} PRIVATE ${S_PRIVATE_DEPS})
endfunction()

# xxHash (libxxhash-dev) has no CMake package: its header and library are found directly.
find_path(XXHASH_INCLUDE_DIR xxhash.h REQUIRED)
find_library(XXHASH_LIBRARY xxhash REQUIRED)
smoe_stage(core DEPS Eigen3::Eigen fmt::fmt PRIVATE_DEPS TBB::tbb ${XXHASH_LIBRARY})
target_include_directories(smoe_core PRIVATE ${XXHASH_INCLUDE_DIR})
# libdeflate (libdeflate-dev) inflates PNG image data 3.3x faster than zlib (src/io/png.cpp);
# found directly, like xxHash.
find_path(LIBDEFLATE_INCLUDE_DIR libdeflate.h REQUIRED)
find_library(LIBDEFLATE_LIBRARY deflate REQUIRED)
# libjpeg-turbo's TurboJPEG (libturbojpeg0-dev) encodes the viewer's frames (src/io/jpeg.cpp):
# about 4 ms for a 1920x1080 frame, where PNG takes tens.
find_package(PkgConfig REQUIRED)
pkg_check_modules(TURBOJPEG REQUIRED IMPORTED_TARGET libturbojpeg)
smoe_stage(io DEPS smoe_core nlohmann_json::nlohmann_json PRIVATE_DEPS PNG::PNG ${LIBDEFLATE_LIBRARY} ${CMAKE_DL_LIBS} PkgConfig::TURBOJPEG)
target_include_directories(smoe_io PRIVATE ${LIBDEFLATE_INCLUDE_DIR})
# OpenImageIO lives in a module loaded on first use (src/io/oiio_module.h): linking it into smoe
# cost every process ~0.33 s of start-up for ~260 shared libraries.
add_library(smoe_oiio MODULE ${CMAKE_SOURCE_DIR}/src/io/oiio/oiio_module.cpp)
target_include_directories(smoe_oiio PRIVATE ${CMAKE_SOURCE_DIR}/include)
target_link_libraries(smoe_oiio PRIVATE OpenImageIO::OpenImageIO fmt::fmt)
set_target_properties(smoe_oiio PROPERTIES OUTPUT_NAME smoe_oiio PREFIX lib CXX_VISIBILITY_PRESET hidden)
target_compile_definitions(smoe_io PRIVATE SMOE_OIIO_MODULE_DIR="$<TARGET_FILE_DIR:smoe_oiio>")
# OpenMesh's IO reads OBJ, PLY, STL and OFF meshes as scenes and proxies (src/scene/mesh_io.cpp).
smoe_stage(scene DEPS smoe_core smoe_io PRIVATE_DEPS TinyGLTF::TinyGLTF embree OpenMeshCore)
smoe_stage(capture DEPS smoe_scene smoe_io smoe_core)
# The sample encoder (OctEncodeArrays) is cloned for AVX-512, AVX2 and baseline x86-64 and must
# give the same bytes in each: no fused multiply-adds (the AVX-512 clone could contract, the
# others cannot), and no trapping maths, so that GCC vectorises its selects and float-to-int
# conversions (values are unchanged; smoe never reads floating-point exception flags).
set_source_files_properties(${CMAKE_SOURCE_DIR}/src/io/samples.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=off;-fno-trapping-math")
# GenerateRowDirections (camera.cpp) is cloned the same way: no fused multiply-adds there either.
set_source_files_properties(${CMAKE_SOURCE_DIR}/src/core/camera.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=off")
smoe_stage(preprocess DEPS smoe_scene smoe_io smoe_core PRIVATE_DEPS OpenMeshCore OpenMeshTools)
# zstd (libzstd-dev) entropy-codes the quantised kernels of MODEL.smoe (src/model/model_io.cpp);
# found directly, like xxHash.
find_path(ZSTD_INCLUDE_DIR zstd.h REQUIRED)
find_library(ZSTD_LIBRARY zstd REQUIRED)
smoe_stage(model DEPS smoe_core nlohmann_json::nlohmann_json PRIVATE_DEPS ${ZSTD_LIBRARY})
target_include_directories(smoe_model PRIVATE ${ZSTD_INCLUDE_DIR})
# The regression's kernel loops (regression_kernels.cpp) clamp before a float-to-int conversion
# (FastExp); GCC vectorises them only when it may assume floating-point operations do not trap,
# which smoe never relies on.
set_source_files_properties(${CMAKE_SOURCE_DIR}/src/model/regression_kernels.cpp PROPERTIES COMPILE_OPTIONS -fno-trapping-math)
smoe_stage(fit DEPS smoe_model smoe_io smoe_core)
smoe_stage(render DEPS smoe_model smoe_scene smoe_io smoe_core)
smoe_stage(eval DEPS smoe_io smoe_core)
smoe_stage(export DEPS smoe_model smoe_io smoe_core)
# cpp-httplib (libcpp-httplib-dev) serves the viewer (src/view/server.cpp only).
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
smoe_stage(view DEPS smoe_render smoe_io smoe_core PRIVATE_DEPS PkgConfig::HTTPLIB)

file(GLOB cli_srcs CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/src/cli/*.cpp)
add_executable(smoe ${cli_srcs})
target_link_libraries(smoe PRIVATE smoe_view smoe_export smoe_eval smoe_render smoe_fit smoe_model smoe_preprocess smoe_capture smoe_scene smoe_io smoe_core CLI11::CLI11)
add_dependencies(smoe smoe_oiio)

if(SMOE_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  if(EXISTS "${SMOE_ASSETS_DIR}/ASSETS.md")
    set(SMOE_HAVE_ASSETS 1)
    message(STATUS "smoe: asset tests use ${SMOE_ASSETS_DIR}")
  else()
    set(SMOE_HAVE_ASSETS 0)
    message(STATUS "smoe: SMOE_ASSETS_DIR (${SMOE_ASSETS_DIR}) not found: the asset tests are NOT registered")
  endif()
  # The viewer end to end in headless Chromium (tests/view/browser_test.py, Python's standard
  # library only): registered only where Chromium is found (scripts/install-deps.sh installs it).
  find_program(SMOE_CHROMIUM NAMES chromium chromium-browser DOC "Chromium for the viewer's browser test")
  find_package(Python3 COMPONENTS Interpreter QUIET)
  if(SMOE_CHROMIUM AND Python3_Interpreter_FOUND)
    message(STATUS "smoe: the viewer's browser test uses ${SMOE_CHROMIUM}")
    add_test(NAME ViewBrowser.DragChangesTheImageAndAdvancesTheFrameCounter
             COMMAND Python3::Interpreter ${CMAKE_SOURCE_DIR}/tests/view/browser_test.py --smoe $<TARGET_FILE:smoe>
                     --chromium ${SMOE_CHROMIUM} --out ${CMAKE_BINARY_DIR}/view-browser-test)
    set_tests_properties(ViewBrowser.DragChangesTheImageAndAdvancesTheFrameCounter PROPERTIES TIMEOUT 300)
  else()
    message(STATUS "smoe: chromium or python3 not found: the viewer's browser test is NOT registered (scripts/install-deps.sh installs both)")
  endif()
  # One test executable per stage folder under tests/.
  foreach(stage core io scene capture preprocess model fit render eval export view cli)
    file(GLOB tsrcs CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tests/${stage}/*_test.cpp)
    if(tsrcs)
      add_executable(smoe_${stage}_tests ${tsrcs} ${CMAKE_SOURCE_DIR}/tests/test_util.cpp)
      target_include_directories(smoe_${stage}_tests PRIVATE ${CMAKE_SOURCE_DIR}/tests)
      target_link_libraries(smoe_${stage}_tests PRIVATE smoe_export smoe_eval smoe_render smoe_fit smoe_model smoe_preprocess smoe_capture smoe_scene smoe_io smoe_core GTest::gtest GTest::gtest_main)
      target_compile_definitions(smoe_${stage}_tests PRIVATE
        SMOE_ASSETS_DIR="${SMOE_ASSETS_DIR}" SMOE_HAVE_ASSETS=${SMOE_HAVE_ASSETS}
        SMOE_SOURCE_DIR="${CMAKE_SOURCE_DIR}" SMOE_BINARY="$<TARGET_FILE:smoe>")
      add_dependencies(smoe_${stage}_tests smoe)
      # tests/io/png_test.cpp writes its PNG fixtures with zlib (found by find_package(PNG)).
      if(stage STREQUAL "io")
        target_link_libraries(smoe_io_tests PRIVATE ZLIB::ZLIB)
        # ...and compares the two PNG decoders of src/io/png.h, private to the io stage.
        target_include_directories(smoe_io_tests PRIVATE ${CMAKE_SOURCE_DIR}/src)
      endif()
      # tests/fit/regularise_test.cpp checks the M-step's covariance floor, private to the fit stage.
      if(stage STREQUAL "fit")
        target_include_directories(smoe_fit_tests PRIVATE ${CMAKE_SOURCE_DIR}/src)
      endif()
      # Asset tests are named Asset* and skipped from registration without the assets.
      if(SMOE_HAVE_ASSETS)
        gtest_discover_tests(smoe_${stage}_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
      else()
        gtest_discover_tests(smoe_${stage}_tests DISCOVERY_TIMEOUT 60 TEST_FILTER "-*Asset*" PROPERTIES TIMEOUT 600)
      endif()
    endif()
  endforeach()
  # Only the viewer's tests link the view stage (and cpp-httplib's client, which its server test
  # talks HTTP with): with cpp-httplib's OpenSSL and Brotli loaded too, LeakSanitizer's tracer
  # crashed at exit reading the dynamic TLS of the dlopen'ed OpenImageIO module
  # (Preprocess.SameBytesWhateverTheResidentMemoryAtStart, "DTLS 18 at 0x2246-0x800003348").
  target_link_libraries(smoe_view_tests PRIVATE smoe_view PkgConfig::HTTPLIB)
endif()

# Fuzz targets (tests/fuzz/*_fuzz.cpp, one reader each). Ordinary builds link each with
# replay_main.cpp and ctest replays its corpus (seeds and the reproducers of fixed findings);
# SMOE_FUZZ builds link libFuzzer instead (make fuzz runs them).
if(SMOE_BUILD_TESTS OR SMOE_FUZZ)
  file(GLOB fuzz_srcs CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tests/fuzz/*_fuzz.cpp)
  add_custom_target(smoe_fuzz_targets)
  foreach(f ${fuzz_srcs})
    get_filename_component(fn ${f} NAME_WE)
    string(REGEX REPLACE "_fuzz$" "" fname ${fn})
    if(SMOE_FUZZ)
      add_executable(fuzz_${fname} ${f} ${CMAKE_SOURCE_DIR}/tests/fuzz/fuzz_util.cpp)
      target_link_options(fuzz_${fname} PRIVATE -fsanitize=fuzzer)
    else()
      add_executable(fuzz_${fname} ${f} ${CMAKE_SOURCE_DIR}/tests/fuzz/fuzz_util.cpp ${CMAKE_SOURCE_DIR}/tests/fuzz/replay_main.cpp)
      add_test(NAME fuzz_replay.${fname} COMMAND fuzz_${fname} ${CMAKE_SOURCE_DIR}/tests/fuzz/corpus/${fname})
      set_tests_properties(fuzz_replay.${fname} PROPERTIES TIMEOUT 300)
    endif()
    # png_fuzz compares the two decoders of src/io/png.h, private to the io stage.
    target_include_directories(fuzz_${fname} PRIVATE ${CMAKE_SOURCE_DIR}/src ${CMAKE_SOURCE_DIR}/tests/fuzz)
    target_link_libraries(fuzz_${fname} PRIVATE smoe_view smoe_render smoe_model smoe_preprocess smoe_scene smoe_io smoe_core)
    add_dependencies(smoe_fuzz_targets fuzz_${fname})
  endforeach()
endif()

if(SMOE_BUILD_BENCH)
  find_package(benchmark QUIET)
  if(benchmark_FOUND)
    file(GLOB bsrcs CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/bench/*_bench.cpp)
    foreach(b ${bsrcs})
      get_filename_component(bn ${b} NAME_WE)
      add_executable(${bn} ${b})
      target_link_libraries(${bn} PRIVATE smoe_eval smoe_render smoe_fit smoe_model smoe_preprocess smoe_capture smoe_scene smoe_io smoe_core benchmark::benchmark)
    endforeach()
  endif()
endif()
