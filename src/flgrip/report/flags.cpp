#include "flgrip/report/flags.hpp"

#include <fstream>
#include <nlohmann/json.hpp>

#include "flgrip/core/error.hpp"

namespace flgrip::report {

Flags flags_of(const std::string& stage, const Findings& findings) {
  Flags flags;
  flags.reserve(findings.size());
  for (const Finding& f : findings) flags.push_back({stage, f.check, f.message});
  return flags;
}

nlohmann::json flags_json(const Flags& flags) {
  nlohmann::json out = nlohmann::json::array();
  for (const Flag& f : flags) out.push_back({{"stage", f.stage}, {"check", f.check}, {"message", f.message}});
  return out;
}

Flags read_flags(const std::filesystem::path& file, const std::string& stage) {
  std::ifstream in(file);
  if (!in) throw InputError(file.string() + ": cannot open (a stage's summary with its flags)");
  nlohmann::json j;
  try {
    in >> j;
  } catch (const nlohmann::json::exception& e) {
    throw InputError(file.string() + ": not JSON: " + e.what());
  }
  if (!j.is_object() || !j.contains("flags") || !j["flags"].is_array())
    throw InputError(file.string() + ": flags: missing or not an array");
  Flags flags;
  for (const nlohmann::json& f : j["flags"]) {
    if (!f.is_object() || !f.contains("check") || !f["check"].is_string() || !f.contains("message") ||
        !f["message"].is_string())
      throw InputError(file.string() + ": flags: each entry needs a check and a message (strings)");
    flags.push_back({stage, f["check"].get<std::string>(), f["message"].get<std::string>()});
  }
  return flags;
}

std::string flags_markdown(const Flags& flags) {
  if (flags.empty()) return "No flags: every check of this result passed.\n\n";
  std::string md = "## Flagged: " + std::to_string(flags.size()) + (flags.size() == 1 ? " check" : " checks") +
                   " failed (exit code 3)\n\n";
  for (const Flag& f : flags) md += "- **" + f.stage + ": `" + f.check + "`**: " + f.message + "\n";
  return md + "\n";
}

std::string flags_text(const Flags& flags) {
  std::string out;
  for (const Flag& f : flags) out += "  FLAG " + f.stage + "/" + f.check + ": " + f.message + "\n";
  return out;
}

}  // namespace flgrip::report
