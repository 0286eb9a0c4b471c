#pragma once
// Number formatting shared by the Markdown reports (internal to report): core's fmt().
#include "flgrip/core/format.hpp"

namespace flgrip::report {

using flgrip::fmt;

}  // namespace flgrip::report
