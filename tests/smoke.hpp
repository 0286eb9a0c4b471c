#pragma once
// Sizes of the heavy tests (docs/reliability.md#heavy-tests). Tests labelled `heavy` in
// tests/CMakeLists.txt run at full size in the Release suite and at smoke size under the
// sanitizers, where the script sets FLGRIP_TEST_SMOKE=1: the same code paths and assertions on
// fewer repetitions, samples or kills, with statistical tolerances widened by the same rule the
// full size uses (binomial or sampling standard errors at the smaller count). Header only, no
// flgrip dependency, so the tests that only run the executable can use it too.
#include <cstdio>
#include <cstdlib>
#include <string_view>

namespace flgrip::test {

/// True when FLGRIP_TEST_SMOKE is set to anything but "" or "0".
inline bool smoke() {
  const char* v = std::getenv("FLGRIP_TEST_SMOKE");
  return v != nullptr && *v != '\0' && std::string_view(v) != "0";
}

/// `full`, or `small` at smoke size (and then says so in the test's output, naming `what`).
template <class T>
T full_or_smoke(const char* what, T full, T small) {
  if (!smoke()) return full;
  std::printf("[ smoke ] %s: %g instead of %g (FLGRIP_TEST_SMOKE)\n", what, static_cast<double>(small),
              static_cast<double>(full));
  return small;
}

}  // namespace flgrip::test
