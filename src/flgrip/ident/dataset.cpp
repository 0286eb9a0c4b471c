#include "flgrip/ident/dataset.hpp"

#include <array>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <optional>
#include <system_error>

#include "flgrip/core/error.hpp"
#include "flgrip/core/user_file.hpp"

namespace flgrip::ident {
namespace {

constexpr std::size_t kMaxDatasetBytes = 1024 * kMiB;  // hours of 1 kHz data; a bound on what is read

// Column indices, in the order dataset_csv writes them.
enum Column : int { kT, kQ1, kQ2, kTau1, kTau2, kDq1, kDq2, kDdq1, kDdq2, kNumColumns };
constexpr std::array<std::string_view, kNumColumns> kColumnNames = {
    "t", "q1", "q2", "tau1", "tau2", "dq1", "dq2", "ddq1", "ddq2"};
constexpr std::string_view kRequiredList = "t,q1,q2,tau1,tau2";
constexpr std::string_view kAllowedList = "t, q1, q2, tau1, tau2, dq1, dq2, ddq1, ddq2";

std::string_view trim(std::string_view s) {
  const auto is_space = [](char c) { return c == ' ' || c == '\t'; };
  while (!s.empty() && is_space(s.front())) s.remove_prefix(1);
  while (!s.empty() && is_space(s.back())) s.remove_suffix(1);
  return s;
}

std::vector<std::string_view> split_fields(std::string_view line) {
  std::vector<std::string_view> fields;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = line.find(',', start);
    if (comma == std::string_view::npos) {
      fields.push_back(trim(line.substr(start)));
      return fields;
    }
    fields.push_back(trim(line.substr(start, comma - start)));
    start = comma + 1;
  }
}

std::optional<int> column_index(std::string_view name) {
  for (int c = 0; c < kNumColumns; ++c) {
    if (kColumnNames[c] == name) return c;
  }
  return std::nullopt;
}

// Lines of the text with their 1-based numbers; a trailing '\r' (CRLF files) is dropped.
struct Line {
  std::size_t number;
  std::string_view text;
};

std::vector<Line> split_lines(std::string_view text) {
  std::vector<Line> lines;
  std::size_t start = 0, number = 1;
  while (start < text.size()) {
    std::size_t end = text.find('\n', start);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(start, end - start);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    lines.push_back({number++, line});
    start = end + 1;
  }
  return lines;
}

class Reporter {
 public:
  explicit Reporter(std::string_view name) : name_(name) {}
  [[noreturn]] void at(std::size_t line, const std::string& message) const {
    throw InputError(std::string(name_) + ":" + std::to_string(line) + ": " + message);
  }
  [[noreturn]] void file(const std::string& message) const {
    throw InputError(std::string(name_) + ": " + message);
  }

 private:
  std::string_view name_;
};

// Parses one field as a finite double, consuming all of it (an optional leading '+' is allowed).
double parse_field(std::string_view field, std::string_view column, std::size_t line,
                   const Reporter& report) {
  const auto fail = [&](std::string_view rule) {
    report.at(line, std::string(column) + " = \"" + std::string(field) + "\": " + std::string(rule));
  };
  std::string_view digits = field;
  if (digits.size() > 1 && digits.front() == '+' && digits[1] != '-' && digits[1] != '+') {
    digits.remove_prefix(1);
  }
  if (digits.empty()) fail("must be a number (the field is empty)");
  double value = 0.0;
  const auto [ptr, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), value);
  if (ec == std::errc::result_out_of_range) {
    fail("must be a finite number (out of the range of a double)");
  }
  if (ec != std::errc() || ptr != digits.data() + digits.size()) fail("must be a number");
  if (!std::isfinite(value)) fail("must be a finite number");
  return value;
}

}  // namespace

bool Dataset::operator==(const Dataset& other) const {
  return t == other.t && q == other.q && tau == other.tau && dq == other.dq && ddq == other.ddq;
}

