#include "flgrip/report/identification_report.hpp"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "flgrip/core/error.hpp"
#include "flgrip/core/user_file.hpp"
#include "flgrip/core/version.hpp"
#include "flgrip/ident/differentiate.hpp"
#include "flgrip/ident/findings.hpp"
#include "flgrip/ident/nonlinear_ls.hpp"
#include "flgrip/report/format.hpp"
#include "flgrip/report/plots.hpp"
#include "flgrip/robust/campaign.hpp"
#include "flgrip/robust/sampling.hpp"
#include "flgrip/sim/quantities.hpp"

namespace flgrip::report {
namespace {

using ident::identifiable;
using ident::poorly_identifiable;
using ident::why_not_identifiable;
using ident::worst_relative_std;
using nlohmann::json;

json number(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

json matrix(const Eigen::MatrixXd& m) {
  json rows = json::array();
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    json row = json::array();
    for (Eigen::Index j = 0; j < m.cols(); ++j) row.push_back(number(m(i, j)));
    rows.push_back(row);
  }
  return rows;
}

json vector(const Eigen::VectorXd& v) {
  json out = json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) out.push_back(number(v[i]));
  return out;
}

// Display unit of a parameter for people: grams, millimetres, else SI.
struct Display {
  double scale;
  const char* unit;
};
Display display_of(const std::string& name) {
  if (name == "m1" || name == "m2" || name == "payload_mass") return {1e3, "g"};
  if (name == "l1" || name == "l2") return {1e3, "mm"};
  if (name.rfind("viscous", 0) == 0) return {1.0, "N m s/rad"};
  return {1.0, "N m"};
}

double truth_of(const IdentificationRun& run, int i) {
  if (!run.truth) return std::nan("");
  return ident::parameter_values(*run.truth, run.options.unknowns)[i];
}

double crb_std_of(const IdentificationRun& run, int i) {
  if (!run.crb || run.crb->rows() <= i) return std::nan("");
  return std::sqrt((*run.crb)(i, i));
}

}  // namespace

namespace {
// "cross_check" of summary.json and estimates.json: both estimates, their difference in combined stds.
json cross_check_json(const ident::CrossCheck& c) {
  const ident::InstrumentalResult& iv = c.iv;
  json j = {{"estimator", "idim-iv"},
            {"ok", iv.ok},
            {"message", iv.message},
            {"iterations", iv.iterations},
            {"converged", iv.converged},
            {"rule", "estimators_disagree when |iv - parallel| > 3 sqrt(std_parallel^2 + std_iv^2) on any parameter"},
            {"disagree", iv.ok && c.comparison.disagree}};
  if (!iv.ok) return j;
  const ident::EstimatorComparison& m = c.comparison;
  json parameters = json::object();
  for (std::size_t i = 0; i < m.names.size(); ++i) {
    const auto k = static_cast<Eigen::Index>(i);
    parameters[m.names[i]] = {{"parallel", number(m.a[k])},   {"parallel_std", number(m.std_a[k])},
                              {"iv", number(m.b[k])},         {"iv_std", number(m.std_b[k])},
                              {"difference", number(m.difference[k])}, {"z", number(m.z[k])}};
  }
  j["parameters"] = parameters;
  j["max_abs_z"] = number(m.max_abs_z);
  j["worst"] = m.worst;
  j["iv_torque_noise_std"] = {number(iv.torque_noise_std[0]), number(iv.torque_noise_std[1])};
  return j;
}
}  // namespace

Flags identification_flags(const IdentificationRun& run) {
  return flags_of("identify", ident::identification_findings(run.result, run.design, run.repetitions, run.cross_check));
}

std::size_t ExcitationSamples::rows() const {
  std::size_t n = 0;
  while (static_cast<double>(n) * sample_period <= duration) ++n;
  return n;
}

std::string excitation_csv(const ExcitationSamples& samples) {
  std::string out = "t,q1,q2,dq1,dq2,ddq1,ddq2\n";
  const std::size_t n = samples.rows();
  for (std::size_t k = 0; k < n; ++k) {
    const double t = static_cast<double>(k) * samples.sample_period;
    const trajectory::Reference r = samples.excitation.at(t);
    for (double v : {t, r.q[0], r.q[1], r.dq[0], r.dq[1], r.ddq[0]}) out.append(format_number(v)).append(",");
    out.append(format_number(r.ddq[1])).append("\n");
  }
  return out;
}

