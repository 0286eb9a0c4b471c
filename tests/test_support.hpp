#pragma once
// Shared helpers of the flgrip test suite: seeded random draws, the paper's reference case and a
// check that a validate() rule throws InputError naming its field, the ids of a result's findings.
#include <gtest/gtest.h>

#include <cstdint>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "flgrip/core/error.hpp"
#include "flgrip/core/finding.hpp"
#include "flgrip/core/random.hpp"
#include "flgrip/core/types.hpp"
#include "flgrip/model/parameters.hpp"

namespace flgrip::test {

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// Uniform draws from a counter-based stream: draw n is a pure function of (seed, stream, n),
/// so every failing case can be replayed from its index.
class Draws {
 public:
  explicit Draws(std::uint64_t seed, std::uint64_t stream = 0) : rng_(seed, stream) {}
  double uniform(double lo, double hi) { return lo + (hi - lo) * rng_.uniform(n_++); }
  Vec2 uniform2(double lo, double hi) {
    const double a = uniform(lo, hi);
    return Vec2(a, uniform(lo, hi));
  }
  Vec2 angles() { return uniform2(-kPi, kPi); }
  std::uint64_t count() const { return n_; }

 private:
  CounterRng rng_;
  std::uint64_t n_ = 0;
};

/// The paper's move (section 5): from (80, -30) deg to (45, -45) deg in Tf = 6 s with Ta = 2 s.
inline Vec2 paper_q_start() { return Vec2(deg_to_rad(80.0), deg_to_rad(-30.0)); }
inline Vec2 paper_q_goal() { return Vec2(deg_to_rad(45.0), deg_to_rad(-45.0)); }
inline constexpr double kPaperTf = 6.0;
inline constexpr double kPaperTa = 2.0;

/// Paper Table 1 plus a 3 g tip payload and both kinds of joint friction: exercises every term.
inline model::Parameters loaded_parameters() {
  model::Parameters p;
  p.payload_mass = 0.003;
  p.viscous = Vec2(2e-5, 1e-5);
  p.coulomb = Vec2(1e-5, 5e-6);
  p.coulomb_velocity = 0.05;
  return p;
}

/// Runs `fn`, which must throw InputError whose message names `field` as "<field> = "
/// (the form flgrip::require writes), and, when given, also contains `where`. Returns the message
/// ("" if nothing or something else was thrown) for further checks.
template <class F>
std::string expect_input_error(F&& fn, std::string_view field, std::string_view where = {}) {
  const std::string needle = std::string(field) + " = ";
  try {
    fn();
    ADD_FAILURE() << "expected InputError naming '" << field << "', nothing was thrown";
    return {};
  } catch (const InputError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find(needle), std::string::npos)
        << "message '" << message << "' does not name the field '" << field << "'";
    if (!where.empty()) {
      EXPECT_NE(message.find(where), std::string::npos)
          << "message '" << message << "' does not name where '" << where << "'";
    }
    return message;
  } catch (const std::exception& e) {
    ADD_FAILURE() << "expected InputError naming '" << field << "', got another exception: "
                  << e.what();
    return {};
  }
}

/// The check ids of `findings`, in their order.
inline std::vector<std::string> checks(const Findings& findings) {
  std::vector<std::string> out;
  for (const Finding& f : findings) out.push_back(f.check);
  return out;
}

}  // namespace flgrip::test
