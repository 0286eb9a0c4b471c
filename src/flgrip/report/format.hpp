#pragma once
// Number formatting shared by the Markdown reports (internal to report).
#include <cmath>
#include <cstdio>
#include <string>

namespace flgrip::report {

/// printf-formats v with `f` (one double conversion); "n/a" for a non-finite value.
inline std::string fmt(double v, const char* f = "%.4g") {
  if (!std::isfinite(v)) return "n/a";
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

}  // namespace flgrip::report
