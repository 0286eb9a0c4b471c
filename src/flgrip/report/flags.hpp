#pragma once
// Flagged results (docs/architecture.md, "Flagged results"): a result that ran but failed a check
// (did not converge, sits on a bound, left its own limits, a spec exceeded, not identifiable, ...)
// is written in full and carries one Flag per failed check. Every subcommand lists its flags in
// summary.json ("flags", [] when none), states them on its report's first screen and exits with
// code 3 when there is any; `flgrip study` carries each stage's flags with the stage named.
// The checks are decided by the module that makes the result (sim/, ident/, robust/, tune/
// findings.hpp, as Findings of core/finding.hpp); report/ attaches the stage and formats them.
#include <filesystem>
#include <nlohmann/json_fwd.hpp>
#include <string>
#include <vector>

#include "flgrip/core/finding.hpp"

namespace flgrip::report {

/// One failed check of a result (a Finding) with the stage that ran it.
struct Flag {
  std::string stage;    ///< who ran the check: the subcommand, or the study's stage folder ("identify", ...)
  std::string check;    ///< stable machine-readable id (docs/architecture.md lists them), e.g. "excitation_infeasible"
  std::string message;  ///< one or two sentences: what happened and what to change
};
using Flags = std::vector<Flag>;

/// The findings of a module's checks (core/finding.hpp) as flags of `stage`, in their order.
Flags flags_of(const std::string& stage, const Findings& findings);

/// The "flags" array of summary.json: [{"stage", "check", "message"}, ...]; [] when none.
nlohmann::json flags_json(const Flags& flags);

/// The flags of a summary.json (or estimates.json) at `file`, re-attributed to `stage` (the study's
/// stage folder). Throws InputError naming the file unless it is JSON with a well-formed "flags" array.
Flags read_flags(const std::filesystem::path& file, const std::string& stage);

/// The first screen's block: a "Flagged" heading and one bullet per flag (stage, check, message);
/// a one-line "No flags" note when there are none.
std::string flags_markdown(const Flags& flags);

/// Lines for a terminal, "  FLAG stage/check: message", one per flag; "" when none.
std::string flags_text(const Flags& flags);

}  // namespace flgrip::report
