#include "flgrip/ident/excitation.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <exception>
#include <string>
#include <vector>

#include <Eigen/Eigenvalues>
#include <nlopt.hpp>

#include "flgrip/core/error.hpp"
#include "flgrip/core/nlopt_driver.hpp"
#include "flgrip/ident/cramer_rao.hpp"
#include "flgrip/ident/nonlinear_ls.hpp"
#include "flgrip/model/dynamics.hpp"

namespace flgrip::ident {
namespace {

constexpr double kFeasibilityTolerance = 1e-9;  // relative violation still called feasible
constexpr double kSingularCriterion = 1e3;    // criterion of a singular information (log scale)
constexpr int kNumConstraints = 8;            // per joint: q upper, q lower, |dq|, |tau|
constexpr int kScaleBisections = 40;
constexpr int kMinRestartBudget = 20;          // evaluations worth a COBYLA restart
constexpr int kMaxRestarts = 50;
constexpr double kRestartImprovement = 1e-6;  // criterion gain [log units] that earns another

/// The predicted accuracy and its summaries from the Cramer-Rao bound (cramer_rao.hpp) of
/// `num_samples` samples: infinite stds when the information is singular.
PredictedAccuracy accuracy_of(const CramerRaoBound& bound, const std::vector<std::string>& names, int num_samples) {
  const Eigen::Index p = bound.scale.size();
  PredictedAccuracy out;
  out.names = names;
  out.num_samples = num_samples;
  out.std = Eigen::VectorXd::Constant(p, kInf);
  out.relative_std = Eigen::VectorXd::Constant(p, kInf);
  if (bound.singular()) return out;
  const Eigen::VectorXd& lambda = bound.eigenvalues;  // ascending
  const Eigen::VectorXd rel_var = bound.relative_variances();
  out.relative_std = rel_var.cwiseSqrt();
  out.std = out.relative_std.cwiseProduct(bound.scale);
  out.max_relative_std = out.relative_std.maxCoeff();
  out.log_det_information = lambda.array().log().sum();
  out.condition_number = lambda[p - 1] / lambda[0];
  return out;
}

double criterion_of(const PredictedAccuracy& a, DesignCriterion criterion) {
  const double v = criterion == DesignCriterion::max_relative_std ? std::log(a.max_relative_std)
                                                                  : -a.log_det_information;
  return std::isfinite(v) ? v : kSingularCriterion;
}

/// Signed largest relative violation of the limits along the periodic `f` over one period (<= 0
/// when feasible): the independent check, by FourierTrajectory::at on t = k dt for k = -1 ..
/// ceil(period / dt) + 1. Each discrete local maximum of a limit ratio is refined by the vertex of
/// the parabola through it and its neighbours, so that a peak between grid points is not missed
/// (error O(dt^3) instead of O(dt^2)).
double limit_violation(const trajectory::FourierTrajectory& f, const model::Model& model,
                       const ExcitationLimits& limits, double dt) {
  const auto steps = static_cast<long>(std::ceil(f.period() / dt - 1e-9));
  const Vec2 range = limits.q_max - limits.q_min;
  std::array<double, kNumConstraints> v{}, v1{}, v2{};  // at k, k - 1, k - 2
  double worst = -kInf;
  for (long k = -1; k <= steps + 1; ++k) {
    const trajectory::Reference r = f.at(static_cast<double>(k) * dt);
    const Vec2 tau = model.inverse_dynamics(r.q, r.dq, r.ddq);
    if (!all_finite(r.q) || !all_finite(r.dq) || !all_finite(tau)) return kInf;
    for (int j = 0; j < 2; ++j) {
      v[4 * j + 0] = (r.q[j] - limits.q_max[j]) / range[j];
      v[4 * j + 1] = (limits.q_min[j] - r.q[j]) / range[j];
      v[4 * j + 2] = std::abs(r.dq[j]) / limits.dq_max[j] - 1.0;
      v[4 * j + 3] = std::abs(tau[j]) / limits.tau_max[j] - 1.0;
    }
    for (int c = 0; c < kNumConstraints; ++c) {
      worst = std::max(worst, v[c]);
      const double curvature = 2.0 * v1[c] - v2[c] - v[c];
      if (k >= 1 && v1[c] >= v2[c] && v1[c] >= v[c] && curvature > 0.0) {
        const double slope = v[c] - v2[c];
        worst = std::max(worst, v1[c] + slope * slope / (8.0 * curvature));
      }
    }
    v2 = v1;
    v1 = v;
  }
  return worst;
}

trajectory::FourierTrajectory scaled(const trajectory::FourierTrajectory& f, double scale) {
  auto a = f.a(), b = f.b();
  for (int l = 0; l < f.harmonics(); ++l) {
    a[l] *= scale;
    b[l] *= scale;
  }
  return trajectory::FourierTrajectory::make(f.q0(), f.base_frequency(), f.harmonics(), a, b);
}

/// The largest scale in [0, 1] (by bisection, assuming the feasible scales form an interval
/// containing 0) at which `f` meets the limits on the fine grid; negative if even scale 0 (rest
/// at q0) violates them.
double feasible_scale(const trajectory::FourierTrajectory& f, const model::Model& model,
                      const ExcitationLimits& limits, double dt) {
  const auto violation = [&](double scale) {
    return limit_violation(scaled(f, scale), model, limits, dt);
  };
  if (violation(1.0) <= kFeasibilityTolerance) return 1.0;
  if (violation(0.0) > kFeasibilityTolerance) return -1.0;
  double lo = 0.0, hi = 1.0;  // scaled down: aim at no violation at all
  for (int i = 0; i < kScaleBisections; ++i) {
    const double mid = 0.5 * (lo + hi);
    (violation(mid) <= 0.0 ? lo : hi) = mid;
  }
  return lo;
}

/// Criterion and constraints of a decision vector x (coefficients over scale()), evaluated from
/// precomputed sin/cos tables; remembers the last x (NLopt asks for the objective and the
/// constraints at the same point) and the best feasible x seen.
class Evaluator {
 public:
  Evaluator(const model::Parameters& nominal, const Unknowns& unknowns, const NoiseModel& noise,
            const ExcitationLimits& limits, const ExcitationDesignOptions& options)
      : model_(nominal),
        information_(nominal, unknowns, noise.tau_std),
        names_(parameter_names(unknowns)),
        limits_(limits),
        criterion_(options.criterion),
        L_(options.harmonics),
        w_(2.0 * kPi * options.base_frequency),
        q0_(0.5 * (limits.q_min + limits.q_max)) {
    const double period = 1.0 / options.base_frequency;
    // Information samples as in predict_accuracy; constraint grid t = 0, grid_dt, ..., period.
    std::vector<double> sample_times, grid_times;
    const auto n_samples = static_cast<int>(std::llround(period * options.sample_rate));
    for (int k = 0; k < n_samples; ++k) sample_times.push_back(k / options.sample_rate);
    const auto n_grid = static_cast<long>(std::ceil(period / options.grid_dt - 1e-9));
    for (long k = 0; k <= n_grid; ++k) {
      grid_times.push_back(std::min(period, static_cast<double>(k) * options.grid_dt));
    }
    tabulate(sample_times, sample_sin_, sample_cos_);
    tabulate(grid_times, grid_sin_, grid_cos_);
  }

