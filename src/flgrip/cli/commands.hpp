#pragma once
// Subcommands of the flgrip executable. Each takes its arguments (after the subcommand name) and
// returns the process exit code: 0 success, 2 bad input (one-line message on stderr, nothing
// written), 3 flagged: the result ran but failed a check (written in full; its flags, each with
// what to change, in summary.json and on the report's first screen; report/flags.hpp), 1 an I/O
// failure, 130 interrupted.
#include <string>
#include <vector>

namespace flgrip::cli {

inline constexpr int kExitOk = 0;
inline constexpr int kExitIo = 1;
inline constexpr int kExitBadInput = 2;
inline constexpr int kExitNumerical = 3;  ///< flagged (a numerical failure or failed check)
inline constexpr int kExitInterrupted = 130;  ///< SIGINT: a partial result was written

int simulate_command(const std::vector<std::string>& args);
int verify_command(const std::vector<std::string>& args);
int identify_command(const std::vector<std::string>& args);
int robustness_command(const std::vector<std::string>& args);
int tune_command(const std::vector<std::string>& args);
int study_command(const std::vector<std::string>& args);

/// Dispatches `flgrip <subcommand> ...`; argv[0] excluded.
int run_main(const std::vector<std::string>& args);

}  // namespace flgrip::cli
