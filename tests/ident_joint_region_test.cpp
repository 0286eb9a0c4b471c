// The joint 95 % region of an identified parameter vector (ident/joint_region.hpp). Data: the
// experiment of studies/identification.ini (its designed 5-harmonic excitation, 8 s at 1 kHz under
// FL-PD with the nominal model, the plant 4-15 % off it), torque noise 2e-5 N m. There the best-
// determined combination of (m1, l1, m2, l2) is narrower than the curvature of the lumped
// parameters pi(theta) along the others, so the estimate's ellipsoid in theta misjudges the distance
// to the truth. Oracle: the score statistic at the truth, ||P_T0 r0||^2 / sigma^2 (r0 the weighted
// residual at the truth, P_T0 the projection on the span of the weighted Jacobian there): for a
// model linear near the truth, as tau = Y pi is in pi, it is the chi-square variate whose quantile
// the region uses.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>

#include <Eigen/Dense>

#include "flgrip/ident/experiment.hpp"
#include "flgrip/ident/identify.hpp"
#include "flgrip/ident/joint_region.hpp"
#include "flgrip/ident/nonlinear_ls.hpp"
#include "flgrip/ident/repetition.hpp"
#include "flgrip/model/dynamics.hpp"
#include "flgrip/trajectory/fourier.hpp"

