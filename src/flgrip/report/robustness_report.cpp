#include "flgrip/report/robustness_report.hpp"

#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <map>
#include <sstream>

#include "flgrip/core/error.hpp"
#include "flgrip/core/user_file.hpp"
#include "flgrip/core/version.hpp"
#include "flgrip/report/format.hpp"
#include "flgrip/report/plots.hpp"
#include "flgrip/robust/findings.hpp"
#include "flgrip/robust/metrics.hpp"
#include "flgrip/robust/sampling.hpp"
#include "flgrip/robust/statistics.hpp"
#include "flgrip/sim/quantities.hpp"

namespace flgrip::report {
namespace {

using nlohmann::json;

json number(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }
json interval(const robust::Interval& i) { return json::array({number(i.low), number(i.high)}); }

using robust::MetricColumn;
using robust::metric_columns;
using robust::successful_values;

std::vector<double> worse_joint(const robust::Campaign& c, const std::string& metric) {
  std::vector<double> v;
  const MetricColumn *a = nullptr, *b = nullptr;
  for (const MetricColumn& m : metric_columns()) {
    if (m.name == metric + "1") a = &m;
    if (m.name == metric + "2") b = &m;
  }
  for (const robust::SampleResult& s : c.samples)
    if (s.status == sim::Status::success) v.push_back(std::max(a->get(s.metrics), b->get(s.metrics)));
  return v;
}

// The successful point with the largest value of metric `m`, and that value (-1 if none succeeded).
std::pair<std::size_t, double> worst_point(const std::vector<robust::SweepPoint>& points, const MetricColumn& m) {
  std::size_t best = 0;
  double worst = -1.0;
  for (std::size_t i = 0; i < points.size(); ++i)
    if (points[i].status == sim::Status::success && m.get(points[i].metrics) > worst) {
      worst = m.get(points[i].metrics);
      best = i;
    }
  return {best, worst};
}

std::string describe_uncertainty(const std::vector<robust::UncertainParameter>& u,
                                 const robust::CorrelatedParameters* correlated) {
  std::string out;
  if (correlated != nullptr && !correlated->names.empty()) {
    for (std::size_t i = 0; i < correlated->names.size(); ++i) out.append(i ? ", " : "").append(correlated->names[i]);
    out.append(" jointly normal with the covariance of ").append(correlated->source);
    if (!u.empty()) out.append(", and ");
  }
  if (u.empty() && out.empty()) return "no parameter uncertainty";
  for (std::size_t i = 0; i < u.size(); ++i)
    out.append(i ? ", " : "").append(u[i].name).append(" ").append(
        u[i].description.empty() ? robust::to_string(u[i].distribution) : u[i].description);
  return out;
}

}  // namespace

Flags robustness_flags(const RobustnessRun& run) {
  return flags_of("robustness", robust::campaign_findings(run.campaign, run.nominal, run.final_error_limit, run.torque_limit));
}

std::string samples_csv_header(const RobustnessRun& run) {
  std::string out = "index,status";
  for (const robust::UncertainParameter& p : run.uncertain) out.append(",").append(p.name);
  if (run.correlated != nullptr)
    for (const std::string& name : run.correlated->names) out.append(",").append(name);
  for (const MetricColumn& m : metric_columns()) out.append(",").append(m.name);
  return out;
}

const char* envelopes_csv_header() { return "t,e1_p05,e1_p50,e1_p95,e2_p05,e2_p50,e2_p95"; }

std::string samples_csv(const RobustnessRun& run) {
  std::string out = samples_csv_header(run) + "\n";
  for (std::size_t i = 0; i < run.campaign.samples.size(); ++i) {
    const robust::SampleResult& s = run.campaign.samples[i];
    out.append(std::to_string(i)).append(",").append(sim::to_string(s.status));
    for (double v : s.parameters) out.append(",").append(format_number(v));
    for (const MetricColumn& m : metric_columns())
      out.append(",").append(s.status == sim::Status::success ? format_number(m.get(s.metrics)) : std::string());
    out += "\n";
  }
  return out;
}

std::string sweep_csv(const RobustnessRun& run, const std::vector<robust::SweepPoint>& points, bool corners) {
  std::string out = corners ? "corner" : "parameter,u";
  for (const robust::UncertainParameter& p : run.uncertain) out.append(",").append(p.name);
  out.append(",status");
  for (const MetricColumn& m : metric_columns()) out.append(",").append(m.name);
  out += "\n";
  for (std::size_t i = 0; i < points.size(); ++i) {
    const robust::SweepPoint& p = points[i];
    if (corners) out.append(std::to_string(i));
    else out.append(run.uncertain[p.parameter].name).append(",").append(format_number(p.u));
    for (double v : p.values) out.append(",").append(format_number(v));
    out.append(",").append(sim::to_string(p.status));
    for (const MetricColumn& m : metric_columns())
      out.append(",").append(p.status == sim::Status::success ? format_number(m.get(p.metrics)) : std::string());
    out += "\n";
  }
  return out;
}

std::string envelopes_csv(const robust::Envelopes& env) {
  std::string out = std::string(envelopes_csv_header()) + "\n";
  for (std::size_t k = 0; k < env.t.size(); ++k) {
    out.append(format_number(env.t[k]));
    for (int j = 0; j < 2; ++j)
      for (const std::vector<Vec2>* band : {&env.p05, &env.p50, &env.p95}) out.append(",").append(format_number((*band)[k][j]));
    out += "\n";
  }
  return out;
}

std::string robustness_summary_json(const RobustnessRun& run) {
  const robust::Campaign& c = run.campaign;
  json metrics = json::object();
  for (const MetricColumn& m : metric_columns()) {
    const std::vector<double> v = successful_values(c, m);
    const robust::SummaryStatistics s = robust::summarize(v);
    // argmax indexes the successful samples: map it back to the sample index.
    std::size_t worst = 0, k = 0;
    for (std::size_t i = 0; i < c.samples.size(); ++i)
      if (c.samples[i].status == sim::Status::success && k++ == s.argmax) worst = i;
    metrics[m.name] = {{"n", s.n},
                       {"mean", number(s.mean)},
                       {"mean_ci95", interval(s.mean_ci95)},
                       {"std", number(s.std)},
                       {"min", number(s.min)},
                       {"max", number(s.max)},
                       {"worst_sample", worst},
                       {"p50", number(s.p50)},
                       {"p50_ci95", interval(s.p50_ci95)},
                       {"p95", number(s.p95)},
                       {"p95_ci95", interval(s.p95_ci95)},
                       {"p99", number(s.p99)},
                       {"p99_ci95", interval(s.p99_ci95)},
                       {"cvar95", number(s.cvar95)}};
  }
  json specs = json::array();
  for (const robust::SpecExceedance& spec : robust::spec_exceedances(c, run.final_error_limit, run.torque_limit)) {
    const robust::Exceedance& e = spec.exceedance;
    specs.push_back({{"metric", spec.metric},
                     {"limit", spec.limit},
                     {"count", e.count},
                     {"n", e.n},
                     {"probability", number(e.probability)},
                     {"wilson_ci95", interval(e.ci95)}});
  }
  json uncertain = json::array();
  for (const robust::UncertainParameter& p : run.uncertain)
    uncertain.push_back({{"name", p.name}, {"distribution", robust::to_string(p.distribution)}});
  json reasons = json::object();
  for (const auto& [reason, count] : c.failure_reasons)
    reasons[reason] = {{"count", count},
                       {"first_sample", c.first_failure_index.at(reason)},
                       {"first_message", c.first_failure_message.at(reason)}};
  json sensitivity = nullptr;
  if (run.sensitivity != nullptr) {
    const robust::SensitivityResult& r = *run.sensitivity;
    json per_metric = json::object();
    for (const auto& [metric, idx] : r.metrics) {
      json params = json::object();
      for (std::size_t i = 0; i < r.parameters.size(); ++i)
        params[r.parameters[i]] = {{"first", number(idx.first[i])},
                                   {"first_ci95", interval(idx.first_ci95[i])},
                                   {"total", number(idx.total[i])},
                                   {"total_ci95", interval(idx.total_ci95[i])}};
      per_metric[metric] = params;
    }
    sensitivity = {{"method", "Saltelli (first order), Jansen (total), bootstrap intervals"},
                   {"base_samples", r.base_samples},
                   {"simulations", r.simulations},
                   {"rows_used", r.rows_used},
                   {"failed_rows", r.failed_rows},
                   {"time_s", r.time_s},
                   {"indices", per_metric}};
  }
  json convergence = json::object();
  for (const char* metric : {"final_error", "max_abs_error"}) {
    json points = json::array();
    for (const robust::ConvergencePoint& p : robust::convergence(worse_joint(c, metric)))
      points.push_back({{"n", p.n}, {"mean", number(p.mean)}, {"half_width95", number(p.half_width95)}});
    convergence[std::string(metric) + "_worse_joint"] = points;
  }
  json worst_corner = nullptr;
  if (run.corners != nullptr) {
    worst_corner = json::object();
    for (const MetricColumn& m : metric_columns()) {
      const auto [best, worst] = worst_point(*run.corners, m);
      json values = json::object();
      for (std::size_t d = 0; d < run.uncertain.size(); ++d) values[run.uncertain[d].name] = (*run.corners)[best].values[d];
      worst_corner[m.name] = {{"value", number(worst)}, {"corner", best}, {"parameters", values}};
    }
  }
  const json j = {
      {"flags", flags_json(robustness_flags(run))},
      {"partial", run.planned_samples > 0 || run.interrupted_in != nullptr},
      {"checkpoint", {{"resumed_samples", run.checkpoint.resumed_samples},
                      {"corrupt_records_recomputed", run.checkpoint.corrupt_records_recomputed}}},
      {"interrupted_in", run.interrupted_in != nullptr ? json(run.interrupted_in) : json(nullptr)},
      {"samples_planned", run.planned_samples > 0 ? run.planned_samples : c.samples.size()},
      {"worst_corner", worst_corner},
      {"convergence", convergence},
      {"sensitivity", sensitivity},
      {"flgrip_version", std::string(version())},
      {"study", run.study_name},
      {"study_file", run.study_file},
      {"design", std::string(robust::to_string(run.options.design))},
      {"seed", run.options.seed},
      {"samples", c.samples.size()},
      {"failures", c.failures},
      {"failure_reasons", reasons},
      {"non_physical", {{"policy", std::string(robust::to_string(c.non_physical.policy))},
                        {"rejected", c.non_physical.rejected},
                        {"resampled", c.non_physical.resampled},
                        {"truncated", c.non_physical.truncated}}},
      {"threads", c.threads_used},  // of the samples computed in this run (0: all resumed)
      {"ranks", c.ranks},
      {"time_s", c.time_s},
      {"samples_resumed", run.checkpoint.resumed_samples},
      {"samples_computed", c.samples.size() - run.checkpoint.resumed_samples},
      {"samples_per_s", c.samples.size() > run.checkpoint.resumed_samples
                            ? number(static_cast<double>(c.samples.size() - run.checkpoint.resumed_samples) / std::max(c.time_s, 1e-9))
                            : json(nullptr)},
      {"uncertain", uncertain},
      {"units", {{"angle", "rad"}, {"torque", "N m"}, {"saturated_fraction", "fraction"}}},
      {"nominal", {{"max_abs_error", json::array({run.nominal.metrics.max_abs_error[0], run.nominal.metrics.max_abs_error[1]})},
                   {"final_error", json::array({run.nominal.metrics.final_error[0], run.nominal.metrics.final_error[1]})}}},
      {"metrics", metrics},
      {"specs", specs},
  };
  return j.dump(2) + "\n";
}

std::string robustness_markdown(const RobustnessRun& run, const PlotSet& plots) {
  const robust::Campaign& c = run.campaign;
  std::ostringstream md;
  md << "# Robustness report: " << run.study_name << "\n\n" << flags_markdown(robustness_flags(run))
     << "Study file `" << run.study_file << "`, flgrip " << version() << "; " << c.samples.size() << " samples ("
     << robust::to_string(run.options.design) << " design, seed " << run.options.seed << "), " << c.failures
     << " failed; " << c.samples.size() - run.checkpoint.resumed_samples << " computed in " << fmt(c.time_s, "%.3g") << " s on "
     << c.ranks << " rank(s) x " << c.threads_used << " threads ("
     << fmt((c.samples.size() - run.checkpoint.resumed_samples) / std::max(c.time_s, 1e-9), "%.0f") << " samples/s)"
     << (run.checkpoint.resumed_samples > 0 ? ", " + std::to_string(run.checkpoint.resumed_samples) + " resumed from a checkpoint" : std::string())
     << ". The controller keeps its nominal "
     << "model; `resolved.ini` repeats the run; `samples.csv` has one row per sample.\n\n";
  if (run.planned_samples > 0)
    md << "**Partial result: the campaign was interrupted after " << c.samples.size() << " of " << run.planned_samples
       << " samples. Run the same command again to resume it from its checkpoint.**\n\n";
  if (run.interrupted_in != nullptr)
    md << "**Partial result: every sample is here, but the run was interrupted during " << run.interrupted_in
       << ", which this report lacks. Run the same command again to complete it (the samples are checkpointed).**\n\n";
  // Headline.
  const robust::SummaryStatistics fin = robust::summarize(worse_joint(c, "final_error"));
  const robust::SummaryStatistics max = robust::summarize(worse_joint(c, "max_abs_error"));
  md << "**Headline.** With " << describe_uncertainty(run.uncertain, run.correlated) << ", 95 % of moves end within "
     << fmt(fin.p95 * 1e3, "%.3g") << " mrad of the goal (P95 of the final error on the worse joint; 95 % interval ["
     << fmt(fin.p95_ci95.low * 1e3, "%.3g") << ", " << fmt(fin.p95_ci95.high * 1e3, "%.3g")
     << "] mrad), and the largest tracking error during the move stays below " << fmt(max.p95 * 1e3, "%.3g")
     << " mrad in 95 % of them (nominal: " << fmt(run.nominal.metrics.max_abs_error.maxCoeff() * 1e3, "%.3g")
     << " mrad).";
  for (int j = 0; j < 2; ++j) {
    std::vector<double> v;
    for (const robust::SampleResult& s : c.samples)
      if (s.status == sim::Status::success) v.push_back(s.metrics.final_error[j]);
    const robust::Exceedance e = robust::exceedance(v, run.final_error_limit[j]);
    md << " Joint " << j + 1 << " misses its final-error spec of " << fmt(run.final_error_limit[j] * 1e3, "%.3g")
       << " mrad in " << fmt(100.0 * e.probability, "%.3g") << " % of moves (Wilson 95 % [" << fmt(100.0 * e.ci95.low, "%.3g")
       << ", " << fmt(100.0 * e.ci95.high, "%.3g") << "] %).";
  }
  // Which parameter drives the final error of the worse joint.
  if (run.sensitivity != nullptr && !run.sensitivity->parameters.empty()) {
    std::vector<double> f1, f2;
    for (const robust::SampleResult& s : c.samples)
      if (s.status == sim::Status::success) {
        f1.push_back(s.metrics.final_error[0]);
        f2.push_back(s.metrics.final_error[1]);
      }
    const int joint = robust::summarize(f2).p95 > robust::summarize(f1).p95 ? 2 : 1;
    for (const auto& [metric, idx] : run.sensitivity->metrics) {
      if (metric != "final_error" + std::to_string(joint)) continue;
      std::size_t best = 0;
      for (std::size_t i = 1; i < idx.first.size(); ++i)
        if (idx.first[i] > idx.first[best]) best = i;
      const std::string& name = run.sensitivity->parameters[best];
      const sim::Quantity* q = sim::find_quantity(name);  // plant parameters by what they are
      md << " The " << (q != nullptr && q->is(sim::kIdentified) ? std::string(q->what) : name) << " (" << name
         << ") alone drives "
         << fmt(100.0 * idx.first[best], "%.3g") << " % of the variance of joint " << joint
         << "'s final error (first-order Sobol index).";
    }
  }
  md << "\n\n";
  if (c.failures > 0) {
    md << "**Failed samples** (counted, not dropped):";
    for (const auto& [reason, count] : c.failure_reasons)
      md << " " << count << " " << reason << " (first: sample " << c.first_failure_index.at(reason) << ", "
         << c.first_failure_message.at(reason) << ");";
    md << "\n\n";
  }
  const robust::NonPhysicalCounts& np = c.non_physical;
  if (np.rejected + np.resampled + np.truncated > 0)
    md << "**Non-physical draws** (`[uncertainty] non_physical = " << robust::to_string(np.policy) << "`): "
       << np.rejected << " samples rejected (failed, not simulated), " << np.resampled << " resampled, "
       << np.truncated << " truncated to the physical bound.\n\n";
  md << "| metric | mean [95 % CI] | std | P50 | P95 [95 % CI] | P99 | CVaR95 | worst | unit |\n"
     << "|---|---|---|---|---|---|---|---|---|\n";
  for (const MetricColumn& m : metric_columns()) {
    const robust::SummaryStatistics s = robust::summarize(successful_values(c, m));
    const double k = m.display_scale;
    md << "| " << m.name << " | " << fmt(s.mean * k) << " [" << fmt(s.mean_ci95.low * k) << ", "
       << fmt(s.mean_ci95.high * k) << "] | " << fmt(s.std * k) << " | " << fmt(s.p50 * k) << " | " << fmt(s.p95 * k)
       << " [" << fmt(s.p95_ci95.low * k) << ", " << fmt(s.p95_ci95.high * k) << "] | " << fmt(s.p99 * k) << " | "
       << fmt(s.cvar95 * k) << " | " << fmt(s.max * k) << " | " << m.display_unit << " |\n";
  }
  if (run.corners != nullptr && !run.corners->empty()) {
    md << "\n## Worst case\n\nOver the " << run.corners->size() << " corners of the box (each parameter at the 0.5 % or "
       << "99.5 % quantile of its distribution):\n\n| metric | worst corner | value | P99 of the campaign | unit |\n"
       << "|---|---|---|---|---|\n";
    for (const MetricColumn& m : metric_columns()) {
      if (m.name.rfind("saturated", 0) == 0) continue;
      const auto [best, worst] = worst_point(*run.corners, m);
      std::string corner;
      for (std::size_t d = 0; d < run.uncertain.size(); ++d)
        corner.append(d ? ", " : "").append(run.uncertain[d].name).append((best >> d) & 1U ? " high" : " low");
      md << "| " << m.name << " | " << corner << " | " << fmt(worst * m.display_scale) << " | "
         << fmt(robust::summarize(successful_values(c, m)).p99 * m.display_scale) << " | " << m.display_unit << " |\n";
    }
  }
  if (run.sensitivity != nullptr) {
    const robust::SensitivityResult& r = *run.sensitivity;
    md << "\n## Sensitivity\n\nFirst-order / total Sobol indices (Saltelli / Jansen, " << r.base_samples << " base samples, "
       << r.simulations << " simulations, " << fmt(r.time_s, "%.3g") << " s; " << r.failed_rows
       << " rows with a failed simulation left out), 95 % bootstrap intervals:\n\n| metric |";
    for (const std::string& p : r.parameters) md << " " << p << " |";
    md << "\n|---|";
    for (std::size_t i = 0; i < r.parameters.size(); ++i) md << "---|";
    md << "\n";
    for (const auto& [metric, idx] : r.metrics) {
      if (metric.rfind("saturated", 0) == 0) continue;
      md << "| " << metric << " |";
      for (std::size_t i = 0; i < r.parameters.size(); ++i)
        md << " " << fmt(idx.first[i], "%.2f") << " / " << fmt(idx.total[i], "%.2f") << " |";
      md << "\n";
    }
  }
  md << "\nIntervals: Student t for the mean, distribution-free order statistics for the percentiles, Wilson for "
        "the exceedance probabilities. CVaR95 is the mean of the worst 5 %.\n\n";
  if (!plots.made) md << "Figures: not made (" << plots.message << ").\n\n";
  else
    for (const PlotSet::Figure& f : plots.figures) md << "## " << f.title << "\n\n![" << f.title << "](" << f.stem << ".png)\n\n";
  return md.str();
}

PlotSet make_robustness_plots(const OutputDir& dir, const RobustnessRun& run) {
  PlotSet set;
  std::ostringstream gp;
  gp << "# gnuplot script written by flgrip; rerun with: gnuplot plots.gp\n"
        "set datafile separator ','\nset datafile missing ''\nset key autotitle columnhead top left\nset grid\n";
  // Columns by name from the headers the files are written with (samples.csv holds the correlated
  // parameters too, after the independent ones).
  const std::string samples_header = samples_csv_header(run);
  const auto column_of = [&](const std::string& metric) { return csv_column(samples_header, metric); };
  const double n = static_cast<double>(std::max<std::size_t>(1, run.campaign.samples.size() - run.campaign.failures));
  const auto figure = [&](const std::string& stem, const std::string& title, const std::string& body) {
    add_figure(gp, set, stem, title, body);
  };
  for (const char* metric : {"max_abs_error", "final_error"}) {
    const std::string name = metric;
    std::string words = name;  // gnuplot's enhanced text would set "_e" as a subscript
    for (char& ch : words)
      if (ch == '_') ch = ' ';
    const std::size_t c1 = column_of(name + "1"), c2 = column_of(name + "2");
    figure(name + "_ecdf", "Empirical distribution of the " + words + " over the samples",
           "set xlabel " + gnuplot_quote(words + " [mrad]") + "\nset ylabel 'fraction of samples'\nset logscale x\n"
           "plot 'samples.csv' using (column(" + std::to_string(c1) + ")*1000):(1.0/" + format_number(n) +
               ") smooth cumulative lw 2 title 'joint 1', 'samples.csv' using (column(" + std::to_string(c2) +
               ")*1000):(1.0/" + format_number(n) + ") smooth cumulative lw 2 title 'joint 2'\nunset logscale x");
  }
  if (run.envelopes != nullptr) {
    for (int j = 1; j <= 2; ++j) {
      const std::string joint = std::to_string(j);
      const auto band = [&](const char* p) { return std::to_string(csv_column(envelopes_csv_header(), "e" + joint + "_" + p)); };
      const std::string lo = band("p05"), mid = band("p50"), hi = band("p95");
      figure("envelope_joint" + joint,
             "Tracking error of joint " + joint + " over the ensemble: median and 5-95 % band (" +
                 std::to_string(run.envelopes->samples_used) + " samples)",
             "set xlabel 't [s]'\nset ylabel 'e [mrad]'\nplot 'envelopes.csv' using 1:(column(" + lo + ")*1000):(column(" +
                 hi + ")*1000) with filledcurves lc rgb '#c6dbef' title '5-95 %', 'envelopes.csv' using 1:(column(" + mid +
                 ")*1000) with lines lw 2 lc rgb '#08519c' title 'median'");
    }
  }
  if (run.sensitivity != nullptr && !run.sensitivity->parameters.empty()) {
    // First-order and total indices of the final errors, as grouped bars.
    std::ostringstream block;
    block << "$sobol << EOD\nparameter S1_joint1 T_joint1 S1_joint2 T_joint2\n";
    const robust::SobolIndices *f1 = nullptr, *f2 = nullptr;
    for (const auto& [metric, idx] : run.sensitivity->metrics) {
      if (metric == "final_error1") f1 = &idx;
      if (metric == "final_error2") f2 = &idx;
    }
    // The names label the bars as quoted tic labels (row i sits at x = i), not as data.
    std::string tics = "set xtics noenhanced\nset xtics (";
    for (std::size_t i = 0; f1 != nullptr && f2 != nullptr && i < run.sensitivity->parameters.size(); ++i) {
      block << i << " " << f1->first[i] << " " << f1->total[i] << " " << f2->first[i] << " " << f2->total[i] << "\n";
      tics += (i ? ", " : "") + gnuplot_quote(run.sensitivity->parameters[i]) + " " + std::to_string(i);
    }
    block << "EOD\n";
    gp << block.str();
    figure("sobol_indices", "Sobol indices of the final error: first order and total",
           "set datafile separator whitespace\nset style data histograms\nset style histogram clustered gap 1\n"
           "set style fill solid 0.8 border -1\nset yrange [0:1.05]\nset xlabel ''\nset ylabel 'index'\n" + tics +
               ")\nplot $sobol using 2 title 'first order, joint 1', '' using 3 title 'total, joint 1', '' using 4 "
           "title 'first order, joint 2', '' using 5 title 'total, joint 2'\nunset yrange\nset xtics autofreq enhanced\n"
               "set datafile separator ','");
  }
  if (run.sweep != nullptr && !run.sweep->empty()) {
    // Final error of the worse joint against the relative change of each swept parameter.
    std::ostringstream block;
    std::string plot;
    for (std::size_t d = 0; d < run.uncertain.size(); ++d) {
      block << "$oat" << d << " << EOD\nchange error\n";
      const double nominal = run.nominal_values[d];
      for (const robust::SweepPoint& p : *run.sweep)
        if (p.parameter == d && p.status == sim::Status::success)
          block << (nominal != 0.0 ? 100.0 * (p.values[d] / nominal - 1.0) : p.values[d]) << " "
                << 1e3 * p.metrics.final_error.maxCoeff() << "\n";
      block << "EOD\n";
      plot += std::string(d ? ", " : "") + "$oat" + std::to_string(d) + " using 1:2 with linespoints lw 2 title " +
              gnuplot_quote(run.uncertain[d].name) + " noenhanced";
    }
    gp << block.str();
    figure("one_at_a_time", "Final error (worse joint) when one parameter changes, the others nominal",
           "set datafile separator whitespace\nset xlabel 'change of the parameter [%] (absolute for a zero nominal)'\n"
           "set ylabel 'final error [mrad]'\nplot " + plot + "\nset datafile separator ','");
  }
  {
    std::ostringstream block;
    block << "$conv << EOD\nn mean low high\n";  // a header: the script reads column heads
    for (const robust::ConvergencePoint& p : robust::convergence(worse_joint(run.campaign, "final_error")))
      block << p.n << " " << 1e3 * p.mean << " " << 1e3 * (p.mean - p.half_width95) << " " << 1e3 * (p.mean + p.half_width95)
            << "\n";
    block << "EOD\n";
    gp << block.str();
    figure("convergence", "Convergence of the mean final error (worse joint) with its 95 % interval",
           "set datafile separator whitespace\nset logscale x\nset xlabel 'samples N'\nset ylabel 'mean final error [mrad]'\n"
           "plot $conv using 1:3:4 with filledcurves lc rgb '#c6dbef' title '95 % interval', $conv using 1:2 with "
           "linespoints lw 2 pt 7 title 'mean'\nunset logscale x\nset datafile separator ','");
  }
  run_gnuplot_script(dir, gp.str(), set);
  return set;
}

RobustnessOutcome robustness_outcome(const RobustnessRun& run) {
  return {json::parse(robustness_summary_json(run)), robustness_flags(run)};
}

RobustnessOutcome read_robustness_outcome(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) throw InputError(file.string() + ": cannot open");
  RobustnessOutcome o;
  try {
    o.summary = json::parse(in);
  } catch (const json::exception& e) {
    throw InputError(file.string() + ": not JSON: " + e.what());
  }
  o.flags = read_flags(file, "robustness");
  return o;
}

}  // namespace flgrip::report
