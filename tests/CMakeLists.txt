find_package(GTest REQUIRED CONFIG)
include(GoogleTest)

# One executable per test file, mirroring src/flgrip/<module>; LIBRARY is the module under test.
function(flgrip_add_test name library)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE ${library} GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

# The shared numerics of core: quantile rule, Wilson interval, parallel for, NLopt driver.
flgrip_add_test(core_numerics_test flgrip_optimize)

foreach(name IN ITEMS model_test trajectory_test control_test sim_test hot_path_test fourier_test sensitivity_test
                     model_scalar_test)
  flgrip_add_test(${name} flgrip_sim)
endforeach()
foreach(name IN ITEMS ident_data_test ident_estimator_test ident_experiment_test ident_pipeline_test ident_excitation_test
                     ident_chain_bound_test ident_parallel_filter_test ident_instrumental_test ident_joint_region_test)
  flgrip_add_test(${name} flgrip_ident)
endforeach()
# The robot on ceres::Jet, the identification's instantiation.
flgrip_add_test(ident_jet_test flgrip_ident)
target_link_libraries(ident_jet_test PRIVATE Ceres::ceres)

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

# The table of named quantities and the enum names arrays, against the study loader's keys.
flgrip_add_test(quantities_test flgrip_cli)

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

# Heavy tests (docs/reliability.md#heavy-tests): repetition and coverage studies, whole pipelines,
# mpirun and kill loops. They get the ctest label `heavy`; CI runs them at full size in build/ and,
# under the sanitizers, at smoke size (FLGRIP_TEST_SMOKE=1, read through test::smoke() in
# test_support.hpp). A test is heavy when its full name (`Suite.Name`, as ctest lists it) matches
# one of these regular expressions, or when it comes from a file listed below (all its tests).
# Add new heavy tests here; the labels are applied when ctest loads the tests, so they hold for
# tests added in any order, in this file or by gtest_discover_tests.
set(FLGRIP_HEAVY_TEST_PATTERNS
  "^IdentRepetition\\."                         # repetition and coverage studies
  "^IdentNls\\.MonteCarlo"
  "^IdentParallelFilter\\.(Unbiased|ExactTorque)"   # closed-loop repetition studies of the parallel filter
  "^IdentInstrumental\\.RigsChain"              # closed-loop repetition studies of the IV estimator
  "^FlgripStudy\\.PipelineRunsEndToEnd"         # whole pipelines
  "^RobustTuning\\.Backoff"                      # robust tuning, back-off rounds, calibrations
  "MpiRanks"                                    # mpirun
  "^Faults\\.Sig(kill|int)"                     # kill loops
)
set(FLGRIP_HEAVY_TEST_FILES)                     # test executables all of whose tests are heavy
# Heavy tests that have no smoke size and take minutes under the sanitizers: label `release_only`
# too, so they run in build/ only. Each has a lighter sibling that runs the same code under the
# sanitizers (named after the pattern).
set(FLGRIP_RELEASE_ONLY_TEST_PATTERNS
  "^StudyResume\\.(Killed|Sigint|AnIoError)"   # StudyResume.AWorkFolder..., TuneResume.*, FlgripStudy.Pipeline...
  "^StudyResumeTune\\."                         # TuneResume.*
  "^FlgripFlags\\.Study"                        # FlgripFlags.Identify..., FlgripStudy.Pipeline... (smoke)
  "^Campaign\\.AtTheStudysEnd"                  # the campaign tests of robust_campaign_test
  "^IdentExcitation\\.(MonteCarloFits|EachCriterion)"  # the other IdentExcitation tests
  "^FlgripTune\\.GlobalSearchIsAtLeast"         # tune_algorithms_test
  "^FlgripRobustness\\.InterruptedCampaignResumes"  # Faults.Sigkill* (smoke)
  "^RobustTuning\\.Backoff"                     # tune_test's robust cases, FlgripStudy.Pipeline... (smoke)
  "^IdentParallelFilter\\.(Unbiased|ExactTorque)"   # IdentParallelFilter.NoiseFree*, kernel tests
)

function(flgrip_label_heavy_tests)
  # Tests added with add_test() (known now) ...
  get_property(tests DIRECTORY PROPERTY TESTS)
  foreach(test IN LISTS tests)
    foreach(pattern IN LISTS FLGRIP_HEAVY_TEST_PATTERNS)
      if(test MATCHES "${pattern}")
        set_property(TEST ${test} APPEND PROPERTY LABELS heavy)
        break()
      endif()
    endforeach()
  endforeach()
  # ... and the gtests, discovered after the build: a script that ctest runs after the discovery
  # scripts, over the list each of them leaves in <executable>_TESTS.
  get_property(executables DIRECTORY PROPERTY BUILDSYSTEM_TARGETS)
  set(script "${CMAKE_CURRENT_BINARY_DIR}/flgrip_heavy_labels.cmake")
  file(WRITE "${script}" "# Generated by tests/CMakeLists.txt: labels heavy tests `heavy`.\n"
                         "set(patterns [==[${FLGRIP_HEAVY_TEST_PATTERNS}]==])\n"
                         "set(files [==[${FLGRIP_HEAVY_TEST_FILES}]==])\n"
                         "set(release_only [==[${FLGRIP_RELEASE_ONLY_TEST_PATTERNS}]==])\n"
                         "set(executables [==[${executables}]==])\n")
  file(APPEND "${script}" [==[
foreach(executable IN LISTS executables)
  list(FIND files "${executable}" whole_file)  # (ctest runs this without IN_LIST's policy)
  foreach(test IN LISTS ${executable}_TESTS)
    set(heavy FALSE)
    if(NOT whole_file EQUAL -1)
      set(heavy TRUE)
    endif()
    foreach(pattern IN LISTS patterns)
      if(test MATCHES "${pattern}")
        set(heavy TRUE)
      endif()
    endforeach()
    set(labels "")
    if(heavy)
      list(APPEND labels heavy)
    endif()
    foreach(pattern IN LISTS release_only)
      if(test MATCHES "${pattern}")
        list(APPEND labels heavy release_only)
        break()
      endif()
    endforeach()
    if(labels)
      list(REMOVE_DUPLICATES labels)
      set_tests_properties("${test}" PROPERTIES LABELS "${labels}")
    endif()
  endforeach()
endforeach()
]==])
  set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES "${script}")
endfunction()
# Deferred to the end of this file, so that it runs after every gtest_discover_tests() above.
cmake_language(DEFER CALL flgrip_label_heavy_tests)
