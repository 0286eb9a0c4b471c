#include <sys/resource.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <filesystem>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <mutex>
#include <sstream>
#include <optional>

#include "flgrip/cli/command_line.hpp"
#include "flgrip/cli/commands.hpp"
#include "flgrip/cli/stages.hpp"
#include "flgrip/cli/study_file.hpp"
#include "flgrip/core/error.hpp"
#include "flgrip/core/version.hpp"
#include "flgrip/report/checkpoint.hpp"
#include "flgrip/report/flags.hpp"
#include "flgrip/report/html.hpp"
#include "flgrip/report/output_dir.hpp"
#include "flgrip/report/plots.hpp"
#include "flgrip/report/robustness_report.hpp"
#include "flgrip/report/simulation_report.hpp"
#include "flgrip/robust/campaign.hpp"
#include "flgrip/robust/distributed.hpp"
#include "flgrip/robust/envelopes.hpp"
#include "flgrip/robust/sensitivity.hpp"
#include "flgrip/robust/sweeps.hpp"
#include "flgrip/sim/simulate.hpp"

namespace flgrip::cli {
namespace {

// Set by SIGINT (and SIGTERM): the campaign stops, drops the running chunk and writes a partial
// result of the completed ones; the phases after it stop too.
volatile std::sig_atomic_t g_interrupted = 0;
extern "C" void on_interrupt(int) { g_interrupted = 1; }

// Progress on stderr (samples done, rate, ETA), at most a few times per second; thread-safe.
std::chrono::steady_clock::time_point g_start;
void print_progress(std::size_t done, std::size_t total) {
  static std::mutex mutex;
  static std::chrono::steady_clock::time_point last;
  const auto now = std::chrono::steady_clock::now();
  const std::lock_guard<std::mutex> lock(mutex);
  if (done != total && now - last < std::chrono::milliseconds(250)) return;
  last = now;
  const double elapsed = std::chrono::duration<double>(now - g_start).count();
  const double rate = done / std::max(elapsed, 1e-9);
  std::fprintf(stderr, "\r  %zu / %zu samples, %.0f /s, ETA %.0f s   %s", done, total, rate,
               (total - done) / std::max(rate, 1e-9), done == total ? "\n" : "");
}

const char* const kUsage = "flgrip robustness STUDY.ini [--replay I] [--out DIR] [--section.key value ...]";
const char* const kAbout =
    "Monte-Carlo campaign over plant-parameter mismatch: each sample draws the [uncertainty] parameters of\n"
    "the plant from the [robustness] design (keyed by seed and sample index, so any sample replays alone\n"
    "and results do not depend on the thread count) and simulates the move while the controller keeps\n"
    "its nominal [controller_model]. Failed samples are counted with their reason, never dropped.\n"
    "Writes samples.csv, summary.json (statistics with intervals, exceedance of the specs), resolved.ini,\n"
    "figures and report.md atomically. Exit codes: 0 ok, 2 bad input (nothing written), 3 flagged: failed\n"
    "samples, rejected draws or a spec exceeded by more than 5 % of the grippers (result written, flags in\n"
    "summary.json and on the report's first screen), 1 I/O failure, 130 interrupted (partial result; rerun resumes).";

// A study's campaign: its [uncertainty] parameters and the [robustness] design.
struct CampaignSetup {
  std::vector<robust::UncertainParameter> uncertain;
  std::optional<robust::CorrelatedParameters> correlated;
  robust::CampaignOptions options;
  const robust::CorrelatedParameters* joint() const { return correlated ? &*correlated : nullptr; }
  int dimensions() const { return robust::design_dimensions(uncertain, joint()); }
};

CampaignSetup campaign_setup(SimulationStudy& study, const StageContext& context) {
  CampaignSetup c;
  c.uncertain = uncertain_parameters(study);
  c.correlated = context.identified != nullptr ? std::optional(use_identified_uncertainty(study, *context.identified))
                                               : identified_uncertainty(study);
  if (c.correlated) {
    if (study.robustness.sensitivity)
      throw InputError(study.file + ": robustness.sensitivity = true: Sobol indices need independent parameters, "
                       "not uncertainty.from_identification");
  }
  c.options = study.robustness;  // its robust::CampaignOptions
  c.options.validate("robustness");
  return c;
}

// --replay I: sample I alone, with its full trajectory and report.
int replay_sample(SimulationStudy& study, const CampaignSetup& c, long long index, bool out_given) {
  const robust::CampaignOptions& options = c.options;
  if (index < 0 || static_cast<std::size_t>(index) >= options.samples)
    throw InputError("command line: --replay = " + std::to_string(index) + ": must be a sample index in [0, " +
                     std::to_string(options.samples - 1) + "]");
  const robust::Design design(options.design, options.samples, c.dimensions(), options.seed);
  robust::DrawGuard guard;
  const sim::Scenario sc = robust::sample_scenario(study.scenario, c.uncertain, design, static_cast<std::size_t>(index),
                                                   nullptr, c.joint(), &guard);
  if (guard.rejected) {  // as in the campaign: not simulated, nothing to write
    std::printf("sample %lld: non_physical: non-physical parameter: %s (uncertainty.non_physical = %s)\n", index,
                guard.message.c_str(), std::string(robust::to_string(study.non_physical)).c_str());
    return kExitNumerical;
  }
  if (!out_given) study.output_dir /= "replay-" + std::to_string(index);
  report::OutputDir out(study.output_dir, output_owner(study));
  sim::TrajectoryLog log;
  const sim::SimSummary s = sim::simulate(sc, study.sim, &log);
  const report::SimulationRun run{study.name + " sample " + std::to_string(index), study.file, sc, study.sim, s, log};
  out.write("trajectory.csv", report::trajectory_csv(log));
  out.write("resolved.ini", resolved_ini(study));
  report::PlotSet plots;
  if (study.plots) plots = report::make_simulation_plots(out, run);
  out.write("summary.json", report::summary_json(run, plots));
  report::write_reports(out, report::report_markdown(run, plots), "flgrip robustness replay: " + run.study_name);
  out.commit();
  std::printf("sample %lld: %s, max |e| %.6g %.6g rad\nreport: %s\n", index, std::string(sim::to_string(s.status)).c_str(),
              s.metrics.max_abs_error[0], s.metrics.max_abs_error[1], (out.final_dir() / "report.md").string().c_str());
  return s.ok() ? kExitOk : kExitNumerical;
}

// The checkpoint's key: everything that changes a sample (the resolved configuration, the joint
// covariance read from a file, the flgrip version), not where the study file or output lies.
std::string campaign_identity(const SimulationStudy& study, const robust::CorrelatedParameters* joint) {
  std::string identity = configuration_text(study) + "flgrip " + std::string(version()) + "\n";
  if (joint != nullptr) {
    std::ostringstream extra_identity;
    extra_identity.precision(17);
    extra_identity << joint->mean.transpose() << "\n" << joint->covariance << "\n";
    identity += extra_identity.str();
  }
  return identity;
}

// Rank 0: loads the completed samples of the checkpoint and recomputes (and rewrites) its corrupt records.
report::CheckpointCounts resume(report::CampaignCheckpoint& checkpoint, robust::Campaign& campaign,
                                const SimulationStudy& study, const CampaignSetup& c) {
  const std::size_t resumed = checkpoint.load(campaign);
  if (resumed > 0) std::fprintf(stderr, "flgrip robustness: resuming after %zu completed samples\n", resumed);
  // Records whose checksum fails are recomputed here (samples are deterministic) and rewritten.
  const std::vector<std::size_t>& bad = checkpoint.corrupt();
  if (!bad.empty())
    std::fprintf(stderr, "flgrip robustness: %s: %zu corrupt record(s) (bad checksum, first: sample %zu) dropped; "
                 "recomputing them\n", checkpoint.path().string().c_str(), bad.size(), bad.front());
  for (std::size_t k = 0; k < bad.size();) {
    std::size_t n = 1;
    while (k + n < bad.size() && bad[k + n] == bad[k] + n) ++n;
    robust::run_campaign_range(campaign, bad[k], n, study.scenario, study.sim, c.uncertain, c.options, nullptr,
                               c.joint());
    checkpoint.rewrite(campaign, bad[k], n);
    k += n;
  }
  return {resumed, bad.size()};
}

// The hidden fault options: exit abruptly (as if killed), or raise SIGINT, after that many chunks (-1: never).
CampaignFaults campaign_faults(const po::variables_map& vm) {
  CampaignFaults f;
  if (vm.count("abort-after-chunks")) f.abort_after_chunks = vm["abort-after-chunks"].as<int>();
  if (vm.count("interrupt-after-chunks")) f.interrupt_after_chunks = vm["interrupt-after-chunks"].as<int>();
  return f;
}

// Runs the samples [first, samples) in chunks, each checkpointed (rank 0) once complete on every
// rank; stops after the chunk during which Ctrl-C came. Returns the number of completed samples.
std::size_t run_chunks(robust::Campaign& campaign, std::size_t first_sample, const SimulationStudy& study,
                       const CampaignSetup& c, const robust::Ranks& ranks, report::CampaignCheckpoint* checkpoint,
                       const CampaignFaults& faults, int& threads_used) {
  const robust::CampaignOptions& options = c.options;
  const std::size_t chunk = std::max<std::size_t>(256, options.samples / 50);
  int chunks = 0;
  std::size_t completed = first_sample;
  for (std::size_t first = first_sample; first < options.samples; first += chunk) {
    const std::size_t count = std::min(chunk, options.samples - first);
    ranks.run_range(campaign, first, count, study.scenario, study.sim, c.uncertain, options,
                    ::isatty(STDERR_FILENO) ? print_progress : nullptr, c.joint(), &g_interrupted);
    // A chunk during which Ctrl-C (or mpirun's SIGTERM) came on any rank may be incomplete: it is
    // dropped, not checkpointed, and the same command recomputes it.
    if (ranks.max(static_cast<std::size_t>(g_interrupted)) != 0) break;
    threads_used = std::max(threads_used, campaign.threads_used);
    if (checkpoint != nullptr) checkpoint->append(campaign, first, count);
    completed = first + count;
    if (++chunks == faults.abort_after_chunks) std::_Exit(137);
    if (chunks == faults.interrupt_after_chunks) std::raise(SIGINT);
    // Every rank stops after the same chunk.
    if (ranks.max(static_cast<std::size_t>(g_interrupted)) != 0) break;
  }
  return completed;
}

// The analyses after a complete campaign (rank 0): Sobol indices, sweeps and corners, envelopes.
struct Phases {
  std::optional<robust::SensitivityResult> sensitivity;
  std::vector<robust::SweepPoint> sweep, box_corners;
  std::optional<robust::Envelopes> envelopes;
  const char* interrupted_in = nullptr;  // the phase Ctrl-C stopped, if any
};

// They stop at Ctrl-C too. Their samples are all checkpointed, so the result is partial (without
// the phase) and the same command resumes: it loads every sample and runs the phases again.
Phases run_phases(const SimulationStudy& study, const CampaignSetup& c, bool partial) {
  Phases p;
  const std::vector<robust::UncertainParameter>& uncertain = c.uncertain;
  const robust::CampaignOptions& options = c.options;
  const auto stopped = [&](const char* phase) {
    if (g_interrupted != 0 && p.interrupted_in == nullptr) p.interrupted_in = phase;
    return p.interrupted_in != nullptr;
  };
  if (!partial && study.robustness.sensitivity && !uncertain.empty() && !stopped("the Sobol indices")) {
    robust::SensitivityOptions so;
    so.base_samples = static_cast<std::size_t>(study.robustness.sensitivity_samples);
    so.seed = options.seed;
    so.threads = options.threads;
    so.stop = &g_interrupted;
    if (::isatty(STDERR_FILENO))
      std::fprintf(stderr, "  Sobol indices: %zu simulations...\n", so.base_samples * (uncertain.size() + 2));
    p.sensitivity = robust::sobol_sensitivity(study.scenario, study.sim, uncertain, so);
    if (stopped("the Sobol indices")) p.sensitivity.reset();
  }
  if (!partial && study.robustness.sweeps && !uncertain.empty() && !stopped("the sweeps")) {
    p.sweep = robust::one_at_a_time(study.scenario, study.sim, uncertain, study.robustness.sweep_points,
                                    options.threads, &g_interrupted);
    if (uncertain.size() <= 12 && !stopped("the sweeps"))
      p.box_corners = robust::corners(study.scenario, study.sim, uncertain, options.threads, &g_interrupted);
    if (stopped("the sweeps")) p.sweep.clear(), p.box_corners.clear();
  }
  if (!partial && study.robustness.envelope_samples > 0 && !stopped("the envelopes")) {
    p.envelopes = robust::time_envelopes(
        study.scenario, study.sim, uncertain, options,
        std::min<std::size_t>(options.samples, static_cast<std::size_t>(study.robustness.envelope_samples)), 201,
        c.joint(), &g_interrupted);
    if (stopped("the envelopes")) p.envelopes.reset();
  }
  return p;
}

// Writes the results (rank 0) and prints the summary; returns the exit code.
int write_results(report::OutputDir& out, const SimulationStudy& study, const CampaignSetup& c,
                  const robust::Campaign& campaign, const sim::SimSummary& nominal, const Phases& p,
                  std::size_t resumed, std::size_t completed, const report::CheckpointCounts& counts, bool partial,
                  bool several_ranks, report::CampaignCheckpoint& checkpoint, report::RobustnessOutcome* outcome) {
  const bool interrupted = partial || p.interrupted_in != nullptr;
  std::vector<double> nominal_values;
  for (const robust::UncertainParameter& u : c.uncertain)
    nominal_values.push_back(robust::scenario_parameter(study.scenario, u.name));
  const report::RobustnessRun run{study.name, study.file, c.uncertain, c.options, campaign, nominal, nominal_values,
                                  study.robustness.final_error_limit, study.robustness.torque_limit,
                                  p.sensitivity ? &*p.sensitivity : nullptr, c.joint(),
                                  p.sweep.empty() ? nullptr : &p.sweep,
                                  p.box_corners.empty() ? nullptr : &p.box_corners,
                                  p.envelopes ? &*p.envelopes : nullptr, partial ? c.options.samples : 0, counts,
                                  p.interrupted_in};
  out.write("samples.csv", report::samples_csv(run));
  out.write("summary.json", report::robustness_summary_json(run));
  if (!p.sweep.empty()) out.write("oat.csv", report::sweep_csv(run, p.sweep, false));
  if (p.envelopes) out.write("envelopes.csv", report::envelopes_csv(*p.envelopes));
  if (!p.box_corners.empty()) out.write("corners.csv", report::sweep_csv(run, p.box_corners, true));
  out.write("resolved.ini", resolved_ini(study));
  report::PlotSet plots;
  // Under mpirun the ranks have a second between Ctrl-C (SIGTERM) and SIGKILL (odls_base_sigkill_timeout):
  // a partial result is written without figures there, so that it is written at all.
  if (interrupted && several_ranks) plots.message = "figures skipped: interrupted under mpirun";
  else if (study.plots) plots = report::make_robustness_plots(out, run);
  else plots.message = "output.plots = false";
  report::write_reports(out, report::robustness_markdown(run, plots), "flgrip robustness: " + study.name);
  out.commit();
  if (!interrupted) checkpoint.remove();  // a partial result keeps it: the same command resumes
  if (outcome != nullptr && !interrupted) *outcome = report::robustness_outcome(run);
  std::printf("study %s: %zu samples (%zu resumed from the checkpoint, %zu computed in %.3g s on %d rank(s) x %d threads, "
              "%.0f samples/s), %zu failed\n",
              study.name.c_str(), campaign.samples.size(), resumed, completed - resumed, campaign.time_s, campaign.ranks,
              campaign.threads_used, (completed - resumed) / std::max(campaign.time_s, 1e-9), campaign.failures);
  if (!plots.made) std::printf("  note: %s\n", plots.message.c_str());
  const report::Flags flags = report::robustness_flags(run);
  std::printf("%s", report::flags_text(flags).c_str());
  std::printf("report: %s%s\n", (out.final_dir() / "report.md").string().c_str(), interrupted ? " (partial)" : "");
  return interrupted ? kExitInterrupted : flags.empty() ? kExitOk : kExitNumerical;
}

}  // namespace

int robustness_command(const std::vector<std::string>& args) {
  const po::options_description keys = study_options(StudyKind::robustness);
  po::options_description extra("Robustness options");
  extra.add_options()("replay", po::value<long long>()->value_name("I"),
                      "simulate sample I alone and write its full trajectory and report");
  // Hidden, for fault tests: exit abruptly (as if killed) after this many checkpointed chunks.
  po::options_description hidden("");
  hidden.add_options()("abort-after-chunks", po::value<int>(), "")("interrupt-after-chunks", po::value<int>(), "");
  po::options_description accepted;
  accepted.add(extra).add(hidden);
  const StudyCommandLine cl = parse_study_command_line(args, keys, accepted);
  if (cl.help) {
    print_study_help(kUsage, kAbout, keys, extra);
    return kExitOk;
  }
  SimulationStudy study = load_study(cl.study_file, cl.overrides, StudyKind::robustness);
  if (cl.out_dir) study.output_dir = *cl.out_dir;
  if (cl.overrides.count("replay"))
    return replay_sample(study, campaign_setup(study, {}), cl.overrides["replay"].as<long long>(), cl.out_dir.has_value());
  return robustness_study(std::move(study), {}, nullptr, campaign_faults(cl.overrides));
}

int robustness_study(SimulationStudy study, const StageContext& context, report::RobustnessOutcome* outcome,
                     CampaignFaults faults) {
  const CampaignSetup c = campaign_setup(study, context);
  // The samples are kept in memory until the statistics: refuse before the run what cannot fit.
  check_campaign_memory(study, c.dimensions(), c.uncertain.size());

  // Every rank validates and stages alike (so no rank waits in a collective for one that failed);
  // rank 0 alone writes, checkpoints and commits.
  const robust::Ranks& ranks = robust::Ranks::world();
  report::OutputDir out(context.write_dir.empty() ? study.output_dir : context.write_dir, output_owner(study));
  const sim::SimSummary nominal = sim::simulate(study.scenario, study.sim);
  g_start = std::chrono::steady_clock::now();
  // The campaign runs in chunks, each appended to a checkpoint next to the output directory; a
  // restart of the same configuration resumes after the last complete chunk.
  const std::string identity = campaign_identity(study, c.joint());
  // Ctrl-C from here on stops the campaign: the running chunk is dropped, the completed ones are
  // written as a partial result (before the checkpoint exists, too).
  // mpirun passes Ctrl-C on to the ranks as SIGTERM (and SIGKILL a second later, by default).
  g_interrupted = 0;
  std::signal(SIGINT, on_interrupt);
  std::signal(SIGTERM, on_interrupt);
  const std::filesystem::path checkpoint_path =
      out.final_dir().parent_path() / ("." + out.final_dir().filename().string() + ".checkpoint");
  std::optional<report::CampaignCheckpoint> checkpoint;
  robust::Campaign campaign;
  campaign.samples.resize(c.options.samples);
  report::CheckpointCounts counts;
  if (ranks.is_root()) {
    checkpoint.emplace(checkpoint_path, report::hash_text(identity), c.options.samples, c.dimensions());
    counts = resume(*checkpoint, campaign, study, c);
  }
  const std::size_t resumed = ranks.broadcast(counts.resumed_samples);
  int threads_used = 0;  // threads of the chunks computed in this run (0: none)
  const std::size_t completed =
      run_chunks(campaign, resumed, study, c, ranks, checkpoint ? &*checkpoint : nullptr, faults, threads_used);
  const bool partial = completed < c.options.samples;
  if (!ranks.is_root()) {  // rank 0 has every row and writes the results
    std::signal(SIGINT, SIG_DFL);
    std::signal(SIGTERM, SIG_DFL);
    return partial ? kExitInterrupted : kExitOk;
  }
  if (partial) {
    std::fprintf(stderr, "\nflgrip robustness: interrupted after %zu of %zu samples; the same command resumes\n",
                 completed, c.options.samples);
    campaign.samples.resize(completed);
  }
  campaign.ranks = ranks.size();
  campaign.threads_used = threads_used;
  robust::recount_failures(campaign, study.scenario, study.sim, c.uncertain, c.options, c.joint());
  campaign.time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - g_start).count();
  const Phases phases = run_phases(study, c, partial);
  std::signal(SIGINT, SIG_DFL);  // the result is written from here on
  std::signal(SIGTERM, SIG_DFL);
  if (phases.interrupted_in != nullptr)
    std::fprintf(stderr, "\nflgrip robustness: interrupted during %s after all %zu samples; the same command resumes "
                 "(the samples are checkpointed)\n", phases.interrupted_in, completed);
  return write_results(out, study, c, campaign, nominal, phases, resumed, completed, counts, partial,
                       ranks.size() > 1, *checkpoint, outcome);
}

}  // namespace flgrip::cli