std::string identification_summary_json(const IdentificationRun& run) {
  json j = {{"flgrip_version", std::string(version())},
                  {"study", run.study_name},
                  {"study_file", run.study_file},
                  {"data_source", run.data_source},
                  {"status", std::string(ident::to_string(run.result.status))},
                  {"ok", run.result.ok},
                  {"identifiable", identifiable(run.result.nls)},
                  {"flags", flags_json(identification_flags(run))},
                  {"estimates", "estimates.json"}};
  if (run.cross_check != nullptr) j["cross_check"] = cross_check_json(*run.cross_check);
  if (run.data_import != nullptr) {
    const ident::MeasuredLog& m = *run.data_import;
    const ident::MeasurementChain& c = run.options.chain;
    j["data_import"] = {{"torque", std::string(enum_name(ident::kTorqueSignalNames, c.torque))},
                        {"controller_period_s", c.sample_period},
                        {"delay_samples", c.delay_samples},
                        {"encoder_resolution_rad", c.encoder_resolution},
                        {"encoder_rounding", std::string(enum_name(control::kEncoderRoundingNames, c.rounding))},
                        {"timestamps", std::string(enum_name(ident::kLogTimestampsNames, m.timestamps))},
                        {"period_s", m.period},
                        {"rows_per_controller_sample", m.rows_per_sample},
                        {"command_phase", m.command_phase},
                        {"max_jitter_periods", m.max_jitter},
                        {"rows_read", m.rows_read},
                        {"samples", m.data.size()},
                        {"ignored_columns", m.ignored_columns},
                        {"notes", m.notes}};
  }
  if (run.excitation != nullptr) {
    const ExcitationSamples& e = *run.excitation;
    j["excitation"] = {{"reference", "excitation.csv"},
                       {"coefficients", "excitation.ini"},
                       {"base_frequency_hz", e.excitation.base_frequency()},
                       {"harmonics", e.excitation.harmonics()},
                       {"period_s", e.excitation.period()},
                       {"sample_period_s", e.sample_period},
                       {"rows", e.rows()}};
  }
  return j.dump(2) + "\n";
}

bool identification_usable(const std::filesystem::path& summary_json) {
  std::ifstream in(summary_json);
  if (!in) return false;
  try {
    const json j = json::parse(in);
    return j.value("ok", false) && j.value("identifiable", false);
  } catch (const json::exception&) {
    return false;
  }
}

std::string identification_failure_summary_json(const std::string& study_name, const std::string& study_file,
                                                const Flags& flags) {
  const json j = {{"flgrip_version", std::string(version())}, {"study", study_name},  {"study_file", study_file},
                  {"status", "experiment_failed"},           {"ok", false},          {"identifiable", false},
                  {"flags", flags_json(flags)}};
  return j.dump(2) + "\n";
}

