#include "flgrip/sim/sensitivity.hpp"

#include "flgrip/sim/sundials.hpp"  // SUNDIALS and one RAII owner per object

#include <algorithm>
#include <cmath>
#include <limits>
#include <type_traits>

#include "flgrip/core/error.hpp"
#include "flgrip/model/parameters.hpp"
#include "flgrip/sim/quantities.hpp"
#include "flgrip/control/controller.hpp"
#include "flgrip/model/dynamics.hpp"
#include "flgrip/sim/dual.hpp"
#include "flgrip/trajectory/trapezoid.hpp"

namespace flgrip::sim {

void require_smooth(const Scenario& sc, std::string_view where) {
  const std::string w(where);
  const control::ControllerOptions& c = sc.controller;
  if (c.law == control::ControlLaw::none) {
    std::vector<std::string_view> laws;  // every law but none: each is smooth in its parameters
    for (const auto& [law, name] : control::kControlLawNames)
      if (law != control::ControlLaw::none) laws.push_back(name);
    std::string text;
    for (std::size_t i = 0; i < laws.size(); ++i)
      text.append(i == 0 ? "" : i + 1 == laws.size() ? " or " : ", ").append(laws[i]);
    throw InputError(w + ": needs controller.law = " + text);
  }
  if (c.digital.enabled() || c.digital.encoder_resolution > 0.0 || c.digital.noise_std > 0.0)
    throw InputError(w + ": needs a continuous-time controller (controller.sample_period = 0, no encoder "
                         "quantization or measurement noise): a digital loop is not differentiable in the gains");
  if (std::isfinite(c.tau_max[0]) || std::isfinite(c.tau_max[1]))
    throw InputError(w + ": needs an unsaturated controller (controller.tau_max = inf): saturation is not "
                         "differentiable; use tuning.tau_max1/2 as constraints instead");
  if (!sc.reference.is_trapezoid()) throw InputError(w + ": needs a trapezoidal move (trajectory.mode = times or limits)");
  FLGRIP_DEMAND(c.gains.kp[0] > 0.0 && c.gains.kp[1] > 0.0);
}

namespace {

// ---- the closed loop on double and Dual, through the shared robot templates -------------------

// State: e1, e2, de1, de2, xi1, xi2, E1 = int e1^2, E2, U1 = int tau1^2, U2.
constexpr int kNy = 10;

// The models and the fixed part of the law on both scalars, made once per run.
struct Setup {
  model::Model plant, hat;  // the simulated gripper and the controller's model
  model::ModelTpl<Dual> plant_dual, hat_dual;
  control::ControlLaw law = control::ControlLaw::fl_pd;
  Vec2 ki = Vec2::Zero(), tau_max = Vec2::Constant(kInf);
  Vec2T<Dual> ki_dual = Vec2T<Dual>::Zero(), tau_max_dual = Vec2T<Dual>::Zero();
  trajectory::TrapezoidTrajectory reference;

