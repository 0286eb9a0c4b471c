#include "flgrip/sim/verify.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

#include "flgrip/core/random.hpp"
#include "flgrip/model/dynamics.hpp"
#include "flgrip/sim/linear_error.hpp"
#include "flgrip/sim/simulate.hpp"

namespace flgrip::sim {
namespace {

struct RandomStates {
  CounterRng rng;
  std::uint64_t k = 0;
  double uniform(double lo, double hi) { return lo + (hi - lo) * rng.uniform(k++); }
  Vec2 angles() { return Vec2(uniform(-kPi, kPi), uniform(-kPi, kPi)); }
  Vec2 range(double s) { return Vec2(uniform(-s, s), uniform(-s, s)); }
};

CheckResult make(std::string name, std::string what, double residual, double tolerance) {
  return {std::move(name), std::move(what), residual, tolerance,
          std::isfinite(residual) && residual <= tolerance};
}

}  // namespace

std::vector<CheckResult> verify_model(const Scenario& scenario, const VerifyOptions& options) {
  std::vector<CheckResult> out;
  const model::Parameters& p = scenario.plant;
  const model::Model m(p);
  RandomStates rs{CounterRng(options.seed, 0)};
  // Torque scale for relative residuals: the largest gravity torque.
  const double tau_scale = std::abs(m.gravity_torque(model::Trig::of(Vec2::Zero()))[0]) + 1e-300;

  double asym = 0.0, min_eig_ratio = kInf, skew = 0.0, inv_fwd = 0.0, regress = 0.0;
  const model::LumpedVector pi = model::lumped_parameters(p);
  for (int n = 0; n < options.random_states; ++n) {
    const Vec2 q = rs.angles(), dq = rs.range(5.0), ddq = rs.range(20.0);
    const model::Trig t = model::Trig::of(q);
    const Mat2 M = m.mass_matrix(t);
    asym = std::max(asym, std::abs(M(0, 1) - M(1, 0)) / M.norm());
    const Eigen::SelfAdjointEigenSolver<Mat2> eig(M);
    min_eig_ratio = std::min(min_eig_ratio, eig.eigenvalues()[0] / eig.eigenvalues()[1]);
    // dM/dt along dq by central differences; N = dM/dt - 2 C must be skew-symmetric.
    // Scale: p3 |dq|, the size of C's entries (pi[2] = p3).
    const double h = 1e-5;
    const Mat2 dM = (m.mass_matrix(Vec2(q + h * dq)) - m.mass_matrix(Vec2(q - h * dq))) / (2.0 * h);
    const Mat2 N = dM - 2.0 * m.coriolis_matrix(t, dq);
    skew = std::max(skew, (N + N.transpose()).norm() / (pi[2] * dq.norm() + 1e-300));
    const Vec2 tau = m.inverse_dynamics(t, dq, ddq);
    const Vec2 ddq_back = m.forward_dynamics(t, dq, tau);
    inv_fwd = std::max(inv_fwd, (ddq_back - ddq).norm() / ddq.norm());
    const Vec2 tau_y = model::regressor(p.g, p.coulomb_velocity, q, dq, ddq) * pi;
    regress = std::max(regress, (tau_y - tau).norm() / (tau.norm() + tau_scale));
  }
  out.push_back(make("mass_symmetric", "|M12 - M21| / |M| over random q", asym, 1e-15));
  out.push_back(make("mass_positive_definite",
                     "1 - min eigenvalue ratio of M over random q (< 1 means SPD)", 1.0 - min_eig_ratio,
                     1.0 - 1e-12));
  out.push_back(make("skew_symmetry", "|N + N^T| / (p3 |dq|), N = dM/dt - 2C, central differences", skew, 1e-8));
  out.push_back(make("inverse_forward", "|fwd(q, dq, inv(q, dq, ddq)) - ddq| / |ddq|", inv_fwd, 1e-12));
  out.push_back(make("regressor", "|Y(q, dq, ddq) pi - inv(q, dq, ddq)| / |tau|", regress, 1e-13));

  // Energy: zero torque, friction off, 2 s at rtol 1e-12 from the trajectory's start at rest.
  {
    Scenario passive = scenario;
    passive.plant.viscous.setZero();
    passive.plant.coulomb.setZero();
    passive.controller.law = control::ControlLaw::none;
    passive.controller.digital = {};
    passive.initial_offset.setZero();
    SimOptions so;
    so.t_end = 2.0;
    so.rtol = 1e-12;
    so.atol = 1e-14;
    so.output_dt = 1e-3;
    TrajectoryLog log;
    const SimSummary s = simulate(passive, so, &log);
    const model::Model pm(passive.plant);
    double drift = kInf;
    if (s.ok() && !log.rows.empty()) {
      const double e0 = pm.total_energy(log.rows[0].q, log.rows[0].dq);
      const double scale = std::max(std::abs(e0), p.g * (pi[3] + pi[4]) + 1e-300);
      drift = 0.0;
      for (const LogRow& r : log.rows) drift = std::max(drift, std::abs(pm.total_energy(r.q, r.dq) - e0) / scale);
    }
    out.push_back(make("energy_drift", "max |E(t) - E(0)| / E scale, zero torque, 2 s, rtol 1e-12", drift, 1e-9));
  }

  // Closed loop with plant == controller model (exact linearization); the closed form is the
  // trapezoid's, so these checks run on the paper's kind of move.
  if (!scenario.reference.is_trapezoid()) return out;
  for (const control::ControlLaw law : {control::ControlLaw::fl_pd, control::ControlLaw::computed_torque}) {
    Scenario exact = scenario;
    exact.controller.law = law;
    exact.controller.model = exact.plant;
    exact.controller.gains.ki.setZero();
    exact.controller.tau_max = Vec2::Constant(kInf);
    exact.controller.digital = {};
    exact.initial_offset.setZero();
    SimOptions so;
    so.t_end = exact.reference.Tf() + 2.0;
    so.rtol = 1e-10;
    so.atol = 1e-12;
    so.output_dt = 1e-3;
    TrajectoryLog log;
    const SimSummary s = simulate(exact, so, &log);
    double worst = s.ok() ? 0.0 : kInf;
    for (const LogRow& r : log.rows)
      for (int i = 0; i < 2; ++i) {
        const double expected = law == control::ControlLaw::fl_pd
            ? linear_error(exact.reference.joint(i), exact.controller.gains.kp[i],
                           exact.controller.gains.kd[i], r.t)
            : 0.0;
        worst = std::max(worst, std::abs(r.e[i] - expected));
      }
    if (law == control::ControlLaw::fl_pd)
      out.push_back(make("fl_pd_closed_form", "max |e_sim - e_closed_form| [rad], plant == model, rtol 1e-10", worst, 1e-9));
    else
      out.push_back(make("computed_torque_exact", "max |e| [rad], computed torque, plant == model, rtol 1e-10", worst, 1e-9));
  }
  return out;
}

}  // namespace flgrip::sim
