#include "flgrip/ident/measured_log.hpp"

#include <algorithm>
#include <cmath>
#include <map>

#include "flgrip/core/error.hpp"
#include "flgrip/core/user_file.hpp"

namespace flgrip::ident {
namespace {

constexpr double kTwoPi = 6.283185307179586;
constexpr std::size_t kMaxLogBytes = 1024 * kMiB;
constexpr double kTorqueHintFactor = 100.0;  // a torque this many times the gravity scale gets a note
constexpr double kMaxResampleStep = 2.0;     // periods: the longest step resampling interpolates across

std::string fmt(double v) { return format_number(v); }
// A value for a message: 4 significant digits.
std::string short_number(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%.4g", v);
  return text;
}

// The nearest integer when `x` is within `tolerance` of it, else 0 (x > 0.5 assumed for a match).
long long near_integer(double x, double tolerance) {
  const double n = std::round(x);
  return n >= 1.0 && std::abs(x - n) <= tolerance ? static_cast<long long>(n) : 0;
}

class Where {
 public:
  Where(std::string_view name, const std::vector<std::size_t>& lines) : name_(name), lines_(lines) {}
  [[noreturn]] void row(std::size_t k, const std::string& message) const {
    throw InputError(name_ + ":" + std::to_string(lines_[k]) + ": " + message);
  }
  [[noreturn]] void file(const std::string& message) const { throw InputError(name_ + ": " + message); }
  std::size_t line(std::size_t k) const { return lines_[k]; }