std::string estimates_json(const IdentificationRun& run) {
  const ident::IdentificationResult& r = run.result;
  const ident::NlsResult& n = r.nls;
  json parameters = json::object();
  json names = json::array();
  for (std::size_t i = 0; i < n.estimates.size(); ++i) {
    const ident::ParameterEstimate& e = n.estimates[i];
    const double truth = truth_of(run, static_cast<int>(i));
    names.push_back(e.name);
    parameters[e.name] = {{"value", number(e.value)},
                          {"std", number(e.std)},
                          {"lower95", number(e.lower95)},
                          {"upper95", number(e.upper95)},
                          {"truth", number(truth)},
                          {"relative_error", number((e.value - truth) / truth)},
                          {"crb_std", number(crb_std_of(run, static_cast<int>(i)))}};
  }
  json unidentifiable = json::array();
  for (const std::string& u : n.unidentifiable) unidentifiable.push_back(u);
  const ident::LinearLsResult& lin = r.linear;
  json j = {
      {"flgrip_version", std::string(version())},
      {"study", run.study_name},
      {"study_file", run.study_file},
      {"data_source", run.data_source},
      {"samples", run.measured.size()},
      {"samples_fitted", r.t.size()},
      {"status", std::string(ident::to_string(r.status))},
      {"ok", r.ok},
      {"message", r.message},
      {"identifiable", identifiable(n)},
      {"identifiable_reason", identifiable(n) ? std::string() : why_not_identifiable(n)},
      {"flags", flags_json(identification_flags(run))},
      {"started_from_linear", r.started_from_linear},
      {"start_note", r.start_note},
      {"derivatives_estimated", r.derivatives_estimated},
      {"filter", run.options.derivative_filter == ident::DerivativeFilter::parallel
                     ? nlohmann::json{{"kind", "parallel"},
                                      {"cutoff_hz", run.options.parallel.cutoff_hz},
                                      {"order", run.options.parallel.order},
                                      {"decimation", r.decimation},
                                      {"torque_noise_std", vector(r.torque_noise_std)},
                                      {"noise_gain_q_dq_ddq", vector(r.filter_noise_gain)}}
                     : nlohmann::json{{"kind", "savitzky-golay"},
                                      {"half_window", run.options.filter.half_window},
                                      {"order", run.options.filter.order},
                                      {"noise_gain_q_dq_ddq", vector(r.filter_noise_gain)}}},
      {"units", {{"mass", "kg"}, {"length", "m"}, {"viscous", "N m s/rad"}, {"coulomb", "N m"}}},
      {"names", names},
      {"parameters", parameters},
      {"covariance", matrix(n.covariance)},
      {"correlation", matrix(n.correlation)},
      {"identifiability",
       {{"rank", n.rank},
        {"condition_number", number(n.condition_number)},
        {"singular_values", vector(n.singular_values)},
        {"unidentifiable", unidentifiable}}},
      {"estimator",
       {{"name", "ceres-nls"},
        {"loss", std::string(ident::to_string(run.options.nls.loss))},
        {"loss_scale", run.options.nls.loss_scale},
        {"converged", n.converged},
        {"termination", n.termination},
        {"iterations", n.iterations},
        {"initial_cost", number(n.initial_cost)},
        {"final_cost", number(n.final_cost)},
        {"residual_std", number(n.residual_std)},
        {"time_s", n.time_s}}},
      {"linear",
       {{"status", std::string(ident::to_string(lin.status))},
        {"message", lin.message},
        {"rank", lin.rank},
        {"condition_number", number(lin.condition_number)},
        {"residual_rms", number(lin.residual_rms)},
        {"consistency_residual", number(lin.consistency_residual)},
        {"m1", number(lin.parameters.m1)},
        {"l1", number(lin.parameters.l1)},
        {"m2", number(lin.parameters.m2)},
        {"l2", number(lin.parameters.l2)}}},
  };
  if (run.cross_check != nullptr) j["cross_check"] = cross_check_json(*run.cross_check);
  if (!run.predictions.empty()) {
    json predictions = json::array();
    for (const IdentificationRun::Prediction& p : run.predictions)
      predictions.push_back({{"experiment", p.name},
                             {"max_relative_std", number(p.accuracy.max_relative_std)},
                             {"relative_std", vector(p.accuracy.relative_std)},
                             {"condition_number", number(p.accuracy.condition_number)}});
    j["predicted_accuracy"] = predictions;
  }
  if (run.design != nullptr)
    j["excitation_design"] = {{"algorithm", run.design->algorithm},
                              {"evaluations", run.design->evaluations},
                              {"stopping_reason", run.design->stopping_reason},
                              {"feasible", run.design->feasible},
                              {"max_violation", number(run.design->max_violation)},
                              {"time_s", run.design->time_s}};
  if (run.repetitions != nullptr) {
    const ident::RepetitionSummary& rep = *run.repetitions;
    json stats = json::array();
    for (const ident::ParameterStatistics& p : rep.parameters)
      stats.push_back({{"name", p.name},
                       {"truth", number(p.truth)},
                       {"mean", number(p.mean)},
                       {"bias", number(p.bias)},
                       {"relative_bias", number(p.relative_bias)},
                       {"empirical_std", number(p.empirical_std)},
                       {"mean_reported_std", number(p.mean_reported_std)},
                       {"crb_std", number(p.crb_std)},
                       {"coverage95", number(p.coverage95)},
                       {"coverage95_wilson", {number(p.coverage_low), number(p.coverage_high)}}});
    json reasons = json::object();
    for (const auto& [reason, count] : rep.failure_reasons) reasons[reason] = count;
    j["repetitions"] = {{"repetitions", rep.repetitions},
                        {"failures", rep.failures},
                        {"failure_reasons", reasons},
                        {"first_failure", rep.first_failure},
                        {"threads", rep.threads_used},
                        {"time_s", rep.time_s},
                        {"mean_residual_std", number(rep.mean_residual_std)},
                        {"joint_coverage95", number(rep.joint_coverage95)},
                        {"joint_coverage95_wilson", {number(rep.joint_coverage_low), number(rep.joint_coverage_high)}},
                        {"parameters", stats}};
  }
  return j.dump(2) + "\n";
}

std::string identified_ini(const IdentificationRun& run) {
  const model::Parameters& p = run.result.nls.parameters;
  std::ostringstream out;
  out << "# Identified by flgrip " << version() << " from " << run.data_source << " (study '" << run.study_name
      << "'); status " << ident::to_string(run.result.status) << ".\n"
      << "# Include it in a later study ([study] include = <this file>) so that the controller uses the\n"
      << "# identified model; the covariance of the estimates is in estimates.json.\n";
  for (const ident::ParameterEstimate& e : run.result.nls.estimates)
    out << "#   " << e.name << " = " << format_number(e.value) << " +- " << format_number(e.std) << " (1 std)\n";
  out << "\n[controller_model]\n";
  for (const model::ParameterField& f : model::parameter_fields())
    out << f.name << " = " << format_number(f.to_study(f.get(p))) << "\n";
  return out.str();
}

// The header line of fit.csv (no newline): the one place its columns are named.
constexpr const char* kFitHeader = "t,tau1,tau2,tau1_fit,tau2_fit,r1,r2";

std::string fit_csv(const IdentificationRun& run) {
  const ident::IdentificationResult& r = run.result;
  std::string out = std::string(kFitHeader) + "\n";
  for (std::size_t k = 0; k < r.t.size() && k < r.tau_predicted.size(); ++k) {
    const Vec2& m = r.fit.tau[k];
    const Vec2& f = r.tau_predicted[k];
    for (double v : {r.t[k], m[0], m[1], f[0], f[1], m[0] - f[0]}) out.append(format_number(v)).append(",");
    out.append(format_number(m[1] - f[1])).append("\n");
  }
  return out;
}