  int size() const { return 4 * L_; }
  int evaluations() const { return evaluations_; }

  /// The coefficients of x as a trajectory.
  trajectory::FourierTrajectory trajectory_of(const std::vector<double>& x) const {
    auto a = trajectory::FourierTrajectory::zero_coefficients();
    auto b = a;
    for (int j = 0; j < 2; ++j) {
      for (int l = 0; l < L_; ++l) {
        a[l][j] = x[index(j, l)] * scale(j, l);
        b[l][j] = x[index(j, l) + 1] * scale(j, l);
      }
    }
    return trajectory::FourierTrajectory::make(q0_, w_ / (2.0 * kPi), L_, a, b);
  }
  std::vector<double> x_of(const trajectory::FourierTrajectory& f) const {
    std::vector<double> x(size());
    for (int j = 0; j < 2; ++j) {
      for (int l = 0; l < L_; ++l) {
        x[index(j, l)] = f.a()[l][j] / scale(j, l);
        x[index(j, l) + 1] = f.b()[l][j] / scale(j, l);
      }
    }
    return x;
  }

  double objective(const double* x) {
    evaluate(x);
    return objective_;
  }
  const std::array<double, kNumConstraints>& constraints(const double* x) {
    evaluate(x);
    return constraints_;
  }

  bool has_best() const { return !best_x_.empty(); }
  const std::vector<double>& best_x() const { return best_x_; }
  double best_objective() const { return best_objective_; }

