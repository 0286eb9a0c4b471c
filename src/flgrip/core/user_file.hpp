#pragma once
// Reading the files a user names (study files, includes, measured CSVs, estimates.json) and checking
// user text before it reaches a report: only regular files are read (a FIFO, a device such as
// /dev/zero or a folder is refused before the first byte is read), up to a size cap, and text must
// be valid UTF-8 (flgrip refuses other bytes rather than storing them).
#include <cstddef>
#include <optional>
#include <string>
#include <string_view>

namespace flgrip {

inline constexpr std::size_t kMiB = std::size_t{1} << 20;

/// The bytes of `path`, a regular file of at most `max_bytes`. Throws InputError
/// "<path>: cannot open <what>: <reason>", "<path>: <what> is not a regular file (...)" or
/// "<path>: <what> has N bytes: at most <cap> are read".
std::string read_user_file(const std::string& path, std::string_view what, std::size_t max_bytes);

/// Length (1-4) of the valid UTF-8 sequence that starts at s[i], or 0 if the bytes there are not
/// one (overlong forms, surrogates, code points above U+10FFFF and cut-short sequences included).
std::size_t utf8_sequence_length(std::string_view s, std::size_t i);

/// Offset of the first byte of `text` that is not part of a valid UTF-8 sequence (overlong forms,
/// surrogates and code points above U+10FFFF are invalid), or nullopt if it is all valid.
std::optional<std::size_t> invalid_utf8_offset(std::string_view text);

/// Throws InputError("<where>: byte 0xNN at offset K is not UTF-8: <what> must be UTF-8 text")
/// when `text` is not valid UTF-8.
void require_utf8(std::string_view text, const std::string& where, std::string_view what);

}  // namespace flgrip
