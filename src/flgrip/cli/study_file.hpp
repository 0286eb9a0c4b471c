#pragma once
// INI study files for every subcommand. One table of keys serves the Boost.Program_options
// description (so `--plant.m1 0.008` overrides `[plant] m1 = 0.008`), the --help text with units
// and defaults, validation with file:line messages, and resolved.ini. Each subcommand accepts the
// sections of its StudyKind.
#include <boost/program_options.hpp>
#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "flgrip/core/enum_names.hpp"
#include "flgrip/ident/excitation.hpp"
#include "flgrip/ident/experiment.hpp"
#include "flgrip/ident/identify.hpp"
#include "flgrip/ident/repetition.hpp"
#include "flgrip/robust/campaign.hpp"
#include "flgrip/sim/quantities.hpp"
#include "flgrip/sim/scenario.hpp"
#include "flgrip/trajectory/trajectory.hpp"
#include "flgrip/tune/tuning.hpp"

namespace flgrip::cli {

namespace po = boost::program_options;

/// Which subcommand a study file is read for; it decides the accepted sections. `study` (the
/// identify -> tune -> robustness pipeline) accepts them all, plus [excitation].
enum class StudyKind { simulation, identification, robustness, tuning, study };
/// The subcommand of each kind.
inline constexpr EnumNames<StudyKind, 5> kStudyKindCommands{{{StudyKind::simulation, "simulate"},
                                                             {StudyKind::identification, "identify"},
                                                             {StudyKind::robustness, "robustness"},
                                                             {StudyKind::tuning, "tune"},
                                                             {StudyKind::study, "study"}}};

/// The subcommand that reads a study of `kind` ("simulate", "identify", ...).
const char* command_name(StudyKind kind);

/// trajectory.mode: times (tf, ta), limits (v_max, a_max) or fourier (trajectory::TrajectoryOptions).
using TrajectoryMode = trajectory::Mode;
inline constexpr const EnumNames<TrajectoryMode, 3>& kTrajectoryModeNames = trajectory::kModeNames;

/// controller.gains: the form the gains are given in. damping: controller.zeta*, omega0_* (paper
/// eq. 29) make the controller's Kp, Kd; direct: controller.kp*, kd* are its Kp, Kd.
enum class GainForm { damping, direct };
inline constexpr EnumNames<GainForm, 2> kGainFormNames{{{GainForm::damping, "damping"}, {GainForm::direct, "direct"}}};

/// identification.start: the start of the nonlinear fit (ident::IdentificationOptions::start_from_linear).
enum class FitStart { linear, model };
inline constexpr EnumNames<FitStart, 2> kFitStartNames{{{FitStart::linear, "linear"}, {FitStart::model, "model"}}};

/// [excitation]: the identification experiment of a `study` pipeline, a designed Fourier series
/// (the pipeline's [trajectory] is the move that is tuned).
struct ExcitationSpec {
  double base_frequency = 0.125;  ///< [Hz]
  int harmonics = 5;
  double duration = 8.0;          ///< [s], the experiment's length
  double sample_period = -1.0;    ///< [s] of the controller during the experiment; < 0 = [controller]'s
};

/// identification.data_torque: what a measured CSV's torque column is; auto = command with a
/// digital [controller] (sample_period > 0), applied without one.
enum class DataTorque { automatic, command, applied };
inline constexpr EnumNames<DataTorque, 3> kDataTorqueNames{
    {{DataTorque::automatic, "auto"}, {DataTorque::command, "command"}, {DataTorque::applied, "applied"}}};

/// [identification]: what to estimate and how, in the library's own option structs.
struct IdentificationSpec {
  std::string data;                 ///< measured CSV; empty = simulate the experiment
  /// How the measured CSV was logged, beyond the [controller]'s sample_period, delay_samples and
  /// encoder_resolution and encoder_rounding (ident/measured_log.hpp): the torque column, the rows'
  /// period (0 = the controller's), the accepted jitter [fraction of the period], resampling.
  DataTorque data_torque = DataTorque::automatic;
  double data_period = 0.0;
  double data_jitter = 0.1;
  bool data_resample = false;
  Vec2 tau_std = Vec2::Zero();      ///< weights [N m]; 0 = the experiment's torque noise (else 1e-5)
  bool design = false;              ///< design the Fourier excitation (NLopt) instead of using a, b
  /// flgrip study: tune with a flagged but usable identification (its flags on the first screen)
  /// instead of stopping after it (flgrip identify ignores it).
  bool continue_when_flagged = false;
  /// Run the second estimator (IDIM-IV, ident/instrumental.hpp) beside the parallel filter and
  /// compare them (finding estimators_disagree); needs filter = parallel.
  bool cross_check = false;
  /// unknowns, filter, nls.loss, nls.loss_scale, start_from_linear (noise and known: from the study)
  ident::IdentificationOptions options;
  ident::ExcitationLimits limits;   ///< of the designed excitation
  /// criterion, max_evaluations (harmonics, base_frequency, seed: from [trajectory], [experiment])
  ident::ExcitationDesignOptions design_options;
  /// repetitions (0 = no validation by repetition), threads (seed: [experiment]'s)
  ident::RepetitionOptions repetition;
};

/// [robustness]: the Monte-Carlo campaign (samples, design, seed and threads: the library's own
/// robust::CampaignOptions) and the specs whose exceedance it estimates.
struct RobustnessSpec : robust::CampaignOptions {
  Vec2 final_error_limit = Vec2::Constant(1e-3);  ///< [rad]
  Vec2 torque_limit = Vec2::Constant(kInf);       ///< [N m]; inf = no torque spec
  bool sensitivity = false;                       ///< Sobol indices (N (k + 2) more simulations)
  long long sensitivity_samples = 1000;           ///< N of the Sobol scheme
  bool sweeps = true;                             ///< one-at-a-time sweeps and worst-case corners
  int sweep_points = 11;
  long long envelope_samples = 1000;              ///< samples behind the e(t) bands; 0 = none
};

/// [tuning]: decision variables (bounds read from "LOWER UPPER"), objective and limits.
struct TuningSpec {
  /// LOWER, UPPER per sim::quantity_names(sim::kTunable), finite with 0 < LOWER < UPPER; nullopt = not tuned
  std::vector<std::optional<std::pair<double, double>>> bounds =
      std::vector<std::optional<std::pair<double, double>>>(sim::count_quantities(sim::kTunable));
  /// The objective, the limits and the optimizer (algorithm, local, evaluations, seed, effort_weight,
  /// constraint_samples); the variables come from the field above.
  tune::TuningOptions options;
  bool robust = false;                 ///< over the [uncertainty] ensemble
  /// robust: samples (ensemble_samples), quantile, alpha, verification_samples, backoff_rounds; the
  /// ensemble's parameters and seed are filled in by the tune command.
  tune::RobustTuning robust_options;
  int landscape_points = 21;           ///< two-variable nominal studies: the grid of the landscape figure
};

/// How many quantities a [uncertainty] section may name (sim::quantity_names(sim::kUncertain)).
inline const int kNumUncertain = static_cast<int>(sim::count_quantities(sim::kUncertain));

/// A fully resolved study.
struct SimulationStudy {
  StudyKind kind = StudyKind::simulation;
  std::string name, description;
  std::string file;  ///< the study file as given on the command line
  std::string include;  ///< [study] include, as given
  trajectory::TrajectoryOptions trajectory;  ///< [trajectory], the keys in degrees converted at the key
  GainForm gain_form = GainForm::damping;  ///< the gains themselves: scenario.controller.gains
  /// The keys bound through sim::Quantity::coordinate: the damping form's omega0 and zeta
  /// (controller.gains = damping; ta unused), from which the controller's Kp, Kd are made once, and
  /// the control law's own parameters (`law`, copied to scenario.controller.law_parameters).
  sim::TuningPoint damping;
  sim::Scenario scenario;               ///< [plant], [controller_model], [controller] (law, limits, digital)
  sim::SimOptions sim;                  ///< [sim]
  ident::ExperimentOptions experiment;  ///< [experiment]
  ExcitationSpec excitation;
  IdentificationSpec identification;
  RobustnessSpec robustness;
  TuningSpec tuning;
  /// distribution texts per sim::quantity_names(sim::kUncertain); empty = fixed
  std::vector<std::string> uncertainty = std::vector<std::string>(sim::count_quantities(sim::kUncertain));
  std::string uncertainty_from_identification;         ///< estimates.json of an identify run
  robust::NonPhysical non_physical = robust::NonPhysical::reject;  ///< [uncertainty] non_physical
  std::filesystem::path output_dir;
  bool plots = true;
};

/// The study keys (section.key) of `kind` with defaults, units and help.
po::options_description study_options(StudyKind kind);
inline po::options_description simulation_study_options() { return study_options(StudyKind::simulation); }

/// Loads `file`, with `overrides` (from the command line, parsed with study_options(kind)) taking
/// precedence. Throws InputError with a one-line message naming the file and line (or the
/// command-line option), the key, the value and the rule.
SimulationStudy load_study(const std::string& file, const po::variables_map& overrides, StudyKind kind);
inline SimulationStudy load_simulation_study(const std::string& file, const po::variables_map& overrides) {
  return load_study(file, overrides, StudyKind::simulation);
}

/// The study's [uncertainty] distributions (absolute, relative forms resolved against the nominal
/// scenario), skipping unset and "fixed" keys; each keeps the user's text as its description.
std::vector<robust::UncertainParameter> uncertain_parameters(const SimulationStudy& study);

/// The jointly normal parameters of [uncertainty] from_identification (an identify run's
/// estimates.json, relative to the study file), with the study's nominal plant moved to their mean;
/// nullopt without the key. Throws InputError for a bad file or a parameter that also has its own
/// distribution.
std::optional<robust::CorrelatedParameters> identified_uncertainty(SimulationStudy& study);
/// The same for correlated parameters at hand (an identify stage's, named by their `source`).
robust::CorrelatedParameters use_identified_uncertainty(SimulationStudy& study, robust::CorrelatedParameters correlated);

/// One stage of a `study` pipeline (kind identification, tuning or robustness): the pipeline with
/// that kind, the sections that kind lacks at their defaults (as its study file has them); for
/// identification, [trajectory] becomes the [excitation] experiment (a Fourier
/// series the identify stage designs, unless identification.data is given).
SimulationStudy stage_study(const SimulationStudy& pipeline, StudyKind kind);

/// "LOWER UPPER" of tuning bounds (as resolved.ini and messages write them); empty for nullopt.
std::string bounds_text(const std::optional<std::pair<double, double>>& bounds);

/// The INI text that repeats the study: every key of its kind with its effective value.
std::string resolved_ini(const SimulationStudy& study);

/// excitation.ini: a [trajectory] section (mode = fourier, the start angles q0, base_frequency,
/// harmonics and the coefficients of the harmonics in use) that repeats `excitation` in a study
/// that includes it; numbers written as resolved.ini writes them (they read back bit for bit).
std::string excitation_ini(const SimulationStudy& study, const trajectory::FourierTrajectory& excitation);

}  // namespace flgrip::cli
