#pragma once
// Single-file HTML reports: the Markdown report rendered by cmark-gfm (CommonMark with GitHub
// tables), with every PNG figure embedded as a data URI so the file opens offline anywhere.
#include <string>

#include "flgrip/report/output_dir.hpp"

namespace flgrip::report {

/// report.html for `markdown`, embedding the PNG files it references from `dir` (a figure that
/// cannot be read keeps its file link). `title` goes into <title>.
std::string html_report(const std::string& markdown, const std::string& title, const OutputDir& dir);

/// Writes `markdown` as report.md and its rendering as report.html into `dir`.
void write_reports(const OutputDir& dir, const std::string& markdown, const std::string& title);

}  // namespace flgrip::report
