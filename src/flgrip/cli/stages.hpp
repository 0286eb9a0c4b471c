#pragma once
// What the `study` pipeline shares with the subcommands whose stages it runs: each subcommand's
// work after its command line, run alone (`flgrip tune STUDY.ini`) or as a stage of `flgrip study`,
// which writes into its work folder and hands each stage what the earlier ones found, in memory.
#include <filesystem>

#include "flgrip/cli/study_file.hpp"
#include "flgrip/report/identification_report.hpp"
#include "flgrip/report/robustness_report.hpp"
#include "flgrip/report/tuning_report.hpp"
#include "flgrip/tune/tuning.hpp"

namespace flgrip::cli {

/// The tuning problem of a study's [tuning] section (variables from "LOWER UPPER" bounds, started
/// at the study's own values). Throws InputError naming the file and key.
tune::TuningOptions tuning_options(const SimulationStudy& study);

/// How a subcommand's work runs; the defaults are the subcommand alone.
struct StageContext {
  /// The folder written; empty = study.output_dir. What the files say names study.output_dir and
  /// study.file (for a stage of `flgrip study`: the final folders, not the work folder).
  std::filesystem::path write_dir;
  /// The identify stage's estimate and covariance, used instead of reading the file of
  /// [uncertainty] from_identification (which study.uncertainty_from_identification still names).
  const robust::CorrelatedParameters* identified = nullptr;
};

/// The work of `flgrip identify`, `flgrip tune` and `flgrip robustness` on a loaded study (command-line
/// overrides applied): runs it, writes its folder and returns the exit code; `*outcome` (when not
/// null) gets what later stages need, when the folder was written. Throws InputError on bad input.
int identify_study(SimulationStudy study, const StageContext& context, report::IdentificationOutcome* outcome);
int tune_study(SimulationStudy study, const StageContext& context, report::TuningOutcome* outcome,
               int abort_after_evaluations = -1);
/// The hidden fault options of `flgrip robustness` (-1: none).
struct CampaignFaults {
  int abort_after_chunks = -1, interrupt_after_chunks = -1;
};
int robustness_study(SimulationStudy study, const StageContext& context, report::RobustnessOutcome* outcome,
                     CampaignFaults faults = {});

}  // namespace flgrip::cli
