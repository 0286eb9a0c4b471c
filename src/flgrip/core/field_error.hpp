#pragma once
// The InputError that `require` throws: bad input in one named field of a library struct.
#include <string>
#include <string_view>

#include "flgrip/core/error.hpp"

namespace flgrip {

/// what() is "<where>: <field> = <value>: <rule>", as `require` reports it; the parts are kept so
/// that a caller that bound the field to a key of its own (the CLI's study keys) can name that key
/// instead, without parsing what().
class FieldError : public InputError {
 public:
  FieldError(std::string_view where, std::string_view field, double value, std::string_view rule);
  const std::string& where() const { return where_; }
  const std::string& field() const { return field_; }
  double value() const { return value_; }
  const std::string& rule() const { return rule_; }

 private:
  std::string where_, field_;
  double value_;
  std::string rule_;
};

}  // namespace flgrip
