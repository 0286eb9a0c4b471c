#include <unistd.h>

#include <cstdio>
#include <iostream>
#include <optional>

#include "flgrip/cli/stages.hpp"
#include "flgrip/cli/command_line.hpp"
#include "flgrip/cli/commands.hpp"
#include "flgrip/cli/study_file.hpp"
#include "flgrip/core/error.hpp"
#include "flgrip/ident/excitation.hpp"
#include "flgrip/ident/experiment.hpp"
#include "flgrip/ident/findings.hpp"
#include "flgrip/ident/identify.hpp"
#include "flgrip/ident/instrumental.hpp"
#include "flgrip/ident/measured_log.hpp"
#include "flgrip/ident/nonlinear_ls.hpp"
#include "flgrip/ident/repetition.hpp"
#include "flgrip/report/identification_report.hpp"
#include "flgrip/report/flags.hpp"
#include "flgrip/report/html.hpp"
#include "flgrip/report/output_dir.hpp"

namespace flgrip::cli {
namespace {

// How the data were logged: the [controller]'s period, delay and encoder (resolution, rounding: the
// rig's controller, which is also what a closed-loop estimator simulates) and [identification]'s
// data_torque (ident/chain.hpp).
ident::MeasurementChain measurement_chain(const SimulationStudy& s) {
  const control::DigitalOptions& digital = s.scenario.controller.digital;
  ident::MeasurementChain c;
  c.sample_period = digital.sample_period;
  c.delay_samples = digital.sample_period > 0.0 ? digital.delay_samples : 0;
  c.encoder_resolution = digital.encoder_resolution;
  c.rounding = digital.encoder_rounding;
  const DataTorque t = s.identification.data_torque;
  c.torque = t == DataTorque::command || (t == DataTorque::automatic && c.digital()) ? ident::TorqueSignal::command
                                                                                       : ident::TorqueSignal::applied;
  return c;
}

// The estimator's settings from the study's [identification] and [experiment] sections.
ident::IdentificationOptions identification_options(const SimulationStudy& s) {
  ident::IdentificationOptions o = s.identification.options;
  for (int j = 0; j < 2; ++j) {
    const double given = s.identification.tau_std[j], sensor = s.experiment.tau_noise_std[j];
    o.noise.tau_std[j] = given > 0.0 ? given : sensor > 0.0 ? sensor : 1e-5;
  }
  o.known = s.scenario.controller.model;  // the nominal model: known g, start, fixed parameters
  o.chain = measurement_chain(s);
  // Parallel filter: cut-off 0 = 8 x the Fourier excitation's highest harmonic. (A simulated
  // experiment's chain is set from the experiment itself, identify_study.)
  if (o.derivative_filter == ident::DerivativeFilter::parallel) {
    if (o.parallel.cutoff_hz == 0.0 && s.scenario.reference.is_fourier()) {
      const trajectory::FourierTrajectory& f = s.scenario.reference.fourier();
      o.parallel.cutoff_hz = 8.0 * f.base_frequency() * f.harmonics();
    }
    require(o.parallel.cutoff_hz > 0.0, s.file, "identification.filter_cutoff_hz", 0.0,
            "0 (automatic) needs trajectory.mode = fourier");
    const double highest = s.experiment.sample_rate / 20.0;
    require(!s.identification.data.empty() || o.parallel.cutoff_hz <= highest, s.file,
            "identification.filter_cutoff_hz", o.parallel.cutoff_hz,
            "must be <= experiment.sample_rate / 20 = " + format_number(highest) + " Hz");
  }
  o.validate("identification");
  return o;
}

// The format of measured data: the chain, the rows' period, the accepted jitter, resampling.
ident::LogFormat log_format(const SimulationStudy& s) {
  ident::LogFormat f;
  f.chain = measurement_chain(s);
  f.log_period = s.identification.data_period;
  f.jitter = s.identification.data_jitter;
  f.resample = s.identification.data_resample;
  f.model = s.scenario.controller.model;
  return f;
}

const char* const kUsage = "flgrip identify STUDY.ini [--data FILE.csv] [--out DIR] [--section.key value ...]";
const char* const kAbout =
    "Estimates the gripper's link masses and lengths (and, on request, payload and friction) from an\n"
    "experiment: measured data (--data) or a simulated experiment in which [plant] tracks [trajectory]\n"
    "under [controller] with its nominal [controller_model], sampled with the [experiment] sensors.\n"
    "Linear least squares on the lumped parameters starts a Ceres fit on the physical ones; the report\n"
    "gives standard errors, 95 % intervals, correlations and identifiability, and with\n"
    "identification.repetitions > 0 validates them by repetition against the Cramer-Rao bound.\n"
    "Writes estimates.json, identified.ini, fit.csv, resolved.ini, figures and report.md atomically.\n"
    "Writes summary.json (with its flags) too. Exit codes: 0 ok, 2 bad input (nothing written), 3 flagged: the\n"
    "fit failed, the parameters are not (or poorly) identifiable, the designed excitation violates its limits or\n"
    "the validation failed (result written, flags in summary.json and on the report's first screen), 1 I/O failure.";

// The excitation design's settings (identification.design = true), validated with its limits.
ident::ExcitationDesignOptions design_options(const SimulationStudy& study, const ident::ExcitationLimits& limits) {
  ident::ExcitationDesignOptions d = study.identification.design_options;
  limits.validate("identification");
  d.harmonics = study.trajectory.harmonics;
  d.base_frequency = study.trajectory.base_frequency;
  d.seed = study.experiment.seed;
  d.validate("identification");
  return d;
}

// A simulated experiment that did not run to the end: resolved.ini, the failure and its flag are
// written, nothing is identified.
int experiment_failed(report::OutputDir& out, const SimulationStudy& study, const sim::SimSummary& summary,
                      report::IdentificationOutcome* handed_over) {
  std::fprintf(stderr, "flgrip identify: the simulated experiment failed: %s: %s\n",
               std::string(sim::to_string(summary.status)).c_str(), summary.message.c_str());
  out.write("resolved.ini", resolved_ini(study));
  out.write("experiment_failure.txt", summary.message + "\n");
  const report::Flags flags = report::flags_of("identify", ident::experiment_findings(summary));
  out.write("summary.json", report::identification_failure_summary_json(study.name, study.file, flags));
  report::write_reports(out, "# Identification report: " + study.name + "\n\n" + report::flags_markdown(flags),
                        "flgrip identification: " + study.name);
  out.commit();
  if (handed_over != nullptr) *handed_over = {false, {}, nullptr, flags};
  std::printf("%s", report::flags_text(flags).c_str());
  return kExitNumerical;
}

// A simulated experiment's truth, its Cramer-Rao bound and, with identification.repetitions > 0,
// the validation by repetition.
struct Validation {
  std::optional<model::Parameters> truth;
  std::optional<Eigen::MatrixXd> crb;
  std::optional<ident::RepetitionSummary> repetitions;
};

Validation validation(const SimulationStudy& study, const ident::Experiment& experiment,
                      const ident::IdentificationOptions& options) {
  Validation v;
  v.truth = study.scenario.plant;
  const ident::Dataset& t = experiment.truth;
  v.crb = ident::experiment_bound(study.scenario, study.experiment, experiment, options.unknowns, options.noise);
  if (study.identification.repetition.repetitions > 0) {
    ident::RepetitionOptions r = study.identification.repetition;
    r.seed = study.experiment.seed;
    r.validate("identification");
    if (::isatty(STDERR_FILENO)) std::fprintf(stderr, "flgrip identify: %d repetitions...\n", r.repetitions);
    // Under a digital controller the noise acts inside the loop: each repetition is simulated.
    v.repetitions = ident::is_digital_experiment(study.scenario)
                        ? ident::repeat_identification(study.scenario, study.sim, study.experiment, options, r)
                        : ident::repeat_identification(t, *v.truth, study.experiment, options, r);
    v.crb = v.repetitions->crb;  // on the samples identify() fits
  }
  return v;
}

// The excitation's frequencies and, for a simulated experiment, the predicted accuracy of the
// candidates for the same sampling and noise.
void add_experiment_facts(report::IdentificationRun& run, const SimulationStudy& study,
                          const ident::ExcitationLimits& limits, bool simulated, bool designed) {
  if (study.scenario.reference.is_fourier()) {
    const trajectory::FourierTrajectory& f = study.scenario.reference.fourier();
    for (int l = 1; l <= f.harmonics(); ++l) run.signal_frequencies.push_back(l * f.base_frequency());
  } else {
    run.signal_frequencies = {0.25, 0.5, 1.0, 2.0};
  }
  if (!simulated) return;
  run.angle_noise_std = study.experiment.q_noise_std;
  const model::Parameters& nominal = study.scenario.controller.model;
  const ident::IdentificationOptions& options = run.options;
  const double rate = study.experiment.sample_rate, duration = study.sim.t_end;
  run.predictions.push_back({"paper's move", ident::predict_accuracy(sim::Scenario{}.reference, nominal,
                                                                       options.unknowns, options.noise, rate, duration)});
  if (limits.q_min[0] < limits.q_max[0] && limits.q_min[1] < limits.q_max[1])
    run.predictions.push_back(
        {"hand-picked excitation",
         ident::predict_accuracy(ident::hand_picked_excitation(limits, study.trajectory.base_frequency,
                                                               std::max(3, study.trajectory.harmonics)),
                                 nominal, options.unknowns, options.noise, rate, duration)});
  run.predictions.push_back({designed ? "designed excitation (used)" : "this experiment",
                             ident::predict_accuracy(study.scenario.reference, nominal, options.unknowns,
                                                     options.noise, rate, duration)});
}

// Writes the results and prints the estimates; returns the exit code.
int write_results(report::OutputDir& out, const SimulationStudy& study, const report::IdentificationRun& run,
                  bool simulated, report::IdentificationOutcome* handed_over) {
  const ident::IdentificationResult& result = run.result;
  out.write("estimates.json", report::estimates_json(run));
  out.write("summary.json", report::identification_summary_json(run));
  out.write("identified.ini", report::identified_ini(run));
  out.write("fit.csv", report::fit_csv(run));
  if (simulated) out.write("measured.csv", ident::dataset_csv(run.measured));
  if (run.repetitions != nullptr) out.write("repetitions.csv", report::repetitions_csv(*run.repetitions));
  if (run.excitation != nullptr) {
    out.write("excitation.csv", report::excitation_csv(*run.excitation));
    out.write("excitation.ini", excitation_ini(study, run.excitation->excitation));
  }
  out.write("resolved.ini", resolved_ini(study));
  report::PlotSet plots;
  if (study.plots) plots = report::make_identification_plots(out, run);
  else plots.message = "output.plots = false";
  report::write_reports(out, report::identification_markdown(run, plots), "flgrip identification: " + study.name);
  out.commit();
  if (handed_over != nullptr) *handed_over = report::identification_outcome(run);

  const report::Flags flags = report::identification_flags(run);
  // "identification ok" only when every check passed: a flagged fit says so on its first line.
  std::string outcome = std::string(ident::to_string(result.status));
  if (!flags.empty()) {
    std::string checks;
    for (const report::Flag& f : flags) checks += (checks.empty() ? "" : ", ") + f.check;
    outcome = "FLAGGED: " + checks + " (fit status " + outcome + ")";
  }
  std::printf("study %s: identification %s (%s, %zu samples)\n", study.name.c_str(), outcome.c_str(),
              run.data_source.c_str(), run.measured.size());
  for (std::size_t i = 0; i < result.nls.estimates.size(); ++i) {
    const ident::ParameterEstimate& e = result.nls.estimates[i];
    std::printf("  %-13s %.6g +- %.2g (95 %%)", e.name.c_str(), e.value, 1.96 * e.std);
    if (run.truth)
      std::printf("   truth %.6g",
                  ident::parameter_values(*run.truth, run.options.unknowns)[static_cast<Eigen::Index>(i)]);
    std::printf("\n");
  }
  if (run.cross_check != nullptr) {
    const ident::CrossCheck& c = *run.cross_check;
    if (c.iv.ok)
      std::printf("  cross-check (IDIM-IV): largest |difference| %.2f combined std (%s): %s\n", c.comparison.max_abs_z,
                  c.comparison.worst.c_str(), c.comparison.disagree ? "the estimators disagree" : "agree");
    else
      std::printf("  cross-check (IDIM-IV) failed: %s\n", c.iv.message.c_str());
  }
  if (run.repetitions != nullptr)
    std::printf("  %d repetitions, %d failed, %.3g s\n", run.repetitions->repetitions, run.repetitions->failures,
                run.repetitions->time_s);
  if (run.data_import != nullptr)
    for (const std::string& note : run.data_import->notes) std::printf("  data: %s\n", note.c_str());
  if (!plots.made) std::printf("  note: %s\n", plots.message.c_str());
  std::printf("%s", report::flags_text(flags).c_str());
  std::printf("report: %s\n", (out.final_dir() / "report.md").string().c_str());
  return flags.empty() ? kExitOk : kExitNumerical;
}

}  // namespace

int identify_command(const std::vector<std::string>& args) {
  const po::options_description keys = study_options(StudyKind::identification);
  po::options_description extra("Identify options");
  extra.add_options()("data", po::value<std::string>()->value_name("FILE.csv"),
                      "measured data (overrides identification.data): t, q1, q2, tau1, tau2 [, dq1, dq2, ddq1, ddq2]");
  const StudyCommandLine cl = parse_study_command_line(args, keys, extra);
  if (cl.help) {
    print_study_help(kUsage, kAbout, keys, extra);
    return kExitOk;
  }
  SimulationStudy study = load_study(cl.study_file, cl.overrides, StudyKind::identification);
  if (cl.overrides.count("data")) study.identification.data = cl.overrides["data"].as<std::string>();
  if (cl.out_dir) study.output_dir = *cl.out_dir;
  return identify_study(std::move(study), {}, nullptr);
}

int identify_study(SimulationStudy study, const StageContext& context, report::IdentificationOutcome* handed_over) {
  ident::IdentificationOptions options = identification_options(study);
  const int repetitions = study.identification.repetition.repetitions;
  if (!study.identification.data.empty() && repetitions > 0)
    throw InputError(study.file + ": identification.repetitions = " + std::to_string(repetitions) +
                     ": validation by repetition needs a simulated experiment (no identification.data / --data)");

  // The excitation: designed (NLopt) within the study's limits, or as given.
  const ident::ExcitationLimits& limits = study.identification.limits;
  const bool designed = study.identification.design;
  const ident::ExcitationDesignOptions d = designed ? design_options(study, limits) : ident::ExcitationDesignOptions{};
  // The data: measured, or a simulated experiment whose truth is known.
  ident::Dataset measured;
  std::optional<ident::Experiment> experiment;
  std::optional<ident::MeasuredLog> log;
  std::string source;
  if (!study.identification.data.empty()) {
    log = ident::load_measured_log(study.identification.data, log_format(study));
    measured = log->data;
    source = study.identification.data;
  }
  // A bad output directory: exit 2 before any work.
  report::OutputDir out(context.write_dir.empty() ? study.output_dir : context.write_dir, output_owner(study));
  std::optional<ident::ExcitationDesign> design;
  if (designed) {
    if (::isatty(STDERR_FILENO)) std::fprintf(stderr, "flgrip identify: designing the excitation...\n");
    design = ident::design_excitation(study.scenario.controller.model, options.unknowns, options.noise, limits, d);
    study.scenario.reference = design->excitation;
  }
  if (study.identification.data.empty()) {
    experiment = ident::simulate_experiment(study.scenario, study.sim, study.experiment);
    if (!experiment->summary.ok()) return experiment_failed(out, study, experiment->summary, handed_over);
    measured = experiment->measured;
    options.chain = experiment->chain;
    source = "simulated experiment";
  }

  const ident::IdentificationResult result = ident::identify(measured, options);
  const Validation v = experiment ? validation(study, *experiment, options) : Validation{};
  report::IdentificationRun run{study.name, study.file, source, measured, options, result, v.truth, v.crb,
                                v.repetitions ? &*v.repetitions : nullptr, {}, design ? &*design : nullptr};
  if (log) run.data_import = &*log;
  // identification.cross_check: the second estimator, IDIM-IV on the same data, simulating the
  // study's controller and reference (the designed one when designed) with its estimate as the plant.
  std::optional<ident::CrossCheck> cross_check;
  if (study.identification.cross_check) {
    cross_check.emplace();
    cross_check->iv = ident::identify_iv(measured, options, study.scenario, study.sim, result);
    if (cross_check->iv.ok) cross_check->comparison = ident::compare_estimators(result.nls, cross_check->iv.iv);
    run.cross_check = &*cross_check;
  }
  add_experiment_facts(run, study, limits, experiment.has_value(), designed);
  // A simulated experiment's Fourier excitation, as a rig runs it: at the controller's rate, else
  // at the experiment's sample rate.
  std::optional<report::ExcitationSamples> excitation;
  if (experiment && study.scenario.reference.is_fourier()) {
    const double ts = study.scenario.controller.digital.sample_period;
    excitation.emplace(report::ExcitationSamples{study.scenario.reference.fourier(),
                                                 ts > 0.0 ? ts : 1.0 / study.experiment.sample_rate, study.sim.t_end});
    run.excitation = &*excitation;
  }
  return write_results(out, study, run, experiment.has_value(), handed_over);
}

}  // namespace flgrip::cli
