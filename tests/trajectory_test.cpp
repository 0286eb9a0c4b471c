// Tests of src/trajectory: the paper's trapezoidal velocity profile (eq. 13-19) and the
// time-optimal limits form.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "test_support.hpp"
#include "flgrip/trajectory/trapezoid.hpp"

namespace flgrip {
namespace {

using test::Draws;
using trajectory::JointSample;
using trajectory::Phase;
using trajectory::TrapezoidProfile;
using trajectory::TrapezoidTrajectory;

constexpr std::uint64_t kSeed = 977;
constexpr double kTolRoundoff = 1e-12;       // relative, between equal double expressions
constexpr double kTolPaper = 1e-5;           // the brief's precision for qdd_max [rad/s^2]
constexpr double kTolFiniteDiff = 1e-7;      // relative, central differences inside a phase
constexpr double kTolLimits = 1e-12;         // relative rounding allowed on v_max, a_max

const Phase kPhases[] = {Phase::accelerate, Phase::cruise, Phase::decelerate, Phase::hold};

TrapezoidTrajectory paper_trajectory() {
  return TrapezoidTrajectory::from_times(test::paper_q_start(), test::paper_q_goal(), test::kPaperTf,
                                         test::kPaperTa);
}

// Composite Simpson rule of f over [a, b] with n (even) intervals.
template <class F>
double simpson(F&& f, double a, double b, int n) {
  const double h = (b - a) / n;
  double s = f(a) + f(b);
  for (int i = 1; i < n; ++i) s += (i % 2 ? 4.0 : 2.0) * f(a + i * h);
  return s * h / 3.0;
}

// ---- the paper's case ---------------------------------------------------------------------------

// Paper eq. 18 for Tf = 6 s, Ta = 2 s: qdd_max = dq / (Ta (Tf - Ta)) = -35 deg / 8 s^2 and
// -15 deg / 8 s^2, i.e. -0.07636 and -0.03272 rad/s^2. (The paper prints |qdd_2| = 0.0330, which
// matches neither; -15 deg / 8 s^2 = -0.032725.)
TEST(Trapezoid, PaperCasePeakAccelerations) {
  const TrapezoidTrajectory tr = paper_trajectory();
  EXPECT_NEAR(tr.joint(0).qdd_max(), -0.07636, kTolPaper);
  EXPECT_NEAR(tr.joint(1).qdd_max(), -0.03272, kTolPaper);
  const Vec2 dq = test::paper_q_goal() - test::paper_q_start();
  for (int i = 0; i < 2; ++i) {
    const double exact = dq[i] / (test::kPaperTa * (test::kPaperTf - test::kPaperTa));
    EXPECT_NEAR(tr.joint(i).qdd_max(), exact, kTolRoundoff * std::abs(exact));
    EXPECT_NEAR(tr.joint(i).qd_max(), exact * test::kPaperTa, kTolRoundoff * std::abs(exact));
  }
  EXPECT_EQ(tr.Tf(), 6.0);
  EXPECT_EQ(tr.Ta(), 2.0);
  EXPECT_FALSE(tr.joint(0).is_triangular());
  const auto starts = tr.phase_starts();
  EXPECT_EQ(starts[0], 0.0);
  EXPECT_EQ(starts[1], 2.0);
  EXPECT_EQ(starts[2], 4.0);
  EXPECT_EQ(starts[3], 6.0);
}

// A set of profiles: the paper's joints, a triangle, a negative move and random ones.
std::vector<TrapezoidProfile> profiles_under_test() {
  std::vector<TrapezoidProfile> out;
  const TrapezoidTrajectory paper = paper_trajectory();
  out.push_back(paper.joint(0));
  out.push_back(paper.joint(1));
  out.push_back(TrapezoidProfile::from_times(0.3, 1.7, 2.0, 1.0));     // triangle
  out.push_back(TrapezoidProfile::from_times(1.0, -2.5, 3.0, 0.25));   // negative move
  Draws draws(kSeed);
  for (int n = 0; n < 20; ++n) {  // 20 random profiles
    const double Tf = draws.uniform(0.1, 10.0);
    out.push_back(TrapezoidProfile::from_times(draws.uniform(-3, 3), draws.uniform(-3, 3), Tf,
                                               draws.uniform(0.01, 0.5) * Tf));
  }
  return out;
}

// Both neighbouring phase formulas agree on q and dq at 0, Ta, Tf - Ta and Tf.
TEST(Trapezoid, PositionAndVelocityAreContinuousAtEveryBreakpoint) {
  for (const TrapezoidProfile& p : profiles_under_test()) {
    const double scale = std::abs(p.q_goal() - p.q_start()) + std::abs(p.q_start()) + 1.0;
    const double vscale = std::abs(p.qd_max()) + 1e-300;
    const double breaks[] = {p.Ta(), p.Tf() - p.Ta(), p.Tf()};
    for (int k = 0; k < 3; ++k) {
      const JointSample left = p.at(breaks[k], kPhases[k]), right = p.at(breaks[k], kPhases[k + 1]);
      EXPECT_NEAR(left.q, right.q, kTolRoundoff * scale) << "break " << k;
      EXPECT_NEAR(left.dq, right.dq, kTolRoundoff * vscale * p.Tf()) << "break " << k;
    }
    // t = 0: the rest before the move and the accelerate formula.
    const JointSample before = p.at(-1e-300), start = p.at(0.0, Phase::accelerate);
    EXPECT_EQ(before.q, start.q);
    EXPECT_EQ(before.dq, start.dq);
  }
}

TEST(Trapezoid, BoundaryValuesAndHoldsOutsideTheMove) {
  for (const TrapezoidProfile& p : profiles_under_test()) {
    const double scale = std::abs(p.q_goal()) + std::abs(p.q_start()) + 1.0;
    EXPECT_EQ(p.at(0.0).q, p.q_start());
    EXPECT_EQ(p.at(0.0).dq, 0.0);
    EXPECT_NEAR(p.at(p.Tf()).q, p.q_goal(), kTolRoundoff * scale);
    EXPECT_EQ(p.at(p.Tf()).dq, 0.0);
    // Decelerate formula approaching Tf from below.
    EXPECT_NEAR(p.at(p.Tf(), Phase::decelerate).q, p.q_goal(), kTolRoundoff * scale);
    EXPECT_EQ(p.at(p.Tf(), Phase::decelerate).dq, 0.0);
    for (double t : {-10.0, -1.0, -1e-9}) {
      const JointSample s = p.at(t);
      EXPECT_EQ(s.q, p.q_start()) << "t = " << t;
      EXPECT_EQ(s.dq, 0.0);
      EXPECT_EQ(s.ddq, 0.0);
    }
    for (double dt : {1e-9, 1.0, 100.0}) {
      const JointSample s = p.at(p.Tf() + dt);
      EXPECT_EQ(s.q, p.q_goal()) << "t = Tf + " << dt;
      EXPECT_EQ(s.dq, 0.0);
      EXPECT_EQ(s.ddq, 0.0);
      EXPECT_EQ(p.phase_at(p.Tf() + dt), Phase::hold);
    }
    // The trapezoid is point-symmetric about its middle: q(Tf/2) is the mean of the ends.
    EXPECT_NEAR(p.at(0.5 * p.Tf()).q, 0.5 * (p.q_start() + p.q_goal()), kTolRoundoff * scale);
  }
}

// dq = dq/dt and ddq = d(dq)/dt by central differences at 50 interior points of every phase.
TEST(Trapezoid, VelocityAndAccelerationAreDerivativesInsideEachPhase) {
  for (const TrapezoidProfile& p : profiles_under_test()) {
    const double bounds[] = {0.0, p.Ta(), p.Tf() - p.Ta(), p.Tf()};
    const double a = std::abs(p.qdd_max());
    for (int k = 0; k < 3; ++k) {
      const double lo = bounds[k], hi = bounds[k + 1];
      if (hi - lo <= 0.0) continue;  // the triangle has no cruise
      const double h = 1e-3 * (hi - lo);  // q is quadratic in a phase: no truncation error
      for (int j = 1; j <= 50; ++j) {
        const double t = lo + (hi - lo) * j / 51.0;
        ASSERT_EQ(p.phase_at(t), kPhases[k]) << "t = " << t;
        const JointSample s = p.at(t), sp = p.at(t + h), sm = p.at(t - h);
        const double q_scale = std::abs(p.q_start()) + std::abs(p.q_goal()) + 1.0;
        // Tolerance: relative truncation allowance plus the rounding of a difference quotient.
        EXPECT_NEAR((sp.q - sm.q) / (2 * h), s.dq, kTolFiniteDiff * a * p.Tf() + 4e-16 * q_scale / h);
        EXPECT_NEAR((sp.dq - sm.dq) / (2 * h), s.ddq,
                    kTolFiniteDiff * a + 4e-16 * a * p.Tf() / h);
      }
    }
  }
}

// Paper eq. 17: the area under dq over [0, Tf] is the displacement. Simpson's rule is exact on
// each phase (dq is linear there).
TEST(Trapezoid, IntegralOfVelocityIsDisplacement) {
  for (const TrapezoidProfile& p : profiles_under_test()) {
    const double bounds[] = {0.0, p.Ta(), p.Tf() - p.Ta(), p.Tf()};
    double area = 0.0;
    for (int k = 0; k < 3; ++k) {
      const Phase phase = kPhases[k];
      area += simpson([&](double t) { return p.at(t, phase).dq; }, bounds[k], bounds[k + 1], 2);
    }
    const double D = p.q_goal() - p.q_start();
    EXPECT_NEAR(area, D, kTolRoundoff * (std::abs(D) + 1.0));
  }
}

// Ta = Tf / 2: no cruise, peak velocity 2 dq / Tf reached at Tf / 2.
TEST(Trapezoid, TriangularProfileHasPeakVelocityTwiceTheMeanVelocity) {
  const double q0 = 0.3, q1 = 1.7, Tf = 2.0;
  const TrapezoidProfile p = TrapezoidProfile::from_times(q0, q1, Tf, 0.5 * Tf);
  EXPECT_TRUE(p.is_triangular());
  const double peak = 2.0 * (q1 - q0) / Tf;
  EXPECT_NEAR(p.qd_max(), peak, kTolRoundoff * peak);
  EXPECT_NEAR(p.at(0.5 * Tf).dq, peak, kTolRoundoff * peak);
  double sampled_peak = 0.0;
  for (int j = 0; j <= 1000; ++j) sampled_peak = std::max(sampled_peak, p.at(Tf * j / 1000.0).dq);
  EXPECT_NEAR(sampled_peak, peak, kTolRoundoff * peak);
  EXPECT_FALSE(TrapezoidProfile::from_times(q0, q1, Tf, 0.49 * Tf).is_triangular());
}

TEST(Trapezoid, ZeroDisplacementIsAtRestEverywhere) {
  const TrapezoidProfile p = TrapezoidProfile::from_times(0.7, 0.7, 3.0, 1.0);
  EXPECT_EQ(p.qdd_max(), 0.0);
  for (int j = -10; j <= 410; ++j) {
    const double t = j / 100.0;
    const JointSample s = p.at(t);
    EXPECT_EQ(s.q, 0.7) << "t = " << t;
    EXPECT_EQ(s.dq, 0.0);
    EXPECT_EQ(s.ddq, 0.0);
  }
}

// A negative move mirrors the positive one: q(t) - q0 = -(q'(t) - q0) for the reflected goal.
TEST(Trapezoid, NegativeDisplacementMirrorsPositive) {
  const double q0 = 0.4, D = 1.3, Tf = 2.5, Ta = 0.6;
  const TrapezoidProfile up = TrapezoidProfile::from_times(q0, q0 + D, Tf, Ta);
  const TrapezoidProfile down = TrapezoidProfile::from_times(q0, q0 - D, Tf, Ta);
  EXPECT_LT(down.qdd_max(), 0.0);
  EXPECT_NEAR(down.qdd_max(), -up.qdd_max(), kTolRoundoff * up.qdd_max());
  double previous = q0;
  for (int j = 0; j <= 300; ++j) {
    const double t = Tf * j / 300.0;
    const JointSample u = up.at(t), d = down.at(t);
    EXPECT_NEAR(d.q - q0, -(u.q - q0), kTolRoundoff * D);
    EXPECT_NEAR(d.dq, -u.dq, kTolRoundoff * D);
    EXPECT_NEAR(d.ddq, -u.ddq, kTolRoundoff * std::abs(u.ddq));
    EXPECT_LE(d.q, previous + kTolRoundoff);  // monotone non-increasing
    previous = d.q;
  }
  EXPECT_NEAR(down.at(Tf).q, q0 - D, kTolRoundoff);
}

// Phase intervals are half-open [start, end).
TEST(Trapezoid, PhaseIntervalsAreHalfOpen) {
  const TrapezoidProfile p = paper_trajectory().joint(0);
  EXPECT_EQ(p.phase_at(0.0), Phase::accelerate);
  EXPECT_EQ(p.phase_at(std::nextafter(2.0, 0.0)), Phase::accelerate);
  EXPECT_EQ(p.phase_at(2.0), Phase::cruise);
  EXPECT_EQ(p.phase_at(4.0), Phase::decelerate);
  EXPECT_EQ(p.phase_at(6.0), Phase::hold);
  EXPECT_EQ(p.at(2.0).ddq, 0.0);
  EXPECT_EQ(p.at(4.0).ddq, -p.qdd_max());
}

// ---- errors -------------------------------------------------------------------------------------

TEST(Trapezoid, InvalidTimesThrowNamingTheField) {
  using test::expect_input_error;
  expect_input_error([] { TrapezoidProfile::from_times(0, 1, 6.0, 3.5); }, "ta");    // Ta > Tf/2
  expect_input_error([] { TrapezoidProfile::from_times(0, 1, 6.0, 0.0); }, "ta");
  expect_input_error([] { TrapezoidProfile::from_times(0, 1, 6.0, -1.0); }, "ta");
  expect_input_error([] { TrapezoidProfile::from_times(0, 1, 6.0, test::kNaN); }, "ta");
  expect_input_error([] { TrapezoidProfile::from_times(0, 1, 6.0, kInf); }, "ta");
  expect_input_error([] { TrapezoidProfile::from_times(0, 1, 0.0, 1.0); }, "tf");
  expect_input_error([] { TrapezoidProfile::from_times(0, 1, -6.0, 1.0); }, "tf");
  expect_input_error([] { TrapezoidProfile::from_times(0, 1, test::kNaN, 1.0); }, "tf");
  expect_input_error([] { TrapezoidProfile::from_times(0, 1, kInf, 1.0); }, "tf");
  expect_input_error([] { TrapezoidProfile::from_times(test::kNaN, 1, 6.0, 1.0); }, "q_start");
  expect_input_error([] { TrapezoidProfile::from_times(0, kInf, 6.0, 1.0); }, "q_goal");
  // The two-joint form names the joint.
  expect_input_error(
      [] { TrapezoidTrajectory::from_times(Vec2(0, 0), Vec2(1, test::kNaN), 6.0, 2.0, "reference"); },
      "q_goal", "reference (joint 2)");
  // The boundary Ta = Tf / 2 is allowed.
  EXPECT_NO_THROW(TrapezoidProfile::from_times(0, 1, 6.0, 3.0));
}

// ---- the limits form ----------------------------------------------------------------------------

struct LimitsCase {
  Vec2 q0, q1, v, a;
};

// 200 random limit problems.
std::vector<LimitsCase> random_limit_cases() {
  std::vector<LimitsCase> out;
  Draws draws(kSeed, 1);
  for (int n = 0; n < 200; ++n)
    out.push_back({draws.uniform2(-2, 2), draws.uniform2(-2, 2), draws.uniform2(0.05, 3.0),
                   draws.uniform2(0.05, 10.0)});
  return out;
}

// |dq_i| <= v_max_i and |ddq_i| <= a_max_i, sampled at 400 instants and via the profile's peaks.
TEST(TrapezoidLimits, ResultRespectsVelocityAndAccelerationLimits) {
  for (const LimitsCase& c : random_limit_cases()) {
    const TrapezoidTrajectory tr = TrapezoidTrajectory::from_limits(c.q0, c.q1, c.v, c.a);
    for (int i = 0; i < 2; ++i) {
      EXPECT_LE(std::abs(tr.joint(i).qd_max()), c.v[i] * (1 + kTolLimits));
      EXPECT_LE(std::abs(tr.joint(i).qdd_max()), c.a[i] * (1 + kTolLimits));
      EXPECT_EQ(tr.joint(i).Tf(), tr.Tf());  // both joints arrive together
      EXPECT_EQ(tr.joint(i).Ta(), tr.Ta());
    }
    for (int j = 0; j <= 400; ++j) {
      const trajectory::Reference r = tr.at(tr.Tf() * j / 400.0);
      for (int i = 0; i < 2; ++i) {
        EXPECT_LE(std::abs(r.dq[i]), c.v[i] * (1 + kTolLimits));
        EXPECT_LE(std::abs(r.ddq[i]), c.a[i] * (1 + kTolLimits));
      }
    }
    EXPECT_NEAR(tr.at(tr.Tf()).q[0], c.q1[0], kTolRoundoff * 4);
    EXPECT_NEAR(tr.at(tr.Tf()).q[1], c.q1[1], kTolRoundoff * 4);
  }
}

// Time optimality, part 1: some constraint is active (a peak equals its limit).
TEST(TrapezoidLimits, AtLeastOneLimitIsActive) {
  for (const LimitsCase& c : random_limit_cases()) {
    const TrapezoidTrajectory tr = TrapezoidTrajectory::from_limits(c.q0, c.q1, c.v, c.a);
    double worst = 0.0;
    for (int i = 0; i < 2; ++i)
      worst = std::max({worst, std::abs(tr.joint(i).qd_max()) / c.v[i],
                        std::abs(tr.joint(i).qdd_max()) / c.a[i]});
    EXPECT_NEAR(worst, 1.0, 1e-12);
  }
}

// One moving joint, v_max not reachable: the triangle Tf = 2 sqrt(D / a), Ta = Tf / 2.
TEST(TrapezoidLimits, FallsBackToTriangleWhenVelocityLimitIsNotReached) {
  const double D = 0.8, a = 2.0, v = 10.0;  // sqrt(D a) = 1.26 < v
  const TrapezoidTrajectory tr =
      TrapezoidTrajectory::from_limits(Vec2(0.1, 0.5), Vec2(0.1 + D, 0.5), Vec2(v, v), Vec2(a, a));
  const double Tf = 2.0 * std::sqrt(D / a);
  EXPECT_NEAR(tr.Tf(), Tf, kTolRoundoff * Tf);
  EXPECT_NEAR(tr.Ta(), 0.5 * Tf, kTolRoundoff * Tf);
  EXPECT_TRUE(tr.joint(0).is_triangular());
  EXPECT_NEAR(tr.joint(0).qdd_max(), a, kTolRoundoff * a);
  EXPECT_NEAR(tr.joint(0).qd_max(), std::sqrt(D * a), kTolRoundoff * v);
}

// 200 random single-joint triangles: is_triangular() holds exactly (the simulator relies on
// Ta == Tf - Ta to merge the two breakpoints of a triangle).
TEST(TrapezoidLimits, TriangularResultsAreExactlyTriangular) {
  // FAILS at the time of writing (26 of 200 cases), see the test report: from_limits computes
  // Ta = A / u with u = sqrt(A), which can round one ulp below u, so Tf - Ta != Ta and the
  // "triangle" has a cruise phase one ulp long. At commit 4e19b52 the simulator then integrated
  // the whole deceleration with the cruise formula
  // (SimClosedForm.TimeOptimalTriangleFromLimitsFollowsClosedForm).
  Draws draws(kSeed, 2);
  int not_triangular = 0;
  for (int n = 0; n < 200; ++n) {
    const double D = draws.uniform(0.01, 3.0), a = draws.uniform(0.1, 10.0);
    const double v = 2.0 * std::sqrt(D * a);  // unreachable: the result must be a triangle
    const TrapezoidTrajectory tr =
        TrapezoidTrajectory::from_limits(Vec2(0, 0), Vec2(D, 0), Vec2(v, v), Vec2(a, a));
    const double Tf = 2.0 * std::sqrt(D / a);
    EXPECT_NEAR(tr.Tf(), Tf, kTolRoundoff * Tf);
    if (!tr.joint(0).is_triangular()) ++not_triangular;
  }
  EXPECT_EQ(not_triangular, 0) << "of 200 triangular limit problems";
}

// One moving joint, v_max reached: Tf = D / v + v / a, Ta = v / a.
TEST(TrapezoidLimits, TrapezoidClosedFormWhenVelocityLimitIsReached) {
  const double D = 3.0, a = 2.0, v = 1.0;  // sqrt(D a) = 2.45 > v
  const TrapezoidTrajectory tr =
      TrapezoidTrajectory::from_limits(Vec2(0.5, -1.0), Vec2(0.5, -1.0 - D), Vec2(v, v), Vec2(a, a));
  EXPECT_NEAR(tr.Tf(), D / v + v / a, kTolRoundoff * 4.0);
  EXPECT_NEAR(tr.Ta(), v / a, kTolRoundoff);
  EXPECT_NEAR(tr.joint(1).qd_max(), -v, kTolRoundoff);
  EXPECT_NEAR(tr.joint(1).qdd_max(), -a, kTolRoundoff * a);
  EXPECT_EQ(tr.joint(0).qdd_max(), 0.0);
}

// Time optimality, part 2: for 30 random problems, a grid of 150 x 150 shorter (Tf, Ta) with a
// common Ta in (0, Tf/2] never satisfies both joints' limits.
TEST(TrapezoidLimits, NoShorterCommonProfileSatisfiesTheLimits) {
  const std::vector<LimitsCase> cases = random_limit_cases();
  for (int n = 0; n < 30; ++n) {
    const LimitsCase& c = cases[n];
    const double Tf_opt = TrapezoidTrajectory::from_limits(c.q0, c.q1, c.v, c.a).Tf();
    int feasible = 0;
    for (int i = 0; i < 150; ++i) {
      const double Tf = Tf_opt * (0.3 + 0.699 * i / 149.0);  // up to 0.999 Tf_opt
      for (int j = 1; j <= 150; ++j) {
        const double Ta = std::min(0.5 * Tf, 0.5 * Tf * j / 150.0);
        bool ok = true;
        for (int k = 0; k < 2 && ok; ++k) {
          const TrapezoidProfile p = TrapezoidProfile::from_times(c.q0[k], c.q1[k], Tf, Ta);
          ok = std::abs(p.qd_max()) <= c.v[k] && std::abs(p.qdd_max()) <= c.a[k];
        }
        feasible += ok;
      }
    }
    EXPECT_EQ(feasible, 0) << "case " << n << ": Tf_opt = " << Tf_opt;
  }
}

TEST(TrapezoidLimits, ZeroMoveGetsTheMinimumDuration) {
  const TrapezoidTrajectory tr =
      TrapezoidTrajectory::from_limits(Vec2(0.2, 0.3), Vec2(0.2, 0.3), Vec2(1, 1), Vec2(1, 1), 0.01);
  EXPECT_EQ(tr.Tf(), 0.01);
  EXPECT_EQ(tr.at(0.005).q, Vec2(0.2, 0.3));
  EXPECT_EQ(tr.at(0.005).dq, Vec2::Zero());
}

TEST(TrapezoidLimits, InvalidLimitsThrowNamingTheField) {
  using test::expect_input_error;
  const Vec2 q0(0, 0), q1(1, 1), ok(1, 1);
  expect_input_error([&] { TrapezoidTrajectory::from_limits(q0, q1, Vec2(0, 1), ok); }, "v_max1");
  expect_input_error([&] { TrapezoidTrajectory::from_limits(q0, q1, Vec2(1, -1), ok); }, "v_max2");
  expect_input_error([&] { TrapezoidTrajectory::from_limits(q0, q1, Vec2(1, kInf), ok); }, "v_max2");
  expect_input_error([&] { TrapezoidTrajectory::from_limits(q0, q1, ok, Vec2(test::kNaN, 1)); }, "a_max1");
  expect_input_error([&] { TrapezoidTrajectory::from_limits(q0, q1, ok, Vec2(1, 0)); }, "a_max2");
  expect_input_error([&] { TrapezoidTrajectory::from_limits(Vec2(test::kNaN, 0), q1, ok, ok); }, "q1_start");
  expect_input_error([&] { TrapezoidTrajectory::from_limits(q0, Vec2(1, kInf), ok, ok); }, "q2_goal");
}

}  // namespace
}  // namespace flgrip