namespace {

// parse_dataset_csv; with `extras`, columns outside the format are skipped and named there (and
// each row's line number recorded) instead of being an error.
Dataset parse_csv(std::string_view text, std::string_view name, std::size_t min_samples, CsvExtras* extras) {
  const Reporter report(name);
  if (text.size() >= 3 && text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);  // UTF-8 BOM
  const std::vector<Line> lines = split_lines(text);

  // Header: the first line that is neither blank nor a '#' comment.
  std::size_t next = 0;
  while (next < lines.size()) {
    const std::string_view s = trim(lines[next].text);
    if (!s.empty() && s.front() != '#') break;
    ++next;
  }
  if (next == lines.size()) {
    report.file(std::string("empty file: expected a header line naming the columns ") +
                std::string(kRequiredList));
  }
  const Line& header = lines[next++];
  const std::vector<std::string_view> names = split_fields(header.text);
  std::array<int, kNumColumns> field_of;  // column -> field index (0-based), -1 when absent
  field_of.fill(-1);
  std::vector<int> column_of(names.size());
  for (std::size_t f = 0; f < names.size(); ++f) {
    const std::optional<int> c = column_index(names[f]);
    if (!c && extras != nullptr) {
      extras->ignored_columns.emplace_back(names[f]);
      column_of[f] = -1;
      continue;
    }
    if (!c) {
      report.at(header.number, "unknown column \"" + std::string(names[f]) + "\" (field " +
                                   std::to_string(f + 1) + "): must be one of " +
                                   std::string(kAllowedList));
    }
    if (field_of[*c] >= 0) {
      report.at(header.number, "duplicate column " + std::string(names[f]) + " (fields " +
                                   std::to_string(field_of[*c] + 1) + " and " +
                                   std::to_string(f + 1) + "): each column may appear once");
    }
    field_of[*c] = static_cast<int>(f);
    column_of[f] = *c;
  }
  for (int c = kT; c <= kTau2; ++c) {
    if (field_of[c] < 0) {
      std::string ignored;
      if (extras != nullptr)
        for (const std::string& n : extras->ignored_columns) ignored += (ignored.empty() ? "" : ", ") + n;
      report.at(header.number, "missing required column " + std::string(kColumnNames[c]) +
                                   ": the header must name " + std::string(kRequiredList) +
                                   (ignored.empty() ? "" : " (columns not in the format, ignored: " + ignored + ")"));
    }
  }
  for (int c : {kDq1, kDdq1}) {
    const bool first = field_of[c] >= 0, second = field_of[c + 1] >= 0;
    if (first != second) {
      const std::string present(kColumnNames[first ? c : c + 1]);
      const std::string absent(kColumnNames[first ? c + 1 : c]);
      report.at(header.number, "column " + present + " without " + absent + ": the pair " +
                                   std::string(kColumnNames[c]) + "," +
                                   std::string(kColumnNames[c + 1]) +
                                   " must be both present or both absent");
    }
  }
  const bool velocities = field_of[kDq1] >= 0, accelerations = field_of[kDdq1] >= 0;

  // Trailing blank lines are allowed; a blank line followed by data is not.
  std::size_t end = lines.size();
  while (end > next && trim(lines[end - 1].text).empty()) --end;

  Dataset d;
  const std::size_t rows = end - next;
  d.t.reserve(rows);
  d.q.reserve(rows);
  d.tau.reserve(rows);
  if (velocities) d.dq.reserve(rows);
  if (accelerations) d.ddq.reserve(rows);
  std::size_t previous_line = 0;
  std::array<double, kNumColumns> v{};
  for (std::size_t i = next; i < end; ++i) {
    const Line& line = lines[i];
    if (trim(line.text).empty()) {
      report.at(line.number, "empty line inside the data: expected " +
                                 std::to_string(names.size()) +
                                 " fields (only trailing empty lines are allowed)");
    }
    const std::vector<std::string_view> fields = split_fields(line.text);
    if (fields.size() != names.size()) {
      report.at(line.number, "row has " + std::to_string(fields.size()) + " fields, expected " +
                                 std::to_string(names.size()) + " (one per header column)");
    }
    for (std::size_t f = 0; f < fields.size(); ++f) {
      if (column_of[f] < 0) continue;  // a column outside the format, not read
      v[column_of[f]] = parse_field(fields[f], kColumnNames[column_of[f]], line.number, report);
    }
    if (!d.t.empty() && !(v[kT] > d.t.back())) {
      report.at(line.number, "t = " + format_number(v[kT]) +
                                 ": must be strictly increasing (previous t = " +
                                 format_number(d.t.back()) + " at line " +
                                 std::to_string(previous_line) + ")");
    }
    previous_line = line.number;
    if (extras != nullptr) extras->lines.push_back(line.number);
    d.t.push_back(v[kT]);
    d.q.emplace_back(v[kQ1], v[kQ2]);
    d.tau.emplace_back(v[kTau1], v[kTau2]);
    if (velocities) d.dq.emplace_back(v[kDq1], v[kDq2]);
    if (accelerations) d.ddq.emplace_back(v[kDdq1], v[kDdq2]);
  }
  if (d.size() < min_samples) {
    report.file("needs at least " + std::to_string(min_samples) + " samples, found " +
                std::to_string(d.size()));
  }
  return d;
}

}  // namespace

Dataset parse_dataset_csv(std::string_view text, std::string_view name, std::size_t min_samples) {
  return parse_csv(text, name, min_samples, nullptr);
}

Dataset parse_dataset_csv_lenient(std::string_view text, std::string_view name, std::size_t min_samples,
                                  CsvExtras& extras) {
  extras = CsvExtras{};
  return parse_csv(text, name, min_samples, &extras);
}

Dataset load_dataset_csv(const std::string& path, std::size_t min_samples) {
  // A regular file only: a FIFO or a device such as /dev/zero is refused before it is read.
  return parse_dataset_csv(read_user_file(path, "data file", kMaxDatasetBytes), path, min_samples);
}

std::string dataset_csv(const Dataset& d) {
  const std::size_t n = d.size();
  FLGRIP_DEMAND(d.q.size() == n && d.tau.size() == n);
  FLGRIP_DEMAND(d.dq.empty() || d.dq.size() == n);
  FLGRIP_DEMAND(d.ddq.empty() || d.ddq.size() == n);
  std::string out = "# flgrip dataset: t [s], q [rad], tau [N m]";
  if (d.has_velocities()) out += ", dq [rad/s]";
  if (d.has_accelerations()) out += ", ddq [rad/s^2]";
  out += "\nt,q1,q2,tau1,tau2";
  if (d.has_velocities()) out += ",dq1,dq2";
  if (d.has_accelerations()) out += ",ddq1,ddq2";
  out += '\n';
  const auto pair = [&out](const Vec2& v) {
    out += ',';
    out += format_number(v[0]);
    out += ',';
    out += format_number(v[1]);
  };
  for (std::size_t k = 0; k < n; ++k) {
    out += format_number(d.t[k]);
    pair(d.q[k]);
    pair(d.tau[k]);
    if (d.has_velocities()) pair(d.dq[k]);
    if (d.has_accelerations()) pair(d.ddq[k]);
    out += '\n';
  }
  return out;
}

}  // namespace flgrip::ident