 private:
  std::string name_;
  const std::vector<std::size_t>& lines_;
};

// Where the period comes from, for messages.
std::string period_source(const LogFormat& f) {
  return f.log_period > 0.0 ? "identification.data_period" : "controller.sample_period";
}

// Hints on a median step `median` that is not the stated period `h`.
std::string median_hint(double median, double h, double tolerance) {
  if (std::abs(median / h / 1000.0 - 1.0) <= 0.01) return "; time stamps in milliseconds? t must be in seconds";
  if (h >= 1.0 && h == std::floor(h))
    return "; a period of " + fmt(h) + " s is a whole number: were whole milliseconds meant (" + fmt(h / 1000.0) +
           " s)?";
  if (median < h) {
    if (const long long n = near_integer(h / median, tolerance * h / median); n >= 2)
      return "; the log is " + std::to_string(n) + " times faster than the controller: give identification.data_period = " +
             fmt(h / static_cast<double>(n));
  } else if (const long long n = near_integer(median / h, tolerance); n >= 2) {
    return "; every " + std::to_string(n) + "th sample? the log rate must be an integer multiple of the controller rate";
  }
  return "";
}

void check_angles(const Dataset& d, const Where& where) {
  for (std::size_t k = 0; k < d.size(); ++k)
    for (int j = 0; j < 2; ++j)
      if (std::abs(d.q[k][j]) > kTwoPi)
        where.row(k, "q" + std::to_string(j + 1) + " = " + fmt(d.q[k][j]) +
                         ": beyond 2 pi: angles must be in radians (did you give degrees?)");
}

// A note when a torque is far beyond the model's gravity torque scale (mN m given as N m?).
void torque_note(const Dataset& d, const model::Parameters& m, const Where& where, std::vector<std::string>& notes) {
  const double scale = m.g * (m.m1 + m.m2 + m.payload_mass) * (m.l1 + m.l2) + m.coulomb.maxCoeff();
  if (!(scale > 0.0) || d.size() == 0) return;
  for (int j = 0; j < 2; ++j) {
    std::size_t worst = 0;
    for (std::size_t k = 1; k < d.size(); ++k)
      if (std::abs(d.tau[k][j]) > std::abs(d.tau[worst][j])) worst = k;
    const double peak = std::abs(d.tau[worst][j]);
    if (peak > kTorqueHintFactor * scale)
      notes.push_back("tau" + std::to_string(j + 1) + " reaches " + short_number(peak) + " N m at line " +
                      std::to_string(where.line(worst)) + ", " + short_number(peak / scale) +
                      " times the model's gravity torque scale g (m1 + m2 + payload)(l1 + l2) = " + short_number(scale) +
                      " N m: torques must be in N m (did you give mN m?)");
  }
}

// A held command with m rows per controller sample changes only at one phase of the rows.
// Returns the phase: the residue mod m of the rows where the command changes (0 if it never does).
int check_held(const Dataset& d, int m, const Where& where) {
  std::map<std::size_t, std::size_t> count;  // residue -> changes
  const auto changed = [&](std::size_t k) { return d.tau[k][0] != d.tau[k - 1][0] || d.tau[k][1] != d.tau[k - 1][1]; };
  const std::size_t rows = static_cast<std::size_t>(m);
  for (std::size_t k = 1; k < d.size(); ++k)
    if (changed(k)) ++count[k % rows];
  if (count.empty()) return 0;
  std::size_t phase = count.begin()->first;
  for (const auto& [residue, n] : count)
    if (n > count[phase]) phase = residue;
  std::size_t first = 0;  // the first change in phase
  for (std::size_t k = 1; k < d.size() && first == 0; ++k)
    if (changed(k) && k % rows == phase) first = k;
  for (std::size_t k = 1; k < d.size(); ++k) {
    if (!changed(k) || k % rows == phase) continue;
    const int j = d.tau[k][0] != d.tau[k - 1][0] ? 0 : 1;
    where.row(k, "tau" + std::to_string(j + 1) + " = " + fmt(d.tau[k][j]) + " (line " + std::to_string(where.line(k - 1)) +
                     ": " + fmt(d.tau[k - 1][j]) + "): a held command (identification.data_torque = command) " +
                     "must be constant over each controller period, changing only every " + std::to_string(m) +
                     " rows (as at line " + std::to_string(where.line(first)) + ")");
  }
  return static_cast<int>(phase);
}

// Interpolates `d` onto t0 + k h. `lines` (row -> line) becomes grid point -> line of the nearest row.
Dataset resample(const Dataset& d, double h, bool held_command, std::vector<std::size_t>& lines, const Where& where) {
  for (std::size_t k = 1; k < d.size(); ++k) {
    const double step = d.t[k] - d.t[k - 1];
    if (step > kMaxResampleStep * h)
      where.row(k, "t = " + fmt(d.t[k]) + ": a step of " + short_number(step / h) + " periods from line " +
                       std::to_string(where.line(k - 1)) + ": resampling interpolates only across steps up to " +
                       fmt(kMaxResampleStep) + " periods (missing rows?)");
  }
  const double t0 = d.t.front();
  const std::size_t n = static_cast<std::size_t>(std::floor((d.t.back() - t0) / h + 1e-9)) + 1;
  Dataset out;
  std::vector<std::size_t> out_lines;
  out.t.reserve(n);
  std::size_t i = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const double t = t0 + static_cast<double>(k) * h;
    while (i + 2 < d.size() && d.t[i + 1] <= t) ++i;
    const double span = d.t[i + 1] - d.t[i];
    const double w = std::clamp((t - d.t[i]) / span, 0.0, 1.0);
    const auto lerp = [w](const Vec2& a, const Vec2& b) -> Vec2 { return (1.0 - w) * a + w * b; };
    const std::size_t nearest = w < 0.5 ? i : i + 1;
    out.t.push_back(t);
    out.q.push_back(lerp(d.q[i], d.q[i + 1]));
    out.tau.push_back(held_command ? d.tau[nearest] : lerp(d.tau[i], d.tau[i + 1]));
    if (d.has_velocities()) out.dq.push_back(lerp(d.dq[i], d.dq[i + 1]));
    if (d.has_accelerations()) out.ddq.push_back(lerp(d.ddq[i], d.ddq[i + 1]));
    out_lines.push_back(lines[nearest]);
  }
  lines = std::move(out_lines);
  return out;
}

}  // namespace

