#pragma once
// Shared by the fuzz targets in fuzz/. The contract every target checks: an input ends in success
// or in flgrip::InputError with a one-line message; any other exception escapes (libFuzzer reports
// it as a crash), and a broken property of a successful parse aborts through property_failed.
#include <filesystem>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace flgrip::fuzz {

/// A directory private to this process under the system temp dir (TMPDIR), removed at normal
/// exit. Fuzz targets write only here.
const std::filesystem::path& scratch_dir();

/// Writes `text` to scratch_dir() / `name` (binary, replacing it) and returns the file's path.
std::string write_scratch(const std::string& name, std::string_view text);

/// Splits an input at its first line "%%": the file text before it, and one command-line
/// argument per line after it (a trailing '\r' dropped). Without "%%" there are no arguments.
std::pair<std::string_view, std::vector<std::string>> split_file_and_args(std::string_view input);

/// Aborts with "fuzz property failed: <what>" on stderr unless `ok`.
void require_property(bool ok, const std::string& what);

/// The InputError contract: a non-empty message without a newline (the CLI prints it as one line).
void check_input_error_message(const char* message);

}  // namespace flgrip::fuzz