std::string repetitions_csv(const ident::RepetitionSummary& summary) {
  std::string out;
  for (std::size_t i = 0; i < summary.parameters.size(); ++i)
    out.append(i ? "," : "").append(summary.parameters[i].name);
  out += "\n";
  for (const Eigen::VectorXd& e : summary.estimates) {
    for (Eigen::Index i = 0; i < e.size(); ++i) out.append(i ? "," : "").append(format_number(e[i]));
    out += "\n";
  }
  return out;
}

std::string identification_markdown(const IdentificationRun& run, const PlotSet& plots) {
  const ident::IdentificationResult& r = run.result;
  const ident::NlsResult& n = r.nls;
  std::ostringstream md;
  md << "# Identification report: " << run.study_name << "\n\n"
     << flags_markdown(identification_flags(run)) << "Study file `" << run.study_file << "`, flgrip " << version() << "; data: " << run.data_source << ", "
     << run.measured.size() << " samples (" << r.t.size() << " fitted"
     << (!r.derivatives_estimated ? ""
         : run.options.derivative_filter == ident::DerivativeFilter::parallel
             ? ", angles, velocities, accelerations and torques through the same zero-phase low-pass (parallel filter)"
             : ", velocities and accelerations from a zero-phase Savitzky-Golay filter")
     << "). `resolved.ini` repeats the run; `identified.ini` carries the estimates into a later study.\n\n";
  if (run.data_import != nullptr && !run.data_import->notes.empty()) {
    md << "Data import:\n\n";
    for (const std::string& note : run.data_import->notes) md << "- " << note << "\n";
    md << "\n";
  }
  if (!r.ok) md << "**The identification did not succeed (" << ident::to_string(r.status) << "): " << r.message << "**\n\n";

  // Headline: the estimates and how sure we are.
  const auto [worst_rel, worst_name] = worst_relative_std(n);
  md << "**Headline.** ";
  for (std::size_t i = 0; i < n.estimates.size(); ++i) {
    const ident::ParameterEstimate& e = n.estimates[i];
    const Display d = display_of(e.name);
    md << (i ? ", " : "") << e.name << " = " << fmt(e.value * d.scale, "%.5g") << " +- "
       << fmt(1.96 * e.std * d.scale, "%.2g") << " " << d.unit;
  }
  md << " (95 % intervals). The least certain is " << worst_name << " at " << fmt(100.0 * worst_rel, "%.3g")
     << " % relative standard deviation.";
  const bool poorly = poorly_identifiable(n);
  if (poorly)
    md << " **This experiment identifies some parameters poorly** (condition number " << fmt(n.condition_number, "%.3g")
       << ", rank " << n.rank << " of " << n.estimates.size() << "): see Identifiability.";
  md << "\n\n";
  if (run.cross_check != nullptr) {
    const ident::CrossCheck& c = *run.cross_check;
    md << "**Cross-check** (identification.cross_check): ";
    if (!c.iv.ok) {
      md << "the instrumental-variable estimator failed (" << c.iv.message << "); nothing confirms the estimate.\n\n";
    } else {
      const ident::EstimatorComparison& m = c.comparison;
      md << "instrumental variables with instruments from the simulated closed loop (" << c.iv.iterations
         << " simulations) give ";
      for (std::size_t i = 0; i < m.names.size(); ++i) {
        const auto k = static_cast<Eigen::Index>(i);
        const Display d = display_of(m.names[i]);
        md << (i ? ", " : "") << m.names[i] << " = " << fmt(m.b[k] * d.scale, "%.5g") << " +- "
           << fmt(1.96 * m.std_b[k] * d.scale, "%.2g") << " " << d.unit << " (" << fmt(m.z[k], "%+.2f") << ")";
      }
      md << "; in brackets the difference from the parallel filter in combined standard deviations, sqrt(std_a^2 + "
            "std_b^2). Largest |difference|: "
         << fmt(m.max_abs_z, "%.2f") << " (" << m.worst << "); "
         << (m.disagree ? "**above 3: the estimators disagree (flag estimators_disagree)**"
                        : "within 3: the estimators agree")
         << ". The two share the data, so the rule is conservative.\n\n";
    }
  }

  md << "| parameter | estimate | std | 95 % interval | truth | (estimate - truth) / std | Cramer-Rao std | unit |\n"
     << "|---|---|---|---|---|---|---|---|\n";
  for (std::size_t i = 0; i < n.estimates.size(); ++i) {
    const ident::ParameterEstimate& e = n.estimates[i];
    const Display d = display_of(e.name);
    const double truth = truth_of(run, static_cast<int>(i));
    md << "| " << e.name << " | " << fmt(e.value * d.scale, "%.6g") << " | " << fmt(e.std * d.scale, "%.3g") << " | ["
       << fmt(e.lower95 * d.scale, "%.6g") << ", " << fmt(e.upper95 * d.scale, "%.6g") << "] | "
       << fmt(truth * d.scale, "%.6g") << " | " << fmt((e.value - truth) / e.std, "%.2f") << " | "
       << fmt(crb_std_of(run, static_cast<int>(i)) * d.scale, "%.3g") << " | " << d.unit << " |\n";
  }
  md << "\nEstimator: Ceres nonlinear least squares on the physical parameters ("
     << (run.options.nls.loss == ident::NlsOptions::Loss::none ? std::string("no robust loss")
                                                                : std::string(ident::to_string(run.options.nls.loss)) +
                                                                      " loss")
     << "), " << (r.started_from_linear ? "started from the linear least-squares estimate" : "started from [controller_model]")
     << (r.start_note.empty() ? "" : " (" + r.start_note + ")") << "; " << n.iterations << " iterations, "
     << fmt(n.time_s * 1e3, "%.3g") << " ms, termination: " << n.termination << ". Residual std "
     << fmt(n.residual_std, "%.3g") << " torque-noise stds (about 1 when the noise model is right); the covariance is "
     << "scaled by it.\n\n";

  if (r.derivatives_estimated && run.options.derivative_filter == ident::DerivativeFilter::parallel) {
    md << "## Parallel filter\n\nThe angles, their two derivatives and the applied torque (integrated over each hold "
       << "interval) through one zero-phase low-pass of cut-off " << fmt(run.options.parallel.cutoff_hz, "%.3g")
       << " Hz, order " << run.options.parallel.order << "; the ends dropped, every " << r.decimation
       << "-th sample fitted. The covariance is propagated from the encoder's quantization and a torque noise of std "
       << fmt(r.torque_noise_std[0], "%.3g") << ", " << fmt(r.torque_noise_std[1], "%.3g")
       << " N m per sample (from the residuals). docs/identification.md, \"Parallel filtering\".\n\n";
  } else if (r.derivatives_estimated && run.measured.size() > 1) {
    const double dt = (run.measured.t.back() - run.measured.t.front()) / static_cast<double>(run.measured.size() - 1);
    const ident::SavitzkyGolayOptions& f = run.options.filter;
    md << "## Velocities and accelerations\n\n"
       << "Estimated from the measured angles by a zero-phase Savitzky-Golay filter (window " << 2 * f.half_window + 1
       << " samples = " << fmt(1e3 * dt * (2 * f.half_window + 1), "%.3g") << " ms, polynomial order " << f.order
       << "): no lag between q, dq, ddq and the torques. White angle noise of std s becomes noise of std "
       << fmt(r.filter_noise_gain[0], "%.3g") << " s on q, " << fmt(r.filter_noise_gain[1], "%.3g") << " s/s on dq and "
       << fmt(r.filter_noise_gain[2], "%.3g") << " s/s^2 on ddq";
    if (std::isfinite(run.angle_noise_std[0]))
      md << " (here s = " << fmt(run.angle_noise_std[0], "%.3g") << " rad: ddq noise "
         << fmt(r.filter_noise_gain[2] * run.angle_noise_std[0], "%.3g") << " rad/s^2)";
    md << ". Noise on the regressor biases least squares (errors in variables), which a wider window reduces.\n\n";
    if (!run.signal_frequencies.empty()) {
      md << "Relative bias of the filter on a sinusoid (its frequency response against the exact derivative):\n\n"
         << "| frequency | q | dq | ddq |\n|---|---|---|---|\n";
      for (double hz : run.signal_frequencies) {
        const double w = 2.0 * kPi * hz;
        md << "| " << fmt(hz, "%.3g") << " Hz |";
        for (int d = 0; d < 3; ++d) md << " " << fmt(ident::savitzky_golay_bias(f, dt, d, w), "%.2g") << " |";
        md << "\n";
      }
      md << "\n";
    }
  }

  md << "## Identifiability\n\n"
     << "Rank " << n.rank << " of " << n.estimates.size() << ", condition number " << fmt(n.condition_number, "%.3g")
     << " (of the Jacobian in relative coordinates; singular values";
  for (Eigen::Index i = 0; i < n.singular_values.size(); ++i) md << " " << fmt(n.singular_values[i], "%.3g");
  md << ").\n\n";
  if (n.unidentifiable.empty() && !poorly) md << "Every parameter is identifiable from these data.\n\n";
  if (n.unidentifiable.empty() && poorly)
    md << "The Jacobian has full rank, but its condition number " << fmt(n.condition_number, "%.3g")
       << " means that its weakest direction is determined that many times less precisely than its strongest: "
       << "the data do not separate some combination of the parameters well (" << worst_name << " has "
       << fmt(100.0 * worst_rel, "%.3g") << " % relative standard deviation). An excitation with larger "
       << "accelerations separates inertia from gravity.\n\n";
  for (const std::string& u : n.unidentifiable) md << "- " << u << "\n";
  if (!n.unidentifiable.empty()) md << "\n";
  if (n.correlation.size() > 0) {
    md << "Correlation of the estimates:\n\n| |";
    for (const auto& e : n.estimates) md << " " << e.name << " |";
    md << "\n|---|";
    for (std::size_t i = 0; i < n.estimates.size(); ++i) md << "---|";
    md << "\n";
    for (Eigen::Index i = 0; i < n.correlation.rows(); ++i) {
      md << "| " << n.estimates[static_cast<std::size_t>(i)].name << " |";
      for (Eigen::Index j = 0; j < n.correlation.cols(); ++j) md << " " << fmt(n.correlation(i, j), "%.3f") << " |";
      md << "\n";
    }
    md << "\n";
  }
  md << "Linear least squares on the lumped parameters: " << ident::to_string(r.linear.status)
     << (r.linear.message.empty() ? "" : " (" + r.linear.message + ")") << ", condition number "
     << fmt(r.linear.condition_number, "%.3g") << ", consistency residual of the over-determined relation "
     << fmt(r.linear.consistency_residual, "%.3g") << ".\n\n";

  if (!run.predictions.empty()) {
    md << "## Excitation: predicted and achieved accuracy\n\n";
    if (run.design != nullptr)
      md << "The excitation was designed with NLopt (" << run.design->algorithm << ", " << run.design->evaluations
         << " evaluations, " << fmt(run.design->time_s, "%.3g") << " s; " << run.design->stopping_reason
         << "); it " << (run.design->feasible ? "meets" : "**violates**") << " the position, velocity and torque "
         << "limits on a 1 ms grid (largest relative violation " << fmt(run.design->max_violation, "%.2g") << ").\n\n";
    md << "Relative standard deviations (Cramer-Rao bound of the same sampling and torque noise, the reference "
          "tracked exactly) of the candidate experiments, and what this run achieved:\n\n| experiment | largest |";
    for (const auto& e : n.estimates) md << " " << e.name << " |";
    md << "\n|---|---|";
    for (std::size_t i = 0; i < n.estimates.size(); ++i) md << "---|";
    md << "\n";
    for (const IdentificationRun::Prediction& p : run.predictions) {
      md << "| " << p.name << " (predicted) | " << fmt(100.0 * p.accuracy.max_relative_std, "%.3g") << " % |";
      for (Eigen::Index i = 0; i < p.accuracy.relative_std.size(); ++i)
        md << " " << fmt(100.0 * p.accuracy.relative_std[i], "%.3g") << " % |";
      md << "\n";
    }
    md << "| this fit (reported) | " << fmt(100.0 * worst_rel, "%.3g") << " % |";
    for (const auto& e : n.estimates) md << " " << fmt(100.0 * e.std / std::abs(e.value), "%.3g") << " % |";
    md << "\n";
    if (run.repetitions != nullptr) {
      double worst = 0.0;
      for (const auto& p : run.repetitions->parameters) worst = std::max(worst, p.empirical_std / std::abs(p.truth));
      md << "| repetitions (empirical) | " << fmt(100.0 * worst, "%.3g") << " % |";
      for (const auto& p : run.repetitions->parameters) md << " " << fmt(100.0 * p.empirical_std / std::abs(p.truth), "%.3g") << " % |";
      md << "\n";
    }
    md << "\n";
  }

  if (run.repetitions != nullptr) {
    const ident::RepetitionSummary& rep = *run.repetitions;
    md << "## Validation by repetition\n\n"
       << rep.repetitions << " repetitions of the experiment with independent noise (" << rep.failures << " failed";
    for (const auto& [reason, count] : rep.failure_reasons) md << "; " << count << " " << reason;
    md << "), " << fmt(rep.time_s, "%.3g") << " s on " << rep.threads_used << " threads.\n\n"
       << "| parameter | relative bias | empirical std | mean reported std | Cramer-Rao std | empirical / CRB | "
          "coverage of 95 % intervals (Wilson 95 %) |\n|---|---|---|---|---|---|---|\n";
    for (const ident::ParameterStatistics& p : rep.parameters) {
      const Display d = display_of(p.name);
      md << "| " << p.name << " | " << fmt(100.0 * p.relative_bias, "%.3g") << " % | "
         << fmt(p.empirical_std * d.scale, "%.3g") << " " << d.unit << " | " << fmt(p.mean_reported_std * d.scale, "%.3g")
         << " | " << fmt(p.crb_std * d.scale, "%.3g") << " | " << fmt(p.empirical_std / p.crb_std, "%.3f") << " | "
         << fmt(100.0 * p.coverage95, "%.1f") << " % [" << fmt(100.0 * p.coverage_low, "%.1f") << ", "
         << fmt(100.0 * p.coverage_high, "%.1f") << "] |\n";
    }
    md << "\nThe joint 95 % region (the ellipsoid of the reported covariance in the model's linear, lumped "
          "coordinates) holds the truth in "
       << fmt(100.0 * rep.joint_coverage95, "%.1f") << " % of the repetitions (Wilson 95 % ["
       << fmt(100.0 * rep.joint_coverage_low, "%.1f") << ", " << fmt(100.0 * rep.joint_coverage_high, "%.1f") << "] %).\n";
    if (run.options.chain.digital())
      md << "\nThe Cramer-Rao bound is the linearized measurement chain's (the encoder's quantization as white noise "
            "of variance r^2/12, the controller's hold and delay, the actuator's noise; docs/identification.md, \"What "
            "the measurement chain allows\"); it does not count the encoder's unknown grid offset or the samples an "
            "estimator's filter drops, so the empirical std may exceed it.\n\n";
    else
      md << "\nThe Cramer-Rao bound counts torque noise only (exact angles and derivatives); with angle noise and "
            "filtered derivatives the empirical std may exceed it.\n\n";
  }

  if (!plots.made) md << "Figures: not made (" << plots.message << ").\n\n";
  else
    for (const PlotSet::Figure& f : plots.figures)
      md << "## " << f.title << "\n\n![" << f.title << "](" << f.stem << ".png)\n\n";
  return md.str();
}

