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
option(FLGRIP_WERROR "Treat warnings as errors" OFF)

add_compile_options(-Wall -Wextra -Wpedantic)
if(FLGRIP_WERROR)
  add_compile_options(-Werror)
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

add_subdirectory(src)

if(FLGRIP_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(FLGRIP_BUILD_BENCH)
  add_subdirectory(bench)
endif()
