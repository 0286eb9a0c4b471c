// Estimators of src/ident: linear least squares on the lumped parameters, Ceres nonlinear least
// squares on the physical ones, their covariances and the Cramer-Rao bound. Synthetic data only:
// q(t) is a sum of sinusoids per joint with analytic dq, ddq, tau = Model(truth).inverse_dynamics,
// plus seeded Gaussian torque noise (CounterRng). Oracles: the known truth, the inverse map
// lumped_parameters, Monte-Carlo statistics against the reported covariance and the CRB, and the
// known null direction l -> a l, m -> m / a^2 without gravity.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <vector>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>

#include "flgrip/core/error.hpp"
#include "flgrip/core/random.hpp"
#include "flgrip/ident/linear_ls.hpp"
#include "flgrip/ident/nonlinear_ls.hpp"
#include "flgrip/model/dynamics.hpp"
#include "smoke.hpp"
#include "test_support.hpp"

namespace flgrip::ident {
namespace {

/// One joint's motion: offset + sum_k A_k sin(2 pi f_k t + phase_k).
struct JointMotion {
  double offset;
  std::vector<double> amplitude, frequency_hz, phase;
};
struct Excitation {
  JointMotion joint[2];
};

/// Rich excitation: accelerations up to ~30 rad/s^2, so inertial torques (~1e-3 N m) and gravity
/// torques (~5e-3 N m) are both well above the noise.
Excitation rich_excitation() {
  return {{{0.8, {0.6, 0.3, 0.15}, {0.4, 1.1, 2.3}, {0.0, 1.0, 2.0}},
           {-0.5, {0.7, 0.35, 0.2}, {0.55, 1.3, 2.9}, {0.5, 2.5, 1.5}}}};
}

/// Weak excitation: slow, tiny swings around a pose; the torques are almost pure gravity.
Excitation weak_excitation() {
  return {{{0.8, {0.02, 0.01}, {0.05, 0.08}, {0.0, 1.0}},
           {-0.5, {0.02, 0.01}, {0.06, 0.09}, {0.5, 2.0}}}};
}

/// Noise-free samples at t = k dt, k = 0..n-1.
FitData make_data(const model::Parameters& truth, const Excitation& e, int n, double dt) {
  const model::Model model(truth);
  FitData d;
  for (int k = 0; k < n; ++k) {
    const double t = k * dt;
    Vec2 q, dq, ddq;
    for (int j = 0; j < 2; ++j) {
      const JointMotion& m = e.joint[j];
      q[j] = m.offset;
      dq[j] = 0.0;
      ddq[j] = 0.0;
      for (std::size_t i = 0; i < m.amplitude.size(); ++i) {
        const double w = 2.0 * kPi * m.frequency_hz[i];
        const double arg = w * t + m.phase[i];
        q[j] += m.amplitude[i] * std::sin(arg);
        dq[j] += m.amplitude[i] * w * std::cos(arg);
        ddq[j] -= m.amplitude[i] * w * w * std::sin(arg);
      }
    }
    d.q.push_back(q);
    d.dq.push_back(dq);
    d.ddq.push_back(ddq);
    d.tau.push_back(model.inverse_dynamics(q, dq, ddq));
  }
  return d;
}

/// Adds independent N(0, tau_std^2) noise, draw index 2 k + j of stream `stream`.
FitData with_noise(FitData d, const NoiseModel& noise, std::uint64_t seed, std::uint64_t stream) {
  const CounterRng rng(seed, stream);
  for (std::size_t k = 0; k < d.size(); ++k) {
    for (int j = 0; j < 2; ++j) d.tau[k][j] += noise.tau_std[j] * rng.normal(2 * k + j);
  }
  return d;
}

model::Parameters paper_truth() { return model::Parameters{}; }

/// A start 15-25 % away from the truth in every estimated parameter (friction and payload: 0.5x).
model::Parameters perturbed_start(const model::Parameters& truth, const Unknowns& u) {
  model::Parameters s = truth;
  s.m1 *= 1.2;
  s.l1 *= 0.85;
  s.m2 *= 0.8;
  s.l2 *= 1.25;
  if (u.payload) s.payload_mass *= 0.5;
  if (u.friction) {
    s.viscous *= 0.5;
    s.coulomb *= 0.5;
  }
  return s;
}

double max_relative_error(const Eigen::VectorXd& estimate, const Eigen::VectorXd& truth) {
  return ((estimate - truth).array() / truth.array().abs()).abs().maxCoeff();
}

constexpr int kSamples = 6000;
constexpr double kDt = 1e-3;
constexpr double kNoiseFreeTolerance = 1e-8;  // relative, both estimators

struct Case {
  const char* name;
  model::Parameters truth;
  Unknowns unknowns;
};
std::vector<Case> noise_free_cases() {
  model::Parameters with_payload = paper_truth();
  with_payload.payload_mass = 0.003;
  return {{"basic", paper_truth(), {}},
          {"payload", with_payload, {true, false}},
          {"friction", test::loaded_parameters(), {false, true}},
          {"payload+friction", test::loaded_parameters(), {true, true}}};
}

// ---------------------------------------------------------------------------------------------

TEST(IdentLinearLs, ClosedFormMapInvertsLumpedParametersExactly) {
  constexpr int kCases = 200;
  constexpr double kTolerance = 1e-12;
  test::Draws draws(101);
  for (int c = 0; c < kCases; ++c) {
    model::Parameters p;
    p.m1 = draws.uniform(1e-3, 5e-2);
    p.l1 = draws.uniform(0.02, 0.2);
    p.m2 = draws.uniform(1e-3, 5e-2);
    p.l2 = draws.uniform(0.02, 0.2);
    p.payload_mass = c % 3 == 0 ? 0.0 : draws.uniform(0.0, 2e-2);
    p.viscous = draws.uniform2(0.0, 1e-4);
    p.coulomb = draws.uniform2(0.0, 1e-4);
    const model::LumpedVector pi = model::lumped_parameters(p);
    for (const bool payload_unknown : {false, true}) {
      if (payload_unknown && p.payload_mass == 0.0) continue;  // mp = 0 is on the boundary
      model::Parameters known = paper_truth();
      known.payload_mass = payload_unknown ? 0.0 : p.payload_mass;
      const LumpedInversion inv = physical_from_lumped(pi, {payload_unknown, true}, known);
      ASSERT_EQ(inv.status, LinearStatus::ok) << "case " << c << ": " << inv.message;
      const Unknowns all{true, true};
      EXPECT_LT(max_relative_error(parameter_values(inv.parameters, all).head(4),
                                   parameter_values(p, all).head(4)),
                kTolerance)
          << "case " << c;
      EXPECT_NEAR(inv.parameters.payload_mass, p.payload_mass, kTolerance * 1e-2) << "case " << c;
      EXPECT_EQ(inv.parameters.viscous, p.viscous);
      EXPECT_EQ(inv.parameters.coulomb, p.coulomb);
      if (!payload_unknown) {
        EXPECT_LT(std::abs(inv.consistency_residual), kTolerance);
      } else {
        EXPECT_TRUE(std::isnan(inv.consistency_residual));
      }
    }
  }
}

TEST(IdentLinearLs, ClosedFormMapReportsNonPhysicalLumpedParameters) {
  model::LumpedVector pi = model::lumped_parameters(paper_truth());
  pi[4] = -pi[4];
  const LumpedInversion inv = physical_from_lumped(pi, {}, paper_truth());
  EXPECT_EQ(inv.status, LinearStatus::non_physical);
  EXPECT_NE(inv.message.find("p5"), std::string::npos) << inv.message;
}

TEST(IdentLinearLs, RecoversTruthFromNoiseFreeData) {
  for (const Case& c : noise_free_cases()) {
    SCOPED_TRACE(c.name);
    const FitData data = make_data(c.truth, rich_excitation(), kSamples, kDt);
    model::Parameters known = c.truth;  // only the non-estimated fields are used
    const LinearLsResult r = linear_least_squares(data, known, c.unknowns, NoiseModel{});
    ASSERT_EQ(r.status, LinearStatus::ok) << r.message;
    EXPECT_EQ(r.rank, static_cast<int>(r.fitted_columns.size()));
    EXPECT_LT(max_relative_error(parameter_values(r.parameters, c.unknowns),
                                 parameter_values(c.truth, c.unknowns)),
              kNoiseFreeTolerance);
    const model::LumpedVector pi_true = model::lumped_parameters(c.truth);
    EXPECT_LT(((r.pi - pi_true).array() / pi_true.array().abs().max(1e-300)).abs().maxCoeff(),
              kNoiseFreeTolerance);
    EXPECT_LT(r.residual_rms, 1e-6);  // in noise std units: numerically zero
    if (!c.unknowns.payload) {
      EXPECT_LT(std::abs(r.consistency_residual), kNoiseFreeTolerance);
    }
  }
}

TEST(IdentLinearLs, ConvenienceOverloadAssumesNoPayloadNoFriction) {
  const FitData data = make_data(paper_truth(), rich_excitation(), 2000, kDt);
  const LinearLsResult r = linear_least_squares(data, 9.81, 1e-3, {}, NoiseModel{});
  ASSERT_EQ(r.status, LinearStatus::ok) << r.message;
  EXPECT_LT(max_relative_error(parameter_values(r.parameters, {}), parameter_values(paper_truth(), {})),
            kNoiseFreeTolerance);
}

TEST(IdentLinearLs, ZeroGravityIsRankDeficient) {
  model::Parameters truth = paper_truth();
  truth.g = 0.0;
  const FitData data = make_data(truth, rich_excitation(), 2000, kDt);
  const LinearLsResult r = linear_least_squares(data, truth, {}, NoiseModel{});
  EXPECT_EQ(r.status, LinearStatus::rank_deficient);
  EXPECT_EQ(r.rank, 3);  // the gravity columns p4, p5 vanish
  EXPECT_EQ(r.condition_number, kInf);
  EXPECT_NE(r.message.find("rank 3"), std::string::npos) << r.message;
}

// ---------------------------------------------------------------------------------------------

TEST(IdentNls, RecoversTruthFromNoiseFreeDataFromAPerturbedStart) {
  for (const Case& c : noise_free_cases()) {
    SCOPED_TRACE(c.name);
    const FitData data = make_data(c.truth, rich_excitation(), kSamples, kDt);
    const NlsResult r =
        nonlinear_least_squares(data, perturbed_start(c.truth, c.unknowns), c.unknowns, NoiseModel{});
    EXPECT_TRUE(r.converged) << r.termination;
    EXPECT_EQ(r.rank, c.unknowns.count());
    EXPECT_LT(max_relative_error(parameter_values(r.parameters, c.unknowns),
                                 parameter_values(c.truth, c.unknowns)),
              kNoiseFreeTolerance)
        << r.termination;
    ASSERT_EQ(r.estimates.size(), static_cast<std::size_t>(c.unknowns.count()));
    EXPECT_EQ(r.estimates[0].name, "m1");
    EXPECT_LT(r.final_cost, 1e-12);
  }
}

TEST(IdentNls, FrictionStartingAtZeroIsFound) {
  const model::Parameters truth = test::loaded_parameters();
  const Unknowns unknowns{true, true};
  model::Parameters start = perturbed_start(truth, unknowns);
  start.viscous = Vec2::Zero();
  start.coulomb = Vec2::Zero();
  const FitData data = make_data(truth, rich_excitation(), kSamples, kDt);
  const NlsResult r = nonlinear_least_squares(data, start, unknowns, NoiseModel{});
  EXPECT_TRUE(r.converged) << r.termination;
  EXPECT_LT(max_relative_error(parameter_values(r.parameters, unknowns),
                               parameter_values(truth, unknowns)),
            kNoiseFreeTolerance);
}

// Monte Carlo: R noisy repetitions of the same trajectory, 4 unknowns.
TEST(IdentNls, MonteCarloEstimateIsUnbiasedEfficientAndHonest) {
  // Heavy (tests/CMakeLists.txt): at smoke size 40 repetitions, tolerances grown as 1 / sqrt(R).
  constexpr int kFullRepetitions = 200;
  const int kRepetitions = test::full_or_smoke("repetitions", kFullRepetitions, 40);
  const double scale = std::sqrt(static_cast<double>(kFullRepetitions) / kRepetitions);  // 1 at full size
  constexpr int kMcSamples = 2000;
  constexpr double kMcDt = 3e-3;
  constexpr double kBiasSigmas = 3.0;              // |mean - truth| < 3 std / sqrt(R)
  const double kStdTolerance = 0.15 * scale;       // empirical vs reported and vs CRB
  const double kCoverageTolerance = 0.04 * scale;  // 95 +- 4 %
  const model::Parameters truth = paper_truth();
  const Unknowns unknowns{};
  NoiseModel noise;
  noise.tau_std = Vec2(5e-5, 3e-5);
  const FitData clean = make_data(truth, rich_excitation(), kMcSamples, kMcDt);
  const Eigen::VectorXd theta = parameter_values(truth, unknowns);
  const int p = unknowns.count();
  const Eigen::MatrixXd crb = cramer_rao_bound(clean, truth, unknowns, noise);

  Eigen::MatrixXd estimates(kRepetitions, p);
  Eigen::VectorXd mean_reported_var = Eigen::VectorXd::Zero(p);
  Eigen::VectorXi covered = Eigen::VectorXi::Zero(p);
  double mean_residual_std = 0.0;
  for (int rep = 0; rep < kRepetitions; ++rep) {
    const FitData data = with_noise(clean, noise, 2024, rep);
    const NlsResult r = nonlinear_least_squares(data, perturbed_start(truth, unknowns), unknowns, noise);
    ASSERT_TRUE(r.converged) << "repetition " << rep << ": " << r.termination;
    for (int i = 0; i < p; ++i) {
      const ParameterEstimate& e = r.estimates[i];
      estimates(rep, i) = e.value;
      mean_reported_var[i] += e.std * e.std / kRepetitions;
      covered[i] += (e.lower95 <= theta[i] && theta[i] <= e.upper95) ? 1 : 0;
    }
    mean_residual_std += r.residual_std / kRepetitions;
  }
  const Eigen::VectorXd mean = estimates.colwise().mean();
  const Eigen::MatrixXd centred = estimates.rowwise() - mean.transpose();
  const Eigen::VectorXd empirical_std =
      (centred.colwise().squaredNorm() / (kRepetitions - 1)).cwiseSqrt().transpose();
  const std::vector<std::string> names = parameter_names(unknowns);
  for (int i = 0; i < p; ++i) {
    SCOPED_TRACE(names[i]);
    const double crb_std = std::sqrt(crb(i, i));
    EXPECT_LT(std::abs(mean[i] - theta[i]), kBiasSigmas * empirical_std[i] / std::sqrt(kRepetitions));
    EXPECT_NEAR(empirical_std[i] / std::sqrt(mean_reported_var[i]), 1.0, kStdTolerance);
    EXPECT_NEAR(empirical_std[i] / crb_std, 1.0, kStdTolerance);
    EXPECT_NEAR(static_cast<double>(covered[i]) / kRepetitions, 0.95, kCoverageTolerance);
    std::printf("[ mc ] %-3s rel.std %.3g  emp/reported %.3f  emp/CRB %.3f  coverage %.3f  "
                "bias/(std/sqrt R) %.2f\n",
                names[i].c_str(), empirical_std[i] / theta[i],
                empirical_std[i] / std::sqrt(mean_reported_var[i]), empirical_std[i] / crb_std,
                static_cast<double>(covered[i]) / kRepetitions,
                (mean[i] - theta[i]) / (empirical_std[i] / std::sqrt(kRepetitions)));
  }
  EXPECT_NEAR(mean_residual_std, 1.0, 0.02);  // the noise model is right
}

TEST(IdentNls, HuberLossResistsOnePercentOutliers) {
  constexpr double kOutlierSigmas = 20.0;
  constexpr double kOutlierFraction = 0.01;
  const model::Parameters truth = paper_truth();
  const Unknowns unknowns{};
  const NoiseModel noise;  // 1e-5 N m
  const FitData clean = with_noise(make_data(truth, rich_excitation(), kSamples, kDt), noise, 7, 0);
  FitData dirty = clean;
  const CounterRng pick(7, 1);
  int outliers = 0;
  for (std::size_t k = 0; k < dirty.size(); ++k) {
    for (int j = 0; j < 2; ++j) {
      const std::uint64_t draw = 2 * k + j;
      if (pick.uniform(2 * draw) < kOutlierFraction) {
        const double sign = pick.uniform(2 * draw + 1) < 0.5 ? -1.0 : 1.0;
        dirty.tau[k][j] += sign * kOutlierSigmas * noise.tau_std[j];
        ++outliers;
      }
    }
  }
  ASSERT_GT(outliers, 0);
  const model::Parameters start = perturbed_start(truth, unknowns);
  const NlsResult reference = nonlinear_least_squares(clean, start, unknowns, noise);
  NlsOptions huber;
  huber.loss = NlsOptions::Loss::huber;
  const NlsResult robust = nonlinear_least_squares(dirty, start, unknowns, noise, huber);
  const NlsResult plain = nonlinear_least_squares(dirty, start, unknowns, noise);
  ASSERT_TRUE(reference.converged && robust.converged && plain.converged)
      << reference.termination << " | " << robust.termination << " | " << plain.termination;
  double robust_shift = 0.0, plain_shift = 0.0;  // max over parameters, in reference stds
  for (int i = 0; i < unknowns.count(); ++i) {
    const double std = reference.estimates[i].std;
    robust_shift = std::max(robust_shift, std::abs(robust.estimates[i].value - reference.estimates[i].value) / std);
    plain_shift = std::max(plain_shift, std::abs(plain.estimates[i].value - reference.estimates[i].value) / std);
  }
  std::printf("[ outliers ] %d outliers; shift from clean fit: huber %.3f std, plain %.3f std\n",
              outliers, robust_shift, plain_shift);
  EXPECT_LT(robust_shift, 1.0);
  EXPECT_GT(plain_shift, 1.0);
  // The redescending Cauchy loss ignores far outliers altogether.
  NlsOptions cauchy;
  cauchy.loss = NlsOptions::Loss::cauchy;
  const NlsResult redescending = nonlinear_least_squares(dirty, start, unknowns, noise, cauchy);
  ASSERT_TRUE(redescending.converged) << redescending.termination;
  for (int i = 0; i < unknowns.count(); ++i) {
    EXPECT_LT(std::abs(redescending.estimates[i].value - reference.estimates[i].value),
              reference.estimates[i].std);
  }
}

TEST(IdentNls, ZeroGravityLeavesTheLengthMassScalingUnidentifiable) {
  constexpr double kDirectionTolerance = 1e-6;
  model::Parameters truth = paper_truth();
  truth.g = 0.0;
  const Unknowns unknowns{};
  const FitData data = make_data(truth, rich_excitation(), kSamples, kDt);
  const NlsResult r = nonlinear_least_squares(data, perturbed_start(truth, unknowns), unknowns, NoiseModel{});
  EXPECT_TRUE(r.converged) << r.termination;  // the pseudo-inverse covariance still exists
  EXPECT_EQ(r.rank, 3);
  EXPECT_GT(r.condition_number, 1.0 / NlsOptions{}.rank_tolerance) << r.singular_values.transpose();
  ASSERT_EQ(r.unidentifiable.size(), 1u);
  ASSERT_EQ(r.null_directions.cols(), 1);
  Eigen::Vector4d expected(-2.0, 1.0, -2.0, 1.0);  // (log m1, log l1, log m2, log l2)
  expected.normalize();
  const Eigen::VectorXd v = r.null_directions.col(0);
  EXPECT_NEAR(std::abs(v.dot(expected)), 1.0, kDirectionTolerance) << v.transpose();
  const std::string& text = r.unidentifiable[0];
  for (const char* needle : {"m1", "l1", "m2", "l2", "log", "l1 -> l1 a", "m1 -> m1 a^-2",
                             "m2 -> m2 a^-2", "l2 -> l2 a"}) {
    EXPECT_NE(text.find(needle), std::string::npos) << "missing '" << needle << "' in: " << text;
  }
  // The data still fix the invariant combinations, e.g. p2 = m2 l2^2 / 3.
  const double p2 = model::lumped_parameters(r.parameters)[1];
  EXPECT_NEAR(p2 / model::lumped_parameters(truth)[1], 1.0, kNoiseFreeTolerance);
  std::printf("[ g = 0 ] %s\n", text.c_str());
}

TEST(IdentNls, WeakExcitationIsIllConditioned) {
  const model::Parameters truth = paper_truth();
  const Unknowns unknowns{};
  const NoiseModel noise;
  const model::Parameters start = perturbed_start(truth, unknowns);
  const NlsResult rich = nonlinear_least_squares(
      with_noise(make_data(truth, rich_excitation(), kSamples, kDt), noise, 3, 0), start, unknowns, noise);
  const NlsResult weak = nonlinear_least_squares(
      with_noise(make_data(truth, weak_excitation(), kSamples, kDt), noise, 3, 0), start, unknowns, noise);
  std::printf("[ excitation ] condition number rich %.3g, weak %.3g\n", rich.condition_number,
              weak.condition_number);
  EXPECT_LT(rich.condition_number, 1e3);
  EXPECT_GT(weak.condition_number, 1e2 * rich.condition_number);
  EXPECT_EQ(weak.rank, 4);  // ill-conditioned, not singular
  // Ill-conditioning shows up as large uncertainty: the worst relative std grows accordingly.
  double rich_rel = 0.0, weak_rel = 0.0;
  for (int i = 0; i < 4; ++i) {
    rich_rel = std::max(rich_rel, rich.estimates[i].std / rich.estimates[i].value);
    weak_rel = std::max(weak_rel, weak.estimates[i].std / std::abs(weak.estimates[i].value));
  }
  EXPECT_GT(weak_rel, 10.0 * rich_rel);
}

// ---------------------------------------------------------------------------------------------

TEST(IdentEstimators, LinearCovarianceEqualsDeltaMappedNlsCovariance) {
  // With payload and friction unknown, theta -> pi is a bijection (9 <-> 9), so both estimators
  // find the same pi and D C_theta D^T must reproduce the linear covariance of pi.
  constexpr double kTolerance = 1e-8;  // relative, elementwise on the scale of the diagonal
  constexpr double kEstimateTolerance = 1e-6;  // in stds: NLS stops at its own tolerances
  const model::Parameters truth = test::loaded_parameters();
  const Unknowns unknowns{true, true};
  const NoiseModel noise;
  const FitData data = with_noise(make_data(truth, rich_excitation(), kSamples, kDt), noise, 11, 0);
  const LinearLsResult lin = linear_least_squares(data, truth, unknowns, noise);
  ASSERT_EQ(lin.status, LinearStatus::ok) << lin.message;
  const NlsResult nls = nonlinear_least_squares(data, perturbed_start(truth, unknowns), unknowns, noise);
  ASSERT_TRUE(nls.converged) << nls.termination;
  const Eigen::MatrixXd D = lumped_jacobian(nls.parameters, unknowns);
  const Eigen::MatrixXd mapped = D * nls.covariance * D.transpose();
  const Eigen::VectorXd d = lin.covariance.diagonal().cwiseSqrt();
  const Eigen::MatrixXd diff =
      (d.cwiseInverse().asDiagonal() * (mapped - lin.covariance) * d.cwiseInverse().asDiagonal());
  EXPECT_LT(diff.cwiseAbs().maxCoeff(), kTolerance) << diff;
  // Same point estimate, too.
  const model::LumpedVector pi_nls = model::lumped_parameters(nls.parameters);
  EXPECT_LT(((pi_nls - lin.pi).array() / d.array()).abs().maxCoeff(), kEstimateTolerance);
  // And both residual measures agree (same fit, 2N vs 2N - p normalization).
  EXPECT_NEAR(lin.residual_rms, nls.residual_std, 1e-2);
}

TEST(IdentEstimators, ConstrainedNlsIsNoLessPreciseThanLinearOnTheLumpedParameters) {
  // With 4 unknowns, pi(theta) is a 4-dimensional surface in the 5 fitted pi: the delta-mapped NLS
  // covariance D C_theta D^T = D (D^T A D)^-1 D^T is below A^-1 = the linear covariance (their
  // difference is positive semidefinite of rank 1), up to the two residual-variance estimates.
  constexpr double kVarianceSlack = 1e-2;  // relative; the s^2 of the two fits differ by O(1/N)
  const model::Parameters truth = paper_truth();
  const Unknowns unknowns{};
  const NoiseModel noise;
  const FitData data = with_noise(make_data(truth, rich_excitation(), kSamples, kDt), noise, 12, 0);
  const LinearLsResult lin = linear_least_squares(data, truth, unknowns, noise);
  const NlsResult nls = nonlinear_least_squares(data, perturbed_start(truth, unknowns), unknowns, noise);
  ASSERT_EQ(lin.status, LinearStatus::ok) << lin.message;
  ASSERT_TRUE(nls.converged) << nls.termination;
  const Eigen::MatrixXd D = lumped_jacobian(nls.parameters, unknowns).topRows(5);
  const Eigen::MatrixXd mapped = D * nls.covariance * D.transpose();
  const Eigen::VectorXd d = lin.covariance.diagonal().cwiseSqrt();
  const Eigen::MatrixXd diff =
      d.cwiseInverse().asDiagonal() * (lin.covariance - mapped) * d.cwiseInverse().asDiagonal();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(diff);
  const Eigen::VectorXd ev = eig.eigenvalues();  // ascending
  EXPECT_GT(ev[0], -kVarianceSlack) << ev.transpose();
  EXPECT_LT(std::abs(ev[3]), kVarianceSlack) << ev.transpose();  // rank 1: four ~0, one > 0
  EXPECT_GT(ev[4], 10.0 * kVarianceSlack) << ev.transpose();
}

TEST(IdentEstimators, InvalidInputsAreInputErrors) {
  const model::Parameters truth = paper_truth();
  const FitData good = make_data(truth, rich_excitation(), 100, kDt);
  FitData short_tau = good;
  short_tau.tau.pop_back();
  FitData short_dq = good;
  short_dq.dq.pop_back();
  FitData one_sample = make_data(truth, rich_excitation(), 1, kDt);
  FitData nan_q = good;
  nan_q.q[5][1] = test::kNaN;
  NoiseModel bad_noise;
  bad_noise.tau_std[1] = 0.0;
  NlsOptions bad_options;
  bad_options.loss_scale = -1.0;

  test::expect_input_error([&] { linear_least_squares(short_tau, truth, {}, NoiseModel{}); },
                           "data.tau.size()", "linear_least_squares");
  test::expect_input_error([&] { nonlinear_least_squares(short_dq, truth, {}, NoiseModel{}); },
                           "data.dq.size()", "nonlinear_least_squares");
  test::expect_input_error([&] { nonlinear_least_squares(one_sample, truth, {}, NoiseModel{}); },
                           "data.size()");
  test::expect_input_error([&] { linear_least_squares(one_sample, truth, {}, NoiseModel{}); },
                           "data.size()");
  test::expect_input_error([&] { cramer_rao_bound(one_sample, truth, {}, NoiseModel{}); },
                           "data.size()", "cramer_rao_bound");
  test::expect_input_error([&] { linear_least_squares(nan_q, truth, {}, NoiseModel{}); },
                           "data.q[5]");
  test::expect_input_error([&] { nonlinear_least_squares(good, truth, {}, bad_noise); },
                           "noise.tau_std[1]");
  test::expect_input_error([&] { nonlinear_least_squares(good, truth, {}, NoiseModel{}, bad_options); },
                           "loss_scale");
  model::Parameters bad_start = truth;
  bad_start.l2 = 0.0;
  test::expect_input_error([&] { nonlinear_least_squares(good, bad_start, {}, NoiseModel{}); }, "l2",
                           "start");
  EXPECT_THROW(parse_loss("tukey", "study.ini"), InputError);
  EXPECT_EQ(parse_loss(to_string(NlsOptions::Loss::cauchy), "x"), NlsOptions::Loss::cauchy);
}

TEST(IdentEstimators, CramerRaoBoundMatchesTheLinearCovarianceMappedBack) {
  // Independent computation: with all 9 unknowns D is invertible, so the CRB of theta is
  // D^-1 (W^T W)^-1 D^-T, the (unscaled) linear covariance mapped back.
  constexpr double kTolerance = 1e-7;
  const model::Parameters truth = test::loaded_parameters();
  const Unknowns unknowns{true, true};
  const NoiseModel noise;
  const FitData data = make_data(truth, rich_excitation(), 2000, kDt);
  const Eigen::MatrixXd crb = cramer_rao_bound(data, truth, unknowns, noise);
  const LinearLsResult lin = linear_least_squares(with_noise(data, noise, 5, 0), truth, unknowns, noise);
  const double s2 = lin.residual_rms * lin.residual_rms * lin.num_residuals / (lin.num_residuals - 9);
  const Eigen::MatrixXd Dinv = lumped_jacobian(truth, unknowns).inverse();
  const Eigen::MatrixXd mapped = Dinv * (lin.covariance / s2) * Dinv.transpose();
  const Eigen::VectorXd d = crb.diagonal().cwiseSqrt();
  const Eigen::MatrixXd diff = d.cwiseInverse().asDiagonal() * (mapped - crb) * d.cwiseInverse().asDiagonal();
  EXPECT_LT(diff.cwiseAbs().maxCoeff(), kTolerance);
}

TEST(IdentNls, TimingOfOneFourParameterFitOnSixThousandSamples) {
  // Measured, not asserted (tests never assert on wall time); target <= 50 ms.
  constexpr int kRuns = 5;
  const model::Parameters truth = paper_truth();
  const NoiseModel noise;
  const FitData data = with_noise(make_data(truth, rich_excitation(), kSamples, kDt), noise, 1, 0);
  double best = kInf, total = 0.0;
  int iterations = 0;
  for (int run = 0; run < kRuns; ++run) {
    const NlsResult r = nonlinear_least_squares(data, perturbed_start(truth, {}), {}, noise);
    ASSERT_TRUE(r.converged) << r.termination;
    best = std::min(best, r.time_s);
    total += r.time_s;
    iterations = r.iterations;
  }
  NlsOptions huber;
  huber.loss = NlsOptions::Loss::huber;
  const NlsResult rh = nonlinear_least_squares(data, perturbed_start(truth, {}), {}, noise, huber);
  const auto t0 = std::chrono::steady_clock::now();
  const LinearLsResult lin = linear_least_squares(data, truth, {}, noise);
  const double linear_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("[ timing ] NLS 4 params, %d samples: best %.1f ms, mean %.1f ms, %d iterations; "
              "huber %.1f ms; linear %.2f ms\n",
              kSamples, 1e3 * best, 1e3 * total / kRuns, iterations, 1e3 * rh.time_s, 1e3 * linear_s);
  RecordProperty("nls_best_ms", std::to_string(1e3 * best));
  EXPECT_EQ(lin.status, LinearStatus::ok);
}

// The class of "stds of 1e-18 on data that identify nothing": along a rank-deficient Jacobian's
// null direction the pseudo-inverse claims zero variance; the honest variance there is infinite.
TEST(IdentNls, RankDeficientJacobianGivesInfiniteNotZeroVarianceAlongItsNullDirection) {
  model::Parameters truth = paper_truth();
  truth.g = 0.0;  // the length-mass scaling leaves the torques unchanged (test above)
  const Unknowns unknowns{};
  const FitData data = make_data(truth, rich_excitation(), kSamples, kDt);
  const NlsResult r = nonlinear_least_squares(data, perturbed_start(truth, unknowns), unknowns, NoiseModel{});
  ASSERT_EQ(r.rank, 3);
  for (int i = 0; i < unknowns.count(); ++i) {  // every parameter moves along (-2, 1, -2, 1)
    EXPECT_TRUE(std::isinf(r.estimates[i].std)) << r.estimates[i].name << " std " << r.estimates[i].std;
    EXPECT_TRUE(std::isinf(r.covariance(i, i)));
  }
}

}  // namespace
}  // namespace flgrip::ident
