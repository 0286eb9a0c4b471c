find_package(benchmark REQUIRED)

add_executable(flgrip_bench sim_bench.cpp)
target_link_libraries(flgrip_bench PRIVATE flgrip_sim benchmark::benchmark)
set_target_properties(flgrip_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
