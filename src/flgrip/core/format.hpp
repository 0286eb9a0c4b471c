#pragma once
// Number formatting for text people read: reports and the messages of findings (core/finding.hpp).
#include <cmath>
#include <cstdio>
#include <string>

namespace flgrip {

/// printf-formats v with `f` (one double conversion); "n/a" for a non-finite value.
inline std::string fmt(double v, const char* f = "%.4g") {
  if (!std::isfinite(v)) return "n/a";
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

}  // namespace flgrip
