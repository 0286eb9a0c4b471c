// Tests of the gnuplot figures: the one quoting rule for text in scripts (proved against the
// installed gnuplot with hostile names: nothing runs, the text prints literally), gnuplot run
// without a shell from a hostile folder name, and the robustness figures' columns taken by name
// from samples.csv's header for independent and identified (correlated) parameters.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "test_files.hpp"
#include "flgrip/report/output_dir.hpp"
#include "flgrip/report/plots.hpp"
#include "flgrip/report/robustness_report.hpp"
#include "flgrip/report/simulation_report.hpp"
#include "flgrip/robust/campaign.hpp"
#include "flgrip/robust/metrics.hpp"

namespace fs = std::filesystem;
using flgrip::test::read_file;
using flgrip::report::csv_column;
using flgrip::report::gnuplot_quote;

namespace {

bool gnuplot_installed() {
  const char* path = std::getenv("PATH");
  std::stringstream dirs(path != nullptr ? path : "");
  for (std::string d; std::getline(dirs, d, ':');)
    if (!d.empty() && ::access((fs::path(d) / "gnuplot").c_str(), X_OK) == 0) return true;
  return false;
}

// A fresh folder under the temporary directory, removed at the end.
struct Scratch {
  fs::path path = fs::temp_directory_path() / ("flgrip-report-plots-" + std::to_string(::getpid()) + "-" +
                                               std::to_string(counter++));
  Scratch() {
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~Scratch() { fs::remove_all(path); }
  static inline int counter = 0;
};

// Every file name below `dir` (recursively).
std::vector<std::string> names_below(const fs::path& dir) {
  std::vector<std::string> names;
  for (const fs::directory_entry& e : fs::recursive_directory_iterator(dir)) names.push_back(e.path().filename().string());
  return names;
}

// Hostile texts: quotes of both kinds, newlines, shell and gnuplot command substitution, macros,
// comments, backslashes, control characters and bytes that are not UTF-8. Each touches a file
// named PWNED... if anything executes it.
const std::vector<std::string>& hostile() {
  static const std::vector<std::string> texts = {
      "o';touch PWNED1;'",
      "\"; system('touch PWNED2') ; \"",
      "$(touch PWNED3)",
      "`touch PWNED4`",
      "a\nsystem('touch PWNED5')\nb",
      "x = 'touch PWNED6'; @x",
      "@x `touch PWNED7` \"`touch PWNED8`\"",
      "end with a backslash \\",
      "# not a comment; print 'PWNED9'",
      "tab\there, cr\rthere, bell\a, del\x7f, nul-free",
      std::string("latin-1 \xe9t\xe9, lone continuation \x80, truncated \xe2\x82, overlong \xc0\xaf, surrogate \xed\xa0\x80"),
      "valid UTF-8: \xc3\xa9t\xc3\xa9 \xe2\x82\xac \xf0\x9f\x98\x80, C1 \xc2\x85 control",
      "\\U+0041 and {/Symbol a}^2_x &{space} ~a",
  };
  return texts;
}

// What gnuplot_quote promises the text prints as (tab, CR and LF as a space; other controls and
// invalid bytes as U+FFFD).
const std::vector<std::string>& printed() {
  static const std::string r = "\xef\xbf\xbd";
  static const std::vector<std::string> texts = {
      "o';touch PWNED1;'",
      "\"; system('touch PWNED2') ; \"",
      "$(touch PWNED3)",
      "`touch PWNED4`",
      "a system('touch PWNED5') b",
      "x = 'touch PWNED6'; @x",
      "@x `touch PWNED7` \"`touch PWNED8`\"",
      "end with a backslash \\",
      "# not a comment; print 'PWNED9'",
      "tab here, cr there, bell" + r + ", del" + r + ", nul-free",
      "latin-1 " + r + "t" + r + ", lone continuation " + r + ", truncated " + r + r + ", overlong " + r + r +
          ", surrogate " + r + r + r,
      "valid UTF-8: \xc3\xa9t\xc3\xa9 \xe2\x82\xac \xf0\x9f\x98\x80, C1 " + r + " control",
      "\\U+0041 and {/Symbol a}^2_x &{space} ~a",
  };
  return texts;
}

}  // namespace

TEST(GnuplotQuote, IsASingleQuotedLiteralWithQuotesDoubledAndNothingElseSpecial) {
  EXPECT_EQ(gnuplot_quote(""), "''");
  EXPECT_EQ(gnuplot_quote("it's"), "'it''s'");
  EXPECT_EQ(gnuplot_quote("''"), "''''''");
  EXPECT_EQ(gnuplot_quote("a\nb\tc\rd"), "'a b c d'");
  EXPECT_EQ(gnuplot_quote("\\ \" ` @ $ ; #"), "'\\ \" ` @ $ ; #'");
  ASSERT_EQ(hostile().size(), printed().size());
  for (std::size_t i = 0; i < hostile().size(); ++i) {
    const std::string q = gnuplot_quote(hostile()[i]);
    SCOPED_TRACE(q);
    // One line, quoted at both ends, every inner ' doubled: the literal cannot be left.
    EXPECT_EQ(q.find('\n'), std::string::npos);
    ASSERT_GE(q.size(), 2u);
    EXPECT_EQ(q.front(), '\'');
    EXPECT_EQ(q.back(), '\'');
    const std::string inner = q.substr(1, q.size() - 2);
    for (std::size_t k = 0; k < inner.size(); ++k)
      if (inner[k] == '\'') {
        ASSERT_LT(k + 1, inner.size());
        EXPECT_EQ(inner[k + 1], '\'');
        ++k;
      }
    EXPECT_EQ(std::regex_replace(inner, std::regex("''"), "'"), printed()[i]);
  }
}

TEST(GnuplotQuote, HostileTextPrintsLiterallyInARealGnuplotRunFromAHostileFolder) {
  if (!gnuplot_installed()) GTEST_SKIP() << "gnuplot is not installed";
  const Scratch scratch;
  // The folder gnuplot runs in has a hostile name too: it is its working directory, never a command.
  const fs::path out = scratch.path / "o';touch PWNED0;' \"$(touch PWNED0)\" `touch PWNED0`";
  std::string script = "set print 'printed.txt'\n";
  for (const std::string& text : hostile())
    script += "print " + gnuplot_quote(text) + "\nset title " + gnuplot_quote(text) + "\nset xlabel " +
              gnuplot_quote(text) + "\n";
  // A figure whose title is hostile, through add_figure.
  flgrip::report::PlotSet set;
  std::ostringstream gp;
  gp << script << "set datafile separator ','\n";
  for (std::size_t i = 0; i < hostile().size(); ++i)
    flgrip::report::add_figure(gp, set, "figure" + std::to_string(i), hostile()[i],
                               "set key title " + gnuplot_quote(hostile()[i]) + "\nplot sin(x) title " +
                                   gnuplot_quote(hostile()[i]),
                               /*enhanced=*/false);
  {
    const flgrip::report::OutputDir dir(out, {"simulate", "s", "0", "0"});
    flgrip::report::run_gnuplot_script(dir, gp.str(), set);
    ASSERT_TRUE(set.made) << set.message << "\n" << read_file(dir.path("gnuplot.log"));
    std::string expected;
    for (const std::string& text : printed()) expected += text + "\n";
    EXPECT_EQ(read_file(dir.path("printed.txt")), expected);
    for (std::size_t i = 0; i < hostile().size(); ++i) EXPECT_TRUE(fs::exists(dir.path("figure" + std::to_string(i) + ".svg")));
  }
  for (const fs::path& where : {scratch.path, fs::current_path()})
    for (const std::string& name : names_below(where)) EXPECT_EQ(name.find("PWNED"), std::string::npos) << where / name;
}

TEST(GnuplotQuote, MissingGnuplotIsReportedNotThrown) {
  const Scratch scratch;
  const char* old = std::getenv("PATH");
  const std::string saved = old != nullptr ? old : "";
  ::setenv("PATH", scratch.path.c_str(), 1);  // an empty folder: exec fails with ENOENT
  flgrip::report::PlotSet set;
  {
    const flgrip::report::OutputDir dir(scratch.path / "out", {"simulate", "s", "0", "0"});
    flgrip::report::run_gnuplot_script(dir, "print 1\n", set);
  }
  ::setenv("PATH", saved.c_str(), 1);
  EXPECT_FALSE(set.made);
  EXPECT_NE(set.message.find("gnuplot not found"), std::string::npos) << set.message;
}

TEST(CsvColumn, NamesTheOneBasedColumnOfAHeader) {
  EXPECT_EQ(csv_column("a,b,c", "a"), 1u);
  EXPECT_EQ(csv_column("a,b,c", "c"), 3u);
  EXPECT_EQ(csv_column("a,bb,b\nb,x", "b"), 3u);  // whole names only, the first line only
  EXPECT_EQ(csv_column(flgrip::report::trajectory_csv_header(), "e2"), 17u);
  EXPECT_DEATH(csv_column("a,b", "x"), "");
}

namespace {

// The metric each ECDF figure of the robustness plots draws, per joint: the samples.csv header
// names of the column(N) in the figure's plot command.
std::vector<std::string> ecdf_columns(const std::string& gp, const std::string& stem, const std::string& header) {
  const std::size_t at = gp.find("set output '" + stem + ".png'");
  EXPECT_NE(at, std::string::npos) << stem;
  const std::size_t plot = gp.find("\nplot ", at);
  const std::string line = gp.substr(plot + 1, gp.find('\n', plot + 1) - plot - 1);
  std::vector<std::string> names, columns;
  std::stringstream h(header);
  for (std::string f; std::getline(h, f, ',');) names.push_back(f);
  const std::regex column(R"(column\((\d+)\))");
  for (std::sregex_iterator it(line.begin(), line.end(), column), end; it != end; ++it)
    columns.push_back(names.at(std::stoul((*it)[1]) - 1));
  return columns;
}

}  // namespace

TEST(RobustnessPlots, EachEcdfDrawsTheColumnOfItsMetricForIndependentAndIdentifiedParameters) {
  namespace robust = flgrip::robust;
  std::vector<robust::UncertainParameter> uncertain(2);
  uncertain[0].name = "l1";
  uncertain[1].name = "payload_mass";
  robust::CorrelatedParameters identified;
  identified.names = {"m1", "m2", "l2"};
  for (const bool with_identified : {false, true}) {
    SCOPED_TRACE(with_identified ? "independent and identified parameters" : "independent parameters");
    robust::CampaignOptions options;
    options.samples = 4;
    robust::Campaign campaign;
    campaign.samples.resize(4);
    for (robust::SampleResult& s : campaign.samples) s.parameters.assign(with_identified ? 5 : 2, 0.5);
    const flgrip::sim::SimSummary nominal;
    const flgrip::report::RobustnessRun run{"s", "s.ini", uncertain, options, campaign, nominal, {1.0, 1.0},
                                            flgrip::Vec2(1e-3, 1e-3), flgrip::Vec2(1.0, 1.0), nullptr,
                                            with_identified ? &identified : nullptr};
    const std::string header = flgrip::report::samples_csv_header(run);
    // The header is what samples.csv is written with.
    const std::string csv = flgrip::report::samples_csv(run);
    EXPECT_EQ(csv.substr(0, csv.find('\n')), header);
    const Scratch scratch;
    std::string gp;
    {
      const flgrip::report::OutputDir dir(scratch.path / "out", {"simulate", "s", "0", "0"});
      flgrip::report::make_robustness_plots(dir, run);  // gnuplot's outcome does not matter here
      gp = read_file(dir.path("plots.gp"));
    }
    for (const std::string metric : {"max_abs_error", "final_error"}) {
      const std::vector<std::string> expected = {metric + "1", metric + "2"};
      EXPECT_EQ(ecdf_columns(gp, metric + "_ecdf", header), expected) << metric;
    }
  }
}
