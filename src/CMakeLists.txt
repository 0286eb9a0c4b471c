# One library per module; each lists the modules it may use (those to its left in
# core -> model -> trajectory -> control -> sim -> ident, robust, tune -> report -> cli), so the build enforces the direction.

add_library(flgrip_core STATIC flgrip/core/error.cpp flgrip/core/version.cpp flgrip/core/user_file.cpp)
target_sources(flgrip_core PRIVATE flgrip/core/statistics.cpp flgrip/core/parallel.cpp)
target_include_directories(flgrip_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(flgrip_core PUBLIC Eigen3::Eigen PRIVATE Threads::Threads Boost::headers)

# The one NLopt driver (its header is in core/, its target apart so that flgrip_core needs no NLopt).
add_library(flgrip_optimize STATIC flgrip/core/nlopt_driver.cpp)
target_link_libraries(flgrip_optimize PUBLIC flgrip_core NLopt::nlopt)
target_compile_features(flgrip_core PUBLIC cxx_std_20)
target_compile_definitions(flgrip_core PRIVATE FLGRIP_VERSION="${PROJECT_VERSION}")

add_library(flgrip_model STATIC flgrip/model/parameters.cpp flgrip/model/dynamics.cpp)
target_link_libraries(flgrip_model PUBLIC flgrip_core)

add_library(flgrip_trajectory STATIC flgrip/trajectory/trapezoid.cpp flgrip/trajectory/fourier.cpp flgrip/trajectory/trajectory.cpp)
target_link_libraries(flgrip_trajectory PUBLIC flgrip_core)

add_library(flgrip_control STATIC flgrip/control/controller.cpp)
target_link_libraries(flgrip_control PUBLIC flgrip_model flgrip_trajectory)

add_library(flgrip_sim STATIC flgrip/sim/simulate.cpp flgrip/sim/steppers.cpp flgrip/sim/linear_error.cpp flgrip/sim/verify.cpp
  flgrip/sim/sensitivity.cpp flgrip/sim/quantities.cpp)
target_sources(flgrip_sim PRIVATE flgrip/sim/findings.cpp)
target_link_libraries(flgrip_sim PUBLIC flgrip_control
  PRIVATE SUNDIALS::cvodes SUNDIALS::nvecserial SUNDIALS::sunmatrixdense SUNDIALS::sunlinsoldense
          Boost::headers)


# Identification: estimators need no simulator (the simulated experiment uses sim).
add_library(flgrip_ident STATIC flgrip/ident/dataset.cpp flgrip/ident/differentiate.cpp flgrip/ident/linear_ls.cpp
  flgrip/ident/nonlinear_ls.cpp flgrip/ident/experiment.cpp flgrip/ident/identify.cpp flgrip/ident/parallel_filter.cpp flgrip/ident/repetition.cpp flgrip/ident/excitation.cpp)
target_sources(flgrip_ident PRIVATE flgrip/ident/cramer_rao.cpp flgrip/ident/chain_bound.cpp)
target_sources(flgrip_ident PRIVATE flgrip/ident/findings.cpp)
target_sources(flgrip_ident PRIVATE flgrip/ident/chain.cpp)
target_sources(flgrip_ident PRIVATE flgrip/ident/measured_log.cpp)
target_sources(flgrip_ident PRIVATE flgrip/ident/instrumental.cpp)
target_sources(flgrip_ident PRIVATE flgrip/ident/joint_region.cpp)
target_link_libraries(flgrip_ident PUBLIC flgrip_sim PRIVATE Ceres::ceres flgrip_optimize)

# Robustness: Monte-Carlo campaigns over parameter mismatch, their statistics and designs.
add_library(flgrip_robust STATIC flgrip/robust/statistics.cpp flgrip/robust/sampling.cpp flgrip/robust/metrics.cpp flgrip/robust/campaign.cpp
  flgrip/robust/sensitivity.cpp flgrip/robust/sweeps.cpp flgrip/robust/envelopes.cpp flgrip/robust/distributed.cpp)
target_sources(flgrip_robust PRIVATE flgrip/robust/findings.cpp)
target_link_libraries(flgrip_robust PUBLIC flgrip_sim PRIVATE Boost::headers MPI::MPI_CXX)

# Tuning: NLopt over simulations.
add_library(flgrip_tune STATIC flgrip/tune/tuning.cpp flgrip/tune/algorithms.cpp flgrip/tune/gradient.cpp)
target_sources(flgrip_tune PRIVATE flgrip/tune/findings.cpp)
target_link_libraries(flgrip_tune PUBLIC flgrip_robust PRIVATE flgrip_optimize)

add_library(flgrip_report STATIC flgrip/report/output_dir.cpp flgrip/report/simulation_report.cpp flgrip/report/plots.cpp
  flgrip/report/identification_report.cpp flgrip/report/robustness_report.cpp flgrip/report/checkpoint.cpp
  flgrip/report/html.cpp flgrip/report/tuning_report.cpp flgrip/report/study_report.cpp flgrip/report/flags.cpp)
target_sources(flgrip_report PRIVATE flgrip/report/tuning_checkpoint.cpp)
target_link_libraries(flgrip_report PUBLIC flgrip_ident flgrip_robust flgrip_tune PRIVATE nlohmann_json::nlohmann_json cmark_gfm Boost::headers)

add_library(flgrip_cli STATIC flgrip/cli/study_file.cpp flgrip/cli/command_line.cpp flgrip/cli/simulate_command.cpp
  flgrip/cli/verify_command.cpp flgrip/cli/identify_command.cpp flgrip/cli/robustness_command.cpp flgrip/cli/tune_command.cpp flgrip/cli/study_command.cpp flgrip/cli/main.cpp)
target_sources(flgrip_cli PRIVATE flgrip/cli/study_work.cpp)
target_link_libraries(flgrip_cli PUBLIC flgrip_report flgrip_ident flgrip_robust flgrip_tune Boost::program_options)

add_executable(flgrip flgrip/cli/flgrip.cpp)
target_link_libraries(flgrip PRIVATE flgrip_cli)
set_target_properties(flgrip PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
