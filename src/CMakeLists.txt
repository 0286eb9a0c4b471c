# One library per module; each lists the modules it may use (those to its left in
# core -> model -> trajectory -> control -> sim -> ident, robust, tune -> report -> cli), so the build enforces the direction.

add_library(flgrip_core STATIC core/error.cpp core/version.cpp core/user_file.cpp)
target_include_directories(flgrip_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(flgrip_core PUBLIC Eigen3::Eigen)
target_compile_features(flgrip_core PUBLIC cxx_std_20)
target_compile_definitions(flgrip_core PRIVATE FLGRIP_VERSION="${PROJECT_VERSION}")

add_library(flgrip_model STATIC model/parameters.cpp model/dynamics.cpp)
target_link_libraries(flgrip_model PUBLIC flgrip_core)

add_library(flgrip_trajectory STATIC trajectory/trapezoid.cpp trajectory/fourier.cpp trajectory/trajectory.cpp)
target_link_libraries(flgrip_trajectory PUBLIC flgrip_core)

add_library(flgrip_control STATIC control/controller.cpp)
target_link_libraries(flgrip_control PUBLIC flgrip_model flgrip_trajectory)

add_library(flgrip_sim STATIC sim/simulate.cpp sim/steppers.cpp sim/linear_error.cpp sim/verify.cpp
  sim/sensitivity.cpp)
target_link_libraries(flgrip_sim PUBLIC flgrip_control
  PRIVATE SUNDIALS::cvodes SUNDIALS::nvecserial SUNDIALS::sunmatrixdense SUNDIALS::sunlinsoldense
          Boost::headers)


# Identification: estimators need no simulator (the simulated experiment uses sim).
add_library(flgrip_ident STATIC ident/dataset.cpp ident/differentiate.cpp ident/linear_ls.cpp
  ident/nonlinear_ls.cpp ident/experiment.cpp ident/identify.cpp ident/repetition.cpp ident/excitation.cpp)
target_link_libraries(flgrip_ident PUBLIC flgrip_sim PRIVATE Ceres::ceres Threads::Threads NLopt::nlopt)

# Robustness: Monte-Carlo campaigns over parameter mismatch, their statistics and designs.
add_library(flgrip_robust STATIC robust/statistics.cpp robust/sampling.cpp robust/metrics.cpp robust/campaign.cpp
  robust/sensitivity.cpp robust/sweeps.cpp robust/envelopes.cpp robust/distributed.cpp)
target_link_libraries(flgrip_robust PUBLIC flgrip_sim PRIVATE Threads::Threads Boost::headers MPI::MPI_CXX)

# Tuning: NLopt over simulations.
add_library(flgrip_tune STATIC tune/tuning.cpp tune/algorithms.cpp tune/gradient.cpp)
target_link_libraries(flgrip_tune PUBLIC flgrip_robust PRIVATE NLopt::nlopt)

add_library(flgrip_report STATIC report/output_dir.cpp report/simulation_report.cpp report/plots.cpp
  report/identification_report.cpp report/robustness_report.cpp report/checkpoint.cpp
  report/html.cpp report/tuning_report.cpp report/study_report.cpp report/flags.cpp)
target_sources(flgrip_report PRIVATE report/tuning_checkpoint.cpp)
target_link_libraries(flgrip_report PUBLIC flgrip_ident flgrip_robust flgrip_tune PRIVATE nlohmann_json::nlohmann_json cmark_gfm Boost::headers)

add_library(flgrip_cli STATIC cli/study_file.cpp cli/command_line.cpp cli/simulate_command.cpp
  cli/verify_command.cpp cli/identify_command.cpp cli/robustness_command.cpp cli/tune_command.cpp cli/study_command.cpp cli/main.cpp)
target_sources(flgrip_cli PRIVATE cli/study_work.cpp)
target_link_libraries(flgrip_cli PUBLIC flgrip_report flgrip_ident flgrip_robust flgrip_tune Boost::program_options)

add_executable(flgrip cli/flgrip.cpp)
target_link_libraries(flgrip PRIVATE flgrip_cli)
set_target_properties(flgrip PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