 private:
  int index(int joint, int l) const { return 2 * (joint * L_ + l); }
  /// Scale of a_il, b_il (l 0-based) [rad/s]: the smaller of dq_max_i and r_i w (l + 1), the
  /// amplitude at which harmonic l alone reaches the velocity limit or spans the half range r_i.
  double scale(int joint, int l) const {
    const double r = 0.5 * (limits_.q_max[joint] - limits_.q_min[joint]);
    return std::min(limits_.dq_max[joint], r * w_ * (l + 1));
  }

  void tabulate(const std::vector<double>& times, Eigen::MatrixXd& s, Eigen::MatrixXd& c) const {
    const auto n = static_cast<Eigen::Index>(times.size());
    s.resize(n, L_);
    c.resize(n, L_);
    for (Eigen::Index k = 0; k < n; ++k) {
      for (int l = 1; l <= L_; ++l) {
        s(k, l - 1) = std::sin(w_ * l * times[k]);
        c(k, l - 1) = std::cos(w_ * l * times[k]);
      }
    }
  }

  /// q, dq, ddq at row k of a table (fourier.hpp formula).
  void reference_at(const Eigen::MatrixXd& s, const Eigen::MatrixXd& c, Eigen::Index k,
                    const double* x, Vec2& q, Vec2& dq, Vec2& ddq) const {
    q = q0_;
    dq.setZero();
    ddq.setZero();
    for (int l = 1; l <= L_; ++l) {
      const double wl = w_ * l, sk = s(k, l - 1), ck = c(k, l - 1);
      for (int j = 0; j < 2; ++j) {
        const double a = x[index(j, l - 1)] * scale(j, l - 1);
        const double b = x[index(j, l - 1) + 1] * scale(j, l - 1);
        q[j] += (a * sk - b * (ck - 1.0)) / wl;
        dq[j] += a * ck + b * sk;
        ddq[j] += wl * (b * ck - a * sk);
      }
    }
  }

  void evaluate(const double* x) {
    if (!last_x_.empty() && std::equal(last_x_.begin(), last_x_.end(), x)) return;
    last_x_.assign(x, x + size());
    ++evaluations_;
    Vec2 q, dq, ddq;
    information_.clear();
    for (Eigen::Index k = 0; k < sample_sin_.rows(); ++k) {
      reference_at(sample_sin_, sample_cos_, k, x, q, dq, ddq);
      information_.add(q, dq, ddq);
    }
    objective_ = criterion_of(accuracy_of(information_.bound(), names_, static_cast<int>(sample_sin_.rows())), criterion_);

    const Vec2 range = limits_.q_max - limits_.q_min;
    constraints_.fill(-kInf);
    for (Eigen::Index k = 0; k < grid_sin_.rows(); ++k) {
      reference_at(grid_sin_, grid_cos_, k, x, q, dq, ddq);
      const Vec2 tau = model_.inverse_dynamics(q, dq, ddq);
      for (int j = 0; j < 2; ++j) {
        double* c = &constraints_[4 * j];
        c[0] = std::max(c[0], (q[j] - limits_.q_max[j]) / range[j]);
        c[1] = std::max(c[1], (limits_.q_min[j] - q[j]) / range[j]);
        c[2] = std::max(c[2], std::abs(dq[j]) / limits_.dq_max[j] - 1.0);
        c[3] = std::max(c[3], std::abs(tau[j]) / limits_.tau_max[j] - 1.0);
      }
    }
    const double worst = *std::max_element(constraints_.begin(), constraints_.end());
    if (worst <= 0.0 && std::isfinite(objective_) &&
        (best_x_.empty() || objective_ < best_objective_)) {
      best_x_ = last_x_;
      best_objective_ = objective_;
    }
  }

  model::Model model_;
  FisherInformation information_;
  std::vector<std::string> names_;
  ExcitationLimits limits_;
  DesignCriterion criterion_;
  int L_;
  double w_;
  Vec2 q0_;
  Eigen::MatrixXd sample_sin_, sample_cos_, grid_sin_, grid_cos_;