PlotSet make_identification_plots(const OutputDir& dir, const IdentificationRun& run) {
  PlotSet set;
  std::ostringstream gp;
  gp << "# gnuplot script written by flgrip; rerun with: gnuplot plots.gp\n"
        "set datafile separator ','\nset key autotitle columnhead top right\nset grid\n";
  const auto figure = [&](const std::string& stem, const std::string& title, const std::string& body) {
    add_figure(gp, set, stem, title, body);
  };
  for (int j = 1; j <= 2; ++j) {
    const std::string n = std::to_string(j), m = std::to_string(csv_column(kFitHeader, "tau" + n)),
                      f = std::to_string(csv_column(kFitHeader, "tau" + n + "_fit"));
    figure("torque_fit_joint" + n, "Measured and predicted torque, joint " + n,
           "set xlabel 't [s]'\nset ylabel 'tau [mN m]'\nplot 'fit.csv' using 1:(column(" + m +
               ")*1000) with points pt 7 ps 0.2 lc rgb '#999999' title 'measured', 'fit.csv' using 1:(column(" + f +
               ")*1000) with lines lw 2 lc rgb '#d62728' title 'identified model'");
  }
  figure("torque_residuals", "Torque residuals (measured - identified model)",
         "set xlabel 't [s]'\nset ylabel 'residual [mN m]'\nplot 'fit.csv' using 1:(column(" +
             std::to_string(csv_column(kFitHeader, "r1")) + ")*1000) with points pt 7 ps 0.2 title 'joint 1', 'fit.csv' using "
             "1:(column(" + std::to_string(csv_column(kFitHeader, "r2")) + ")*1000) with points pt 7 ps 0.2 title 'joint 2'");
  // Estimates with their 95 % intervals relative to the truth (or to the estimate itself).
  {
    std::ostringstream block;
    block << "$est << EOD\nindex deviation lower upper\n";  // a header: the script reads column heads
    const auto& est = run.result.nls.estimates;
    std::string tics = "set xtics noenhanced\nset xtics (";
    for (std::size_t i = 0; i < est.size(); ++i) {
      const double truth = truth_of(run, static_cast<int>(i));
      const double ref = std::isfinite(truth) && truth != 0.0 ? truth : est[i].value;
      block << i << " " << 100.0 * (est[i].value / ref - 1.0) << " " << 100.0 * (est[i].lower95 / ref - 1.0) << " "
            << 100.0 * (est[i].upper95 / ref - 1.0) << "\n";
      tics += (i ? ", " : "") + gnuplot_quote(est[i].name) + " " + std::to_string(i);  // labels, not data
    }
    block << "EOD\n";
    gp << block.str();
    figure("estimates", std::string("Estimates with 95 % intervals, relative to ") + (run.truth ? "the truth" : "the estimate"),
           "set datafile separator whitespace\nset xlabel ''\nset ylabel 'deviation [%]'\nset xrange [-0.5:" +
               std::to_string(est.size()) + "-0.5]\n" + tics + ")\nplot $est using 1:2:3:4 with yerrorbars pt 7 lw 2 notitle, 0 "
               "with lines lc rgb '#999999' notitle\nset datafile separator ','\nunset xrange\nset xtics autofreq enhanced");
  }
  if (run.repetitions != nullptr && !run.repetitions->estimates.empty()) {
    const auto& params = run.repetitions->parameters;
    std::ostringstream body;
    body << "set xlabel 'estimate / truth - 1 [%]'\nset ylabel 'repetitions'\nset style fill solid 0.5\nbin(x, w) = w * "
            "floor(x / w)\nset multiplot layout 1," << params.size() << "\n";
    for (std::size_t i = 0; i < params.size(); ++i) {
      const double spread = 100.0 * params[i].empirical_std / std::abs(params[i].truth);  // [%]
      const double width = std::max(1e-6, 4.0 * spread / 15.0);
      // Tics about two standard deviations apart, on a 1-2-5 grid.
      const double raw = std::max(1e-6, 2.0 * spread), decade = std::pow(10.0, std::floor(std::log10(raw)));
      const double step = raw / decade < 2.0 ? decade : raw / decade < 5.0 ? 2.0 * decade : 5.0 * decade;
      body << "set xtics " << format_number(step) << "\nset title " << gnuplot_quote(params[i].name) << " noenhanced\nplot 'repetitions.csv' using (bin(100*(column(" << i + 1 << ")/"
           << format_number(params[i].truth) << "-1), " << format_number(width)
           << ")):(1.0) smooth frequency with boxes notitle\n";
    }
    body << "unset multiplot";
    figure("repetition_histograms", "Estimates over the repetitions", body.str());
  }
  run_gnuplot_script(dir, gp.str(), set);
  return set;
}