  void set(const Scenario& sc) {
    plant = model::Model(sc.plant);
    hat = model::Model(sc.controller.model);
    plant_dual = plant.cast<Dual>();
    hat_dual = hat.cast<Dual>();
    law = sc.controller.law;
    ki = sc.controller.gains.ki;
    tau_max = sc.controller.tau_max;  // inf: require_smooth()
    for (int j = 0; j < 2; ++j) {
      ki_dual[j] = Dual(ki[j]);
      tau_max_dual[j] = Dual(tau_max[j]);
    }
    reference = sc.reference.trapezoid();
  }
  template <class T>
  const model::ModelTpl<T>& plant_of() const {
    if constexpr (std::is_same_v<T, Dual>) return plant_dual;
    else return plant;
  }
  template <class T>
  const model::ModelTpl<T>& model_of() const {
    if constexpr (std::is_same_v<T, Dual>) return hat_dual;
    else return hat;
  }
  template <class T>
  const Vec2T<T>& ki_of() const {
    if constexpr (std::is_same_v<T, Dual>) return ki_dual;
    else return ki;
  }
  template <class T>
  const Vec2T<T>& tau_max_of() const {
    if constexpr (std::is_same_v<T, Dual>) return tau_max_dual;
    else return tau_max;
  }
};

template <class T>
struct Outputs {
  T tau[2], dq[2];
};

// dy/dt of the closed loop (sim/closed_loop.hpp with a continuous, unsaturated controller) with
// the tuning point (gains, Ta, the law's parameters) as (possibly dual) parameters, plus the
// applied torque and the joint velocity. The plant's acceleration is M^-1 (tau - bias), the bias being the inverse dynamics at zero
// acceleration.
template <class T>
void loop(const Setup& s, const TuningPointTpl<T>& p, double t, trajectory::Phase phase, const T* y, T* dy, Outputs<T>* out) {
  const trajectory::ReferenceTpl<T> ref = s.reference.at<trajectory::PositionForm::time_factor>(t, phase, p.ta);
  const Vec2T<T> e(y[0], y[1]), de(y[2], y[3]), xi(y[4], y[5]);
  const Vec2T<T> q = ref.q - e, dq = ref.dq - de;
  Vec2T<T> kp, kd;  // paper eq. 29
  for (int j = 0; j < 2; ++j) {
    kp[j] = p.omega0[j] * p.omega0[j];
    kd[j] = T(2.0) * p.zeta[j] * p.omega0[j];
  }
  const model::TrigTpl<T> trig = model::TrigTpl<T>::of(q);
  const control::CommandTpl<T> cmd =
      control::LawTpl<T>{s.law, s.model_of<T>(), kp, kd, s.ki_of<T>(), s.tau_max_of<T>(), p.law}.evaluate(
          trig, dq, e, de, xi, ref.ddq);
  const model::ModelTpl<T>& plant = s.plant_of<T>();
  const Vec2T<T> ddq = plant.solve_mass(trig, cmd.tau - plant.bias_torque(trig, dq));
  for (int j = 0; j < 2; ++j) {
    dy[j] = y[2 + j];
    dy[2 + j] = ref.ddq[j] - ddq[j];
    dy[4 + j] = s.ki[j] != 0.0 ? y[j] : T(0.0);
    dy[6 + j] = y[j] * y[j];
    dy[8 + j] = cmd.tau[j] * cmd.tau[j];
  }
  if (out != nullptr)
    for (int j = 0; j < 2; ++j) {
      out->tau[j] = cmd.tau[j];
      out->dq[j] = dq[j];
    }
}

bool same_instant(double a, double b) {
  return std::abs(a - b) <= 8.0 * std::numeric_limits<double>::epsilon() * std::max(1.0, std::abs(b));
}

}  // namespace

// ---- CVODES workspace ------------------------------------------------------------------------

struct SmoothEvaluator::Impl {
  // RAII owners (sundials.hpp), in creation order: destroyed in reverse, integrator first.
  sundials::Context ctx;
  sundials::Vector y{kNy, ctx}, atol{kNy, ctx};
  sundials::VectorArray yS;  // one per parameter, cloned from y (none without parameters)
  sundials::DenseMatrix A{kNy, kNy, ctx};
  sundials::DenseLinearSolver ls{y, A, ctx};
  sundials::CvodeMemory mem{CV_ADAMS, ctx};
  int ns = 0;
  bool initialized = false, sens_initialized = false;
  std::array<double, kMaxParameters> pbar{};
  std::array<const Quantity*, kMaxParameters> parameters{};  // parameter k: a tunable quantity
  // The evaluation being integrated: its tuning point, and the same as duals seeded with
  // direction k along parameter k (set together by set_point).
  Setup setup;
  TuningPoint values{};
  TuningPointTpl<Dual> dual_values{};
  trajectory::Phase phase = trajectory::Phase::accelerate;

  void set_point(const TuningPoint& point) {
    values = point;
    for (const Quantity& q : quantities())  // every coordinate of the point is a tunable quantity's
      if (q.is(kTunable)) q.dual_coordinate(dual_values) = Dual(q.coordinate(values));
    for (int k = 0; k < ns; ++k) parameters[k]->dual_coordinate(dual_values).d[k] = 1.0;
  }

