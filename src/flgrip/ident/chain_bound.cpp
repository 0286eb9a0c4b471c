#include "flgrip/ident/chain_bound.hpp"

#include <array>
#include <cmath>
#include <string>
#include <vector>

#include <ceres/jet.h>

#include "flgrip/core/error.hpp"
#include "flgrip/ident/nonlinear_ls.hpp"
#include "flgrip/model/dynamics.hpp"

namespace flgrip::ident {
namespace {

constexpr int kMaxUnknowns = 9;
constexpr int kDirections = 4 + 2 + kMaxUnknowns;  // d/dx, d/da, d/dtheta
using Jet = ceres::Jet<double, kDirections>;
using JetModel = model::ModelTpl<Jet>;
using JetState = std::array<Jet, 4>;
using Filter = KalmanFisher<4, 2, 2, kMaxUnknowns>;

// The physical parameters of `p` in kNames order of nonlinear_ls.cpp (m1, l1, m2, l2, payload,
// viscous1, viscous2, coulomb1, coulomb2), and which of them are unknown.
std::array<double, kMaxUnknowns> all_values(const model::Parameters& p) {
  return {p.m1, p.l1, p.m2, p.l2, p.payload_mass, p.viscous[0], p.viscous[1], p.coulomb[0], p.coulomb[1]};
}
std::array<bool, kMaxUnknowns> estimated(const Unknowns& u) {
  return {true, true, true, true, u.payload, u.friction, u.friction, u.friction, u.friction};
}

// The truth on Jets: the unknown parameters (values `all`) seeded as directions 6, 7, ... when
// `seed`, else constants.
JetModel jet_model(const model::Parameters& truth, const Unknowns& unknowns, const std::array<double, kMaxUnknowns>& all,
                   bool seed) {
  const std::array<bool, kMaxUnknowns> est = estimated(unknowns);
  std::array<Jet, kMaxUnknowns> th;
  int c = 0;
  for (int i = 0; i < kMaxUnknowns; ++i) {
    th[i] = Jet(all[i]);
    if (est[i]) {
      if (seed) th[i].v[6 + c] = 1.0;
      ++c;
    }
  }
  const bool friction = truth.has_friction() || unknowns.friction;
  return JetModel::from_physical(th[0], th[1], th[2], th[3], th[4], Vec2T<Jet>(th[5], th[6]), Vec2T<Jet>(th[7], th[8]),
                                 Jet(truth.g), Jet(truth.coulomb_velocity), friction);
}

// dx/dt = (dq, M^-1 (a - C dq - G - F)) on Jets.
JetState rhs(const JetModel& m, const JetState& x, const Vec2T<Jet>& a) {
  const Vec2T<Jet> q(x[0], x[1]), dq(x[2], x[3]);
  const Vec2T<Jet> ddq = m.forward_dynamics(model::TrigTpl<Jet>::of(q), dq, a);
  return {x[2], x[3], ddq[0], ddq[1]};
}

// The one-period map x_k -> x_(k+1) under the held torque a by `substeps` classical RK4 steps, with
// x seeded as directions 0..3 and a as 4, 5: the Jacobians come out in the Jets' derivatives.
JetState one_period(const JetModel& m, const Vec2& q, const Vec2& dq, const Vec2& a_value, double Ts, int substeps) {
  JetState x{Jet(q[0], 0), Jet(q[1], 1), Jet(dq[0], 2), Jet(dq[1], 3)};
  const Vec2T<Jet> a(Jet(a_value[0], 4), Jet(a_value[1], 5));
  const double h = Ts / substeps;
  const auto axpy = [](const JetState& y, double s, const JetState& k) {
    return JetState{y[0] + s * k[0], y[1] + s * k[1], y[2] + s * k[2], y[3] + s * k[3]};
  };
  for (int s = 0; s < substeps; ++s) {
    const JetState k1 = rhs(m, x, a);
    const JetState k2 = rhs(m, axpy(x, 0.5 * h, k1), a);
    const JetState k3 = rhs(m, axpy(x, 0.5 * h, k2), a);
    const JetState k4 = rhs(m, axpy(x, h, k3), a);
    for (int i = 0; i < 4; ++i) x[i] += (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
  }
  return x;
}

void jacobians(const JetState& x, int p, Filter::StateMatrix& Phi, Filter::NoiseGain& Gamma,
               Filter::Sensitivity* Theta) {
  for (int i = 0; i < 4; ++i) {
    for (int j = 0; j < 4; ++j) Phi(i, j) = x[i].v[j];
    for (int j = 0; j < 2; ++j) Gamma(i, j) = x[i].v[4 + j];
    if (Theta != nullptr)
      for (int c = 0; c < p; ++c) (*Theta)(i, c) = x[i].v[6 + c];
  }
}

}  // namespace

ChainNoise ChainNoise::of(double encoder_resolution, const Vec2& angle_std, const Vec2& actuator_std) {
  ChainNoise n;
  n.angle_variance = angle_std.cwiseAbs2() + Vec2::Constant(encoder_resolution * encoder_resolution / 12.0);
  n.actuator_std = actuator_std;
  return n;
}

void ChainNoise::validate(std::string_view where) const {
  for (int j = 0; j < 2; ++j) {
    const std::string n = std::to_string(j + 1);
    require(std::isfinite(angle_variance[j]) && angle_variance[j] >= 0.0, where, "angle_variance" + n,
            angle_variance[j], "must be a finite number >= 0 rad^2");
    require(std::isfinite(actuator_std[j]) && actuator_std[j] >= 0.0, where, "actuator_std" + n, actuator_std[j],
            "must be a finite number >= 0 N m");
    require(angle_variance[j] > 0.0 || actuator_std[j] > 0.0, where, "angle_variance" + n, angle_variance[j],
            "must be > 0 when actuator_std" + n + " is 0 (a noise-free chain has no bound)");
  }
}

void ChainBoundOptions::validate(std::string_view where) const {
  require(substeps >= 1 && substeps <= 1000, where, "substeps", substeps, "must be an integer in [1, 1000]");
  for (int i = 0; i < 4; ++i)
    require(std::isfinite(initial_std[i]) && initial_std[i] > 0.0, where, "initial_std[" + std::to_string(i) + "]",
            initial_std[i], "must be a finite number > 0");
  require(std::isfinite(covariance_step) && covariance_step > 0.0 && covariance_step <= 0.1, where, "covariance_step",
          covariance_step, "must be in (0, 0.1]");
}

ChainInformation chain_information(const model::Parameters& truth, const Unknowns& unknowns, double sample_period,
                                   std::span<const Vec2> q, std::span<const Vec2> dq, std::span<const Vec2> applied,
                                   const ChainNoise& noise, const ChainBoundOptions& options) {
  constexpr std::string_view kWhere = "chain_information";
  truth.validate(std::string(kWhere) + ": truth");
  noise.validate(kWhere);
  options.validate(kWhere);
  require(std::isfinite(sample_period) && sample_period > 0.0, kWhere, "sample_period", sample_period,
          "must be a finite number > 0 s");
  require(!q.empty(), kWhere, "q.size", 0.0, "must be >= 1");
  const std::size_t n = q.size();
  require(dq.size() == n, kWhere, "dq.size", static_cast<double>(dq.size()),
          "must equal q.size = " + std::to_string(n));
  require(applied.size() + 1 >= n, kWhere, "applied.size", static_cast<double>(applied.size()),
          "must be >= q.size - 1 = " + std::to_string(n - 1));
  for (std::size_t k = 0; k < n; ++k)
    require(all_finite(q[k]) && all_finite(dq[k]) && (k + 1 == n || all_finite(applied[k])), kWhere, "sample",
            static_cast<double>(k), "q, dq and applied must be finite");

  const int p = unknowns.count();
  const Eigen::VectorXd values = parameter_values(truth, unknowns);
  const std::array<double, kMaxUnknowns> all = all_values(truth);
  const JetModel model = jet_model(truth, unknowns, all, /*seed=*/true);

  const Eigen::Matrix4d P0 = options.initial_std.cwiseAbs2().asDiagonal();
  Filter::OutputMatrix H = Filter::OutputMatrix::Zero();
  H(0, 0) = H(1, 1) = 1.0;
  const Filter::OutputCovariance R = noise.angle_variance.asDiagonal();
  const Filter::NoiseCovariance Q = noise.actuator_std.cwiseAbs2().asDiagonal();

  // The covariance term: filters at theta_c -/+ h_c, whose Riccati recursions give dS/dtheta_c.
  std::vector<JetModel> shifted;
  std::vector<Filter> shifted_filters;
  Eigen::VectorXd steps = Eigen::VectorXd::Zero(p);
  if (options.covariance_term) {
    const std::array<bool, kMaxUnknowns> est = estimated(unknowns);
    int c = 0;
    for (int i = 0; i < kMaxUnknowns; ++i) {
      if (!est[i]) continue;
      const double scale = values[c] != 0.0 ? std::abs(values[c]) : 1e-6;
      steps[c] = options.covariance_step * scale;
      for (double sign : {-1.0, 1.0}) {
        std::array<double, kMaxUnknowns> shifted_values = all;
        shifted_values[i] += sign * steps[c];
        shifted.push_back(jet_model(truth, unknowns, shifted_values, /*seed=*/false));
        shifted_filters.emplace_back(1, P0);
      }
      ++c;
    }
  }

  ChainInformation out;
  out.covariance_term = Eigen::MatrixXd::Zero(p, p);
  Filter filter(p, P0);
  Filter::StateMatrix Phi;
  Filter::NoiseGain Gamma;
  Filter::Sensitivity Theta = Filter::Sensitivity::Zero(4, p);
  Filter::Sensitivity no_theta = Filter::Sensitivity::Zero(4, 1);
  std::array<Filter::OutputCovariance, kMaxUnknowns> dS;
  for (std::size_t k = 0; k < n && out.ok; ++k) {
    if (!filter.measure(H, R)) {
      out.ok = false;
      out.message = "the innovation covariance is not positive definite at sample " + std::to_string(k);
      break;
    }
    if (options.covariance_term) {
      for (auto& f : shifted_filters) f.measure(H, R);
      const Filter::OutputCovariance& S = filter.innovation_covariance();
      const Eigen::LLT<Filter::OutputCovariance> llt(S);
      for (int c = 0; c < p; ++c)
        dS[c] = llt.solve((shifted_filters[2 * c + 1].innovation_covariance() -
                           shifted_filters[2 * c].innovation_covariance()) /
                          (2.0 * steps[c]));  // S^-1 dS_c
      for (int i = 0; i < p; ++i)
        for (int j = 0; j < p; ++j) out.covariance_term(i, j) += 0.5 * (dS[i] * dS[j]).trace();
    }
    if (k + 1 == n) break;
    const JetState x1 = one_period(model, q[k], dq[k], applied[k], sample_period, options.substeps);
    jacobians(x1, p, Phi, Gamma, &Theta);
    filter.propagate(Phi, Gamma, Q, Theta);
    for (std::size_t s = 0; s < shifted.size(); ++s) {
      const JetState xs = one_period(shifted[s], q[k], dq[k], applied[k], sample_period, options.substeps);
      jacobians(xs, 1, Phi, Gamma, nullptr);
      shifted_filters[s].propagate(Phi, Gamma, Q, no_theta);
    }
  }
  out.samples = n;
  out.mean_term = filter.information();
  out.bound = bound_of_information(out.mean_term + out.covariance_term, values);
  return out;
}

}  // namespace flgrip::ident
