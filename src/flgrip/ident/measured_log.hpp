#pragma once
// A measured log of a rig, read for identification: the dataset CSV (ident/dataset.hpp) plus what
// the study states about how it was logged (the measurement chain, ident/chain.hpp), checked
// against it.
//
// The log's period h: format.log_period, else the controller's chain.sample_period Ts; h = 0 (a
// continuous-time controller and no log period) reads the file as logged, with only the dataset
// rules and the angle check below. With h > 0:
//   - Ts must be an integer multiple m of h (m = 1: one row per controller sample);
//   - the median time step must be h (within format.jitter * h);
//   - every stamp must lie within format.jitter * h of the nominal grid t_0 + k h (row k); the
//     nominal grid then replaces the stamps. With format.resample the rows are instead
//     interpolated onto that grid: angles, velocities, accelerations and an applied torque
//     linearly between the two rows around each grid time, a held command taken from the row
//     nearest to it; a step longer than 2 h is then refused (too long a gap to interpolate);
//   - a torque declared the held command (chain.torque == command) with m > 1 must be constant
//     over each controller period: it may change only every m rows, at one phase.
// Always: |q| <= 2 pi (radians, not degrees). Columns outside the format are ignored and named in
// the notes; torques far beyond the model's gravity torque get a note (mN m for N m?).
//
// Every violation throws InputError with one line "<file>:<line>: <column> = <value>: <rule>"
// (or "<file>: ..." for a rule of the whole file, such as the median step), with a hint where a
// unit mistake is likely.
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "flgrip/core/enum_names.hpp"
#include "flgrip/ident/chain.hpp"
#include "flgrip/ident/dataset.hpp"
#include "flgrip/model/parameters.hpp"

namespace flgrip::ident {

/// What the study states about a log.
struct LogFormat {
  MeasurementChain chain;        ///< the controller's period, delay and encoder; what the torque column is
  double log_period = 0.0;       ///< h [s]; 0 = chain.sample_period (one row per controller sample)
  double jitter = 0.1;           ///< accepted |t_k - (t_0 + k h)| as a fraction of h, in [0, 0.5)
  bool resample = false;         ///< interpolate onto the nominal grid instead of refusing jitter beyond it
  std::size_t min_samples = 20;  ///< rows needed (after resampling)
  /// The nominal model, for the torque plausibility note (its gravity torque scale).
  model::Parameters model;

  /// The period of the log [s]: log_period, else chain.sample_period; 0 = as logged.
  double period() const { return log_period > 0.0 ? log_period : chain.sample_period; }
};

/// How the time stamps were used.
enum class LogTimestamps { as_logged, nominal, resampled };
inline constexpr EnumNames<LogTimestamps, 3> kLogTimestampsNames{{{LogTimestamps::as_logged, "as_logged"},
                                                                  {LogTimestamps::nominal, "nominal"},
                                                                  {LogTimestamps::resampled, "resampled"}}};

/// A log read and checked.
struct MeasuredLog {
  Dataset data;                              ///< the samples used (t on the nominal grid unless as_logged)
  LogTimestamps timestamps = LogTimestamps::as_logged;
  double period = 0.0;                       ///< h [s]; 0 when as_logged
  int rows_per_sample = 0;                   ///< m = Ts / h; 0 without a digital controller
  /// A held command with m > 1: the row index mod m at which it changes, i.e. the first row of
  /// each controller period (rows phase + j m start period j); 0 otherwise or if it never changes.
  int command_phase = 0;
  double max_jitter = 0.0;                   ///< max |t_k - (t_0 + k h)| / h of the stamps read (0 when as_logged)
  std::size_t rows_read = 0;                 ///< rows in the file
  std::vector<std::string> ignored_columns;  ///< header names outside the format, not read
  std::vector<std::string> notes;            ///< one line each: ignored columns, stamps, resampling, hints
};

/// Reads CSV text `text` (named `name` in messages) as described above. Throws InputError.
MeasuredLog parse_measured_log(std::string_view text, std::string_view name, const LogFormat& format);

/// Reads the file `path` (a regular file of at most 1 GiB) as parse_measured_log does.
MeasuredLog load_measured_log(const std::string& path, const LogFormat& format);

}  // namespace flgrip::ident
