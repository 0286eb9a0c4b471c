// The identification pipeline (identify: derivatives, linear LS, Ceres NLS) and its validation by
// repetition (repeat_identification). Data: one closed-loop simulated experiment of a plant that
// differs from the controller's nominal model, moving fast through large angles (a trapezoid of
// 1.5 s with 0.5 s ramps, 3 s at 1 kHz). Oracles: the known plant; the first-order propagation of
// the filter's own derivative errors through the least-squares normal equations; the Cramer-Rao
// bound and binomial statistics of the 95 % intervals; bit equality across thread counts.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <Eigen/LU>

#include "flgrip/core/error.hpp"
#include "flgrip/ident/experiment.hpp"
#include "flgrip/ident/findings.hpp"
#include "flgrip/ident/identify.hpp"
#include "flgrip/ident/nonlinear_ls.hpp"
#include "flgrip/ident/repetition.hpp"
#include "flgrip/model/dynamics.hpp"
#include "smoke.hpp"
#include "test_support.hpp"

namespace flgrip::ident {
namespace {

/// The simulated plant: every inertial parameter 4-20 % away from the paper's Table 1.
model::Parameters plant() {
  model::Parameters p;
  p.m1 = 0.0091;
  p.l1 = 0.061;
  p.m2 = 0.0048;
  p.l2 = 0.040;
  return p;
}

/// A well-excited move: 120 deg on joint 1 and 100 deg on joint 2 in Tf = 1.5 s (Ta = 0.5 s,
/// reference accelerations 4.2 and 3.5 rad/s^2), then 1.5 s of settling; the paper's FL-PD
/// controller with the nominal model, whose gravity mismatch also kicks the light link 2 (plant
/// peaks 12 and 70 rad/s^2, torques up to 6e-3 and 7e-4 N m). 3001 samples, simulated once.
const Experiment& experiment() {
  static const Experiment ex = [] {
    sim::Scenario sc;
    sc.plant = plant();
    sc.controller.model = model::Parameters{};
    sc.reference = trajectory::TrapezoidTrajectory::from_times(
        Vec2(deg_to_rad(80), deg_to_rad(-30)), Vec2(deg_to_rad(-40), deg_to_rad(70)), 1.5, 0.5);
    sim::SimOptions so;
    so.t_end = 3.0;
    return simulate_experiment(sc, so, ExperimentOptions{});
  }();
  return ex;
}

/// Max over the estimated parameters of |estimate / truth - 1|.
double max_relative_error(const model::Parameters& estimate, const Unknowns& u) {
  const Eigen::VectorXd e = parameter_values(estimate, u), t = parameter_values(plant(), u);
  return ((e - t).array() / t.array()).abs().maxCoeff();
}

void print_statistics(const char* label, const RepetitionSummary& s) {
  for (const ParameterStatistics& p : s.parameters) {
    std::printf("[ %s ] %-2s bias/(std/sqrt R) %+6.2f  rel.bias %+.2e  emp/reported %.3f  "
                "emp/CRB %.3f  coverage %.3f [%.3f, %.3f]\n",
                label, p.name.c_str(), p.bias / (p.empirical_std / std::sqrt(s.estimates.size())),
                p.relative_bias, p.empirical_std / p.mean_reported_std, p.empirical_std / p.crb_std,
                p.coverage95, p.coverage_low, p.coverage_high);
  }
  std::printf("[ %s ] %d repetitions, %d failures, mean residual std %.4f, %.2f s on %d threads\n",
              label, s.repetitions, s.failures, s.mean_residual_std, s.time_s, s.threads_used);
}

// ---- identify() ------------------------------------------------------------------------------

TEST(IdentPipeline, NoiseFreeExperimentWithTrueDerivativesRecoversThePlant) {
  constexpr double kTolerance = 1e-6;          // relative; the simulation is accurate to ~1e-8
  constexpr double kTorqueTolerance = 1e-7;    // predicted vs simulated torque, of the max torque
  const Experiment& ex = experiment();
  ASSERT_TRUE(ex.summary.ok()) << ex.summary.message;
  const IdentificationOptions options;
  const IdentificationResult r = identify(ex.truth, options);
  ASSERT_TRUE(r.ok) << r.message;
  EXPECT_EQ(r.status, IdentificationStatus::ok);
  EXPECT_TRUE(r.started_from_linear) << r.start_note;
  EXPECT_FALSE(r.derivatives_estimated);
  EXPECT_EQ(r.filter_noise_gain, Eigen::Vector3d::Zero());
  EXPECT_EQ(r.t, ex.truth.t);
  EXPECT_EQ(r.linear.status, LinearStatus::ok) << r.linear.message;
  EXPECT_LT(max_relative_error(r.linear.parameters, options.unknowns), kTolerance);
  EXPECT_LT(max_relative_error(r.nls.parameters, options.unknowns), kTolerance);
  ASSERT_EQ(r.tau_predicted.size(), ex.truth.size());
  double worst = 0.0, scale = 0.0;
  for (std::size_t k = 0; k < ex.truth.size(); ++k) {
    worst = std::max(worst, (r.tau_predicted[k] - ex.truth.tau[k]).cwiseAbs().maxCoeff());
    scale = std::max(scale, ex.truth.tau[k].cwiseAbs().maxCoeff());
  }
  EXPECT_LT(worst, kTorqueTolerance * scale);
  std::printf("[ noise-free ] NLS rel. error %.2e, linear %.2e, condition number %.3g\n",
              max_relative_error(r.nls.parameters, options.unknowns),
              max_relative_error(r.linear.parameters, options.unknowns), r.nls.condition_number);
}

// With only q, the filter's derivative errors e_d = (q^, dq^, ddq^) - (q, dq, ddq) are a fixed,
// noise-free function of the trajectory (its bias: the part of q beyond degree 4 over a window).
// They leave a torque misfit e_tau = tau - Y(q^, dq^, ddq^) pi(theta) at the true parameters, and
// least squares moves the estimate by the solution of the normal equations,
// d theta = (J^T J)^-1 J^T e_tau (J = Y D, weighted, D = d pi / d theta), to first order. So the
// error is predicted by the filter's own errors, and bounded per parameter by Cauchy-Schwarz:
// |d theta_i| <= sqrt((J^T J)^-1_ii) |e_tau|.
TEST(IdentPipeline, FilteredDerivativesShiftTheEstimateAsTheFilterErrorPredicts) {
  constexpr double kPredictionTolerance = 0.05;  // relative: the second-order remainder
  const Experiment& ex = experiment();
  ASSERT_TRUE(ex.summary.ok()) << ex.summary.message;
  const IdentificationOptions options;
  const IdentificationResult r = identify(ex.measured, options);  // t, q, tau only
  ASSERT_TRUE(r.ok) << r.message;
  EXPECT_TRUE(r.derivatives_estimated);
  const std::size_t m = static_cast<std::size_t>(options.filter.half_window);
  ASSERT_EQ(r.t.size(), ex.truth.size() - 2 * m);
  EXPECT_EQ(r.t.front(), ex.truth.t[m]);
  EXPECT_EQ(r.fit.tau.front(), ex.truth.tau[m]);
  EXPECT_EQ(r.filter_noise_gain, savitzky_golay_noise_gain(options.filter, 1e-3));

  const Unknowns& u = options.unknowns;
  const model::Parameters truth = plant();
  const model::LumpedVector pi = model::lumped_parameters(truth);
  const Eigen::MatrixXd D = lumped_jacobian(truth, u);
  const int p = u.count();
  Eigen::MatrixXd JtJ = Eigen::MatrixXd::Zero(p, p);
  Eigen::VectorXd Jte = Eigen::VectorXd::Zero(p);
  double e_norm2 = 0.0;
  for (std::size_t k = 0; k < r.fit.size(); ++k) {
    const model::RegressorMatrix Y = model::regressor(truth.g, truth.coulomb_velocity, r.fit.q[k],
                                                      r.fit.dq[k], r.fit.ddq[k]);
    const Eigen::Matrix2d W = options.noise.tau_std.cwiseInverse().asDiagonal();
    const Eigen::MatrixXd J = W * Y * D;
    const Eigen::Vector2d e = W * (r.fit.tau[k] - Y * pi);
    JtJ += J.transpose() * J;
    Jte += J.transpose() * e;
    e_norm2 += e.squaredNorm();
  }
  const Eigen::MatrixXd JtJ_inv = JtJ.inverse();
  const Eigen::VectorXd predicted = JtJ_inv * Jte;
  const Eigen::VectorXd actual = parameter_values(r.nls.parameters, u) - parameter_values(truth, u);
  const std::vector<std::string> names = parameter_names(u);
  for (int i = 0; i < p; ++i) {
    SCOPED_TRACE(names[i]);
    const double bound = std::sqrt(JtJ_inv(i, i) * e_norm2);
    EXPECT_NEAR(actual[i], predicted[i], kPredictionTolerance * std::abs(predicted[i]));
    EXPECT_LE(std::abs(actual[i]), bound);
    std::printf("[ filter bias ] %-2s rel. error %+.3e  predicted %+.3e  bound %.3e\n",
                names[i].c_str(), actual[i] / parameter_values(truth, u)[i],
                predicted[i] / parameter_values(truth, u)[i], bound / parameter_values(truth, u)[i]);
  }
}

TEST(IdentPipeline, WithoutTheLinearStartCeresStartsFromTheKnownParameters) {
  constexpr double kTolerance = 1e-6;
  IdentificationOptions options;
  options.start_from_linear = false;  // known = the paper's Table 1, 4-20 % off
  const IdentificationResult r = identify(experiment().truth, options);
  ASSERT_TRUE(r.ok) << r.message;
  EXPECT_FALSE(r.started_from_linear);
  EXPECT_NE(r.start_note.find("start_from_linear"), std::string::npos) << r.start_note;
  EXPECT_LT(max_relative_error(r.nls.parameters, options.unknowns), kTolerance);
}

TEST(IdentPipeline, MeasuredVelocitiesAreKeptAndOnlyTheMissingAccelerationsAreFiltered) {
  constexpr double kTolerance = 1e-4;  // relative; the filter's ddq bias alone (see above)
  const Experiment& ex = experiment();
  Dataset d = ex.measured;
  d.dq = ex.truth.dq;  // velocities measured (e.g. tachometers), accelerations not
  const IdentificationResult r = identify(d, IdentificationOptions{});
  ASSERT_TRUE(r.ok) << r.message;
  EXPECT_TRUE(r.derivatives_estimated);
  const std::size_t m = static_cast<std::size_t>(IdentificationOptions{}.filter.half_window);
  ASSERT_EQ(r.fit.size(), ex.truth.size() - 2 * m);
  EXPECT_EQ(r.fit.dq.front(), ex.truth.dq[m]);
  EXPECT_EQ(r.fit.dq.back(), ex.truth.dq[ex.truth.size() - 1 - m]);
  EXPECT_NE(r.fit.ddq.front(), ex.truth.ddq[m]);  // filtered
  EXPECT_LT(max_relative_error(r.nls.parameters, Unknowns{}), kTolerance);
}

// ---- repeat_identification() -----------------------------------------------------------------

// Heavy tests (tests/CMakeLists.txt): at smoke size (FLGRIP_TEST_SMOKE) they run fewer
// repetitions, and each statistical tolerance grows as 1 / sqrt(R), as the standard error it
// stands for does; the code paths and assertions stay the same.
constexpr int kFullRepetitions = 300;
constexpr std::uint64_t kSeed = 20240901;
int repetitions() { return test::full_or_smoke("repetitions", kFullRepetitions, 40); }

/// Torque noise only: exact q, the truth's dq and ddq, tau noise of the std the weights declare.
struct TorqueNoiseStudy {
  ExperimentOptions sensors;
  IdentificationOptions options;
  RepetitionOptions repetition;
  TorqueNoiseStudy() {
    sensors.tau_noise_std = Vec2(2e-5, 1e-5);
    options.noise.tau_std = sensors.tau_noise_std;
    repetition.repetitions = repetitions();
    repetition.seed = kSeed;
    repetition.true_derivatives = true;
  }
};

TEST(IdentRepetition, TorqueNoiseEstimatesAreUnbiasedEfficientAndTheirIntervalsCover95Percent) {
  TorqueNoiseStudy study;
  const int kRepetitions = study.repetition.repetitions;
  const double scale = std::sqrt(static_cast<double>(kFullRepetitions) / kRepetitions);  // 1 at full size
  constexpr double kBiasSigmas = 3.0;                // |bias| <= 3 std / sqrt(R)
  const double kStdTolerance = 0.15 * scale;         // empirical vs reported, and vs the CRB
  const double kCoverageTolerance = 0.03 * scale;    // 95 +- 3 % (binomial std at R = 300: 1.3 %)
  constexpr double kResidualTolerance = 0.02;        // the residual std estimates the declared noise
  constexpr double kZ95 = 1.959963984540054;
  constexpr double kWilsonTolerance = 1e-12;
  study.repetition.threads = 2;
  const Experiment& ex = experiment();
  const RepetitionSummary s =
      repeat_identification(ex.truth, plant(), study.sensors, study.options, study.repetition);
  print_statistics("torque noise", s);
  EXPECT_EQ(s.repetitions, kRepetitions);
  EXPECT_EQ(s.failures, 0);
  EXPECT_TRUE(s.failure_reasons.empty());
  EXPECT_EQ(s.first_failure, -1);
  ASSERT_EQ(s.estimates.size(), static_cast<std::size_t>(kRepetitions));
  ASSERT_EQ(s.parameters.size(), 4u);
  for (const ParameterStatistics& p : s.parameters) {
    SCOPED_TRACE(p.name);
    EXPECT_LE(std::abs(p.bias), kBiasSigmas * p.empirical_std / std::sqrt(kRepetitions));
    EXPECT_NEAR(p.empirical_std / p.mean_reported_std, 1.0, kStdTolerance);
    EXPECT_NEAR(p.empirical_std / p.crb_std, 1.0, kStdTolerance);
    EXPECT_NEAR(p.coverage95, 0.95, kCoverageTolerance);
    // Wilson score interval: its ends solve |c - p| = z sqrt(p (1 - p) / R), c = coverage95.
    for (const double end : {p.coverage_low, p.coverage_high}) {
      EXPECT_NEAR(std::abs(p.coverage95 - end), kZ95 * std::sqrt(end * (1 - end) / kRepetitions),
                  kWilsonTolerance);
    }
    EXPECT_LT(p.coverage_low, p.coverage95);
    if (p.coverage95 < 1.0) {
      EXPECT_GT(p.coverage_high, p.coverage95);
    } else {  // every interval covered (possible at smoke size): the Wilson interval ends at 1
      EXPECT_EQ(p.coverage_high, 1.0);
    }
  }
  EXPECT_NEAR(s.mean_residual_std, 1.0, kResidualTolerance);

  // Thread count changes nothing, bit for bit (results are written by repetition index).
  study.repetition.threads = 1;
  const RepetitionSummary one =
      repeat_identification(ex.truth, plant(), study.sensors, study.options, study.repetition);
  EXPECT_EQ(one.threads_used, 1);
  ASSERT_EQ(one.estimates.size(), s.estimates.size());
  for (std::size_t r = 0; r < s.estimates.size(); ++r) {
    ASSERT_EQ(one.estimates[r], s.estimates[r]) << "repetition " << r;
  }
  for (std::size_t i = 0; i < s.parameters.size(); ++i) {
    EXPECT_EQ(one.parameters[i].mean, s.parameters[i].mean);
    EXPECT_EQ(one.parameters[i].empirical_std, s.parameters[i].empirical_std);
    EXPECT_EQ(one.parameters[i].mean_reported_std, s.parameters[i].mean_reported_std);
    EXPECT_EQ(one.parameters[i].coverage95, s.parameters[i].coverage95);
  }
  EXPECT_EQ(one.mean_residual_std, s.mean_residual_std);
}

TEST(IdentRepetition, AnyRepetitionCanBeReplayedAloneFromItsSeed) {
  constexpr int kReplayed = 7;
  TorqueNoiseStudy study;
  study.repetition.repetitions = kReplayed + 1;
  const Experiment& ex = experiment();
  const RepetitionSummary s =
      repeat_identification(ex.truth, plant(), study.sensors, study.options, study.repetition);
  ASSERT_EQ(s.failures, 0);
  Dataset measured = measure(ex.truth, study.sensors, repetition_seed(kSeed, kReplayed));
  measured.dq = ex.truth.dq;
  measured.ddq = ex.truth.ddq;
  const IdentificationResult r = identify(measured, study.options);
  ASSERT_TRUE(r.ok) << r.message;
  EXPECT_EQ(parameter_values(r.nls.parameters, study.options.unknowns), s.estimates[kReplayed]);
  EXPECT_NE(repetition_seed(kSeed, 0), repetition_seed(kSeed + 1, 0));
  EXPECT_NE(repetition_seed(kSeed, 1), repetition_seed(kSeed + 1, 0));
}

TEST(IdentRepetition, FailedFitsAreCountedWithTheirReasonNotThrown) {
  constexpr int kCount = 6;
  TorqueNoiseStudy study;
  study.repetition.repetitions = kCount;
  study.repetition.threads = 2;
  study.options.start_from_linear = false;  // start 4-20 % off ...
  study.options.nls.max_iterations = 1;     // ... and allow one step: cannot converge
  const RepetitionSummary s =
      repeat_identification(experiment().truth, plant(), study.sensors, study.options, study.repetition);
  EXPECT_EQ(s.failures, kCount);
  ASSERT_EQ(s.failure_reasons.size(), 1u);
  EXPECT_EQ(s.failure_reasons.begin()->first, "no_convergence");
  EXPECT_EQ(s.failure_reasons.begin()->second, kCount);
  EXPECT_EQ(s.first_failure, 0);
  EXPECT_TRUE(s.estimates.empty());
  ASSERT_EQ(s.parameters.size(), 4u);
  EXPECT_TRUE(std::isnan(s.parameters[0].mean));
  EXPECT_GT(s.parameters[0].crb_std, 0.0);  // the bound needs no fit
}

/// The mean estimate that errors-in-variables theory predicts when the regressor's ddq carries
/// zero-mean noise of std sigma_ddq per joint (the filtered angle noise): E|tau - Y^ pi|^2 =
/// (pi* - pi)^T A (pi* - pi) + pi^T S pi + const, with A = sum_k Y_k^T W^2 Y_k on the true samples
/// and S = sigma_ddq^2 sum_k sum_j w_j^2 (u_kj u_kj^T + v_kj v_kj^T), where u_kj, v_kj are row j of
/// dY/dddq1 and dY/dddq2 (Y is linear in ddq). The estimate minimizes it over theta; solved here
/// by Gauss-Newton from the truth. The noise on q and dq is neglected (its gains are ~1e3 and ~1e5
/// times smaller than ddq's, and its effect enters at second order).
Eigen::VectorXd errors_in_variables_mean(const FitData& exact, const model::Parameters& truth,
                                         const Unknowns& u, const NoiseModel& noise,
                                         double sigma_ddq) {
  using Mat9 = Eigen::Matrix<double, model::kNumLumped, model::kNumLumped>;
  Mat9 A = Mat9::Zero(), S = Mat9::Zero();
  const Vec2 w2 = noise.tau_std.cwiseAbs2().cwiseInverse();
  for (std::size_t k = 0; k < exact.size(); ++k) {
    const auto Y = [&](const Vec2& ddq) {
      return model::regressor(truth.g, truth.coulomb_velocity, exact.q[k], exact.dq[k], ddq);
    };
    const model::RegressorMatrix Y0 = Y(Vec2::Zero());
    const model::RegressorMatrix U = Y(Vec2(1, 0)) - Y0, V = Y(Vec2(0, 1)) - Y0;
    A += Y(exact.ddq[k]).transpose() * w2.asDiagonal() * Y(exact.ddq[k]);
    S += sigma_ddq * sigma_ddq *
         (U.transpose() * w2.asDiagonal() * U + V.transpose() * w2.asDiagonal() * V);
  }
  const model::LumpedVector pi_true = model::lumped_parameters(truth);
  model::Parameters p = truth;
  for (int it = 0; it < 20; ++it) {
    const model::LumpedVector pi = model::lumped_parameters(p);
    const Eigen::MatrixXd D = lumped_jacobian(p, u);
    const Eigen::VectorXd gradient = D.transpose() * (S * pi - A * (pi_true - pi));
    const Eigen::VectorXd step = -(D.transpose() * (A + S) * D).lu().solve(gradient);
    const Eigen::VectorXd theta = parameter_values(p, u) + step;
    p.m1 = theta[0];
    p.l1 = theta[1];
    p.m2 = theta[2];
    p.l2 = theta[3];
  }
  return parameter_values(p, u);
}

// Angle noise with Savitzky-Golay derivatives, on top of the torque noise above. The filter turns
// white angle noise sigma_q into ddq noise of std gain_ddq sigma_q (gain_ddq = 3.05e4 / s^2 for the
// default window at 1 kHz: a 16-bit encoder's quantization noise, 2.8e-5 rad, becomes 0.85 rad/s^2
// against reference accelerations of ~4 rad/s^2). Noise in a regressor is the errors-in-variables
// problem: least squares attenuates the inertial lumped parameters p1..p3 towards zero while the
// gravity ones p4, p5 (from q, nearly noise-free) stay put, so l1 = p3/p5 and l2 = 1.5 p2/p5 come
// out short and m2 = 2 p5/l2 heavy. The bias grows as sigma_q^2 and does not average out.
// Measured (R = 100 per level, seed kSeed; emp = empirical std, rep = RMS reported std):
//   sigma_q = 1e-5 rad: bias m1 +0.84 %, l1 -1.42 %, m2 +2.03 %, l2 -1.97 % (predicted +0.84,
//                       -1.40, +1.98, -1.93 %), 7-33 std/sqrt(R); emp/CRB 0.89-1.09,
//                       emp/rep 0.80-1.02; coverage 10-95 %;
//   sigma_q = 2e-5 rad: bias +3.3, -5.4, +8.1, -7.5 % (predicted +3.4, -5.4, +7.9, -7.3 %),
//                       20-100 std/sqrt(R); emp/CRB 1.08-1.36; emp/rep 0.81-1.10; coverage 0-66 %.
// So the CRB (torque noise only) is no longer the yardstick (nor a bound: the estimator is biased,
// and shrinkage can even lower its scatter), and the intervals, which assume an unbiased
// estimator, do not cover once the bias exceeds a std. What is defensible, and asserted: the bias
// is the one errors-in-variables theory predicts from the filter's noise gain
// (errors_in_variables_mean, within 10 % here), and the reported std, fitted to the inflated
// residuals, is within a factor 1.5 of the empirical scatter, as is the CRB.
TEST(IdentRepetition, AngleNoiseBiasesTheEstimateAsErrorsInVariablesPredicts) {
  constexpr int kFullAngleRepetitions = 100;
  const int kAngleRepetitions = test::full_or_smoke("repetitions per noise level", kFullAngleRepetitions, 30);
  constexpr double kPredictionTolerance = 0.10;  // relative, plus 3 std / sqrt(R)
  constexpr double kBiasSigmas = 3.0;
  // 1/1.5 <= emp/reported, emp/CRB <= 1.5 at R = 100; a log-tolerance growing as 1 / sqrt(R).
  const double kFactor = std::pow(1.5, std::sqrt(static_cast<double>(kFullAngleRepetitions) / kAngleRepetitions));
  const Experiment& ex = experiment();
  TorqueNoiseStudy study;
  study.repetition.repetitions = kAngleRepetitions;
  study.repetition.true_derivatives = false;
  study.repetition.threads = 2;
  const Unknowns& u = study.options.unknowns;
  const Eigen::VectorXd theta = parameter_values(plant(), u);
  const std::size_t m = static_cast<std::size_t>(study.options.filter.half_window);
  const auto interior = [&](const std::vector<Vec2>& v) {
    return std::vector<Vec2>(v.begin() + m, v.end() - m);
  };
  const FitData exact{interior(ex.truth.q), interior(ex.truth.dq), interior(ex.truth.ddq),
                      interior(ex.truth.tau)};
  const double gain_ddq = savitzky_golay_noise_gain(study.options.filter, 1e-3)[2];
  for (const double sigma_q : {1e-5, 2e-5}) {
    SCOPED_TRACE("sigma_q = " + std::to_string(sigma_q));
    study.sensors.q_noise_std = Vec2::Constant(sigma_q);
    const RepetitionSummary s =
        repeat_identification(ex.truth, plant(), study.sensors, study.options, study.repetition);
    print_statistics(sigma_q < 1.5e-5 ? "angle 1e-5" : "angle 2e-5", s);
    ASSERT_EQ(s.failures, 0);
    const Eigen::VectorXd predicted =
        errors_in_variables_mean(exact, plant(), u, study.options.noise, gain_ddq * sigma_q) - theta;
    for (int i = 0; i < u.count(); ++i) {
      const ParameterStatistics& p = s.parameters[static_cast<std::size_t>(i)];
      SCOPED_TRACE(p.name);
      std::printf("[ eiv ] sigma_q %.0e  %-2s bias %+.3e  predicted %+.3e (relative)\n", sigma_q,
                  p.name.c_str(), p.relative_bias, predicted[i] / theta[i]);
      EXPECT_NEAR(p.bias, predicted[i],
                  kPredictionTolerance * std::abs(predicted[i]) +
                      kBiasSigmas * p.empirical_std / std::sqrt(kAngleRepetitions));
      EXPECT_LE(p.empirical_std / p.mean_reported_std, kFactor);
      EXPECT_GE(p.empirical_std / p.mean_reported_std, 1.0 / kFactor);
      EXPECT_LE(p.empirical_std / p.crb_std, kFactor);
      EXPECT_GE(p.empirical_std / p.crb_std, 1.0 / kFactor);
    }
  }
  std::printf("[ eiv ] ddq noise gain %.3g rad/s^2 per rad\n", gain_ddq);
}

// ---- validation ------------------------------------------------------------------------------

TEST(IdentPipeline, EveryValidationRuleNamesTheField) {
  const IdentificationOptions good;
  EXPECT_NO_THROW(good.validate("identify"));
  IdentificationOptions o = good;
  o.noise.tau_std[1] = 0.0;
  test::expect_input_error([&] { o.validate("study"); }, "noise.tau_std[1]", "study");
  o = good;
  o.filter.order = 1;
  test::expect_input_error([&] { o.validate("study"); }, "order", "study: filter");
  o = good;
  o.filter.half_window = 1;
  test::expect_input_error([&] { o.validate("study"); }, "half_window", "study: filter");
  o = good;
  o.nls.max_iterations = 0;
  test::expect_input_error([&] { o.validate("study"); }, "max_iterations", "study: nls");
  o = good;
  o.known.coulomb_velocity = 0.0;
  test::expect_input_error([&] { o.validate("study"); }, "coulomb_velocity", "study: known");

  RepetitionOptions r;
  EXPECT_NO_THROW(r.validate("mc"));
  r.repetitions = 1;
  test::expect_input_error([&] { r.validate("mc"); }, "repetitions", "mc");
  r = {};
  r.threads = -1;
  test::expect_input_error([&] { r.validate("mc"); }, "threads", "mc");

  // Data rules of identify() and repeat_identification().
  Dataset d = experiment().measured;
  d.tau.pop_back();
  test::expect_input_error([&] { identify(d, good); }, "data.tau.size()", "identify");
  d = experiment().measured;
  d.dq.resize(3);
  test::expect_input_error([&] { identify(d, good); }, "data.dq.size()", "identify");
  test::expect_input_error(
      [&] { repeat_identification(experiment().measured, plant(), {}, good, {}); },
      "truth.dq.size()", "repeat_identification");
  model::Parameters bad = plant();
  bad.m2 = -1.0;
  test::expect_input_error(
      [&] { repeat_identification(experiment().truth, bad, {}, good, {}); }, "m2",
      "repeat_identification: true parameters");
  ExperimentOptions sensors;
  sensors.sample_rate = 0.0;
  test::expect_input_error(
      [&] { repeat_identification(experiment().truth, plant(), sensors, good, {}); },
      "sample_rate", "repeat_identification: sensors");
}


// The checks of an identification (ident/findings.hpp), on hand-made results: each threshold
// flags a value above it and not one below.
IdentificationResult fitted(double condition_number, double relative_std) {
  IdentificationResult r;
  r.ok = true;
  r.status = IdentificationStatus::ok;
  r.nls.estimates = {{"m1", 0.1, 0.1 * relative_std, 0.0, 0.0}, {"m2", 0.2, 0.2 * relative_std * 0.5, 0.0, 0.0}};
  r.nls.rank = 2;
  r.nls.condition_number = condition_number;
  return r;
}

TEST(IdentFindings, ConditionNumberAboveItsThresholdIsPoorlyIdentifiedBelowIsNot) {
  const IdentificationResult good = fitted(0.5 * kPoorCondition, 0.5 * kPoorRelativeStd);
  EXPECT_FALSE(poorly_identifiable(good.nls));
  EXPECT_TRUE(identification_findings(good, nullptr, nullptr).empty());
  const IdentificationResult poor = fitted(2.0 * kPoorCondition, 0.5 * kPoorRelativeStd);
  EXPECT_TRUE(poorly_identifiable(poor.nls));
  const Findings f = identification_findings(poor, nullptr, nullptr);
  ASSERT_EQ(test::checks(f), std::vector<std::string>{"poorly_identifiable"});
  EXPECT_NE(f[0].message.find("condition number 2e+06 (flagged above 1e+06)"), std::string::npos) << f[0].message;
  EXPECT_TRUE(estimate_usable(poor));  // poorly identified, yet usable: its finding travels with it
}

TEST(IdentFindings, RelativeStdAboveItsThresholdIsPoorlyIdentifiedAndNamesTheParameter) {
  const IdentificationResult poor = fitted(10.0, 2.0 * kPoorRelativeStd);  // m1 10 %, m2 5 %
  const Findings f = identification_findings(poor, nullptr, nullptr);
  ASSERT_EQ(test::checks(f), std::vector<std::string>{"poorly_identifiable"});
  EXPECT_NE(f[0].message.find("m1 has 10 % relative std (flagged above 5 %)"), std::string::npos) << f[0].message;
  EXPECT_EQ(f[0].message.find("condition number"), std::string::npos) << f[0].message;
  EXPECT_DOUBLE_EQ(worst_relative_std(poor.nls).first, 2.0 * kPoorRelativeStd);
  EXPECT_EQ(worst_relative_std(poor.nls).second, "m1");
  IdentificationResult infinite = fitted(10.0, 0.01);
  infinite.nls.estimates[1].std = kInf;  // an infinite std counts as the worst
  EXPECT_TRUE(poorly_identifiable(infinite.nls));
  EXPECT_EQ(worst_relative_std(infinite.nls).second, "m2");
}

TEST(IdentFindings, RankDeficiencyIsNotIdentifiableAndUnusableAndFailureIsFlagged) {
  IdentificationResult r = fitted(kInf, 0.01);
  r.nls.rank = 1;
  r.nls.unidentifiable = {"m1 and m2 move together"};
  EXPECT_FALSE(identifiable(r.nls));
  EXPECT_FALSE(estimate_usable(r));
  EXPECT_EQ(why_not_identifiable(r.nls), "rank 1 of 2 (condition number n/a); m1 and m2 move together");
  EXPECT_EQ(test::checks(identification_findings(r, nullptr, nullptr)), std::vector<std::string>{"not_identifiable"});
  EXPECT_FALSE(identifiable(NlsResult{}));  // no estimate at all
  r = fitted(10.0, 0.01);
  r.ok = false;
  r.status = IdentificationStatus::no_convergence;
  EXPECT_FALSE(estimate_usable(r));
  EXPECT_EQ(test::checks(identification_findings(r, nullptr, nullptr)), std::vector<std::string>{"identification_failed"});
}

TEST(IdentFindings, InfeasibleDesignAndFailedValidationAreFlagged) {
  const IdentificationResult r = fitted(10.0, 0.01);
  ExcitationDesign design;
  design.feasible = true;
  EXPECT_TRUE(identification_findings(r, &design, nullptr).empty());
  design.feasible = false;
  design.max_violation = 0.25;
  const Findings f = identification_findings(r, &design, nullptr);
  ASSERT_EQ(test::checks(f), std::vector<std::string>{"excitation_infeasible"});
  EXPECT_NE(f[0].message.find("by up to 25 %"), std::string::npos) << f[0].message;

  RepetitionSummary rep;
  rep.repetitions = 50;
  rep.parameters.resize(1);
  rep.parameters[0].name = "m1";
  rep.parameters[0].coverage95 = 0.94;
  rep.parameters[0].coverage_high = 0.99;  // not demonstrably below 95 %
  EXPECT_TRUE(identification_findings(r, nullptr, &rep).empty());
  rep.parameters[0].coverage_high = 0.5 * (kValidationCoverage + 0.94);  // demonstrably below
  EXPECT_EQ(test::checks(identification_findings(r, nullptr, &rep)), std::vector<std::string>{"validation_failed"});
  rep.parameters[0].coverage_high = 0.99;
  rep.failures = 1;
  rep.first_failure = 7;
  const Findings g = identification_findings(r, nullptr, &rep);
  ASSERT_EQ(test::checks(g), std::vector<std::string>{"validation_failed"});
  EXPECT_NE(g[0].message.find("1 of 50 repetitions failed (first: 7)"), std::string::npos) << g[0].message;
}

TEST(IdentFindings, AnExperimentThatStoppedEarlyIsFlaggedACompleteOneIsNot) {
  sim::SimSummary experiment;
  EXPECT_TRUE(experiment_findings(experiment).empty());
  experiment.status = sim::Status::diverged;
  experiment.message = "error above 10 rad";
  const Findings f = experiment_findings(experiment);
  ASSERT_EQ(test::checks(f), std::vector<std::string>{"experiment_failed"});
  EXPECT_EQ(f[0].message.rfind("The simulated experiment failed (diverged: error above 10 rad), so nothing was identified.", 0), 0U)
      << f[0].message;
}

}  // namespace
}  // namespace flgrip::ident