  std::vector<double> last_x_;
  double objective_ = kInf;
  std::array<double, kNumConstraints> constraints_{};
  int evaluations_ = 0;
  std::vector<double> best_x_;
  double best_objective_ = kInf;
};

/// Runs one NLopt phase from x (updated in place) through the one NloptDriver (a callback's
/// exception stops the phase with its message); returns its stopping reason. Exceptions from
/// NLopt are outcomes here: roundoff_limited usually means the point is fine.
std::string run_phase(nlopt::algorithm algorithm, Evaluator& ev, std::vector<double>& x,
                      int max_evaluations) {
  NloptDriver driver([&ev](const double* u, double*) { return ev.objective(u); },
                     [&ev](const double* u, double* c, double*) {
                       const auto& values = ev.constraints(u);
                       std::copy(values.begin(), values.end(), c);
                     });
  nlopt::opt opt(algorithm, static_cast<unsigned>(ev.size()));
  opt.set_lower_bounds(std::vector<double>(x.size(), -1.0));
  opt.set_upper_bounds(std::vector<double>(x.size(), 1.0));
  driver.set_min_objective(opt);
  driver.add_inequality_constraints(opt, std::vector<double>(kNumConstraints, 0.0));
  opt.set_maxeval(max_evaluations);
  opt.set_xtol_rel(1e-7);
  opt.set_ftol_abs(1e-10);
  if (algorithm == nlopt::LN_COBYLA) opt.set_initial_step(0.05);
  double f = 0.0;
  const NloptOutcome outcome = driver.run(opt, x, f);
  switch (outcome.stop) {
    case NloptOutcome::Stop::result: return nlopt_result_name(outcome.result);
    case NloptOutcome::Stop::roundoff_limited: return "roundoff_limited";
    case NloptOutcome::Stop::callback_failed:
    case NloptOutcome::Stop::forced_stop: return "forced_stop: " + outcome.message;
    case NloptOutcome::Stop::error: return "nlopt error: " + outcome.message;
  }
  return "?";
}

}  // namespace

void ExcitationLimits::validate(std::string_view where) const {
  for (int j = 0; j < 2; ++j) {
    const std::string i = j == 0 ? "[0]" : "[1]";
    require(std::isfinite(q_min[j]), where, "q_min" + i, q_min[j], "must be finite [rad]");
    require(std::isfinite(q_max[j]) && q_max[j] > q_min[j], where, "q_max" + i, q_max[j],
            "must be finite and > q_min" + i + " = " + format_number(q_min[j]) + " [rad]");
    require(std::isfinite(dq_max[j]) && dq_max[j] > 0.0, where, "dq_max" + i, dq_max[j],
            "must be finite and > 0 [rad/s]");
    require(!std::isnan(tau_max[j]) && tau_max[j] > 0.0, where, "tau_max" + i, tau_max[j],
            "must be > 0 [N m] (inf = no limit)");
  }
}

std::string_view to_string(DesignCriterion criterion) {
  return enum_name(kDesignCriterionNames, criterion, "unknown");
}

DesignCriterion parse_design_criterion(std::string_view text, std::string_view where) {
  return parse_enum(kDesignCriterionNames, text, where, "criterion");
}

void ExcitationDesignOptions::validate(std::string_view where) const {
  require(harmonics >= 1 && harmonics <= trajectory::kMaxHarmonics, where, "harmonics", harmonics,
          "must be an integer in [1, " + std::to_string(trajectory::kMaxHarmonics) + "]");
  require(std::isfinite(base_frequency) && base_frequency > 0.0, where, "base_frequency",
          base_frequency, "must be finite and > 0 [Hz]");
  require(max_evaluations >= 10, where, "max_evaluations", max_evaluations, "must be >= 10");
  require(global_fraction >= 0.0 && global_fraction <= 0.9, where, "global_fraction",
          global_fraction, "must be in [0, 0.9]");
  const double top = base_frequency * harmonics;  // highest harmonic [Hz]
  require(std::isfinite(grid_dt) && grid_dt > 0.0 && grid_dt <= 1.0 / (8.0 * top), where,
          "grid_dt", grid_dt,
          "must be > 0 and <= 1 / (8 base_frequency harmonics) = " +
              format_number(1.0 / (8.0 * top)) + " s");
  require(std::isfinite(sample_rate) && sample_rate >= 4.0 * top, where, "sample_rate",
          sample_rate,
          "must be finite and >= 4 base_frequency harmonics = " + format_number(4.0 * top) +
              " Hz");
  require(std::isfinite(recheck_dt) && recheck_dt > 0.0, where, "recheck_dt", recheck_dt,
          "must be finite and > 0 [s]");
}

PredictedAccuracy predict_accuracy(const trajectory::Trajectory& reference,
                                   const model::Parameters& nominal, const Unknowns& unknowns,
                                   const NoiseModel& noise, double sample_rate, double duration) {
  constexpr std::string_view kWhere = "predict_accuracy";
  nominal.validate(std::string(kWhere) + ": nominal");
  noise.validate(kWhere);
  require(std::isfinite(sample_rate) && sample_rate > 0.0, kWhere, "sample_rate", sample_rate,
          "must be finite and > 0 [Hz]");
  require(std::isfinite(duration) && duration > 0.0, kWhere, "duration", duration,
          "must be finite and > 0 [s]");
  const long long n = std::llround(duration * sample_rate);
  require(2 * n > unknowns.count(), kWhere, "duration", duration,
          "must give more residuals (2 per sample at sample_rate) than unknowns (" +
              std::to_string(unknowns.count()) + ")");

  FisherInformation information(nominal, unknowns, noise.tau_std);
  for (long long k = 0; k < n; ++k) {
    const trajectory::Reference r = reference.at(static_cast<double>(k) / sample_rate);
    information.add(r.q, r.dq, r.ddq);
  }
  return accuracy_of(information.bound(), parameter_names(unknowns), static_cast<int>(n));
}

trajectory::FourierTrajectory hand_picked_excitation(const ExcitationLimits& limits,
                                                     double base_frequency, int harmonics) {
  constexpr std::string_view kWhere = "hand_picked_excitation";
  limits.validate(kWhere);
  require(std::isfinite(base_frequency) && base_frequency > 0.0, kWhere, "base_frequency",
          base_frequency, "must be finite and > 0 [Hz]");
  require(harmonics >= 1 && harmonics <= trajectory::kMaxHarmonics, kWhere, "harmonics",
          harmonics,
          "must be an integer in [1, " + std::to_string(trajectory::kMaxHarmonics) + "]");
  constexpr double kPrimary = 0.4, kSecondary = 0.2, kVelocityShare = 0.5;
  const double w = 2.0 * kPi * base_frequency;
  const Vec2 q0 = 0.5 * (limits.q_min + limits.q_max);
  const Vec2 r = 0.5 * (limits.q_max - limits.q_min);
  auto a = trajectory::FourierTrajectory::zero_coefficients();
  const auto b = a;
  // Position amplitude A of sin(w l t) is a = A w l (fourier.hpp).
  const auto add = [&](int joint, int l, double amplitude) { a[l - 1][joint] += amplitude * w * l; };
  add(0, 1, kPrimary * r[0]);
  add(0, std::min(3, harmonics), kSecondary * r[0]);
  add(1, std::min(2, harmonics), kPrimary * r[1]);
  add(1, 1, -kSecondary * r[1]);
  for (int j = 0; j < 2; ++j) {
    double peak = 0.0;  // bound on |dq_j|: sum_l |a_jl|
    for (int l = 0; l < harmonics; ++l) peak += std::abs(a[l][j]);
    const double cap = kVelocityShare * limits.dq_max[j];
    if (peak > cap) {
      for (int l = 0; l < harmonics; ++l) a[l][j] *= cap / peak;
    }
  }
  return trajectory::FourierTrajectory::make(q0, base_frequency, harmonics, a, b, kWhere);
}

ExcitationDesign design_excitation(const model::Parameters& nominal, const Unknowns& unknowns,
                                   const NoiseModel& noise, const ExcitationLimits& limits,
                                   const ExcitationDesignOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  constexpr std::string_view kWhere = "design_excitation";
  nominal.validate(std::string(kWhere) + ": nominal");
  noise.validate(kWhere);
  limits.validate(kWhere);
  options.validate(kWhere);

  const model::Model model(nominal);
  const double period = 1.0 / options.base_frequency;
  const auto predict = [&](const trajectory::FourierTrajectory& f) {
    return predict_accuracy(f, nominal, unknowns, noise, options.sample_rate, period);
  };
  const auto elapsed = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };

