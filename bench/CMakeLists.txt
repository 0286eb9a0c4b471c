find_package(benchmark REQUIRED)

add_executable(flgrip_bench sim_bench.cpp)
target_link_libraries(flgrip_bench PRIVATE flgrip_sim benchmark::benchmark)
set_target_properties(flgrip_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})

add_executable(ident_bench ident_bench.cpp)
target_link_libraries(ident_bench PRIVATE flgrip_ident benchmark::benchmark)
set_target_properties(ident_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})

add_executable(tune_bench tune_bench.cpp)
target_link_libraries(tune_bench PRIVATE flgrip_tune benchmark::benchmark)
set_target_properties(tune_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})

# The figures of docs/identification.md, "What the measurement chain allows" (run by hand, not by CI).
add_executable(chain_bound_spike chain_bound_spike.cpp)
target_link_libraries(chain_bound_spike PRIVATE flgrip_cli)
set_target_properties(chain_bound_spike PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
