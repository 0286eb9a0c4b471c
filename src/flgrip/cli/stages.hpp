#pragma once
// What the `study` pipeline shares with the subcommands whose stages it runs.
#include "flgrip/cli/study_file.hpp"
#include "flgrip/tune/tuning.hpp"

namespace flgrip::cli {

/// The tuning problem of a study's [tuning] section (variables from "LOWER UPPER" bounds, started
/// at the study's own values). Throws InputError naming the file and key.
tune::TuningOptions tuning_options(const SimulationStudy& study);

}  // namespace flgrip::cli