  ExcitationDesign out;
  const trajectory::FourierTrajectory hand =
      hand_picked_excitation(limits, options.base_frequency, options.harmonics);
  out.start_scale = feasible_scale(hand, model, limits, options.recheck_dt);
  if (out.start_scale < 0.0) {
    // Even resting at the midpoint breaks a limit (gravity there exceeds tau_max).
    out.excitation = scaled(hand, 0.0);
    out.max_violation =
        std::max(0.0, limit_violation(out.excitation, model, limits, options.recheck_dt));
    out.feasible = false;
    out.algorithm = "none";
    out.stopping_reason = "limits infeasible: resting at the midpoint of [q_min, q_max] violates "
                          "them (relative violation " + format_number(out.max_violation) + ")";
    out.time_s = elapsed();
    return out;
  }
  const trajectory::FourierTrajectory start = scaled(hand, out.start_scale);
  out.start_predicted = predict(start);
  out.start_criterion_value = criterion_of(out.start_predicted, options.criterion);

  Evaluator ev(nominal, unknowns, noise, limits, options);
  std::vector<double> x = ev.x_of(start);
  ev.objective(x.data());  // the start is feasible: the fallback best point
  std::string reasons;
  const int global_budget = static_cast<int>(options.global_fraction * options.max_evaluations);
  if (global_budget > 0) {
    nlopt::srand(options.seed);
    out.algorithm = "GN_ISRES+LN_COBYLA";
    reasons = "GN_ISRES: " + run_phase(nlopt::GN_ISRES, ev, x, global_budget) + "; ";
    if (ev.has_best()) x = ev.best_x();
  } else {
    out.algorithm = "LN_COBYLA";
  }
  // COBYLA's trust radius only shrinks, and on these max-over-grid constraints it often stalls
  // early: restart it from the best feasible point (fresh radius) while it still improves.
  int restarts = 0;
  std::string last_reason;
  while (true) {
    const int budget = options.max_evaluations - ev.evaluations();
    if (budget < kMinRestartBudget || restarts >= kMaxRestarts) break;
    const double before = ev.best_objective();
    last_reason = run_phase(nlopt::LN_COBYLA, ev, x, budget);
    ++restarts;
    if (ev.has_best()) x = ev.best_x();
    if (last_reason.rfind("forced_stop", 0) == 0 || last_reason.rfind("nlopt error", 0) == 0 ||
        !(ev.best_objective() < before - kRestartImprovement)) {
      break;
    }
  }
  reasons += "LN_COBYLA: " + std::to_string(restarts) + " run(s), last " + last_reason;
  out.evaluations = ev.evaluations();

