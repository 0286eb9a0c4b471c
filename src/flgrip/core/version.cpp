#include "flgrip/core/version.hpp"

namespace flgrip {
std::string_view version() { return FLGRIP_VERSION; }
}  // namespace flgrip