robust::CorrelatedParameters read_identification_estimates(const std::string& path) {
  // A regular file only (a FIFO or /dev/zero is refused before it is read), of at most 16 MiB.
  const std::string text = read_user_file(path, "identification estimates", 16 * kMiB);
  json j;
  try {
    j = json::parse(text);
  } catch (const json::exception& e) {
    throw InputError(path + ": not valid JSON: " + e.what());
  }
  robust::CorrelatedParameters c;
  c.source = path;
  // Flagged not identifiable: its covariance does not bound what the data left undetermined.
  const bool refused = j.is_object() && ((j.contains("identifiable") && j["identifiable"] == false) ||
                                         (j.contains("identifiability") && j["identifiability"].is_object() &&
                                          j["identifiability"].contains("rank") && j["identifiability"]["rank"].is_number() &&
                                          j.contains("names") && j["names"].is_array() &&
                                          j["identifiability"]["rank"].get<double>() < static_cast<double>(j["names"].size())));
  if (refused) {
    std::string why = j.contains("identifiable_reason") && j["identifiable_reason"].is_string()
                          ? j["identifiable_reason"].get<std::string>()
                          : std::string("rank below the number of parameters");
    for (char& ch : why)
      if (ch == '\n' || ch == '\r') ch = ' ';  // the message stays on one line
    throw InputError(path + ": identifiable = false: an estimate flagged not identifiable (" + why +
                     ") has no finite covariance and cannot be the mismatch of a later stage; identify from an "
                     "experiment that excites every parameter");
  }
  try {
    const json& names = j.at("names");
    const json& cov = j.at("covariance");
    const std::size_t n = names.size();
    if (n == 0) throw InputError(path + ": names: must list at least one parameter");
    c.mean.resize(static_cast<Eigen::Index>(n));
    c.covariance.resize(static_cast<Eigen::Index>(n), static_cast<Eigen::Index>(n));
    if (cov.size() != n) throw InputError(path + ": covariance: must be " + std::to_string(n) + " x " + std::to_string(n));
    for (std::size_t i = 0; i < n; ++i) {
      const std::string name = names.at(i).get<std::string>();
      // Only plant parameters vary jointly (the nominal plant moves to their mean). The name as JSON
      // (quoted, escaped): the message stays on one line whatever the file holds.
      const sim::Quantity* q = sim::find_quantity(name);
      if (q == nullptr || !q->is(sim::kIdentified))
        throw InputError(path + ": names[" + std::to_string(i) + "] = " + json(name).dump() +
                         ": not a plant parameter: must be one of " + sim::quantity_names_text(sim::kIdentified));
      for (std::size_t k = 0; k < i; ++k)
        if (c.names[k] == name)
          throw InputError(path + ": names[" + std::to_string(i) + "] = " + name + ": already listed as names[" +
                           std::to_string(k) + "]; each parameter may appear once");
      c.names.push_back(name);
      const json& value = j.at("parameters").at(name).at("value");
      if (!value.is_number()) throw InputError(path + ": parameters." + name + ".value: must be a number");
      c.mean[static_cast<Eigen::Index>(i)] = value.get<double>();
      if (cov.at(i).size() != n) throw InputError(path + ": covariance[" + std::to_string(i) + "]: must have " + std::to_string(n) + " entries");
      for (std::size_t k = 0; k < n; ++k) {
        if (!cov.at(i).at(k).is_number())
          throw InputError(path + ": covariance[" + std::to_string(i) + "][" + std::to_string(k) + "]: must be a number");
        c.covariance(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(k)) = cov.at(i).at(k).get<double>();
      }
    }
  } catch (const json::exception& e) {
    throw InputError(path + ": missing or malformed field: " + e.what());
  }
  robust::MultivariateNormal(c.mean, c.covariance, path);  // SPD check: "<path>: covariance: <rule>"
  return c;
}

