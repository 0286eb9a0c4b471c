#include "flgrip/core/nlopt_driver.hpp"

#include <cmath>
#include <exception>
#include <utility>

namespace flgrip {

std::string nlopt_result_name(nlopt::result r) {
  switch (r) {
    case nlopt::SUCCESS: return "success";
    case nlopt::STOPVAL_REACHED: return "stopval_reached";
    case nlopt::FTOL_REACHED: return "ftol_reached";
    case nlopt::XTOL_REACHED: return "xtol_reached";
    case nlopt::MAXEVAL_REACHED: return "maxeval_reached";
    case nlopt::MAXTIME_REACHED: return "maxtime_reached";
    case nlopt::FAILURE: return "failure";
    case nlopt::INVALID_ARGS: return "invalid_args";
    case nlopt::OUT_OF_MEMORY: return "out_of_memory";
    case nlopt::ROUNDOFF_LIMITED: return "roundoff_limited";
    case nlopt::FORCED_STOP: return "forced_stop";
    default: return "nlopt result " + std::to_string(static_cast<int>(r));
  }
}

NloptDriver::NloptDriver(Objective objective, Constraints constraints)
    : objective_(std::move(objective)), constraints_(std::move(constraints)) {}

void NloptDriver::set_min_objective(nlopt::opt& opt) { opt.set_min_objective(&NloptDriver::objective_callback, this); }

void NloptDriver::add_inequality_constraints(nlopt::opt& opt, const std::vector<double>& tolerances) {
  opt.add_inequality_mconstraint(&NloptDriver::constraints_callback, this, tolerances);
}

void NloptDriver::fail(std::string_view what) {
  if (!callback_failed_) callback_error_ = what;
  callback_failed_ = true;
  if (running_ != nullptr) running_->force_stop();
}

double NloptDriver::objective_callback(unsigned /*n*/, const double* x, double* grad, void* data) {
  auto* self = static_cast<NloptDriver*>(data);
  try {
    return self->objective_(x, grad);
  } catch (const std::exception& e) {
    self->fail(e.what());
  } catch (...) {
    self->fail("unknown exception");
  }
  return HUGE_VAL;
}

void NloptDriver::constraints_callback(unsigned m, double* c, unsigned /*n*/, const double* x, double* grad,
                                       void* data) {
  auto* self = static_cast<NloptDriver*>(data);
  try {
    self->constraints_(x, c, grad);
    return;
  } catch (const std::exception& e) {
    self->fail(e.what());
  } catch (...) {
    self->fail("unknown exception");
  }
  for (unsigned i = 0; i < m; ++i) c[i] = HUGE_VAL;
}

NloptOutcome NloptDriver::run(nlopt::opt& opt, std::vector<double>& x, double& value,
                              std::optional<std::uint64_t> seed) {
  callback_error_.clear();
  callback_failed_ = false;
  running_ = &opt;
  if (seed) nlopt::srand(*seed);
  NloptOutcome out;
  try {
    out.result = opt.optimize(x, value);
    out.stop = NloptOutcome::Stop::result;
  } catch (const nlopt::roundoff_limited&) {
    out.stop = NloptOutcome::Stop::roundoff_limited;
  } catch (const nlopt::forced_stop&) {
    out.stop = callback_failed_ ? NloptOutcome::Stop::callback_failed : NloptOutcome::Stop::forced_stop;
    out.message = callback_error_;
  } catch (const std::exception& e) {
    out.stop = NloptOutcome::Stop::error;
    out.message = e.what();
  }
  running_ = nullptr;
  if (out.stop != NloptOutcome::Stop::callback_failed && callback_failed_) {
    // NLopt ended the run another way after a callback failed (e.g. an exception from NLopt
    // itself): the callback's failure is still the reason.
    out.stop = NloptOutcome::Stop::callback_failed;
    out.message = callback_error_;
  }
  return out;
}

}  // namespace flgrip
