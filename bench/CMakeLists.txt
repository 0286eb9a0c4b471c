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
