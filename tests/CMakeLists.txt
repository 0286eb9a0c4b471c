find_package(GTest REQUIRED CONFIG)
include(GoogleTest)

# One executable per test file, mirroring src/<module>; LIBRARY is the module under test.
function(flgrip_add_test name library)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE ${library} GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

foreach(name IN ITEMS model_test trajectory_test control_test sim_test hot_path_test fourier_test sensitivity_test)
  flgrip_add_test(${name} flgrip_sim)
endforeach()
foreach(name IN ITEMS ident_data_test ident_estimator_test ident_experiment_test ident_pipeline_test ident_excitation_test)
  flgrip_add_test(${name} flgrip_ident)
endforeach()

foreach(name IN ITEMS robust_statistics_test robust_sampling_test robust_campaign_test robust_sensitivity_test
                     robust_sweeps_test robust_envelopes_test)
  flgrip_add_test(${name} flgrip_robust)
endforeach()

flgrip_add_test(tune_test flgrip_tune)
flgrip_add_test(tune_algorithms_test flgrip_tune)

# Output folders: what is replaced, what is refused (links, a user's files, another study's result).
flgrip_add_test(report_output_test flgrip_report)

# The study-file loader and the flgrip executable end to end (exit codes, messages, outputs).
flgrip_add_test(cli_test flgrip_cli)
target_link_libraries(cli_test PRIVATE nlohmann_json::nlohmann_json)
target_compile_definitions(cli_test PRIVATE FLGRIP_EXE="$<TARGET_FILE:flgrip>"
                                            FLGRIP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(cli_test flgrip)

# Non-physical draws of [uncertainty] (reject, resample, truncate).
flgrip_add_test(robust_guard_test flgrip_robust)

# The bad-input catalogue and the fault tests, through the flgrip executable.
foreach(name IN ITEMS bad_input_test fault_test)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE GTest::gtest_main nlohmann_json::nlohmann_json)
  target_compile_definitions(${name} PRIVATE FLGRIP_EXE="$<TARGET_FILE:flgrip>")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
  add_dependencies(${name} flgrip)
endforeach()
target_compile_definitions(fault_test PRIVATE FLGRIP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# gnuplot figures: the quoting rule against a real gnuplot, columns by name.
flgrip_add_test(report_plots_test flgrip_report)
