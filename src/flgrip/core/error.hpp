#pragma once
// Error tiers (docs/architecture.md):
//   1. broken invariant      -> FLGRIP_DEMAND aborts with the failed condition;
//   2. bad user input        -> throw InputError, message names where (file, key, line), value, rule;
//   3. numerical outcome     -> never thrown: recorded in a Summary with a reason;
//   4. C callbacks           -> catch at the boundary, translate to the library's failure code.
#include <stdexcept>
#include <string>
#include <string_view>

namespace flgrip {

/// Bad user input. The CLI prints what() on one line and exits with code 2.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Throws InputError("<where>: <field> = <value>: <rule>") unless `ok`.
void require(bool ok, std::string_view where, std::string_view field, double value,
             std::string_view rule);

/// Formats a double with enough digits to round-trip (shortest form).
std::string format_number(double value);

[[noreturn]] void demand_failed(const char* condition, const char* file, int line);

}  // namespace flgrip

#define FLGRIP_DEMAND(condition) \
  ((condition) ? static_cast<void>(0) : ::flgrip::demand_failed(#condition, __FILE__, __LINE__))
