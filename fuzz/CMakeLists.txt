# libFuzzer targets, one per parser of user input (docs/reliability.md). Each target's
# LLVMFuzzerTestOneInput is also linked into a gtest that replays its committed corpus and
# regressions, so the normal and sanitizer builds check every input ever found to crash.
set(FLGRIP_FUZZ_TARGETS study_file_fuzz included_study_fuzz dataset_csv_fuzz estimates_json_fuzz)

add_library(flgrip_fuzz_support STATIC fuzz_support.cpp)
target_include_directories(flgrip_fuzz_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_features(flgrip_fuzz_support PUBLIC cxx_std_20)
if(FLGRIP_FUZZ)
  target_compile_options(flgrip_fuzz_support PRIVATE -fsanitize=fuzzer-no-link)
endif()

# The module each target exercises.
set(study_file_fuzz_library flgrip_cli)
set(included_study_fuzz_library flgrip_cli)
set(dataset_csv_fuzz_library flgrip_ident)
set(estimates_json_fuzz_library flgrip_report)

if(FLGRIP_BUILD_TESTS)
  find_package(GTest REQUIRED CONFIG)
  include(GoogleTest)
endif()

foreach(target IN LISTS FLGRIP_FUZZ_TARGETS)
  if(FLGRIP_FUZZ)
    add_executable(${target} ${target}.cpp)
    target_link_libraries(${target} PRIVATE flgrip_fuzz_support ${${target}_library})
    target_compile_options(${target} PRIVATE -fsanitize=fuzzer-no-link)
    target_link_options(${target} PRIVATE -fsanitize=fuzzer)
    set_target_properties(${target} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/fuzz)
  endif()
  if(FLGRIP_BUILD_TESTS)
    add_executable(${target}_replay_test replay_test.cpp ${target}.cpp)
    target_link_libraries(${target}_replay_test PRIVATE flgrip_fuzz_support ${${target}_library} GTest::gtest_main)
    target_compile_definitions(${target}_replay_test PRIVATE FLGRIP_FUZZ_TARGET="${target}"
                                                             FLGRIP_FUZZ_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
    gtest_discover_tests(${target}_replay_test TEST_PREFIX "${target}." DISCOVERY_TIMEOUT 60)
  endif()
endforeach()
