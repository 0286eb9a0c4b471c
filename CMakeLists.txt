cmake_minimum_required(VERSION 3.25)
project(flgrip VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(FLGRIP_BUILD_TESTS "Build the GoogleTest suite" ON)
option(FLGRIP_BUILD_BENCH "Build the Google Benchmark suite" ON)
option(FLGRIP_WERROR "Treat warnings as errors (CI turns it on; docs/reliability.md)" OFF)
set(FLGRIP_SANITIZE "" CACHE STRING
    "Sanitizers for every target, as for -fsanitize= (e.g. address,undefined); empty = none")
option(FLGRIP_FUZZ "Build the libFuzzer targets in fuzz/ (clang only; implies address,undefined)" OFF)

add_compile_options(-Wall -Wextra -Wpedantic -Wshadow)
if(FLGRIP_WERROR)
  add_compile_options(-Werror)
endif()

if(FLGRIP_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "FLGRIP_FUZZ needs clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++")
  endif()
  if(NOT FLGRIP_SANITIZE)
    set(FLGRIP_SANITIZE "address,undefined")
  endif()
  # Coverage instrumentation (-fsanitize=fuzzer-no-link) goes on the code the fuzzers explore:
  # every library in src/ (below) and fuzz/. The tests' own code is not instrumented, so the
  # same tree also builds and runs the whole test suite under the sanitizers.
endif()
if(FLGRIP_SANITIZE)
  # A finding aborts the process (no recovery), so ctest and the fuzzer see it as a failure.
  add_compile_options(-fsanitize=${FLGRIP_SANITIZE} -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=${FLGRIP_SANITIZE} -fno-sanitize-recover=all)
endif()

# Third-party libraries; each is linked only by the module that needs it.
find_package(Eigen3 3.3 REQUIRED CONFIG)
find_package(SUNDIALS 6 REQUIRED CONFIG COMPONENTS cvodes nvecserial sunmatrixdense sunlinsoldense)
find_package(Boost 1.74 REQUIRED CONFIG COMPONENTS program_options)
find_package(nlohmann_json 3 REQUIRED CONFIG)
find_package(Ceres REQUIRED CONFIG)
find_package(NLopt REQUIRED CONFIG)
find_package(Threads REQUIRED)
find_package(MPI REQUIRED COMPONENTS CXX)
# cmark-gfm (CommonMark with GitHub tables) renders the HTML reports; Debian ships no CMake config.
find_path(CMARK_GFM_INCLUDE_DIR cmark-gfm.h PATH_SUFFIXES cmark-gfm REQUIRED)
find_path(CMARK_GFM_EXTENSIONS_INCLUDE_DIR cmark-gfm-core-extensions.h REQUIRED)
find_library(CMARK_GFM_LIBRARY cmark-gfm REQUIRED)
find_library(CMARK_GFM_EXTENSIONS_LIBRARY cmark-gfm-extensions REQUIRED)
add_library(cmark_gfm INTERFACE)
target_include_directories(cmark_gfm SYSTEM INTERFACE ${CMARK_GFM_INCLUDE_DIR} ${CMARK_GFM_EXTENSIONS_INCLUDE_DIR})
target_link_libraries(cmark_gfm INTERFACE ${CMARK_GFM_EXTENSIONS_LIBRARY} ${CMARK_GFM_LIBRARY})

add_subdirectory(src)
if(FLGRIP_FUZZ)
  get_property(flgrip_src_targets DIRECTORY src PROPERTY BUILDSYSTEM_TARGETS)
  foreach(target IN LISTS flgrip_src_targets)
    target_compile_options(${target} PRIVATE -fsanitize=fuzzer-no-link)
  endforeach()
endif()

if(FLGRIP_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(FLGRIP_BUILD_BENCH)
  add_subdirectory(bench)
endif()
# Fuzz targets (FLGRIP_FUZZ) and, with the tests, the replay of their corpus and regressions.
if(FLGRIP_FUZZ OR FLGRIP_BUILD_TESTS)
  add_subdirectory(fuzz)
endif()
