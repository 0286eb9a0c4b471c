#pragma once
// One names array per enum, shared by parsing, printing and --help: declare
//   inline constexpr EnumNames<Law, 3> kLawNames{{{Law::none, "none"}, {Law::fl_pd, "fl-pd"}, ...}};
// and write to_string / parse_* / the CLI's choice list with the helpers below, so that a value's
// spelling exists once.
#include <array>
#include <cstddef>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "flgrip/core/error.hpp"

namespace flgrip {

template <class E, std::size_t N>
using EnumNames = std::array<std::pair<E, std::string_view>, N>;

/// The name of `value`; `fallback` for a value the array does not list (a broken invariant).
template <class E, std::size_t N>
constexpr std::string_view enum_name(const EnumNames<E, N>& names, E value, std::string_view fallback = "?") {
  for (const auto& [e, name] : names)
    if (e == value) return name;
  return fallback;
}

/// The value named exactly `text`, or nullopt.
template <class E, std::size_t N>
constexpr std::optional<E> find_enum(const EnumNames<E, N>& names, std::string_view text) {
  for (const auto& [e, name] : names)
    if (name == text) return e;
  return std::nullopt;
}

/// The names in array order joined by `separator`, the last two by `last_separator`
/// ("a, b, c" or "a, b or c").
template <class E, std::size_t N>
std::string enum_names_text(const EnumNames<E, N>& names, std::string_view separator = ", ",
                            std::optional<std::string_view> last_separator = std::nullopt) {
  std::string out;
  for (std::size_t i = 0; i < N; ++i) {
    if (i > 0) out.append(i + 1 == N && last_separator ? *last_separator : separator);
    out.append(names[i].second);
  }
  return out;
}

/// The names as a choice list that starts at `first` (the default) and goes on in array order,
/// wrapping around: e.g. {fl-pd, computed-torque, none} for first = fl_pd of {none, fl-pd,
/// computed-torque}.
template <class E, std::size_t N>
std::vector<std::string> enum_choices(const EnumNames<E, N>& names, E first) {
  std::size_t start = 0;
  for (std::size_t i = 0; i < N; ++i)
    if (names[i].first == first) start = i;
  std::vector<std::string> out;
  for (std::size_t i = 0; i < N; ++i) out.emplace_back(names[(start + i) % N].second);
  return out;
}

/// The value named `text`; otherwise throws InputError
/// "<where>: <key> = <text>: must be one of a, b, c" (without "<where>: " when where is empty and
/// without "<key> = " when key is empty).
template <class E, std::size_t N>
E parse_enum(const EnumNames<E, N>& names, std::string_view text, std::string_view where, std::string_view key) {
  if (const std::optional<E> e = find_enum(names, text)) return *e;
  std::string message;
  if (!where.empty()) message.append(where).append(": ");
  if (!key.empty()) message.append(key).append(" = ");
  message.append(text).append(": must be one of ").append(enum_names_text(names));
  throw InputError(message);
}

}  // namespace flgrip
