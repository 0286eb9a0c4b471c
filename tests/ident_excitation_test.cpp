// Excitation design of src/flgrip/ident/excitation: the predicted (Cramer-Rao) accuracy of a reference
// and the NLopt design of Fourier coefficients under joint limits. Oracles: the independent
// cramer_rao_bound on FitData sampled from the same reference, the exact scaling laws of the
// Fisher information (samples, duration over whole periods, noise), the fine-grid limit check,
// repeatability, the start point's criterion, and Monte-Carlo fits (Ceres NLS) of noisy torques.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <vector>

#include "flgrip/core/error.hpp"
#include "flgrip/core/random.hpp"
#include "flgrip/ident/excitation.hpp"
#include "flgrip/ident/linear_ls.hpp"
#include "flgrip/ident/nonlinear_ls.hpp"
#include "flgrip/model/dynamics.hpp"
#include "flgrip/sim/scenario.hpp"
#include "test_support.hpp"

namespace flgrip::ident {
namespace {

constexpr double kPaperDuration = 8.0;  // [s], the default simulation of the paper's move
constexpr double kSampleRate = 200.0;   // [Hz], ExcitationDesignOptions' default

/// Noise-free FitData of `reference` tracked exactly: t_k = k / rate, k < round(duration rate).
FitData sample_reference(const trajectory::Trajectory& reference, const model::Parameters& p,
                         double rate, double duration) {
  const model::Model model(p);
  FitData d;
  const long long n = std::llround(duration * rate);
  for (long long k = 0; k < n; ++k) {
    const trajectory::Reference r = reference.at(static_cast<double>(k) / rate);
    d.q.push_back(r.q);
    d.dq.push_back(r.dq);
    d.ddq.push_back(r.ddq);
    d.tau.push_back(model.inverse_dynamics(r.q, r.dq, r.ddq));
  }
  return d;
}

trajectory::Trajectory paper_move() { return sim::Scenario{}.reference; }

/// One design with the default options, shared by several tests (it takes a few seconds).
const ExcitationDesign& default_design() {
  static const ExcitationDesign design =
      design_excitation(model::Parameters{}, Unknowns{}, NoiseModel{}, ExcitationLimits{},
                        ExcitationDesignOptions{});
  return design;
}

// ---------------------------------------------------------------------------------------------

TEST(IdentExcitation, PredictedStdEqualsCramerRaoBoundOfTheSampledReference) {
  // Same formula, different rounding (accumulation, eigen- vs singular-value inversion): the
  // relative difference is bounded by a few eps times the condition number of the information.
  constexpr double kRoundoffFactor = 1.0;
  constexpr double kEps = std::numeric_limits<double>::epsilon();
  struct Case {
    const char* name;
    model::Parameters p;
    Unknowns unknowns;
  };
  model::Parameters with_payload;
  with_payload.payload_mass = 0.003;
  const std::vector<Case> cases = {{"basic", model::Parameters{}, {}},
                                   {"payload", with_payload, {true, false}},
                                   {"payload+friction", test::loaded_parameters(), {true, true}}};
  const ExcitationLimits limits;
  const std::vector<std::pair<const char*, trajectory::Trajectory>> references = {
      {"paper", paper_move()}, {"hand-picked", hand_picked_excitation(limits, 0.1, 5)}};
  for (const Case& c : cases) {
    for (const auto& [ref_name, reference] : references) {
      const PredictedAccuracy a =
          predict_accuracy(reference, c.p, c.unknowns, NoiseModel{}, kSampleRate, kPaperDuration);
      const FitData data = sample_reference(reference, c.p, kSampleRate, kPaperDuration);
      const Eigen::MatrixXd crb = cramer_rao_bound(data, c.p, c.unknowns, NoiseModel{});
      const Eigen::VectorXd theta = parameter_values(c.p, c.unknowns);
      const double kTolerance = std::max(kRoundoffFactor * kEps * a.condition_number, 4 * kEps);
      double worst = 0.0;
      ASSERT_EQ(a.relative_std.size(), theta.size());
      EXPECT_EQ(a.names, parameter_names(c.unknowns));
      EXPECT_EQ(a.num_samples, static_cast<int>(data.size()));
      for (Eigen::Index i = 0; i < theta.size(); ++i) {
        const double expected = std::sqrt(crb(i, i)) / std::abs(theta[i]);
        EXPECT_NEAR(a.relative_std[i], expected, kTolerance * expected)
            << c.name << ", " << ref_name << ", " << a.names[i];
        EXPECT_NEAR(a.std[i], std::sqrt(crb(i, i)), kTolerance * std::sqrt(crb(i, i)));
        worst = std::max(worst, std::abs(a.relative_std[i] / expected - 1.0));
      }
      std::printf("[ crb ] %-16s %-11s condition %.2e, max rel. difference %.1e = %.3f eps cond\n",
                  c.name, ref_name, a.condition_number, worst, worst / (kEps * a.condition_number));
      EXPECT_DOUBLE_EQ(a.max_relative_std, a.relative_std.maxCoeff());
    }
  }
}

TEST(IdentExcitation, PredictedStdScalesAsOneOverRootSamplesAndLinearlyWithNoise) {
  const ExcitationLimits limits;
  const trajectory::FourierTrajectory f = hand_picked_excitation(limits, 0.1, 5);
  const model::Parameters p;
  const Unknowns u;
  const NoiseModel noise;
  const double T = f.period();
  const PredictedAccuracy base = predict_accuracy(f, p, u, noise, kSampleRate, T);

  // Two whole periods repeat the same samples: the information doubles exactly.
  constexpr double kExactTolerance = 1e-9;
  const PredictedAccuracy twice = predict_accuracy(f, p, u, noise, kSampleRate, 2.0 * T);
  const double p_count = static_cast<double>(u.count());
  for (Eigen::Index i = 0; i < base.relative_std.size(); ++i) {
    EXPECT_NEAR(base.relative_std[i] / twice.relative_std[i], std::sqrt(2.0), kExactTolerance);
  }
  EXPECT_NEAR(twice.log_det_information - base.log_det_information, p_count * std::log(2.0),
              kExactTolerance);
  EXPECT_NEAR(twice.condition_number / base.condition_number, 1.0, kExactTolerance);

  // Twice the sample rate over a period: a Riemann sum of a smooth periodic integrand, so the
  // information doubles to within the (tiny) quadrature error.
  constexpr double kQuadratureTolerance = 1e-6;
  const PredictedAccuracy dense = predict_accuracy(f, p, u, noise, 2.0 * kSampleRate, T);
  for (Eigen::Index i = 0; i < base.relative_std.size(); ++i) {
    EXPECT_NEAR(base.relative_std[i] / dense.relative_std[i], std::sqrt(2.0),
                kQuadratureTolerance);
  }

  // The std is linear in the torque noise; the relative information is not affected in shape.
  constexpr double kNoiseFactor = 3.0;
  NoiseModel louder;
  louder.tau_std = kNoiseFactor * noise.tau_std;
  const PredictedAccuracy loud = predict_accuracy(f, p, u, louder, kSampleRate, T);
  for (Eigen::Index i = 0; i < base.relative_std.size(); ++i) {
    EXPECT_NEAR(loud.relative_std[i] / base.relative_std[i], kNoiseFactor, kExactTolerance);
  }
  EXPECT_NEAR(loud.condition_number / base.condition_number, 1.0, kExactTolerance);
}

TEST(IdentExcitation, OptimizedExcitationPredictsFarBetterAccuracyThanThePaperMove) {
  const ExcitationLimits limits;
  const ExcitationDesignOptions options;
  const model::Parameters p;
  const Unknowns u;
  const ExcitationDesign& design = default_design();
  const PredictedAccuracy paper =
      predict_accuracy(paper_move(), p, u, NoiseModel{}, kSampleRate, kPaperDuration);
  const PredictedAccuracy hand = predict_accuracy(
      hand_picked_excitation(limits, options.base_frequency, options.harmonics), p, u,
      NoiseModel{}, kSampleRate, 1.0 / options.base_frequency);
  const PredictedAccuracy& opt = design.predicted;
  const auto print = [](const char* name, const PredictedAccuracy& a) {
    std::printf("[ predicted ] %-12s max rel.std %.3e  (", name, a.max_relative_std);
    for (Eigen::Index i = 0; i < a.relative_std.size(); ++i) {
      std::printf("%s %.2e%s", a.names[i].c_str(), a.relative_std[i],
                  i + 1 < a.relative_std.size() ? ", " : ")");
    }
    std::printf("  log det %.2f  cond %.3g  N %d\n", a.log_det_information, a.condition_number,
                a.num_samples);
  };
  print("paper move", paper);
  print("hand-picked", hand);
  print("start", design.start_predicted);
  print("optimized", opt);
  std::printf("[ design ] %s, %d evaluations, %.2f s, start scale %.4f, %s\n",
              design.algorithm.c_str(), design.evaluations, design.time_s, design.start_scale,
              design.stopping_reason.c_str());
  RecordProperty("paper_max_relative_std", std::to_string(paper.max_relative_std));
  RecordProperty("hand_max_relative_std", std::to_string(hand.max_relative_std));
  RecordProperty("optimized_max_relative_std", std::to_string(opt.max_relative_std));

  constexpr double kPaperFactor = 10.0;  // "much larger": at least an order of magnitude
  EXPECT_GT(paper.max_relative_std, kPaperFactor * opt.max_relative_std);
  EXPECT_GT(hand.max_relative_std, opt.max_relative_std);
  EXPECT_GT(paper.max_relative_std, hand.max_relative_std);
}

TEST(IdentExcitation, DesignMeetsTheLimitsOnAFineGridAndImprovesOnItsStart) {
  const ExcitationDesign& d = default_design();
  constexpr double kViolationTolerance = 1e-9;  // relative to the limit
  EXPECT_TRUE(d.feasible) << d.stopping_reason;
  EXPECT_LE(d.max_violation, kViolationTolerance);
  EXPECT_LE(d.criterion_value, d.start_criterion_value);
  EXPECT_DOUBLE_EQ(d.criterion_value, std::log(d.predicted.max_relative_std));
  EXPECT_GT(d.evaluations, 1);
  EXPECT_LE(d.evaluations, ExcitationDesignOptions{}.max_evaluations);

  // Independent check on an even finer grid (0.2 ms), by Trajectory::at and inverse dynamics.
  const ExcitationLimits limits;
  const model::Model model(model::Parameters{});
  const double T = d.excitation.period();
  constexpr int kSteps = 50000;
  double worst = -kInf;
  double q_span[2] = {kInf, -kInf};
  double kind[8];
  std::fill(kind, kind + 8, -kInf);
  for (int k = 0; k <= kSteps; ++k) {
    const trajectory::Reference r = d.excitation.at(T * k / kSteps);
    const Vec2 tau = model.inverse_dynamics(r.q, r.dq, r.ddq);
    for (int j = 0; j < 2; ++j) {
      const double range = limits.q_max[j] - limits.q_min[j];
      const double v[4] = {(r.q[j] - limits.q_max[j]) / range, (limits.q_min[j] - r.q[j]) / range,
                           std::abs(r.dq[j]) / limits.dq_max[j] - 1.0,
                           std::abs(tau[j]) / limits.tau_max[j] - 1.0};
      for (int c = 0; c < 4; ++c) kind[4 * j + c] = std::max(kind[4 * j + c], v[c]);
      worst = std::max({worst, v[0], v[1], v[2], v[3]});
    }
    q_span[0] = std::min(q_span[0], r.q[0]);
    q_span[1] = std::max(q_span[1], r.q[0]);
  }
  std::printf("[ limits ] design: q1 in [%.1f, %.1f] deg; worst relative violation %.3e\n",
              rad_to_deg(q_span[0]), rad_to_deg(q_span[1]), worst);
  std::printf("[ limits ] margins (0 = active) joint 1: q_max %.3f q_min %.3f dq %.3f tau %.3f; "
              "joint 2: q_max %.3f q_min %.3f dq %.3f tau %.3f\n",
              kind[0], kind[1], kind[2], kind[3], kind[4], kind[5], kind[6], kind[7]);
  EXPECT_LE(worst, kViolationTolerance);
  // The design uses its room: some limit is (nearly) active.
  constexpr double kActiveTolerance = 1e-2;
  EXPECT_GT(worst, -kActiveTolerance);
  EXPECT_EQ(d.excitation.q0(), 0.5 * (limits.q_min + limits.q_max));
}

TEST(IdentExcitation, SameSeedGivesIdenticalCoefficients) {
  ExcitationDesignOptions options;
  options.max_evaluations = 600;
  options.global_fraction = 0.5;  // exercise the seeded global phase
  options.seed = 7;
  const auto run = [&] {
    return design_excitation(model::Parameters{}, Unknowns{}, NoiseModel{}, ExcitationLimits{},
                             options);
  };
  const ExcitationDesign first = run(), second = run();
  EXPECT_EQ(first.algorithm, "GN_ISRES+LN_COBYLA");
  EXPECT_EQ(first.evaluations, second.evaluations);
  for (int l = 0; l < options.harmonics; ++l) {
    EXPECT_EQ(first.excitation.a()[l], second.excitation.a()[l]) << "harmonic " << l + 1;
    EXPECT_EQ(first.excitation.b()[l], second.excitation.b()[l]) << "harmonic " << l + 1;
  }
  EXPECT_EQ(first.criterion_value, second.criterion_value);
  EXPECT_TRUE(first.feasible);
  EXPECT_LE(first.criterion_value, first.start_criterion_value);
  std::printf("[ seeded ] %s: max rel.std %.3e after %d evaluations (%.2f s), %s\n",
              first.algorithm.c_str(), first.predicted.max_relative_std, first.evaluations,
              first.time_s, first.stopping_reason.c_str());
}

TEST(IdentExcitation, EachCriterionImprovesItsOwnObjective) {
  ExcitationDesignOptions d_opt;
  d_opt.criterion = DesignCriterion::d_optimal;
  const ExcitationDesign d = design_excitation(model::Parameters{}, Unknowns{}, NoiseModel{},
                                               ExcitationLimits{}, d_opt);
  const ExcitationDesign& m = default_design();
  ASSERT_TRUE(d.feasible) << d.stopping_reason;
  // Own objective: no worse than the common start, and strictly better.
  EXPECT_LT(d.criterion_value, d.start_criterion_value);
  EXPECT_DOUBLE_EQ(d.criterion_value, -d.predicted.log_det_information);
  EXPECT_LT(m.criterion_value, m.start_criterion_value);
  // Each design is the better one by its own criterion (deterministic runs: not a flaky claim,
  // but a local optimizer could in principle fail it after a change of the formulation).
  EXPECT_GE(d.predicted.log_det_information, m.predicted.log_det_information);
  EXPECT_LE(m.predicted.max_relative_std, d.predicted.max_relative_std);
  // The start is the same for both, so the criteria are two views of one start point.
  EXPECT_DOUBLE_EQ(d.start_predicted.max_relative_std, m.start_predicted.max_relative_std);
  std::printf("[ criteria ] d_optimal: log det %.2f (start %.2f), max rel.std %.3e, %.2f s; "
              "max_relative_std: log det %.2f, max rel.std %.3e (start %.3e)\n",
              d.predicted.log_det_information, d.start_predicted.log_det_information,
              d.predicted.max_relative_std, d.time_s, m.predicted.log_det_information,
              m.predicted.max_relative_std, m.start_predicted.max_relative_std);
}

TEST(IdentExcitation, MonteCarloFitsAchieveThePredictedAccuracy) {
  // 40 noisy repetitions per reference, Ceres NLS from a perturbed start, exact q, dq, ddq: the
  // empirical std of each parameter matches the Cramer-Rao prediction (the estimator is
  // efficient at this noise). The std of a 40-sample std is ~11 %: 35 % is ~3 sigma.
  constexpr int kRepetitions = 40;
  constexpr double kStdTolerance = 0.35;
  const model::Parameters truth;
  const Unknowns u;
  const NoiseModel noise;
  model::Parameters start = truth;
  start.m1 *= 1.1;
  start.l1 *= 0.9;
  start.m2 *= 0.9;
  start.l2 *= 1.1;
  const ExcitationLimits limits;
  const std::vector<std::pair<const char*, trajectory::Trajectory>> references = {
      {"hand-picked", hand_picked_excitation(limits, 0.1, 5)},
      {"optimized", default_design().excitation}};
  for (const auto& [name, reference] : references) {
    const double T = reference.fourier().period();
    const PredictedAccuracy predicted = predict_accuracy(reference, truth, u, noise, kSampleRate, T);
    const FitData clean = sample_reference(reference, truth, kSampleRate, T);
    const Eigen::VectorXd theta = parameter_values(truth, u);
    Eigen::VectorXd sum = Eigen::VectorXd::Zero(theta.size()), sum2 = sum;
    int ok = 0;
    for (int r = 0; r < kRepetitions; ++r) {
      FitData data = clean;
      const CounterRng rng(2024, static_cast<std::uint64_t>(r));
      for (std::size_t k = 0; k < data.size(); ++k) {
        for (int j = 0; j < 2; ++j) data.tau[k][j] += noise.tau_std[j] * rng.normal(2 * k + j);
      }
      const NlsResult fit = nonlinear_least_squares(data, start, u, noise);
      if (!fit.converged) continue;
      ++ok;
      const Eigen::VectorXd e = (parameter_values(fit.parameters, u) - theta).cwiseQuotient(theta);
      sum += e;
      sum2 += e.cwiseAbs2();
    }
    ASSERT_EQ(ok, kRepetitions) << name;
    const Eigen::VectorXd mean = sum / ok;
    const Eigen::VectorXd emp =
        ((sum2 / ok - mean.cwiseAbs2()) * (static_cast<double>(ok) / (ok - 1))).cwiseSqrt();
    for (Eigen::Index i = 0; i < theta.size(); ++i) {
      std::printf("[ achieved ] %-11s %-2s rel.std empirical %.3e predicted %.3e ratio %.3f\n",
                  name, predicted.names[i].c_str(), emp[i], predicted.relative_std[i],
                  emp[i] / predicted.relative_std[i]);
      EXPECT_NEAR(emp[i] / predicted.relative_std[i], 1.0, kStdTolerance)
          << name << " " << predicted.names[i];
    }
  }
}

TEST(IdentExcitation, LimitsThatEvenRestBreaksAreReportedNotThrown) {
  ExcitationLimits limits;
  limits.tau_max = Vec2(1e-4, 1e-4);  // below gravity at the midpoint pose
  ExcitationDesignOptions options;
  options.max_evaluations = 50;
  const ExcitationDesign d =
      design_excitation(model::Parameters{}, Unknowns{}, NoiseModel{}, limits, options);
  EXPECT_FALSE(d.feasible);
  EXPECT_GT(d.max_violation, 0.0);
  EXPECT_NE(d.stopping_reason.find("limits infeasible"), std::string::npos) << d.stopping_reason;
}

TEST(IdentExcitation, HandPickedExcitationRespectsPositionAndVelocityLimits) {
  ExcitationLimits limits;
  limits.dq_max = Vec2(0.05, 0.05);  // tight enough that the velocity cap acts
  for (const int harmonics : {1, 2, 5}) {
    const trajectory::FourierTrajectory f = hand_picked_excitation(limits, 0.1, harmonics);
    constexpr int kSteps = 20000;
    for (int k = 0; k <= kSteps; ++k) {
      const trajectory::Reference r = f.at(f.period() * k / kSteps);
      for (int j = 0; j < 2; ++j) {
        ASSERT_LE(r.q[j], limits.q_max[j]);
        ASSERT_GE(r.q[j], limits.q_min[j]);
        ASSERT_LE(std::abs(r.dq[j]), 0.5 * limits.dq_max[j] * (1.0 + 1e-12));
      }
    }
  }
}

TEST(IdentExcitation, ValidateRulesNameTheirFields) {
  const auto bad_limits = [](auto mutate) {
    ExcitationLimits l;
    mutate(l);
    return [l] { l.validate("limits"); };
  };
  test::expect_input_error(bad_limits([](ExcitationLimits& l) { l.q_min[0] = test::kNaN; }),
                           "q_min[0]", "limits");
  test::expect_input_error(bad_limits([](ExcitationLimits& l) { l.q_max[1] = l.q_min[1]; }),
                           "q_max[1]", "limits");
  test::expect_input_error(bad_limits([](ExcitationLimits& l) { l.dq_max[0] = 0.0; }),
                           "dq_max[0]", "limits");
  test::expect_input_error(bad_limits([](ExcitationLimits& l) { l.tau_max[1] = -1.0; }),
                           "tau_max[1]", "limits");
  EXPECT_NO_THROW(bad_limits([](ExcitationLimits& l) { l.tau_max[0] = kInf; })());

  const auto bad_options = [](auto mutate) {
    ExcitationDesignOptions o;
    mutate(o);
    return [o] { o.validate("options"); };
  };
  using O = ExcitationDesignOptions;
  test::expect_input_error(bad_options([](O& o) { o.harmonics = 0; }), "harmonics", "options");
  test::expect_input_error(bad_options([](O& o) { o.harmonics = 13; }), "harmonics");
  test::expect_input_error(bad_options([](O& o) { o.base_frequency = -0.1; }), "base_frequency");
  test::expect_input_error(bad_options([](O& o) { o.max_evaluations = 5; }), "max_evaluations");
  test::expect_input_error(bad_options([](O& o) { o.global_fraction = 1.0; }), "global_fraction");
  test::expect_input_error(bad_options([](O& o) { o.grid_dt = 0.5; }), "grid_dt");
  test::expect_input_error(bad_options([](O& o) { o.sample_rate = 1.0; }), "sample_rate");
  test::expect_input_error(bad_options([](O& o) { o.recheck_dt = 0.0; }), "recheck_dt");
  EXPECT_NO_THROW(ExcitationDesignOptions{}.validate("options"));
  EXPECT_NO_THROW(ExcitationLimits{}.validate("limits"));

  test::expect_input_error([] { parse_design_criterion("e_optimal", "study"); }, "criterion",
                           "study");
  for (const DesignCriterion c : {DesignCriterion::max_relative_std, DesignCriterion::d_optimal}) {
    EXPECT_EQ(parse_design_criterion(to_string(c), "study"), c);
  }

  const trajectory::Trajectory ref = paper_move();
  test::expect_input_error(
      [&] { predict_accuracy(ref, model::Parameters{}, Unknowns{}, NoiseModel{}, 0.0, 8.0); },
      "sample_rate", "predict_accuracy");
  test::expect_input_error(
      [&] { predict_accuracy(ref, model::Parameters{}, Unknowns{}, NoiseModel{}, 200.0, 0.005); },
      "duration", "predict_accuracy");
  test::expect_input_error(
      [] { hand_picked_excitation(ExcitationLimits{}, 0.1, 0); }, "harmonics",
      "hand_picked_excitation");
  ExcitationLimits bad;
  bad.dq_max[1] = -1.0;
  test::expect_input_error(
      [&] {
        design_excitation(model::Parameters{}, Unknowns{}, NoiseModel{}, bad,
                          ExcitationDesignOptions{});
      },
      "dq_max[1]", "design_excitation");
}

}  // namespace
}  // namespace flgrip::ident
