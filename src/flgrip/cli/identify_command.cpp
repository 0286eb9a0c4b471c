#include <unistd.h>

#include <cstdio>
#include <iostream>
#include <optional>

#include "flgrip/cli/command_line.hpp"
#include "flgrip/cli/commands.hpp"
#include "flgrip/cli/stages.hpp"
#include "flgrip/cli/study_file.hpp"
#include "flgrip/core/error.hpp"
#include "flgrip/ident/excitation.hpp"
#include "flgrip/ident/experiment.hpp"
#include "flgrip/ident/identify.hpp"
#include "flgrip/ident/nonlinear_ls.hpp"
#include "flgrip/ident/repetition.hpp"
#include "flgrip/report/identification_report.hpp"
#include "flgrip/report/flags.hpp"
#include "flgrip/report/html.hpp"
#include "flgrip/report/output_dir.hpp"

namespace flgrip::cli {
namespace {

// The estimator's settings from the study's [identification] and [experiment] sections.
ident::IdentificationOptions identification_options(const SimulationStudy& s) {
  ident::IdentificationOptions o;
  o.unknowns.payload = s.identification.payload;
  o.unknowns.friction = s.identification.friction;
  for (int j = 0; j < 2; ++j) {
    const double given = s.identification.tau_std[j], sensor = s.experiment.tau_noise_std[j];
    o.noise.tau_std[j] = given > 0.0 ? given : sensor > 0.0 ? sensor : 1e-5;
  }
  o.filter.half_window = s.identification.filter_half_window;
  o.filter.order = s.identification.filter_order;
  o.nls.loss = ident::parse_loss(s.identification.loss, "identification");
  o.nls.loss_scale = s.identification.loss_scale;
  o.start_from_linear = s.identification.start == "linear";
  o.known = s.scenario.controller.model;  // the nominal model: known g, start, fixed parameters
  o.validate("identification");
  return o;
}

}  // namespace

int identify_command(const std::vector<std::string>& args) {
  const po::options_description keys = study_options(StudyKind::identification);
  po::options_description extra("Identify options");
  extra.add_options()("data", po::value<std::string>()->value_name("FILE.csv"),
                      "measured data (overrides identification.data): t, q1, q2, tau1, tau2 [, dq1, dq2, ddq1, ddq2]");
  const StudyCommandLine cl = parse_study_command_line(args, keys, extra);
  if (cl.help) {
    print_study_help(
        "flgrip identify STUDY.ini [--data FILE.csv] [--out DIR] [--section.key value ...]",
        "Estimates the gripper's link masses and lengths (and, on request, payload and friction) from an\n"
        "experiment: measured data (--data) or a simulated experiment in which [plant] tracks [trajectory]\n"
        "under [controller] with its nominal [controller_model], sampled with the [experiment] sensors.\n"
        "Linear least squares on the lumped parameters starts a Ceres fit on the physical ones; the report\n"
        "gives standard errors, 95 % intervals, correlations and identifiability, and with\n"
        "identification.repetitions > 0 validates them by repetition against the Cramer-Rao bound.\n"
        "Writes estimates.json, identified.ini, fit.csv, resolved.ini, figures and report.md atomically.\n"
        "Writes summary.json (with its flags) too. Exit codes: 0 ok, 2 bad input (nothing written), 3 flagged: the\n"
        "fit failed, the parameters are not (or poorly) identifiable, the designed excitation violates its limits or\n"
        "the validation failed (result written, flags in summary.json and on the report's first screen), 1 I/O failure.",
        keys, extra);
    return kExitOk;
  }
  SimulationStudy study = load_study(cl.study_file, cl.overrides, StudyKind::identification);
  if (cl.overrides.count("data")) study.identification.data = cl.overrides["data"].as<std::string>();
  if (cl.out_dir) study.output_dir = *cl.out_dir;
  return identify_study(std::move(study), {}, nullptr);
}

int identify_study(SimulationStudy study, const StageContext& context, report::IdentificationOutcome* handed_over) {
  const ident::IdentificationOptions options = identification_options(study);
  if (!study.identification.data.empty() && study.identification.repetitions > 0)
    throw InputError(study.file + ": identification.repetitions = " + std::to_string(study.identification.repetitions) +
                     ": validation by repetition needs a simulated experiment (no identification.data / --data)");

  // The excitation: designed (NLopt) within the study's limits, or as given.
  ident::ExcitationLimits limits;
  const IdentificationSpec& spec = study.identification;
  for (int j = 0; j < 2; ++j) {
    limits.q_min[j] = deg_to_rad(spec.q_min_deg[j]);
    limits.q_max[j] = deg_to_rad(spec.q_max_deg[j]);
  }
  limits.dq_max = spec.dq_max;
  limits.tau_max = spec.tau_max;
  std::optional<ident::ExcitationDesign> design;
  const model::Parameters& nominal = study.scenario.controller.model;
  ident::ExcitationDesignOptions d;
  if (spec.design) {
    limits.validate("identification");
    d.harmonics = study.trajectory.harmonics;
    d.base_frequency = study.trajectory.base_frequency;
    d.criterion = ident::parse_design_criterion(spec.design_criterion, "identification");
    d.max_evaluations = spec.design_evaluations;
    d.seed = study.experiment.seed;
    d.validate("identification");
  }
  // The data: measured, or a simulated experiment whose truth is known.
  ident::Dataset measured;
  std::optional<ident::Experiment> experiment;
  std::string source;
  if (!study.identification.data.empty()) {
    measured = ident::load_dataset_csv(study.identification.data);
    source = study.identification.data;
  }
  // A bad output directory: exit 2 before any work.
  report::OutputDir out(context.write_dir.empty() ? study.output_dir : context.write_dir, output_owner(study));
  if (spec.design) {
    if (::isatty(STDERR_FILENO)) std::fprintf(stderr, "flgrip identify: designing the excitation...\n");
    design = ident::design_excitation(nominal, options.unknowns, options.noise, limits, d);
    study.scenario.reference = design->excitation;
  }
  if (study.identification.data.empty()) {
    experiment = ident::simulate_experiment(study.scenario, study.sim, study.experiment);
    if (!experiment->summary.ok()) {
      std::fprintf(stderr, "flgrip identify: the simulated experiment failed: %s: %s\n",
                   std::string(sim::to_string(experiment->summary.status)).c_str(),
                   experiment->summary.message.c_str());
      out.write("resolved.ini", resolved_ini(study));
      out.write("experiment_failure.txt", experiment->summary.message + "\n");
      const report::Flags flags = {{"identify", "experiment_failed",
                                    "The simulated experiment failed (" + std::string(sim::to_string(experiment->summary.status)) +
                                        ": " + experiment->summary.message +
                                        "), so nothing was identified. Change the excitation ([trajectory] or [excitation]), "
                                        "the [controller] or [sim] so that the experiment runs to the end."}};
      out.write("summary.json", report::identification_failure_summary_json(study.name, study.file, flags));
      report::write_reports(out, "# Identification report: " + study.name + "\n\n" + report::flags_markdown(flags),
                            "flgrip identification: " + study.name);
      out.commit();
      if (handed_over != nullptr) *handed_over = {false, {}, nullptr, flags};
      std::printf("%s", report::flags_text(flags).c_str());
      return kExitNumerical;
    }
    measured = experiment->measured;
    source = "simulated experiment";
  }

  const ident::IdentificationResult result = ident::identify(measured, options);
  std::optional<ident::RepetitionSummary> repetitions;
  std::optional<model::Parameters> truth;
  std::optional<Eigen::MatrixXd> crb;
  if (experiment) {
    truth = study.scenario.plant;
    const ident::Dataset& t = experiment->truth;
    crb = ident::cramer_rao_bound(ident::FitData{t.q, t.dq, t.ddq, t.tau}, *truth, options.unknowns, options.noise);
    if (study.identification.repetitions > 0) {
      ident::RepetitionOptions r;
      r.repetitions = study.identification.repetitions;
      r.seed = study.experiment.seed;
      r.threads = study.identification.threads;
      r.validate("identification");
      if (::isatty(STDERR_FILENO))
        std::fprintf(stderr, "flgrip identify: %d repetitions...\n", r.repetitions);
      repetitions = ident::repeat_identification(t, *truth, study.experiment, options, r);
      crb = repetitions->crb;  // on the samples identify() fits
    }
  }

  report::IdentificationRun run{study.name, study.file, source, measured, options, result, truth, crb,
                                repetitions ? &*repetitions : nullptr, {}, design ? &*design : nullptr};
  if (study.scenario.reference.is_fourier()) {
    const trajectory::FourierTrajectory& f = study.scenario.reference.fourier();
    for (int l = 1; l <= f.harmonics(); ++l) run.signal_frequencies.push_back(l * f.base_frequency());
  } else {
    run.signal_frequencies = {0.25, 0.5, 1.0, 2.0};
  }
  if (experiment) run.angle_noise_std = study.experiment.q_noise_std;
  // Predicted accuracy of the candidates, for the same sampling and noise as the experiment.
  if (experiment) {
    const double rate = study.experiment.sample_rate, duration = study.sim.t_end;
    run.predictions.push_back({"paper's move", ident::predict_accuracy(sim::Scenario{}.reference, nominal,
                                                                         options.unknowns, options.noise, rate, duration)});
    if (limits.q_min[0] < limits.q_max[0] && limits.q_min[1] < limits.q_max[1])
      run.predictions.push_back(
          {"hand-picked excitation",
           ident::predict_accuracy(ident::hand_picked_excitation(limits, study.trajectory.base_frequency,
                                                                 std::max(3, study.trajectory.harmonics)),
                                   nominal, options.unknowns, options.noise, rate, duration)});
    run.predictions.push_back({design ? "designed excitation (used)" : "this experiment",
                               ident::predict_accuracy(study.scenario.reference, nominal, options.unknowns,
                                                       options.noise, rate, duration)});
  }
  out.write("estimates.json", report::estimates_json(run));
  out.write("summary.json", report::identification_summary_json(run));
  out.write("identified.ini", report::identified_ini(run));
  out.write("fit.csv", report::fit_csv(run));
  if (experiment) out.write("measured.csv", ident::dataset_csv(measured));
  if (repetitions) out.write("repetitions.csv", report::repetitions_csv(*repetitions));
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
  std::printf("study %s: identification %s (%s, %zu samples)\n", study.name.c_str(), outcome.c_str(), source.c_str(),
              measured.size());
  for (std::size_t i = 0; i < result.nls.estimates.size(); ++i) {
    const ident::ParameterEstimate& e = result.nls.estimates[i];
    std::printf("  %-13s %.6g +- %.2g (95 %%)", e.name.c_str(), e.value, 1.96 * e.std);
    if (truth) std::printf("   truth %.6g", ident::parameter_values(*truth, options.unknowns)[static_cast<Eigen::Index>(i)]);
    std::printf("\n");
  }
  if (repetitions)
    std::printf("  %d repetitions, %d failed, %.3g s\n", repetitions->repetitions, repetitions->failures,
                repetitions->time_s);
  if (!plots.made) std::printf("  note: %s\n", plots.message.c_str());
  std::printf("%s", report::flags_text(flags).c_str());
  std::printf("report: %s\n", (out.final_dir() / "report.md").string().c_str());
  return flags.empty() ? kExitOk : kExitNumerical;
}

}  // namespace flgrip::cli
