#include "flgrip/sim/steppers.hpp"

#include <algorithm>
#include <boost/numeric/odeint.hpp>
#include <cmath>
#include <exception>
#include <functional>
#include <limits>

#include "flgrip/core/error.hpp"
#include "flgrip/sim/sundials.hpp"

namespace flgrip::sim {
namespace {

namespace odeint = boost::numeric::odeint;

// Times closer than this (relative) are the same instant: guards t + (t_stop - t) != t_stop.
bool reached(double t, double t_stop) {
  return t_stop - t <= 4.0 * std::numeric_limits<double>::epsilon() * std::max(1.0, std::abs(t_stop));
}

class Dopri5Stepper final : public Stepper {
 public:
  explicit Dopri5Stepper(const SimOptions& o)
      : dense_(odeint::make_dense_output(o.atol, o.rtol, odeint::runge_kutta_dopri5<State>())) {}

  void bind(const ClosedLoop& system) override {
    system_ = &system;
    rhs_count_ = 0;
    dt_ = 0.0;
  }

  void restart(double t, const State& x) override {
    // First step size: keep the last accepted one across segments, else a small fraction.
    if (dt_ <= 0.0) dt_ = 1e-3;
    dense_.initialize(x, t, dt_);
  }

  bool step(double t_stop, std::string& reason) override {
    const double t = dense_.current_time();
    if (t + dense_.current_time_step() > t_stop) {
      snapped_ = dense_.current_state();
      dense_.initialize(snapped_, t, t_stop - t);
    }
    try {
      auto counted = [this](const State& x, State& dx, double tt) {
        ++rhs_count_;
        (*system_)(x, dx, tt);
      };
      dense_.do_step(std::ref(counted));
    } catch (const std::exception& ex) {
      reason = std::string("dopri5: ") + ex.what();
      return false;
    }
    if (reached(dense_.current_time(), t_stop)) {
      // Land exactly on the breakpoint (the difference is below one ulp of t).
      snapped_ = dense_.current_state();
      dense_.initialize(snapped_, t_stop, dense_.current_time_step());
    }
    dt_ = dense_.current_time_step();
    return true;
  }

  double time() const override { return dense_.current_time(); }
  const State& state() const override { return dense_.current_state(); }
  void interpolate(double t, State& x) const override {
    // calc_state is logically const but not declared so in odeint.
    const_cast<Dense&>(dense_).calc_state(t, x);
  }
  std::int64_t rhs_evaluations() const override { return rhs_count_; }

 private:
  using Dense = odeint::result_of::make_dense_output<odeint::runge_kutta_dopri5<State>>::type;
  Dense dense_;
  const ClosedLoop* system_ = nullptr;
  std::int64_t rhs_count_ = 0;
  double dt_ = 0.0;
  State snapped_{};
};

// ---- Fehlberg 7(8) ---------------------------------------------------------------------------

// Runge-Kutta-Fehlberg 7(8) with step-size control (Boost.Odeint); no dense output of its own.
// interpolate() takes one uncontrolled RKF78 step from the last step's start to t: as accurate
// as the accepted step (its size is at most the accepted one), and it leaves the main trajectory
// untouched, so a run with a log gives bit-identical metrics to one without.
class Rkf78Stepper final : public Stepper {
 public:
// GCC 12 warns that copying the stepper's (not yet used) scratch arrays reads them uninitialized;
// they are always written before being read.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wuninitialized"
  explicit Rkf78Stepper(const SimOptions& o) : controlled_(ErrorChecker(o.atol, o.rtol)) {}
#pragma GCC diagnostic pop

  void bind(const ClosedLoop& system) override {
    system_ = &system;
    rhs_count_ = 0;
    dt_ = 0.0;
  }

  void restart(double t, const State& x) override {
    if (dt_ <= 0.0) dt_ = 1e-3;
    t_ = t_prev_ = t;
    x_ = x_prev_ = x;
  }

  bool step(double t_stop, std::string& reason) override {
    auto counted = [this](const State& x, State& dx, double tt) {
      ++rhs_count_;
      (*system_)(x, dx, tt);
    };
    const double dt_wanted = dt_;
    const bool clipped = t_ + dt_ > t_stop;
    double dt = clipped ? t_stop - t_ : dt_;
    State x = x_;
    double t = t_;
    for (int failures = 0;; ++failures) {
      if (failures == kMaxFailures || !(dt > 0.0)) {
        reason = "rkf78: no acceptable step size after " + std::to_string(failures) + " tries";
        return false;
      }
      if (controlled_.try_step(std::ref(counted), x, t, dt) == odeint::success) break;
    }
    x_prev_ = x_;
    t_prev_ = t_;
    x_ = x;
    t_ = reached(t, t_stop) ? t_stop : t;
    // After a step shortened to land on t_stop, keep the longer step size for the next segment.
    dt_ = clipped ? std::max(dt, dt_wanted) : dt;
    return true;
  }

  double time() const override { return t_; }
  const State& state() const override { return x_; }
  void interpolate(double t, State& x) const override {
    x = x_prev_;
    if (t <= t_prev_) return;
    if (t >= t_) {
      x = x_;
      return;
    }
    auto counted = [this](const State& xx, State& dx, double tt) { (*system_)(xx, dx, tt); };
    const_cast<odeint::runge_kutta_fehlberg78<State>&>(plain_).do_step(std::ref(counted), x, t_prev_, t - t_prev_);
  }
  std::int64_t rhs_evaluations() const override { return rhs_count_; }