  // COBYLA may stop at a slightly infeasible point: take the best feasible one evaluated.
  trajectory::FourierTrajectory design = ev.has_best() ? ev.trajectory_of(ev.best_x()) : start;
  // Independent re-check on the fine grid; a peak between optimizer grid points is repaired by
  // scaling the coefficients down.
  const double repair = feasible_scale(design, model, limits, options.recheck_dt);
  if (repair < 1.0) {
    reasons += "; scaled by " + format_number(repair) + " to meet the limits on the " +
               format_number(options.recheck_dt) + " s grid";
    design = scaled(design, std::max(0.0, repair));
  }
  PredictedAccuracy predicted = predict(design);
  double value = criterion_of(predicted, options.criterion);
  if (value > out.start_criterion_value) {
    reasons += "; no better than the start, which is returned";
    design = start;
    predicted = out.start_predicted;
    value = out.start_criterion_value;
  }
  out.excitation = design;
  out.predicted = predicted;
  out.criterion_value = value;
  out.max_violation =
      std::max(0.0, limit_violation(design, model, limits, options.recheck_dt));
  out.feasible = out.max_violation <= kFeasibilityTolerance;
  out.stopping_reason = reasons;
  out.time_s = elapsed();
  return out;
}

}  // namespace flgrip::ident
