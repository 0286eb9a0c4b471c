// The linearized-chain Cramer-Rao bound of src/flgrip/ident/chain_bound. Oracles: the Gaussian
// likelihood's information computed directly from the stacked mean and covariance of all readings
// (small linear systems); the torque-noise bound of cramer_rao.hpp as the limit of exact angles,
// to O(Ts); the linear growth of the information over the periods of a periodic experiment.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include <Eigen/Dense>

#include "flgrip/control/controller.hpp"
#include "flgrip/core/types.hpp"
#include "flgrip/ident/chain_bound.hpp"
#include "flgrip/ident/cramer_rao.hpp"
#include "flgrip/sim/simulate.hpp"
#include "flgrip/trajectory/fourier.hpp"
#include "test_support.hpp"

namespace flgrip::ident {
namespace {

// ---- (3) Kalman information against the likelihood of the stacked readings ----------------------

/// A random stable-ish linear time-varying system x_(k+1) = Phi_k x_k + Gamma_k w_k + Theta_k dtheta,
/// y_k = H x_k + v_k, k = 0..N, drawn from `draws`; its information by the Kalman recursion and
/// directly: y ~ N(M dtheta, Sigma) with M and Sigma stacked over all readings, F = M^T Sigma^-1 M.
template <int Nx, int Ny, int Nw, int P>
void expect_kalman_information_equals_direct(std::uint64_t seed, int N) {
  test::Draws draws(seed);
  using KF = KalmanFisher<Nx, Ny, Nw, P>;
  const auto random = [&](int rows, int cols, double lo, double hi) {
    Eigen::MatrixXd m(rows, cols);
    for (int i = 0; i < rows; ++i)
      for (int j = 0; j < cols; ++j) m(i, j) = draws.uniform(lo, hi);
    return m;
  };
  std::vector<Eigen::MatrixXd> Phi, Gamma, Theta;
  for (int k = 0; k < N; ++k) {
    Phi.push_back(Eigen::MatrixXd::Identity(Nx, Nx) * 0.9 + random(Nx, Nx, -0.2, 0.2));
    Gamma.push_back(random(Nx, Nw, -1.0, 1.0));
    Theta.push_back(random(Nx, P, -1.0, 1.0));
  }
  const Eigen::MatrixXd H = random(Ny, Nx, -1.0, 1.0);
  const Eigen::MatrixXd L0 = random(Nx, Nx, -1.0, 1.0);
  const Eigen::MatrixXd P0 = L0 * L0.transpose() + 0.1 * Eigen::MatrixXd::Identity(Nx, Nx);
  const Eigen::MatrixXd R = (random(Ny, 1, 0.2, 1.0)).asDiagonal();
  const Eigen::MatrixXd Q = (random(Nw, 1, 0.1, 0.5)).asDiagonal();

  KF kalman(P, P0);
  for (int k = 0; k <= N; ++k) {
    ASSERT_TRUE(kalman.measure(H, R));
    if (k < N) kalman.propagate(Phi[k], Gamma[k], Q, Theta[k]);
  }

  // Direct: x_k = A_k x_0 + sum_j B_kj w_j + m_k dtheta, with A_(k+1) = Phi_k A_k, etc.
  const int n = N + 1;
  std::vector<Eigen::MatrixXd> A(n), m(n);
  std::vector<std::vector<Eigen::MatrixXd>> B(n, std::vector<Eigen::MatrixXd>(N, Eigen::MatrixXd::Zero(Nx, Nw)));
  A[0] = Eigen::MatrixXd::Identity(Nx, Nx);
  m[0] = Eigen::MatrixXd::Zero(Nx, P);
  for (int k = 0; k < N; ++k) {
    A[k + 1] = Phi[k] * A[k];
    m[k + 1] = Phi[k] * m[k] + Theta[k];
    for (int j = 0; j < k; ++j) B[k + 1][j] = Phi[k] * B[k][j];
    B[k + 1][k] = Gamma[k];
  }
  Eigen::MatrixXd M(n * Ny, P), Sigma(n * Ny, n * Ny);
  for (int i = 0; i < n; ++i) {
    M.middleRows(i * Ny, Ny) = H * m[i];
    for (int k = 0; k < n; ++k) {
      Eigen::MatrixXd c = H * A[i] * P0 * A[k].transpose() * H.transpose();
      for (int j = 0; j < N; ++j) c += H * B[i][j] * Q * B[k][j].transpose() * H.transpose();
      if (i == k) c += R;
      Sigma.block(i * Ny, k * Ny, Ny, Ny) = c;
    }
  }
  const Eigen::MatrixXd direct = M.transpose() * Sigma.ldlt().solve(M);
  const Eigen::MatrixXd recursive = kalman.information();
  constexpr double kTolerance = 1e-9;  // two exact computations; rounding only
  EXPECT_LE((recursive - direct).norm(), kTolerance * direct.norm())
      << "Kalman:\n" << recursive << "\ndirect:\n" << direct;
}

TEST(IdentChainBound, KalmanInformationEqualsTheLikelihoodOfAllReadingsScalar) {
  expect_kalman_information_equals_direct<1, 1, 1, 1>(11, 60);
}

TEST(IdentChainBound, KalmanInformationEqualsTheLikelihoodOfAllReadingsTwoStatesTwoParameters) {
  expect_kalman_information_equals_direct<3, 2, 2, 2>(12, 40);
}

// ---- the gripper's chain ---------------------------------------------------------------------------

/// A true plant off the nominal model, as in the identification study.
model::Parameters true_plant() {
  model::Parameters p;
  p.m1 = 0.0083;
  p.l1 = 0.0601;
  p.m2 = 0.0049;
  p.l2 = 0.0445;
  return p;
}

/// A 3-harmonic Fourier excitation of period 1 s around (60, -45) deg.
trajectory::FourierTrajectory excitation() {
  trajectory::FourierTrajectory::Coefficients a = trajectory::FourierTrajectory::zero_coefficients(), b = a;
  a[0] = Vec2(0.6, -0.5);
  b[0] = Vec2(-0.3, 0.4);
  a[1] = Vec2(-0.5, 0.7);
  b[1] = Vec2(0.4, 0.3);
  a[2] = Vec2(0.8, -0.6);
  b[2] = Vec2(0.2, -0.5);
  return trajectory::FourierTrajectory::make(Vec2(deg_to_rad(60.0), deg_to_rad(-45.0)), 1.0, 3, a, b);
}

/// The true states and applied torques at t_k = k Ts of the plant under a digital FL-PD
/// controller at Ts (no delay, exact angles) over [0, t_end].
struct ClosedLoopRun {
  std::vector<Vec2> q, dq, ddq, tau;
};
ClosedLoopRun simulate_run(double Ts, double t_end) {
  sim::Scenario sc;
  sc.plant = true_plant();
  sc.reference = excitation();
  sc.controller.digital.sample_period = Ts;
  sim::SimOptions o;
  o.t_end = t_end;
  o.output_dt = Ts;
  o.rtol = 1e-10;
  o.atol = 1e-12;
  sim::TrajectoryLog log;
  const sim::SimSummary s = sim::simulate(sc, o, &log);
  EXPECT_TRUE(s.ok()) << s.message;
  ClosedLoopRun r;
  for (const sim::LogRow& row : log.rows) {
    r.q.push_back(row.q);
    r.dq.push_back(row.dq);
    r.ddq.push_back(row.ddq);
    r.tau.push_back(row.tau);  // the torque held over [t_k, t_(k+1))
  }
  return r;
}

Eigen::VectorXd relative_std(const CramerRaoBound& b) { return b.relative_variances().cwiseSqrt(); }

/// x(t_k + Ts) from x(t_k) under the constant torque a: RK4 with 20 sub-steps (double).
std::pair<Vec2, Vec2> one_period(const model::Model& m, Vec2 q, Vec2 dq, const Vec2& a, double Ts) {
  constexpr int kSub = 20;
  const double h = Ts / kSub;
  const auto f = [&](const Vec2& qq, const Vec2& vv) { return m.forward_dynamics(qq, vv, a); };
  for (int s = 0; s < kSub; ++s) {
    const Vec2 k1q = dq, k1v = f(q, dq);
    const Vec2 k2q = dq + 0.5 * h * k1v, k2v = f(q + 0.5 * h * k1q, dq + 0.5 * h * k1v);
    const Vec2 k3q = dq + 0.5 * h * k2v, k3v = f(q + 0.5 * h * k2q, dq + 0.5 * h * k2v);
    const Vec2 k4q = dq + h * k3v, k4v = f(q + h * k3q, dq + h * k3v);
    q += (h / 6.0) * (k1q + 2.0 * k2q + 2.0 * k3q + k4q);
    dq += (h / 6.0) * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
  }
  return {q, dq};
}

TEST(IdentChainBound, TheLoggedTorqueAtTkIsTheOneHeldOverTheFollowingInterval) {
  // What chain_information's `applied` assumes of a simulated log under a digital controller with
  // a one-sample delay and an encoder: the row at t_k holds the torque acting over [t_k, t_(k+1)).
  // The plant's state at t_(k+1) follows from t_k under that torque, not under its neighbours'.
  constexpr double kTs = 1e-3;
  sim::Scenario sc;
  sc.plant = true_plant();
  sc.reference = excitation();
  sc.controller.digital.sample_period = kTs;
  sc.controller.digital.delay_samples = 1;
  sc.controller.digital.encoder_resolution = deg_to_rad(360.0 / 4096.0);
  sim::SimOptions o;
  o.t_end = 0.5;
  o.output_dt = kTs;
  o.rtol = 1e-11;
  o.atol = 1e-13;
  sim::TrajectoryLog log;
  ASSERT_TRUE(sim::simulate(sc, o, &log).ok());
  const model::Model plant(true_plant());
  double held = 0.0, previous = 0.0, next = 0.0;
  for (std::size_t k = 1; k + 2 < log.rows.size(); ++k) {
    const sim::LogRow &r = log.rows[k], &r1 = log.rows[k + 1];
    const auto miss = [&](const Vec2& a) { return (one_period(plant, r.q, r.dq, a, kTs).first - r1.q).norm(); };
    held = std::max(held, miss(r.tau));
    previous = std::max(previous, miss(log.rows[k - 1].tau));
    next = std::max(next, miss(r1.tau));
  }
  constexpr double kIntegration = 1e-9;  // [rad] the simulator's tolerance over one period
  EXPECT_LT(held, kIntegration);
  EXPECT_GT(previous, 100.0 * held);  // the chatter makes neighbouring torques differ
  EXPECT_GT(next, 100.0 * held);
}

/// The chain's relative std for exact angles (angle variance 0, actuator noise sigma) and the
/// torque-noise bound with tau_std = sigma at the same instants, on `run`.
std::pair<Eigen::VectorXd, Eigen::VectorXd> exact_angle_and_torque_bounds(const ClosedLoopRun& run, double Ts, double sigma) {
  ChainNoise noise;
  noise.actuator_std = Vec2::Constant(sigma);
  const ChainInformation chain = chain_information(true_plant(), Unknowns{}, Ts, run.q, run.dq, run.tau, noise);
  EXPECT_TRUE(chain.ok) << chain.message;
  FisherInformation torque(true_plant(), Unknowns{}, Vec2::Constant(sigma));
  for (std::size_t k = 0; k + 1 < run.q.size(); ++k) torque.add(run.q[k], run.dq[k], run.ddq[k]);
  return {relative_std(chain.bound), relative_std(torque.bound())};
}

TEST(IdentChainBound, ExactAnglesGiveTheTorqueNoiseBoundToOrderTs) {
  // With the angles read exactly, the readings tell the acceleration over each interval, so the
  // chain's information tends to that of torque noise sigma per interval (FisherInformation with
  // tau_std = sigma), the gap shrinking in proportion to Ts.
  constexpr double kSigma = 2e-5, kDuration = 2.0;
  const ClosedLoopRun coarse = simulate_run(2e-3, kDuration), fine = simulate_run(1e-3, kDuration);
  const auto [chain2, torque2] = exact_angle_and_torque_bounds(coarse, 2e-3, kSigma);
  const auto [chain1, torque1] = exact_angle_and_torque_bounds(fine, 1e-3, kSigma);
  const double gap2 = (chain2.array() / torque2.array() - 1.0).abs().maxCoeff();
  const double gap1 = (chain1.array() / torque1.array() - 1.0).abs().maxCoeff();
  std::printf("relative gap of the std to the torque-noise bound: %.3g at Ts = 2 ms, %.3g at 1 ms\n", gap2, gap1);
  constexpr double kGapAt1ms = 0.05;  // O(Ts) with a modest constant
  EXPECT_LT(gap1, kGapAt1ms);
  // First order: halving Ts halves the gap (ratio 2 within [1.5, 2.7]).
  EXPECT_GT(gap2 / gap1, 1.5);
  EXPECT_LT(gap2 / gap1, 2.7);
}

TEST(IdentChainBound, InformationGrowsLinearlyOverThePeriodsOfAPeriodicExperiment) {
  // The closed loop settles on the periodic reference within a period; after that each period
  // adds the same information (the predictor's sensitivities forget the start).
  constexpr double kTs = 1e-3;
  constexpr int kPeriods = 4, kPerPeriod = 1000;  // period 1 s
  const ClosedLoopRun run = simulate_run(kTs, kPeriods);
  ChainNoise noise = ChainNoise::of(deg_to_rad(360.0 / 4096.0), Vec2::Zero(), Vec2::Constant(2e-5));
  std::vector<Eigen::MatrixXd> F;
  for (int n = 1; n <= kPeriods; ++n) {
    const std::size_t rows = static_cast<std::size_t>(n * kPerPeriod + 1);
    const std::span<const Vec2> q(run.q.data(), rows), dq(run.dq.data(), rows), tau(run.tau.data(), rows);
    const ChainInformation c = chain_information(true_plant(), Unknowns{}, kTs, q, dq, tau, noise);
    ASSERT_TRUE(c.ok) << c.message;
    F.push_back(c.mean_term);
  }
  const Eigen::MatrixXd increment = F[2] - F[1];
  constexpr double kPeriodicity = 1e-3;  // the periodic steady state repeats to the loop's settling
  EXPECT_LE((F[3] - F[2] - increment).norm(), kPeriodicity * increment.norm());
  // The first period's information is of the same size, not a multiple (no spurious growth).
  EXPECT_LE((F[0] - increment).norm(), 0.2 * increment.norm());
}

TEST(IdentChainBound, TheCovarianceTermIsSmallAgainstTheMeanTerm) {
  // Measured, not assumed: the dependence of S_k on theta adds little information here.
  constexpr double kTs = 1e-3;
  const ClosedLoopRun run = simulate_run(kTs, 1.0);
  ChainBoundOptions o;
  o.covariance_term = true;
  const ChainInformation c = chain_information(
      true_plant(), Unknowns{}, kTs, run.q, run.dq, run.tau,
      ChainNoise::of(deg_to_rad(360.0 / 4096.0), Vec2::Zero(), Vec2::Constant(2e-5)), o);
  ASSERT_TRUE(c.ok);
  const Eigen::VectorXd d = c.mean_term.diagonal().cwiseSqrt();
  const Eigen::MatrixXd rel = d.cwiseInverse().asDiagonal() * c.covariance_term * d.cwiseInverse().asDiagonal();
  std::printf("largest |covariance term| relative to the mean term's diagonal: %.3g\n", rel.cwiseAbs().maxCoeff());
  EXPECT_GT(rel.cwiseAbs().maxCoeff(), 0.0);  // it was computed
  EXPECT_LT(rel.cwiseAbs().maxCoeff(), 1e-5);
}

TEST(IdentChainBound, InvalidArgumentsNameTheField) {
  const std::vector<Vec2> two(2, Vec2::Zero()), one(1, Vec2::Zero());
  const ChainNoise noise = ChainNoise::of(1e-3, Vec2::Zero(), Vec2::Constant(1e-5));
  test::expect_input_error([&] { chain_information(true_plant(), Unknowns{}, 1e-3, two, one, two, noise); }, "dq.size",
                           "chain_information");
  test::expect_input_error([&] { chain_information(true_plant(), Unknowns{}, 0.0, two, two, two, noise); },
                           "sample_period");
  ChainNoise silent;
  test::expect_input_error([&] { chain_information(true_plant(), Unknowns{}, 1e-3, two, two, two, silent); },
                           "angle_variance1");
  ChainBoundOptions o;
  o.substeps = 0;
  test::expect_input_error([&] { chain_information(true_plant(), Unknowns{}, 1e-3, two, two, two, noise, o); },
                           "substeps");
}

}  // namespace
}  // namespace flgrip::ident
