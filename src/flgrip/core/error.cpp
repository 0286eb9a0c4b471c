#include "flgrip/core/error.hpp"

#include "flgrip/core/field_error.hpp"

#include <charconv>
#include <cstdio>
#include <cstdlib>

namespace flgrip {

std::string format_number(double value) {
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, value);
  return std::string(buffer, result.ptr);
}

namespace {
std::string field_message(std::string_view where, std::string_view field, double value, std::string_view rule) {
  std::string message;
  if (!where.empty()) message.append(where).append(": ");
  message.append(field).append(" = ").append(format_number(value)).append(": ").append(rule);
  return message;
}
}  // namespace

FieldError::FieldError(std::string_view where, std::string_view field, double value, std::string_view rule)
    : InputError(field_message(where, field, value, rule)), where_(where), field_(field), value_(value), rule_(rule) {}

void require(bool ok, std::string_view where, std::string_view field, double value,
             std::string_view rule) {
  if (ok) return;
  throw FieldError(where, field, value, rule);
}

void demand_failed(const char* condition, const char* file, int line) {
  std::fprintf(stderr, "flgrip: internal error: %s failed at %s:%d\n", condition, file, line);
  std::abort();
}

}  // namespace flgrip