  static int rhs(sunrealtype t, N_Vector y, N_Vector ydot, void* user) {
    try {
      const Impl& self = *static_cast<const Impl*>(user);
      const double* py = N_VGetArrayPointer(y);
      double* pd = N_VGetArrayPointer(ydot);
      loop<double>(self.setup, self.values, t, self.phase, py, pd, nullptr);
      for (int i = 0; i < kNy; ++i)
        if (!std::isfinite(pd[i])) return 1;  // recoverable: CVODES retries with a smaller step
      return 0;
    } catch (...) {
      return -1;  // never let an exception cross the C boundary
    }
  }

  // All sensitivity right-hand sides at once: dual state y + eps yS_k, dual parameters p + eps e_k.
  static int sens_rhs(int ns, sunrealtype t, N_Vector y, N_Vector /*ydot*/, N_Vector* yS, N_Vector* ySdot, void* user,
                      N_Vector /*tmp1*/, N_Vector /*tmp2*/) {
    try {
      const Impl& self = *static_cast<const Impl*>(user);
      Dual yd[kNy], dyd[kNy];
      self.dual_state(N_VGetArrayPointer(y), yS, yd);
      loop<Dual>(self.setup, self.dual_values, t, self.phase, yd, dyd, nullptr);
      for (int k = 0; k < ns; ++k) {
        double* out = N_VGetArrayPointer(ySdot[k]);
        for (int i = 0; i < kNy; ++i) {
          out[i] = dyd[i].d[k];
          if (!std::isfinite(out[i])) return 1;
        }
      }
      return 0;
    } catch (...) {
      return -1;
    }
  }