namespace flgrip::ident {
namespace {

constexpr double kTauStd = 2e-5;

model::Parameters truth() {
  model::Parameters p;
  p.m1 = 0.0083;
  p.l1 = 0.0601;
  p.m2 = 0.0049;
  p.l2 = 0.0445;
  return p;
}

model::Parameters nominal() {
  model::Parameters p;
  p.m1 = 0.00799;
  p.l1 = 0.05831;
  p.m2 = 0.00521;
  p.l2 = 0.0422;
  return p;
}

/// The noise-free experiment of studies/identification.ini (its excitation.ini, rounded).
const Experiment& experiment() {
  static const Experiment ex = [] {
    using C = trajectory::FourierTrajectory::Coefficients;
    C a = trajectory::FourierTrajectory::zero_coefficients(), b = a;
    const double a1[] = {0.15025562, -0.14711836, -0.00321674, 0.13135765, 1.69177209};
    const double b1[] = {-0.02022813, -0.15203558, 0.01377587, -0.09202122, 0.56381817};
    const double a2[] = {-0.12743913, 0.14590586, 0.09750322, 0.18093488, 1.69479507};
    const double b2[] = {-0.08265416, -0.12023415, -0.08077919, 0.29816032, -0.24533703};
    for (int l = 0; l < 5; ++l) {
      a[l] = Vec2(a1[l], a2[l]);
      b[l] = Vec2(b1[l], b2[l]);
    }
    sim::Scenario sc;
    sc.plant = truth();
    sc.controller.model = nominal();
    sc.controller.gains = control::Gains::from_damping(Vec2::Constant(0.9815), Vec2::Constant(9.3731));
    sc.reference = trajectory::FourierTrajectory::make(Vec2(deg_to_rad(60), deg_to_rad(-45)), 0.125, 5, a, b);
    sim::SimOptions so;
    so.t_end = 8.0;
    so.output_dt = 0.001;
    return simulate_experiment(sc, so, ExperimentOptions{});
  }();
  return ex;
}

IdentificationOptions options() {
  IdentificationOptions o;
  o.noise.tau_std = Vec2::Constant(kTauStd);
  o.filter.half_window = 25;
  o.filter.order = 4;
  o.known = nominal();
  return o;
}

/// Weighted Jacobian d r / d theta (2n x p) and residual r (2n) of tau = Y pi(theta) at p.
void linearize(const FitData& fit, const model::Parameters& p, const Unknowns& u, Eigen::MatrixXd& J,
               Eigen::VectorXd& r) {
  const model::LumpedVector pi = model::lumped_parameters(p);
  const Eigen::MatrixXd D = lumped_jacobian(p, u);
  const auto n = static_cast<Eigen::Index>(fit.size());
  J.resize(2 * n, D.cols());
  r.resize(2 * n);
  for (Eigen::Index s = 0; s < n; ++s) {
    const auto k = static_cast<std::size_t>(s);
    const model::RegressorMatrix Y = model::regressor(p.g, p.coulomb_velocity, fit.q[k], fit.dq[k], fit.ddq[k]);
    for (int j = 0; j < 2; ++j) {
      r[2 * s + j] = (fit.tau[k][j] - Y.row(j).dot(pi)) / kTauStd;
      J.row(2 * s + j) = Y.row(j) * D / kTauStd;
    }
  }
}

TEST(IdentJointRegion, ToFirstOrderTheRegionIsTheCovarianceEllipsoid) {
  const Experiment& ex = experiment();
  ASSERT_TRUE(ex.summary.ok());
  ExperimentOptions sensors;
  sensors.tau_noise_std = Vec2::Constant(kTauStd);
  const IdentificationOptions o = options();
  const IdentificationResult id = identify(measure(ex.truth, sensors, repetition_seed(2026, 0)), o);
  ASSERT_TRUE(id.ok);
  const JointRegion region = joint_region(id.fit, id.nls, o.unknowns, o.noise);
  ASSERT_TRUE(region.ok());
  // A step of 1e-3 reported std along each parameter: offset = step (G D = I) to 1e-4 of it.
  for (Eigen::Index i = 0; i < 4; ++i) {
    model::Parameters p = id.nls.parameters;
    const double step = 1e-3 * std::sqrt(id.nls.covariance(i, i));
    double* field[] = {&p.m1, &p.l1, &p.m2, &p.l2};
    *field[i] += step;
    const Eigen::VectorXd d = region.offset(p);
    for (Eigen::Index k = 0; k < 4; ++k) EXPECT_NEAR(d[k], k == i ? step : 0.0, 1e-4 * step) << i << " " << k;
  }
  EXPECT_NEAR(region.distance2(id.nls.parameters), 0.0, 1e-20);
  EXPECT_TRUE(region.contains(id.nls.parameters));
  EXPECT_FALSE(JointRegion{}.ok());
  EXPECT_EQ(JointRegion{}.distance2(truth()), std::numeric_limits<double>::infinity());
}

TEST(IdentJointRegion, DistanceToTheTruthIsTheLinearModelsChiSquareWhereTheThetaEllipsoidsIsNot) {
  const Experiment& ex = experiment();
  ASSERT_TRUE(ex.summary.ok());
  ExperimentOptions sensors;
  sensors.tau_noise_std = Vec2::Constant(kTauStd);
  const IdentificationOptions o = options();
  const int R = 40;
  double sum_region = 0.0, sum_theta = 0.0;
  for (int r = 0; r < R; ++r) {
    const IdentificationResult id = identify(measure(ex.truth, sensors, repetition_seed(2026, r)), o);
    ASSERT_TRUE(id.ok) << r;
    Eigen::MatrixXd J;
    Eigen::VectorXd r0;
    linearize(id.fit, truth(), o.unknowns, J, r0);
    const Eigen::VectorXd projected = J * J.colPivHouseholderQr().solve(r0);
    const double sigma2 = id.nls.residual_std * id.nls.residual_std;
    const double score = projected.squaredNorm() / sigma2;  // the oracle, chi2_4 distributed
    const double region = joint_region(id.fit, id.nls, o.unknowns, o.noise).distance2(truth());
    const Eigen::VectorXd d = parameter_values(id.nls.parameters, o.unknowns) - parameter_values(truth(), o.unknowns);
    const double ellipsoid = d.dot(id.nls.covariance.llt().solve(d));  // the theta ellipsoid's
    sum_region += (region - score) * (region - score);
    sum_theta += (ellipsoid - score) * (ellipsoid - score);
  }
  const double rms_region = std::sqrt(sum_region / R), rms_theta = std::sqrt(sum_theta / R);
  std::printf("[ joint region ] rms difference to the score statistic: region %.4f, theta ellipsoid %.4f\n",
              rms_region, rms_theta);
  EXPECT_LT(rms_region, 0.05);  // measured 0.013 (chi2_4 itself: std 2.8)
  EXPECT_GT(rms_theta, 0.3);    // measured 1.3: the curvature the region removes is present
}

}  // namespace
}  // namespace flgrip::ident
