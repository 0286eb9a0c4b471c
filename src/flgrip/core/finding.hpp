#pragma once
// A failed check of a result (docs/architecture.md, "Flagged results"). The module that makes a
// result judges it (ident::identification_findings, tune::tuning_findings, ...); report/ attaches
// the stage that ran the check (report::Flag) and formats it.
#include <string>
#include <vector>

namespace flgrip {

/// One failed check of a result.
struct Finding {
  std::string check;    ///< stable machine-readable id (docs/architecture.md lists them), e.g. "excitation_infeasible"
  std::string message;  ///< one or two sentences: what happened and what to change
};
using Findings = std::vector<Finding>;

}  // namespace flgrip
