find_package(GTest REQUIRED CONFIG)
include(GoogleTest)

# One executable per module test file, mirroring src/<module>.
set(FLGRIP_TESTS
  model_test
  trajectory_test
  control_test
  sim_test
  hot_path_test
)
set(FLGRIP_IDENT_TESTS
  ident_data_test
  ident_estimator_test
  ident_experiment_test
)
foreach(name IN LISTS FLGRIP_TESTS)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE flgrip_sim GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endforeach()
foreach(name IN LISTS FLGRIP_IDENT_TESTS)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE flgrip_ident GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endforeach()

# The study-file loader and the flgrip executable end to end (exit codes, messages, outputs).
add_executable(cli_test cli_test.cpp)
target_link_libraries(cli_test PRIVATE flgrip_cli nlohmann_json::nlohmann_json GTest::gtest_main)
target_compile_definitions(cli_test PRIVATE FLGRIP_EXE="$<TARGET_FILE:flgrip>"
                                            FLGRIP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(cli_test flgrip)
gtest_discover_tests(cli_test DISCOVERY_TIMEOUT 60)
