#include "flgrip/cli/command_line.hpp"

#include <sys/resource.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <optional>
#include <utility>
#include <sstream>

#include "flgrip/cli/study_file.hpp"
#include "flgrip/core/error.hpp"
#include "flgrip/core/user_file.hpp"
#include "flgrip/report/checkpoint.hpp"
#include "flgrip/sim/result.hpp"

namespace flgrip::cli {

namespace {
po::options_description generic_options() {
  po::options_description d("Options");
  d.add_options()("help,h", "show this help and exit")(
      "out", po::value<std::string>()->value_name("DIR"),
      "output directory (default: [output] dir, else results/<study name>)");
  return d;
}
}  // namespace

StudyCommandLine parse_study_command_line(const std::vector<std::string>& args,
                                          const po::options_description& study_keys,
                                          const po::options_description& extra) {
  po::options_description all;
  all.add(generic_options()).add(extra).add(study_keys);
  all.add_options()("study", po::value<std::string>(), "study file");
  po::positional_options_description positional;
  positional.add("study", 1);
  // Non-UTF-8 bytes would reach the reports (JSON, HTML) after all the work: refuse them first.
  for (std::size_t i = 0; i < args.size(); ++i) {
    std::string where = "command line: argument " + std::to_string(i + 1);
    if (args[i].rfind("--", 0) == 0) where += " (" + args[i].substr(0, args[i].find('=')) + ")";
    else if (i > 0 && args[i - 1].rfind("--", 0) == 0) where += " (the value of " + args[i - 1] + ")";
    else where += " (the study file)";
    require_utf8(args[i], where, "an argument");
  }
  StudyCommandLine cl;
  try {
    po::store(po::command_line_parser(args).options(all).positional(positional).run(), cl.overrides);
  } catch (const po::error& e) {
    throw InputError(std::string("command line: ") + e.what());
  }
  cl.help = cl.overrides.count("help") > 0;
  if (cl.overrides.count("study")) cl.study_file = cl.overrides["study"].as<std::string>();
  if (cl.overrides.count("out")) cl.out_dir = cl.overrides["out"].as<std::string>();
  if (!cl.help && cl.study_file.empty()) throw InputError("command line: missing STUDY.ini (see --help)");
  return cl;
}

std::string configuration_text(const SimulationStudy& study) {
  SimulationStudy s = study;
  s.file.clear();
  s.output_dir.clear();
  s.include.clear();
  std::istringstream in(resolved_ini(s));
  std::string text, line;
  while (std::getline(in, line))
    if (line.rfind("#", 0) != 0) text += line + "\n";
  return text;
}

namespace {
std::string hex(std::uint64_t h) {
  char b[17];
  std::snprintf(b, sizeof b, "%016llx", static_cast<unsigned long long>(h));
  return b;
}
}  // namespace

report::OutputOwner output_owner(const SimulationStudy& study) {
  std::error_code ec;
  std::filesystem::path file = std::filesystem::weakly_canonical(std::filesystem::absolute(study.file, ec), ec);
  if (ec) file = std::filesystem::absolute(study.file, ec).lexically_normal();
  return {command_name(study.kind), study.name, hex(report::hash_text(configuration_text(study))),
          hex(report::hash_text(file.string()))};
}

namespace {
// Bytes readable as one number from `path` (a /proc or /sys file); nullopt if absent or "max".
std::optional<double> number_in(const char* path, const char* key = nullptr) {
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    if (key != nullptr && line.rfind(key, 0) != 0) continue;
    const std::string value = key != nullptr ? line.substr(std::string(key).size()) : line;
    char* end = nullptr;
    const double v = std::strtod(value.c_str(), &end);
    if (end == value.c_str()) return std::nullopt;
    return key != nullptr ? v * 1024.0 : v;  // /proc lines are in kB
  }
  return std::nullopt;
}
std::string gigabytes(double bytes) {
  char b[32];
  std::snprintf(b, sizeof b, "%.3g GB", bytes / 1e9);
  return b;
}
}  // namespace

namespace {
// The memory this process may still allocate, and what limits it: MemAvailable, RLIMIT_AS and
// RLIMIT_DATA (less what is already mapped), the cgroup v2 memory.max (less memory.current).
std::pair<double, std::string> available_memory() {
  double best = std::numeric_limits<double>::infinity();
  std::string what = "no limit found";
  const auto consider = [&](std::optional<double> bytes, const std::string& name) {
    if (bytes && *bytes < best) {
      best = std::max(0.0, *bytes);
      what = name;
    }
  };
  consider(number_in("/proc/meminfo", "MemAvailable:"), "MemAvailable in /proc/meminfo");
  rlimit r{};
  if (::getrlimit(RLIMIT_AS, &r) == 0 && r.rlim_cur != RLIM_INFINITY)
    consider(static_cast<double>(r.rlim_cur) - number_in("/proc/self/status", "VmSize:").value_or(0.0),
             "the address-space limit (RLIMIT_AS, ulimit -v)");
  if (::getrlimit(RLIMIT_DATA, &r) == 0 && r.rlim_cur != RLIM_INFINITY)
    consider(static_cast<double>(r.rlim_cur) - number_in("/proc/self/status", "VmData:").value_or(0.0),
             "the data-segment limit (RLIMIT_DATA, ulimit -d)");
  std::ifstream cgroup("/proc/self/cgroup");
  for (std::string line; std::getline(cgroup, line);)
    if (line.rfind("0::", 0) == 0) {  // cgroup v2
      const std::string dir = "/sys/fs/cgroup" + line.substr(3);
      if (const std::optional<double> max = number_in((dir + "/memory.max").c_str()))  // "max": no limit
        consider(*max - number_in((dir + "/memory.current").c_str()).value_or(0.0), "the cgroup's memory.max");
    }
  return {best, what};
}
}  // namespace

void check_campaign_memory(const SimulationStudy& study, int dimensions, std::size_t sobol_parameters) {
  // Measured (max RSS of 2e4 against 2e5 samples, docs/robustness.md): the SampleResult with its
  // parameters, samples.csv built in memory, the sorted copies the statistics take.
  constexpr double kBytesPerSample = 530.0, kBytesPerDimension = 25.0;
  const double samples = static_cast<double>(study.robustness.samples);
  double bytes = samples * (kBytesPerSample + kBytesPerDimension * dimensions);
  if (study.robustness.sensitivity && sobol_parameters > 0)  // Saltelli: N (k + 2) simulations' metrics
    bytes += static_cast<double>(study.robustness.sensitivity_samples) * static_cast<double>(sobol_parameters + 2) *
             (sizeof(sim::Metrics) + 1.0);
  if (study.robustness.envelope_samples > 0)  // e(t) on 201 points per envelope sample
    bytes += std::min(samples, static_cast<double>(study.robustness.envelope_samples)) * 201.0 * (sizeof(Vec2) + 8.0);
  const auto [available, limit] = available_memory();
  if (bytes > available)
    throw InputError(study.file + ": robustness.samples = " + std::to_string(study.robustness.samples) +
                     ": needs about " + gigabytes(bytes) + " of memory, more than the " + gigabytes(available) +
                     " available (" + limit + "); use fewer samples");
}

void print_study_help(const std::string& usage, const std::string& about,
                      const po::options_description& study_keys, const po::options_description& extra) {
  std::cout << "Usage: " << usage << "\n\n" << about << "\n\n" << generic_options();
  if (!extra.options().empty()) std::cout << "\n" << extra;
  std::cout << "\n" << study_keys << "\n";
}

}  // namespace flgrip::cli