  void dual_state(const double* py, N_Vector* sensitivities, Dual* yd) const {
    for (int i = 0; i < kNy; ++i) {
      yd[i] = Dual(py[i]);
      for (int k = 0; k < ns; ++k) yd[i].d[k] = N_VGetArrayPointer(sensitivities[k])[i];
    }
  }
};

SmoothEvaluator::SmoothEvaluator(const SimOptions& options, const std::vector<std::string>& parameters, int samples)
    : options_(options), impl_(std::make_unique<Impl>()) {
  FLGRIP_DEMAND(samples >= 1);
  for (const std::string& name : parameters) parameters_.push_back(&quantity(name, kTunable, "tuning", "variable"));
  if (parameters_.size() > static_cast<std::size_t>(kMaxParameters))
    throw InputError("tuning: variables = " + std::to_string(parameters_.size()) + " names: must be at most " +
                     std::to_string(kMaxParameters) + " with gradients (one dual direction each, sim::kDualDirections)");
  Impl& m = *impl_;
  m.ns = static_cast<int>(parameters_.size());
  std::copy(parameters_.begin(), parameters_.end(), m.parameters.begin());
  m.yS = sundials::VectorArray(m.ns, m.y);
  // Absolute tolerances: the errors as given; the quadratures start at 0 and grow, so a tiny
  // floor lets the relative tolerance govern them.
  double* a = N_VGetArrayPointer(m.atol);
  for (int i = 0; i < 6; ++i) a[i] = options_.atol;
  for (int i = 6; i < kNy; ++i) a[i] = 1e-6 * options_.atol;
  const std::size_t n = static_cast<std::size_t>(samples) + 1;
  result_.sample_times.resize(n);
  for (std::size_t k = 0; k < n; ++k)
    result_.sample_times[k] = k + 1 == n ? options_.t_end : options_.t_end * static_cast<double>(k) / samples;
  result_.tau.assign(2 * n, 0.0);
  result_.dq.assign(2 * n, 0.0);
  result_.d_tau.assign(2 * n * kMaxParameters, 0.0);
  result_.d_dq.assign(2 * n * kMaxParameters, 0.0);
}

SmoothEvaluator::~SmoothEvaluator() = default;  // Impl's owners free the SUNDIALS objects

const SmoothResult& SmoothEvaluator::run(const Scenario& sc, bool gradient) {
  using trajectory::Phase;
  Impl& m = *impl_;
  SmoothResult& r = result_;
  r.status = Status::success;
  r.message.clear();
  r.steps = 0;
  gradient = gradient && m.ns > 0;

  // The setup of this evaluation.
  Setup& s = m.setup;
  s.set(sc);
  const trajectory::TrapezoidTrajectory& tr = s.reference;
  m.set_point(tuning_point(sc));  // omega0 = sqrt(Kp) > 0 (require_smooth), zeta, Ta, the law's
  int ta_slot = -1;                // the parameter whose breakpoints move (Ta), if any
  for (int k = 0; k < m.ns; ++k) {
    double& value = m.parameters[k]->coordinate(m.values);
    m.pbar[k] = std::max(std::abs(value), 1e-3);
    if (&value == &m.values.ta) ta_slot = k;
  }

  // Initial state (the start at rest on the reference plus the offset) and zero sensitivities.
  double* y = N_VGetArrayPointer(m.y);
  std::fill(y, y + kNy, 0.0);
  for (int j = 0; j < 2; ++j) y[j] = -sc.initial_offset[j];
  for (int k = 0; k < m.ns; ++k) N_VConst(0.0, m.yS[k]);
  r.ise.setZero();
  r.effort.setZero();
  for (int k = 0; k < kMaxParameters; ++k) {
    r.d_ise[k].setZero();
    r.d_effort[k].setZero();
  }

  // Segments [start_i, start_{i+1}) of the four phases, clipped to t_end. Breakpoint i moves with
  // Ta by d(start_i)/d(Ta) = 0, 1, -1, 0.
  const double t_end = options_.t_end;
  const double starts[5] = {0.0, tr.Ta(), tr.Tf() - tr.Ta(), tr.Tf(), kInf};
  const double dstart_dta[4] = {0.0, 1.0, -1.0, 0.0};
  const Phase phases[4] = {Phase::accelerate, Phase::cruise, Phase::decelerate, Phase::hold};
  const std::size_t n_samples = r.sample_times.size();
  std::size_t next_sample = 0;

  const auto record = [&](std::size_t k, double t) {
    if (gradient) {
      Dual yd[kNy], dyd[kNy];
      m.dual_state(y, m.yS, yd);
      Outputs<Dual> o;
      loop<Dual>(s, m.dual_values, t, m.phase, yd, dyd, &o);
      for (int j = 0; j < 2; ++j) {
        r.tau[2 * k + j] = o.tau[j].v;
        r.dq[2 * k + j] = o.dq[j].v;
        for (int p = 0; p < kMaxParameters; ++p) {
          r.d_tau[(2 * k + j) * kMaxParameters + p] = p < m.ns ? o.tau[j].d[p] : 0.0;
          r.d_dq[(2 * k + j) * kMaxParameters + p] = p < m.ns ? o.dq[j].d[p] : 0.0;
        }
      }
    } else {
      double dy[kNy];
      Outputs<double> o;
      loop<double>(s, m.values, t, m.phase, y, dy, &o);
      for (int j = 0; j < 2; ++j) {
        r.tau[2 * k + j] = o.tau[j];
        r.dq[2 * k + j] = o.dq[j];
      }
    }
  };

  double t = 0.0;
  for (int i = 0; i < 4 && r.ok(); ++i) {
    const double t_a = std::min(starts[i], t_end), t_b = std::min(starts[i + 1], t_end);
    m.phase = phases[i];
    if (i > 0 && starts[i] <= t_end && ta_slot >= 0 && gradient && dstart_dta[i] != 0.0) {
      // Jump of the sensitivities where the breakpoint moves with Ta: s+ = s- + (f- - f+) d(tb)/d(Ta).
      double f_minus[kNy], f_plus[kNy];
      loop<double>(s, m.values, t_a, phases[i - 1], y, f_minus, nullptr);
      loop<double>(s, m.values, t_a, phases[i], y, f_plus, nullptr);
      double* st = N_VGetArrayPointer(m.yS[ta_slot]);
      for (int q = 0; q < kNy; ++q) st[q] += (f_minus[q] - f_plus[q]) * dstart_dta[i];
    }
    if (t_a >= t_end && i > 0) break;
    const bool last = t_b >= t_end;
    if (!(t_b > t_a) && !last) continue;  // an empty phase (the triangle's cruise)
    // Restart the integrator at the segment start.
    if (!m.initialized) {
      FLGRIP_DEMAND(CVodeInit(m.mem, &Impl::rhs, t_a, m.y) == CV_SUCCESS);
      FLGRIP_DEMAND(CVodeSVtolerances(m.mem, options_.rtol, m.atol) == CV_SUCCESS);
      FLGRIP_DEMAND(CVodeSetUserData(m.mem, &m) == CV_SUCCESS);
      FLGRIP_DEMAND(CVodeSetLinearSolver(m.mem, m.ls, m.A) == CV_SUCCESS);
      FLGRIP_DEMAND(CVodeSetMaxNumSteps(m.mem, static_cast<long>(std::min<std::int64_t>(options_.max_steps, 1L << 30))) ==
                    CV_SUCCESS);
      m.initialized = true;
    } else {
      FLGRIP_DEMAND(CVodeReInit(m.mem, t_a, m.y) == CV_SUCCESS);
    }
    if (gradient) {
      if (!m.sens_initialized) {
        FLGRIP_DEMAND(CVodeSensInit(m.mem, m.ns, CV_STAGGERED, &Impl::sens_rhs, m.yS) == CV_SUCCESS);
        FLGRIP_DEMAND(CVodeSensEEtolerances(m.mem) == CV_SUCCESS);
        FLGRIP_DEMAND(CVodeSetSensErrCon(m.mem, SUNTRUE) == CV_SUCCESS);
        m.sens_initialized = true;
      } else {
        FLGRIP_DEMAND(CVodeSensReInit(m.mem, CV_STAGGERED, m.yS) == CV_SUCCESS);
      }
      FLGRIP_DEMAND(CVodeSetSensParams(m.mem, nullptr, m.pbar.data(), nullptr) == CV_SUCCESS);
    } else if (m.sens_initialized) {
      FLGRIP_DEMAND(CVodeSensToggleOff(m.mem) == CV_SUCCESS);
    }
    FLGRIP_DEMAND(CVodeSetStopTime(m.mem, t_b) == CV_SUCCESS);
    t = t_a;
    // Samples in [t_a, t_b) (the last segment also takes t_end), then the segment end.
    while (r.ok()) {
      const bool have_sample = next_sample < n_samples &&
                               (r.sample_times[next_sample] < t_b || (last && next_sample + 1 == n_samples));
      const double target = have_sample ? std::max(r.sample_times[next_sample], t) : t_b;
      if (target > t && !same_instant(t, target)) {
        sunrealtype t_out = t;
        const int flag = CVode(m.mem, target, m.y, &t_out, CV_NORMAL);
        long steps = 0;
        if (flag < 0) {
          r.status = flag == CV_TOO_MUCH_WORK ? Status::max_steps : Status::integrator_failure;
          r.message = std::string("cvodes: ") + CVodeGetReturnFlagName(flag) + " at t = " + format_number(t_out) + " s";
          CVodeGetNumSteps(m.mem, &steps);
          r.steps += steps;
          break;
        }
        if (gradient) FLGRIP_DEMAND(CVodeGetSens(m.mem, &t_out, m.yS) == CV_SUCCESS);
        t = target;
        if (std::abs(y[0]) > 1e3 || std::abs(y[1]) > 1e3 || !std::isfinite(y[0]) || !std::isfinite(y[1])) {
          r.status = Status::diverged;
          r.message = std::string("state diverged (|e| > 1e3 rad) at t = ").append(format_number(t)).append(" s");
          break;
        }
      }
      if (!have_sample) break;
      record(next_sample++, t);
    }
    long steps = 0;
    CVodeGetNumSteps(m.mem, &steps);
    r.steps += steps;
    if (r.steps > options_.max_steps && r.ok()) {
      r.status = Status::max_steps;
      r.message = std::string("more than max_steps = ").append(std::to_string(options_.max_steps)).append(" steps");
    }
    t = t_b;
    if (last) break;
  }
  if (!r.ok()) return r;
  for (int j = 0; j < 2; ++j) {
    r.ise[j] = y[6 + j];
    r.effort[j] = y[8 + j];
    if (gradient)
      for (int k = 0; k < m.ns; ++k) {
        const double* st = N_VGetArrayPointer(m.yS[k]);
        r.d_ise[k][j] = st[6 + j];
        r.d_effort[k][j] = st[8 + j];
      }
  }
  return r;
}

}  // namespace flgrip::sim
