#pragma once
// Measured joint data for identification: time, joint angles and joint torques, optionally the
// joint velocities and accelerations, read from and written to CSV.
//
// CSV format (the one dataset_csv writes and load_dataset_csv reads):
//   - optional comment lines starting with '#' (and blank lines) before the header;
//   - a header naming the columns t,q1,q2,tau1,tau2 in any order, optionally the pair dq1,dq2 and
//     the pair ddq1,ddq2 (each pair both or neither);
//   - one row per sample, comma-separated, one number per header column.
// Units are SI: t [s], q [rad] (radians, not degrees; q1 from the x axis, q2 relative to link 1,
// as in model/dynamics.hpp), tau [N m], dq [rad/s], ddq [rad/s^2]. Fields may be surrounded by
// spaces; CRLF line endings and trailing empty lines are accepted.
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "flgrip/core/types.hpp"

namespace flgrip::ident {

/// Sampled joint data: t [s] strictly increasing, q [rad], tau [N m] of the same length; dq
/// [rad/s] and ddq [rad/s^2] are either empty (not measured) or of the same length.
struct Dataset {
  std::vector<double> t;      ///< sample times [s], strictly increasing
  std::vector<Vec2> q, tau;   ///< joint angles [rad], joint torques [N m]
  std::vector<Vec2> dq, ddq;  ///< optional: empty unless the source had them [rad/s], [rad/s^2]

  /// Number of samples.
  std::size_t size() const { return t.size(); }
  /// True when joint velocities were measured (dq is not empty).
  bool has_velocities() const { return !dq.empty(); }
  /// True when joint accelerations were measured (ddq is not empty).
  bool has_accelerations() const { return !ddq.empty(); }

  /// Value equality of every member (compares doubles with ==, so -0 == 0 and NaN != NaN).
  bool operator==(const Dataset& other) const;
};

/// Parses CSV text in the format above; `name` is the file name used in messages. Throws
/// InputError with a one-line message starting with "<name>:<line>: " (or "<name>: " when no
/// single line is at fault) that names the column, the value and the rule broken. Every number
/// must be finite, t strictly increasing, and there must be at least `min_samples` rows.
Dataset parse_dataset_csv(std::string_view text, std::string_view name,
                          std::size_t min_samples = 20);

/// What parse_dataset_csv_lenient reports besides the dataset.
struct CsvExtras {
  std::vector<std::string> ignored_columns;  ///< header names outside the format, in header order
  std::vector<std::size_t> lines;            ///< the 1-based line number of each row read
};

/// As parse_dataset_csv, but a header column outside the format (e.g. simulate's qd1, e1) is not
/// an error: its fields are skipped unread and its name is listed in `extras.ignored_columns`;
/// `extras.lines` gets each row's line number. Every other rule is the same.
Dataset parse_dataset_csv_lenient(std::string_view text, std::string_view name, std::size_t min_samples,
                                  CsvExtras& extras);

/// Loads a CSV file in the format above (angles in radians); throws InputError as
/// parse_dataset_csv does, or "<path>: cannot open data file: <reason>" when the file cannot be
/// read, is not a regular file (a FIFO, a device, a folder) or exceeds 1 GiB.
Dataset load_dataset_csv(const std::string& path, std::size_t min_samples = 20);

/// Writes `d` as CSV in the format above (a comment line, then the header t,q1,q2,tau1,tau2
/// followed by dq1,dq2 and ddq1,ddq2 when present), each value in the shortest form that
/// round-trips (flgrip::format_number), so parsing the result gives back `d` bit for bit; `d`
/// must be consistent (equal lengths, optional parts empty or full length).
std::string dataset_csv(const Dataset& d);

}  // namespace flgrip::ident