IdentificationOutcome identification_outcome(const IdentificationRun& run) {
  IdentificationOutcome o;
  const ident::NlsResult& n = run.result.nls;
  o.usable = ident::estimate_usable(run.result);  // as identification_usable reads summary.json
  o.flags = identification_flags(run);
  o.document = json::parse(estimates_json(run));  // what estimates.json holds
  if (!o.usable) return o;
  o.estimates.mean.resize(static_cast<Eigen::Index>(n.estimates.size()));
  for (std::size_t i = 0; i < n.estimates.size(); ++i) {
    o.estimates.names.push_back(n.estimates[i].name);
    o.estimates.mean[static_cast<Eigen::Index>(i)] = n.estimates[i].value;
  }
  o.estimates.covariance = n.covariance;
  return o;
}

IdentificationOutcome read_identification_outcome(const std::filesystem::path& dir) {
  IdentificationOutcome o;
  const std::filesystem::path summary = dir / "summary.json";
  o.usable = identification_usable(summary);
  if (std::filesystem::exists(summary)) o.flags = read_flags(summary, "identify");
  if (!o.usable) return o;
  const std::string estimates = (dir / "estimates.json").string();
  o.estimates = read_identification_estimates(estimates);
  o.document = json::parse(read_user_file(estimates, "identification estimates", 16 * kMiB));
  return o;
}

}  // namespace flgrip::report