 private:
  static constexpr int kMaxFailures = 500;
  using ErrorChecker = odeint::default_error_checker<double, odeint::array_algebra, odeint::default_operations>;
  using Controlled = odeint::controlled_runge_kutta<odeint::runge_kutta_fehlberg78<State>, ErrorChecker>;
  Controlled controlled_;
  odeint::runge_kutta_fehlberg78<State> plain_;
  const ClosedLoop* system_ = nullptr;
  std::int64_t rhs_count_ = 0;
  double dt_ = 0.0, t_ = 0.0, t_prev_ = 0.0;
  State x_{}, x_prev_{};
};

// ---- CVODES -----------------------------------------------------------------------------------

class CvodesStepper final : public Stepper {
 public:
  explicit CvodesStepper(const SimOptions& o)
      : options_(o),
        y_(kStateSize, ctx_),
        tmp_(kStateSize, ctx_),
        A_(kStateSize, kStateSize, ctx_),
        ls_(y_, A_, ctx_),
        mem_(CV_ADAMS, ctx_) {}
  CvodesStepper(const CvodesStepper&) = delete;
  CvodesStepper& operator=(const CvodesStepper&) = delete;

  void bind(const ClosedLoop& system) override {
    system_ = &system;
    rhs_before_ = -current_rhs();  // counters of the previous simulation's last segment
  }

  void restart(double t, const State& x) override {
    rhs_before_ += current_rhs();
    std::copy(x.begin(), x.end(), N_VGetArrayPointer(y_));
    if (!initialized_) {
      FLGRIP_DEMAND(CVodeInit(mem_, &CvodesStepper::rhs, t, y_) == CV_SUCCESS);
      FLGRIP_DEMAND(CVodeSStolerances(mem_, options_.rtol, options_.atol) == CV_SUCCESS);
      FLGRIP_DEMAND(CVodeSetUserData(mem_, this) == CV_SUCCESS);
      FLGRIP_DEMAND(CVodeSetLinearSolver(mem_, ls_, A_) == CV_SUCCESS);
      FLGRIP_DEMAND(CVodeSetMaxNumSteps(mem_, -1) == CV_SUCCESS);  // the simulator counts steps
      initialized_ = true;
    } else {
      FLGRIP_DEMAND(CVodeReInit(mem_, t, y_) == CV_SUCCESS);
    }
    t_ = t;
    copy_state();
  }

  bool step(double t_stop, std::string& reason) override {
    CVodeSetStopTime(mem_, t_stop);
    sunrealtype t_out = t_;
    const int flag = CVode(mem_, t_stop, y_, &t_out, CV_ONE_STEP);
    if (flag < 0) {
      reason = std::string("cvodes: ") + CVodeGetReturnFlagName(flag);
      return false;
    }
    t_ = flag == CV_TSTOP_RETURN || reached(t_out, t_stop) ? t_stop : t_out;
    copy_state();
    return true;
  }

  double time() const override { return t_; }
  const State& state() const override { return x_; }
  void interpolate(double t, State& x) const override {
    if (CVodeGetDky(mem_, t, 0, tmp_) != CV_SUCCESS) {  // t outside the last step: use the end
      x = x_;
      return;
    }
    const double* p = N_VGetArrayPointer(tmp_);
    std::copy(p, p + kStateSize, x.begin());
  }
  std::int64_t rhs_evaluations() const override { return rhs_before_ + current_rhs(); }

 private:
  static int rhs(sunrealtype t, N_Vector y, N_Vector ydot, void* user) {
    try {
      auto* self = static_cast<CvodesStepper*>(user);
      State x, dx;
      const double* py = N_VGetArrayPointer(y);
      std::copy(py, py + kStateSize, x.begin());
      (*self->system_)(x, dx, t);
      for (double v : dx)
        if (!std::isfinite(v)) return 1;  // recoverable: CVODES retries with a smaller step
      std::copy(dx.begin(), dx.end(), N_VGetArrayPointer(ydot));
      return 0;
    } catch (...) {
      return -1;  // never let an exception cross the C boundary
    }
  }
  std::int64_t current_rhs() const {
    if (!initialized_) return 0;
    long n = 0, nls = 0;
    CVodeGetNumRhsEvals(mem_, &n);
    CVodeGetNumLinRhsEvals(mem_, &nls);  // difference-quotient Jacobian evaluations
    return n + nls;
  }
  void copy_state() {
    const double* p = N_VGetArrayPointer(y_);
    std::copy(p, p + kStateSize, x_.begin());
  }

  SimOptions options_;
  // RAII owners (sundials.hpp), in creation order: destroyed in reverse, integrator first.
  sundials::Context ctx_;
  sundials::Vector y_, tmp_;
  sundials::DenseMatrix A_;
  sundials::DenseLinearSolver ls_;
  sundials::CvodeMemory mem_;
  bool initialized_ = false;
  const ClosedLoop* system_ = nullptr;
  double t_ = 0.0;
  State x_{};
  std::int64_t rhs_before_ = 0;
};

}  // namespace

std::unique_ptr<Stepper> make_dopri5_stepper(const SimOptions& options) {
  return std::make_unique<Dopri5Stepper>(options);
}
std::unique_ptr<Stepper> make_rkf78_stepper(const SimOptions& options) {
  return std::make_unique<Rkf78Stepper>(options);
}
std::unique_ptr<Stepper> make_cvodes_stepper(const SimOptions& options) {
  return std::make_unique<CvodesStepper>(options);
}

}  // namespace flgrip::sim