MeasuredLog parse_measured_log(std::string_view text, std::string_view name, const LogFormat& format) {
  CsvExtras extras;
  MeasuredLog log;
  log.data = parse_dataset_csv_lenient(text, name, format.resample ? 2 : format.min_samples, extras);
  Dataset& d = log.data;
  std::vector<std::size_t> lines = std::move(extras.lines);
  const Where where(name, lines);
  log.rows_read = d.size();
  log.ignored_columns = extras.ignored_columns;
  if (!log.ignored_columns.empty()) {
    std::string list;
    for (const std::string& c : log.ignored_columns) list += (list.empty() ? "" : ", ") + c;
    log.notes.push_back("columns outside t, q1, q2, tau1, tau2, dq1, dq2, ddq1, ddq2 ignored: " + list);
  }
  check_angles(d, where);

  const double h = format.period(), ts = format.chain.sample_period, tol = format.jitter;
  const bool held = format.chain.torque == TorqueSignal::command;
  if (held && !(ts > 0.0))
    where.file("the torque is declared the held command (identification.data_torque = command): needs the "
               "controller's period, controller.sample_period > 0");
  if (h > 0.0 && d.size() >= 2) {
    FLGRIP_DEMAND(tol >= 0.0 && tol < 0.5);
    log.period = h;
    if (ts > 0.0) {
      const long long m = near_integer(ts / h, 1e-6 * ts / h);
      if (m == 0)
        where.file("log period " + fmt(h) + " s (identification.data_period): the controller's period " + fmt(ts) +
                   " s must be an integer multiple of it (the log rate an integer multiple of the controller rate)");
      log.rows_per_sample = static_cast<int>(m);
    }
    // The median step must be the period.
    std::vector<double> steps(d.size() - 1);
    for (std::size_t k = 1; k < d.size(); ++k) steps[k - 1] = d.t[k] - d.t[k - 1];
    std::nth_element(steps.begin(), steps.begin() + static_cast<std::ptrdiff_t>(steps.size() / 2), steps.end());
    const double median = steps[steps.size() / 2];
    if (std::abs(median - h) > std::max(tol, 1e-6) * h)
      where.file("median time step = " + short_number(median) + " s: must be the log period " + fmt(h) + " s (" +
                 period_source(format) + ")" + median_hint(median, h, std::max(tol, 1e-6)));
    // Each stamp near its place on the nominal grid.
    const double t0 = d.t.front();
    std::size_t worst = 0;
    for (std::size_t k = 0; k < d.size(); ++k) {
      const double off = std::abs(d.t[k] - (t0 + static_cast<double>(k) * h)) / h;
      if (off > log.max_jitter) {
        log.max_jitter = off;
        worst = k;
      }
      if (off > std::max(tol, 1e-6) && !format.resample) {  // 1e-6: the roundoff of printed stamps
        const double step = d.t[k] - d.t[k - 1];
        const long long gap = near_integer(step / h, 0.25);
        where.row(k, "t = " + fmt(d.t[k]) + ": " + short_number(off) + " periods off the nominal grid t_0 + k h = " +
                         fmt(t0 + static_cast<double>(k) * h) + " (h = " + fmt(h) + " s): time stamps must lie within " +
                         fmt(tol) + " of a period of it (identification.data_jitter), or set " +
                         "identification.data_resample = true" +
                         (gap >= 2 ? "; a step of " + std::to_string(gap) + " periods from line " +
                                         std::to_string(where.line(k - 1)) + ": missing rows?"
                                   : ""));
      }
    }
    const std::size_t worst_line = where.line(worst);
    if (format.resample) {
      d = resample(d, h, held, lines, where);
      log.timestamps = LogTimestamps::resampled;
      log.notes.push_back("time stamps resampled to the nominal period " + fmt(h) + " s (t_0 + k h, " +
                          std::to_string(d.size()) + " samples from " + std::to_string(log.rows_read) +
                          " rows; the stamps were up to " + short_number(log.max_jitter) +
                          " periods off the grid, at line " + std::to_string(worst_line) + "): angles, velocities, accelerations" +
                          (held ? "" : " and torques") + " interpolated linearly" +
                          (held ? ", the held command taken from the nearest row" : ""));
      if (d.size() < format.min_samples)
        where.file("needs at least " + std::to_string(format.min_samples) + " samples after resampling, found " +
                   std::to_string(d.size()));
    } else {
      for (std::size_t k = 0; k < d.size(); ++k) d.t[k] = t0 + static_cast<double>(k) * h;
      log.timestamps = LogTimestamps::nominal;
      log.notes.push_back("time stamps within " + short_number(log.max_jitter) + " periods of the nominal grid t_0 + k h (h = " +
                          fmt(h) + " s, tolerance " + fmt(tol) + " of a period, identification.data_jitter, worst at line " +
                          std::to_string(worst_line) + "): the nominal grid is used");
    }
    if (held && log.rows_per_sample > 1) log.command_phase = check_held(d, log.rows_per_sample, where);
  }
  torque_note(d, format.model, where, log.notes);
  return log;
}

MeasuredLog load_measured_log(const std::string& path, const LogFormat& format) {
  return parse_measured_log(read_user_file(path, "data file", kMaxLogBytes), path, format);
}

}  // namespace flgrip::ident
