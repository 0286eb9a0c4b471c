// What the rig's measurement chain allows: the linearized-chain Cramer-Rao bound
// (ident/chain_bound.hpp) of the identification study's designed experiment, for 1 to 10 periods,
// against today's continuous chain and today's torque-noise bound; the quantization chatter of the
// held command; which noise dominates; the experiment length and the encoder that bring every
// parameter to a bound std <= 1/3 %. Prints the figures of docs/identification.md, "What the
// measurement chain allows". Not a test: run by hand,
//   build/flgrip identify studies/identification.ini --out DIR
//   build/chain_bound_spike studies/identification.ini DIR/excitation.ini
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include "flgrip/cli/study_file.hpp"
#include "flgrip/core/types.hpp"
#include "flgrip/ident/chain_bound.hpp"
#include "flgrip/ident/cramer_rao.hpp"
#include "flgrip/ident/nonlinear_ls.hpp"
#include "flgrip/sim/simulate.hpp"

namespace {

using namespace flgrip;

// The rig of issue 12.
constexpr double kTs = 1e-3;                   // controller period [s]
constexpr int kDelay = 1;                      // samples
constexpr double kEncoderCounts = 4096.0;      // per turn
constexpr double kActuatorStd = 2e-5;          // [N m] per joint, held per interval
constexpr double kTodayAngleStdDeg = 1e-4;     // today's continuous chain
constexpr double kTarget = 1.0 / 300.0;        // relative bound std giving 3 std <= 1 %
constexpr int kMaxPeriods = 10;

struct Series {
  std::vector<Vec2> q, dq, ddq, tau;
};

Series run(sim::Scenario scenario, const sim::SimOptions& base, const control::DigitalOptions& digital, double t_end) {
  scenario.controller.digital = digital;
  sim::SimOptions o = base;
  o.t_end = t_end;
  o.output_dt = kTs;
  sim::TrajectoryLog log;
  const sim::SimSummary s = sim::simulate(scenario, o, &log);
  if (!s.ok()) throw std::runtime_error("simulation failed: " + s.message);
  Series r;
  for (const sim::LogRow& row : log.rows) {
    r.q.push_back(row.q);
    r.dq.push_back(row.dq);
    r.ddq.push_back(row.ddq);
    r.tau.push_back(row.tau);  // digital: the torque held over [t_k, t_(k+1)) (simulate.cpp)
  }
  return r;
}

control::DigitalOptions rig_controller(double encoder_resolution) {
  control::DigitalOptions d;
  d.sample_period = kTs;
  d.delay_samples = kDelay;
  d.encoder_resolution = encoder_resolution;
  d.velocity = control::VelocityEstimate::difference;
  return d;
}

struct Context {
  model::Parameters truth;
  ident::Unknowns unknowns;
  std::size_t per_period = 0;  // samples per period
};

/// Relative std [%] of the bound; NaN when singular.
Eigen::VectorXd percent(const ident::CramerRaoBound& b) {
  if (b.singular()) return Eigen::VectorXd::Constant(b.scale.size(), std::nan(""));
  return 100.0 * b.relative_variances().cwiseSqrt();
}

ident::ChainInformation chain(const Context& c, const Series& s, int periods, const ident::ChainNoise& noise,
                              const ident::ChainBoundOptions& options = {}) {
  const std::size_t rows = static_cast<std::size_t>(periods) * c.per_period + 1;
  const std::span<const Vec2> q(s.q.data(), rows), dq(s.dq.data(), rows), tau(s.tau.data(), rows);
  return ident::chain_information(c.truth, c.unknowns, kTs, q, dq, tau, noise, options);
}

Eigen::VectorXd torque_only(const Context& c, const Series& s, int periods) {
  const std::size_t rows = static_cast<std::size_t>(periods) * c.per_period + 1;
  ident::FisherInformation f(c.truth, c.unknowns, Vec2::Constant(kActuatorStd));
  for (std::size_t k = 0; k < rows; ++k) f.add(s.q[k], s.dq[k], s.ddq[k]);
  return percent(f.bound());
}

void row(const char* what, int periods, const Eigen::VectorXd& v) {
  std::printf("| %-44s | %2d |", what, periods);
  for (Eigen::Index i = 0; i < v.size(); ++i) std::printf(" %7.3f |", v[i]);
  std::printf(" %7.3f |\n", v.maxCoeff());
}

int spike(const std::string& study_file, const std::string& excitation_file) {
  const cli::po::variables_map none;
  cli::SimulationStudy study = cli::load_study(study_file, none, cli::StudyKind::identification);
  const cli::SimulationStudy excitation = cli::load_study(excitation_file, none, cli::StudyKind::simulation);
  study.scenario.reference = excitation.scenario.reference;
  if (!study.scenario.reference.is_fourier()) throw std::runtime_error(excitation_file + ": not a Fourier excitation");
  const double period = study.scenario.reference.fourier().period();

  Context c;
  c.truth = study.scenario.plant;
  c.unknowns = study.identification.options.unknowns;
  c.per_period = static_cast<std::size_t>(std::llround(period / kTs));
  const double r = 2.0 * kPi / kEncoderCounts;
  const double t_end = kMaxPeriods * period;
  const std::vector<std::string> names = ident::parameter_names(c.unknowns);

  const Series rig = run(study.scenario, study.sim, rig_controller(r), t_end);
  const Series rig_exact = run(study.scenario, study.sim, rig_controller(0.0), t_end);
  const Series continuous = run(study.scenario, study.sim, control::DigitalOptions{}, t_end);
  // Continuous control: the torque varies over an interval; its mean is the trapezoid of the ends.
  Series continuous_held = continuous;
  for (std::size_t k = 0; k + 1 < continuous.tau.size(); ++k)
    continuous_held.tau[k] = 0.5 * (continuous.tau[k] + continuous.tau[k + 1]);

  const ident::ChainNoise rig_noise = ident::ChainNoise::of(r, Vec2::Zero(), Vec2::Constant(kActuatorStd));
  const ident::ChainNoise today_noise =
      ident::ChainNoise::of(0.0, Vec2::Constant(deg_to_rad(kTodayAngleStdDeg)), Vec2::Constant(kActuatorStd));
  ident::ChainNoise no_quantization = rig_noise, no_actuator = rig_noise;
  no_quantization.angle_variance.setZero();
  no_actuator.actuator_std.setZero();

  std::printf("Experiment: %s with %s, period %.3g s, %zu samples per period at Ts = %g s\n", study_file.c_str(),
              excitation_file.c_str(), period, c.per_period, kTs);
  std::printf("Rig: digital controller, delay %d sample, encoder %.0f counts (r = %.9g deg), actuator noise %g N m\n",
              kDelay, kEncoderCounts, rad_to_deg(r), kActuatorStd);
  std::printf("Every period continues the periodic excitation; nothing is dropped (the first period's\n"
              "transient is included).\n\n");

  std::printf("## Bound relative std [%%]\n\n| %-44s | n  |", "chain (noise)");
  for (const std::string& n : names) std::printf(" %7s |", n.c_str());
  std::printf("     max |\n|---|---|");
  for (std::size_t i = 0; i <= names.size(); ++i) std::printf("---|");
  std::printf("\n");
  for (int n : {1, 2, 3, 5, 7, 10}) {
    row("rig: 4096 counts, 1 kHz hold, delay 1", n, percent(chain(c, rig, n, rig_noise).bound));
    row("today's chain: 1e-4 deg, continuous", n, percent(chain(c, continuous_held, n, today_noise).bound));
    row("today's torque-only bound (2e-5 N m)", n, torque_only(c, continuous, n));
  }
  std::printf("\n## Which noise dominates (rig trajectory) [%%]\n\n");
  for (int n : {1, 10}) {
    row("rig, both", n, percent(chain(c, rig, n, rig_noise).bound));
    row("rig, quantization off (actuator only)", n, percent(chain(c, rig, n, no_quantization).bound));
    row("rig, actuator noise off (quantization only)", n, percent(chain(c, rig, n, no_actuator).bound));
    row("torque-only bound on the rig trajectory", n, torque_only(c, rig, n));
    row("torque-only bound, same loop with exact angles", n, torque_only(c, rig_exact, n));
  }
  {
    // The bound is close to proportional to the actuator noise: the std that one period needs.
    const double worst = percent(chain(c, rig, 1, rig_noise).bound).maxCoeff();
    ident::ChainNoise quieter = rig_noise;
    quieter.actuator_std *= 100.0 * kTarget / worst;
    std::printf("\nActuator noise %.2g N m: largest std %.3f %% in 1 period (rig)\n", quieter.actuator_std[0],
                percent(chain(c, rig, 1, quieter).bound).maxCoeff());
    ident::ChainBoundOptions two, four;
    two.substeps = 2;
    four.substeps = 4;
    std::printf("RK4 sub-steps 1 / 2 / 4: largest std %.6f / %.6f / %.6f %% (1 period, rig)\n", worst,
                percent(chain(c, rig, 1, rig_noise, two).bound).maxCoeff(),
                percent(chain(c, rig, 1, rig_noise, four).bound).maxCoeff());
  }

  // The covariance term, measured.
  {
    ident::ChainBoundOptions o;
    o.covariance_term = true;
    const ident::ChainInformation with = chain(c, rig, 1, rig_noise, o);
    const Eigen::VectorXd d = with.mean_term.diagonal().cwiseSqrt().cwiseInverse();
    const double size = (d.asDiagonal() * with.covariance_term * d.asDiagonal()).cwiseAbs().maxCoeff();
    const Eigen::VectorXd a = percent(with.bound), b = percent(ident::bound_of_information(with.mean_term,
                                                                                           ident::parameter_values(c.truth, c.unknowns)));
    std::printf("\nCovariance term (1 period, rig): largest entry %.2g of the mean term's diagonal; changes the "
                "bound std by at most %.2g %% of itself\n",
                size, 100.0 * (a.array() / b.array() - 1.0).abs().maxCoeff());
  }

  // Quantization chatter of the held command: rig command minus the same loop with exact angles.
  {
    std::printf("\n## Quantization chatter of the held command (first period)\n\n");
    for (int j = 0; j < 2; ++j) {
      double sum = 0.0, sum2 = 0.0, peak = 0.0;
      for (std::size_t k = 0; k < c.per_period; ++k) {
        const double e = rig.tau[k][j] - rig_exact.tau[k][j];
        sum += e;
        sum2 += e * e;
        peak = std::max(peak, std::abs(e));
      }
      const double m = sum / c.per_period, sd = std::sqrt(std::max(0.0, sum2 / c.per_period - m * m));
      std::printf("joint %d: std %.3g mN m, peak %.3g mN m (%.0f times the actuator noise std)\n", j + 1, 1e3 * sd,
                  1e3 * peak, sd / kActuatorStd);
    }
  }

  // The length for every bound std <= 1/3 %.
  std::printf("\n## Experiment length for every bound std <= %.3f %%\n\n", 100.0 * kTarget);
  int needed = 0;
  double worst10 = 0.0;
  for (int n = 1; n <= kMaxPeriods; ++n) {
    const double worst = percent(chain(c, rig, n, rig_noise).bound).maxCoeff();
    std::printf("%2d periods (%5.0f s): largest std %.3f %%\n", n, n * period, worst);
    if (needed == 0 && worst <= 100.0 * kTarget) needed = n;
    if (n == kMaxPeriods) worst10 = worst;
  }
  if (needed > 0) std::printf("-> %d periods (%.0f s) suffice on the rig\n", needed, needed * period);
  else
    std::printf("-> none up to %d periods; by the information's linear growth about %.0f periods would\n", kMaxPeriods,
                std::ceil(kMaxPeriods * std::pow(worst10 / (100.0 * kTarget), 2)));

  std::printf("\n## Encoder that reaches it (same controller, 1 and %d periods)\n\n", std::max(needed, 1));
  for (int bits = 12; bits <= 20; bits += 2) {
    const double rb = 2.0 * kPi / std::ldexp(1.0, bits);
    const Series s = run(study.scenario, study.sim, rig_controller(rb), std::max(needed, 1) * period);
    const ident::ChainNoise nb = ident::ChainNoise::of(rb, Vec2::Zero(), Vec2::Constant(kActuatorStd));
    const double w1 = percent(chain(c, s, 1, nb).bound).maxCoeff();
    std::printf("%2d bits: largest std %.3f %% in 1 period", bits, w1);
    if (needed > 1) std::printf(", %.3f %% in %d periods", percent(chain(c, s, needed, nb).bound).maxCoeff(), needed);
    std::printf("\n");
  }

  const auto t0 = std::chrono::steady_clock::now();
  const ident::ChainInformation timed = chain(c, rig, kMaxPeriods, rig_noise);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("\nchain_information on %zu readings: %.3f s\n", timed.samples, wall);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: %s STUDY.ini EXCITATION.ini (the excitation.ini of `flgrip identify STUDY.ini`)\n",
                 argv[0]);
    return 2;
  }
  try {
    return spike(argv[1], argv[2]);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 2;
  }
}
