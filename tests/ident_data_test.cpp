// Tests of src/ident data handling: the dataset CSV loader and writer (every input rule names file,
// line, column and rule; the round trip is bit-exact), and Savitzky-Golay differentiation against
// published coefficient tables, exact polynomial derivatives, the filter's own predicted frequency
// response and noise gain (checked against sinusoids and seeded white noise), and linearity.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "flgrip/core/error.hpp"
#include "flgrip/core/random.hpp"
#include "flgrip/ident/dataset.hpp"
#include "flgrip/ident/differentiate.hpp"
#include "flgrip/ident/measured_log.hpp"
#include "test_support.hpp"

namespace flgrip {
namespace {

namespace fs = std::filesystem;
using ident::Dataset;
using ident::DerivativeEstimate;
using ident::SavitzkyGolayOptions;
using test::Draws;
using test::expect_input_error;

constexpr std::uint64_t kSeed = 20240613;

// Tolerances, each relative to the scale named next to its use.
constexpr double kTolTable = 1e-13;        // filter weights vs exact rational table entries
constexpr double kTolPolynomial = 1e-9;    // derivative of a polynomial vs the max |derivative|
constexpr double kTolBiasRelative = 0.01;  // measured sinusoid error vs predicted bias
constexpr double kTolBiasAbsolute = 1e-10; // ... or absolutely, where the bias is below roundoff
constexpr double kTolNoise = 0.02;         // empirical noise std vs predicted gain
constexpr double kTolRoundoff = 1e-12;     // two algebraically equal double computations
constexpr double kTolCollinear = 1e-9;     // error orthogonal to the true signal, vs its norm

// ---- files ---------------------------------------------------------------------------------

/// A scratch directory removed at the end of the test.
class TempDir {
 public:
  TempDir() {
    static int counter = 0;
    path_ = fs::temp_directory_path() /
            ("flgrip-ident-data-test-" + std::to_string(::getpid()) + "-" + std::to_string(counter++));
    fs::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  std::string write(const std::string& name, const std::string& content) const {
    const std::string file = (path_ / name).string();
    std::ofstream(file, std::ios::binary) << content;
    return file;
  }
  std::string path(const std::string& name) const { return (path_ / name).string(); }

 private:
  fs::path path_;
};

/// `count` valid rows of t,q1,q2,tau1,tau2 at t = 0, 0.01, ... (each ending in '\n').
std::string valid_rows(int count, int first = 0) {
  std::string rows;
  for (int k = first; k < first + count; ++k) {
    rows += format_number(0.01 * k) + ",0.5,-0.25,0.001,-0.002\n";
  }
  return rows;
}

/// Loads `content` from a file and returns the InputError message ("" and a failure otherwise).
std::string load_error(const TempDir& dir, const std::string& content, std::size_t min_samples,
                       std::string* path_out = nullptr) {
  static int counter = 0;
  const std::string path = dir.write("case" + std::to_string(counter++) + ".csv", content);
  if (path_out) *path_out = path;
  try {
    ident::load_dataset_csv(path, min_samples);
    ADD_FAILURE() << "no InputError for content:\n" << content;
  } catch (const InputError& e) {
    return e.what();
  }
  return {};
}

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

bool same_bits(const std::vector<Vec2>& a, const std::vector<Vec2>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t k = 0; k < a.size(); ++k) {
    if (!same_bits(a[k][0], b[k][0]) || !same_bits(a[k][1], b[k][1])) return false;
  }
  return true;
}

bool same_bits(const Dataset& a, const Dataset& b) {
  if (a.t.size() != b.t.size()) return false;
  for (std::size_t k = 0; k < a.t.size(); ++k) {
    if (!same_bits(a.t[k], b.t[k])) return false;
  }
  return same_bits(a.q, b.q) && same_bits(a.tau, b.tau) && same_bits(a.dq, b.dq) &&
         same_bits(a.ddq, b.ddq);
}

// ---- dataset -------------------------------------------------------------------------------

TEST(Dataset, LoadsColumnsInAnyOrderWithCommentsCrlfSpacesAndTrailingEmptyLine) {
  TempDir dir;
  const std::string content =
      "# recorded on the bench\r\n"
      "#   angles in rad\r\n"
      " tau2 , q1,t ,dq2,dq1, q2,tau1\r\n"
      " 4 , 1.5 ,0, -1e-3 , +2 , -0.25 ,3\r\n"
      "8,2.5,0.125,7,6,-0.5,6e0\r\n"
      "\r\n";
  const Dataset d = ident::load_dataset_csv(dir.write("ok.csv", content), 2);
  ASSERT_EQ(d.size(), 2u);
  EXPECT_TRUE(d.has_velocities());
  EXPECT_FALSE(d.has_accelerations());
  EXPECT_EQ(d.t, (std::vector<double>{0.0, 0.125}));
  EXPECT_EQ(d.q[0], Vec2(1.5, -0.25));
  EXPECT_EQ(d.q[1], Vec2(2.5, -0.5));
  EXPECT_EQ(d.tau[0], Vec2(3.0, 4.0));
  EXPECT_EQ(d.tau[1], Vec2(6.0, 8.0));
  EXPECT_EQ(d.dq[0], Vec2(2.0, -1e-3));
  EXPECT_EQ(d.dq[1], Vec2(6.0, 7.0));
  EXPECT_TRUE(d.ddq.empty());
}

TEST(Dataset, CsvRoundTripIsBitExact) {
  // 200 rows of random values spanning many magnitudes, plus -0, the smallest subnormal and the
  // largest double; each combination of optional columns.
  Draws draws(kSeed);
  const auto value = [&] {
    return (draws.uniform(0.0, 1.0) < 0.5 ? -1.0 : 1.0) * std::exp(draws.uniform(-40.0, 40.0));
  };
  for (int variant = 0; variant < 4; ++variant) {
    Dataset d;
    double t = -1.0;
    for (int k = 0; k < 200; ++k) {
      t += std::exp(draws.uniform(-20.0, 0.0));
      d.t.push_back(t);
      d.q.emplace_back(value(), value());
      d.tau.emplace_back(value(), value());
      if (variant & 1) d.dq.emplace_back(value(), value());
      if (variant & 2) d.ddq.emplace_back(value(), value());
    }
    d.q[3] = Vec2(-0.0, std::numeric_limits<double>::denorm_min());
    d.tau[4] = Vec2(std::numeric_limits<double>::max(), -std::numeric_limits<double>::min());
    TempDir dir;
    const std::string path = dir.write("round.csv", ident::dataset_csv(d));
    const Dataset back = ident::load_dataset_csv(path);
    EXPECT_TRUE(same_bits(back, d)) << "variant " << variant;
    EXPECT_TRUE(back == d) << "variant " << variant;
    EXPECT_EQ(back.has_velocities(), (variant & 1) != 0);
    EXPECT_EQ(back.has_accelerations(), (variant & 2) != 0);
    // Writing what was read gives the same text.
    EXPECT_EQ(ident::dataset_csv(back), ident::dataset_csv(d));
  }
}

TEST(Dataset, UnreadableFileNamesPathAndReason) {
  TempDir dir;
  const std::string path = dir.path("does-not-exist.csv");
  try {
    ident::load_dataset_csv(path);
    FAIL() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), path + ": cannot open data file: " + std::strerror(ENOENT));
  }
  // A directory is refused before it is read.
  const std::string directory = dir.path("");
  try {
    ident::load_dataset_csv(directory);
    FAIL() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), directory + ": data file is a directory: flgrip reads only regular files");
  }
}

TEST(Dataset, EveryBadInputNamesFileLineColumnAndRule) {
  TempDir dir;
  const std::string header = "t,q1,q2,tau1,tau2\n";
  struct Case {
    std::string what, content;
    std::size_t min_samples;
    std::string location;           // ":<line>: " or ": " after the path
    std::vector<std::string> parts;  // substrings the message must contain
  };
  const std::vector<Case> cases = {
      {"empty file", "", 2, ": ", {"empty file", "t,q1,q2,tau1,tau2"}},
      {"comments only", "# nothing\n\n# here\n", 2, ": ", {"empty file"}},
      {"missing column", "t,q1,tau2,q2\n" + valid_rows(2), 2, ":1: ",
       {"missing required column tau1"}},
      {"unknown column", "# c\nt,q1,q2,tau1,tau2,qq3\n", 2, ":2: ",
       {"unknown column \"qq3\"", "field 6", "must be one of"}},
      {"duplicate column", "t,q1,q2,tau1,q1,tau2\n", 2, ":1: ",
       {"duplicate column q1", "fields 2 and 5"}},
      {"dq1 without dq2", "t,q1,q2,tau1,tau2,dq1\n", 2, ":1: ",
       {"column dq1 without dq2", "both present or both absent"}},
      {"ddq2 without ddq1", "t,q1,q2,ddq2,tau1,tau2\n", 2, ":1: ",
       {"column ddq2 without ddq1", "both present or both absent"}},
      {"too few fields", header + valid_rows(2) + "0.5,1,2,3\n", 2, ":4: ",
       {"row has 4 fields, expected 5"}},
      {"too many fields", "#\n" + header + "0,1,2,3,4,5\n", 2, ":3: ",
       {"row has 6 fields, expected 5"}},
      {"word", header + "0,abc,2,3,4\n", 2, ":2: ", {"q1 = \"abc\"", "must be a number"}},
      {"trailing garbage", header + valid_rows(1) + "1,1,2,3,1.0x\n", 2, ":3: ",
       {"tau2 = \"1.0x\"", "must be a number"}},
      {"empty field", header + "0,1, ,3,4\n", 2, ":2: ", {"q2 = \"\"", "must be a number"}},
      {"hex", header + "0,1,2,0x10,4\n", 2, ":2: ", {"tau1 = \"0x10\"", "must be a number"}},
      {"nan", header + "0,1,2,3,nan\n", 2, ":2: ", {"tau2 = \"nan\"", "must be a finite number"}},
      {"inf", header + valid_rows(2) + "1,-inf,2,3,4\n", 2, ":4: ",
       {"q1 = \"-inf\"", "must be a finite number"}},
      {"overflow", header + "1e999,1,2,3,4\n", 2, ":2: ",
       {"t = \"1e999\"", "must be a finite number"}},
      {"t repeated", header + valid_rows(3) + "0.02,1,2,3,4\n", 2, ":5: ",
       {"t = 0.02", "must be strictly increasing", "previous t = 0.02 at line 4"}},
      {"t decreasing", "# a\n" + header + valid_rows(2) + "-1,1,2,3,4\n", 2, ":5: ",
       {"t = -1", "must be strictly increasing", "previous t = 0.01 at line 4"}},
      {"empty line inside", header + valid_rows(2) + "\n" + valid_rows(2, 2), 2, ":4: ",
       {"empty line inside the data", "expected 5 fields"}},
      {"too few samples", header + valid_rows(3) + "\n\n", 20, ": ",
       {"needs at least 20 samples, found 3"}},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.what);
    std::string path;
    const std::string message = load_error(dir, c.content, c.min_samples, &path);
    EXPECT_EQ(message.rfind(path + c.location, 0), 0u)
        << "message '" << message << "' does not start with '" << path + c.location << "'";
    EXPECT_EQ(message.find('\n'), std::string::npos) << "message is not one line: " << message;
    for (const std::string& part : c.parts) {
      EXPECT_NE(message.find(part), std::string::npos)
          << "message '" << message << "' does not contain '" << part << "'";
    }
  }
}

TEST(Dataset, ExactlyMinSamplesRowsAreAccepted) {
  TempDir dir;
  const Dataset d = ident::load_dataset_csv(dir.write("20.csv", "t,q1,q2,tau1,tau2\n" + valid_rows(20)));
  EXPECT_EQ(d.size(), 20u);
  EXPECT_FALSE(d.has_velocities());
  EXPECT_FALSE(d.has_accelerations());
}

// ---- Savitzky-Golay ------------------------------------------------------------------------

TEST(SavitzkyGolay, WeightsMatchPublishedTables) {
  // Savitzky & Golay (1964) convolution tables (as corrected by Steinier et al. 1972).
  struct Table {
    int half_window, order, derivative;
    std::vector<double> numerators;
    double denominator;
  };
  const std::vector<Table> tables = {
      {2, 2, 0, {-3, 12, 17, 12, -3}, 35},
      {2, 2, 1, {-2, -1, 0, 1, 2}, 10},
      {2, 2, 2, {2, -1, -2, -1, 2}, 7},
      {2, 3, 1, {1, -8, 0, 8, -1}, 12},
      {3, 4, 0, {5, -30, 75, 131, 75, -30, 5}, 231},
      {3, 2, 0, {-2, 3, 6, 7, 6, 3, -2}, 21},
      {3, 2, 2, {5, 0, -3, -4, -3, 0, 5}, 42},
  };
  for (const Table& tab : tables) {
    SCOPED_TRACE("m = " + std::to_string(tab.half_window) + ", order = " +
                 std::to_string(tab.order) + ", d = " + std::to_string(tab.derivative));
    const Eigen::VectorXd h = ident::savitzky_golay_weights({tab.half_window, tab.order},
                                                            tab.derivative);
    ASSERT_EQ(h.size(), static_cast<Eigen::Index>(tab.numerators.size()));
    for (Eigen::Index j = 0; j < h.size(); ++j) {
      EXPECT_NEAR(h[j], tab.numerators[j] / tab.denominator, kTolTable) << "j = " << j;
    }
  }
}

TEST(SavitzkyGolay, NoiseGainOfQuadraticFitMatchesClosedForm) {
  // For the quadratic fit, ||h_0||^2 is the centre weight 3(3m^2 + 3m - 1)/((2m-1)(2m+1)(2m+3))
  // (h_0 is a row of a projection) and h_1 = j / sum j^2, so ||h_1||^2 = 3 / (m(m+1)(2m+1)).
  const double dt = 0.004;
  for (int m = 2; m <= 30; ++m) {
    const Eigen::Vector3d gain = ident::savitzky_golay_noise_gain({m, 2}, dt);
    const double mm = m;
    const double g0 = std::sqrt(3.0 * (3 * mm * mm + 3 * mm - 1) /
                                ((2 * mm - 1) * (2 * mm + 1) * (2 * mm + 3)));
    const double g1 = std::sqrt(3.0 / (mm * (mm + 1) * (2 * mm + 1))) / dt;
    EXPECT_NEAR(gain[0], g0, kTolRoundoff * g0) << "m = " << m;
    EXPECT_NEAR(gain[1], g1, kTolRoundoff * g1) << "m = " << m;
  }
}

TEST(SavitzkyGolay, PolynomialsUpToOrderAreDifferentiatedExactlyIncludingEdges) {
  // 60 cases: orders 2..6, three window widths each, four random polynomials of degree 0..order
  // in the scaled time s = (t - tc) / T, 150 samples from t0 = 0.37 s with dt = 0.01 s.
  Draws draws(kSeed, 1);
  const int n = 150;
  const double t0 = 0.37, dt = 0.01, T = 0.5, tc = t0 + 0.5 * (n - 1) * dt;
  int cases = 0;
  for (int order = 2; order <= 6; ++order) {
    for (int m : {order / 2 + 1, order + 3, 20}) {
      for (int trial = 0; trial < 4; ++trial, ++cases) {
        const int degree = trial == 0 ? order : static_cast<int>(draws.uniform(0.0, order + 1.0));
        std::vector<Vec2> c(degree + 1);
        for (Vec2& ck : c) ck = draws.uniform2(-1.0, 1.0);
        // p(t) = sum c_k s^k: value and derivatives in t by Horner on the derivative coefficients.
        const auto eval = [&](double t, int d) {
          const double s = (t - tc) / T;
          Vec2 sum = Vec2::Zero();
          for (int k = degree; k >= d; --k) {
            double falling = 1.0;
            for (int i = 0; i < d; ++i) falling *= (k - i);
            sum = sum * s + falling * c[k];
          }
          return Vec2(sum / std::pow(T, d));
        };
        std::vector<double> t(n);
        std::vector<Vec2> q(n);
        for (int k = 0; k < n; ++k) {
          t[k] = t0 + k * dt;
          q[k] = eval(t[k], 0);
        }
        const DerivativeEstimate est = ident::savitzky_golay(t, q, {m, order});
        ASSERT_EQ(est.first, static_cast<std::size_t>(m));
        ASSERT_EQ(est.last, static_cast<std::size_t>(n - 1 - m));
        const std::vector<Vec2>* got[3] = {&est.q, &est.dq, &est.ddq};
        for (int d = 0; d < 3; ++d) {
          double scale = 1e-300;
          for (int k = 0; k < n; ++k) scale = std::max(scale, eval(t[k], d).cwiseAbs().maxCoeff());
          if (degree < d) scale = std::max(scale, eval(t[0], 0).cwiseAbs().maxCoeff() / std::pow(T, d));
          for (int k = 0; k < n; ++k) {
            const double error = ((*got[d])[k] - eval(t[k], d)).cwiseAbs().maxCoeff();
            ASSERT_LE(error, kTolPolynomial * scale)
                << "order " << order << ", m " << m << ", degree " << degree << ", d " << d
                << ", sample " << k;
          }
        }
      }
    }
  }
  EXPECT_EQ(cases, 60);
}

TEST(SavitzkyGolay, SinusoidInteriorErrorEqualsPredictedBias) {
  // For q = A sin(w t + phi) the centred estimate of the d-th derivative is the true one scaled by
  // a real factor (the filter is zero-phase), so ||error|| / ||true|| over the interior is the
  // predicted relative bias |H_d - (i w)^d| / w^d. 8 filter/frequency cases x 3 derivatives.
  struct Case {
    SavitzkyGolayOptions options;
    double dt, omega;
  };
  const std::vector<Case> cases = {
      {{12, 4}, 1e-3, 10.0}, {{12, 4}, 1e-3, 40.0},  {{12, 4}, 1e-3, 120.0},
      {{5, 2}, 0.01, 2.0},   {{5, 2}, 0.01, 8.0},    {{20, 6}, 2e-3, 30.0},
      {{20, 6}, 2e-3, 80.0}, {{3, 3}, 0.005, 50.0},
  };
  for (const Case& c : cases) {
    const int n = 2000;
    const double A = 0.7, phi = 0.3;
    std::vector<double> t(n);
    std::vector<Vec2> q(n);
    for (int k = 0; k < n; ++k) {
      t[k] = 0.1 + k * c.dt;
      q[k] = Vec2(A * std::sin(c.omega * t[k] + phi), -A * std::cos(c.omega * t[k]));
    }
    const DerivativeEstimate est = ident::savitzky_golay(t, q, c.options);
    const std::vector<Vec2>* got[3] = {&est.q, &est.dq, &est.ddq};
    for (int d = 0; d < 3; ++d) {
      const double bias = ident::savitzky_golay_bias(c.options, c.dt, d, c.omega);
      const double wd = std::pow(c.omega, d);
      for (int joint = 0; joint < 2; ++joint) {
        double err2 = 0.0, true2 = 0.0;
        for (std::size_t k = est.first; k <= est.last; ++k) {
          // d-th derivative of sin(x + phi) is sin(x + phi + d pi/2); of -cos(x), -cos(x + d pi/2).
          const double x = c.omega * t[k] + d * kPi / 2;
          const double exact = joint == 0 ? A * wd * std::sin(x + phi) : -A * wd * std::cos(x);
          const double e = (*got[d])[k][joint] - exact;
          err2 += e * e;
          true2 += exact * exact;
        }
        const double measured = std::sqrt(err2 / true2);
        EXPECT_NEAR(measured, bias, kTolBiasRelative * bias + kTolBiasAbsolute)
            << "m " << c.options.half_window << ", order " << c.options.order << ", omega "
            << c.omega << ", d " << d << ", joint " << joint;
      }
    }
  }
  // The cases span biases from negligible to large, so the comparison is not vacuous.
  EXPECT_LT(ident::savitzky_golay_bias({12, 4}, 1e-3, 2, 10.0), 1e-6);
  EXPECT_GT(ident::savitzky_golay_bias({5, 2}, 0.01, 1, 8.0), 1e-2);
}

TEST(SavitzkyGolay, InteriorEstimatesHaveNoTimeLag) {
  // Zero phase: the interior error is a multiple of the true derivative (nothing in quadrature),
  // whereas a lag of even 1 % of a sample would leave a quadrature part of 0.01 w dt ||true||.
  const SavitzkyGolayOptions options{12, 4};
  const double dt = 1e-3, omega = 60.0;
  const int n = 1500;
  std::vector<double> t(n);
  std::vector<Vec2> q(n);
  for (int k = 0; k < n; ++k) {
    t[k] = k * dt;
    q[k] = Vec2(std::sin(omega * t[k] + 1.0), std::sin(omega * t[k]));
  }
  const DerivativeEstimate est = ident::savitzky_golay(t, q, options);
  const std::vector<Vec2>* got[3] = {&est.q, &est.dq, &est.ddq};
  for (int d = 0; d < 3; ++d) {
    Eigen::VectorXd exact(est.last - est.first + 1), error(exact.size());
    for (std::size_t k = est.first; k <= est.last; ++k) {
      exact[k - est.first] = std::pow(omega, d) * std::sin(omega * t[k] + 1.0 + d * kPi / 2);
      error[k - est.first] = (*got[d])[k][0] - exact[k - est.first];
    }
    const double along = error.dot(exact) / exact.squaredNorm();
    const double quadrature = (error - along * exact).norm();
    EXPECT_LE(quadrature, kTolCollinear * exact.norm()) << "d " << d;
    EXPECT_GT(std::abs(along), 1e-9) << "d " << d << ": the test needs a measurable bias";
    EXPECT_LT(kTolCollinear, 0.01 * omega * dt);
  }
}

TEST(SavitzkyGolay, WhiteNoiseStdMatchesNoiseGain) {
  // 200000 samples of white noise, std 1e-3 rad, independent streams per joint; the filter output
  // is correlated over a window (about 25 samples), so about 8000 independent values per estimate
  // and a statistical spread of about 0.8 % of the std: 2 % is 2.5 sigma.
  const SavitzkyGolayOptions options{12, 4};
  const double dt = 2e-3, sigma = 1e-3;
  const int n = 200000;
  const CounterRng rng1(kSeed, 11), rng2(kSeed, 12);
  std::vector<double> t(n);
  std::vector<Vec2> q(n);
  for (int k = 0; k < n; ++k) {
    t[k] = k * dt;
    q[k] = sigma * Vec2(rng1.normal(k), rng2.normal(k));
  }
  const DerivativeEstimate est = ident::savitzky_golay(t, q, options);
  const Eigen::Vector3d gain = ident::savitzky_golay_noise_gain(options, dt);
  const std::vector<Vec2>* got[3] = {&est.q, &est.dq, &est.ddq};
  for (int d = 0; d < 3; ++d) {
    for (int joint = 0; joint < 2; ++joint) {
      double sum = 0.0, sum2 = 0.0;
      const double count = static_cast<double>(est.last - est.first + 1);
      for (std::size_t k = est.first; k <= est.last; ++k) {
        const double v = (*got[d])[k][joint];
        sum += v;
        sum2 += v * v;
      }
      const double mean = sum / count;
      const double std_dev = std::sqrt(sum2 / count - mean * mean);
      EXPECT_NEAR(std_dev, gain[d] * sigma, kTolNoise * gain[d] * sigma)
          << "d " << d << ", joint " << joint;
    }
  }
}

TEST(SavitzkyGolay, EdgeSamplesComeFromEndWindowsAndAreNoisierAtTheEnds) {
  // The first m and last m outputs are the end windows' fits evaluated off-centre: they equal the
  // off-centre weights applied to the first/last 2m+1 samples, and at the very first and last
  // sample those weights amplify white noise at least as much as the centred ones.
  const SavitzkyGolayOptions options{6, 3};
  const int m = options.half_window, width = 2 * m + 1, n = 40;
  const double dt = 0.02;
  Draws draws(kSeed, 2);
  std::vector<double> t(n);
  std::vector<Vec2> q(n);
  for (int k = 0; k < n; ++k) {
    t[k] = k * dt;
    q[k] = draws.angles();
  }
  const DerivativeEstimate est = ident::savitzky_golay(t, q, options);
  const std::vector<Vec2>* got[3] = {&est.q, &est.dq, &est.ddq};
  for (const SavitzkyGolayOptions& o : {options, SavitzkyGolayOptions{}, SavitzkyGolayOptions{5, 2}}) {
    for (int d = 0; d < 3; ++d) {
      const double centred = ident::savitzky_golay_weights(o, d, 0).norm();
      for (int end : {-o.half_window, o.half_window}) {
        EXPECT_GE(ident::savitzky_golay_weights(o, d, end).norm(), centred * (1 - kTolRoundoff))
            << "m " << o.half_window << ", order " << o.order << ", d " << d << ", end " << end;
      }
    }
  }
  for (int d = 0; d < 3; ++d) {
    const double scale = std::pow(dt, -d);
    for (int offset = -m; offset <= m; ++offset) {
      if (offset == 0) continue;
      const Eigen::VectorXd h = ident::savitzky_golay_weights(options, d, offset);
      // Left end: sample k = m + offset for offset < 0; right end: n - 1 - m + offset for > 0.
      const int k = offset < 0 ? m + offset : n - 1 - m + offset;
      const int start = offset < 0 ? 0 : n - width;
      Vec2 expected = Vec2::Zero();
      for (int j = 0; j < width; ++j) expected += h[j] * q[start + j];
      expected *= scale;
      const double tol = kTolRoundoff * h.lpNorm<1>() * scale * kPi;
      EXPECT_NEAR((*got[d])[k][0], expected[0], tol) << "d " << d << ", k " << k;
      EXPECT_NEAR((*got[d])[k][1], expected[1], tol) << "d " << d << ", k " << k;
    }
  }
}

TEST(SavitzkyGolay, FilterIsLinear) {
  // filter(a x + b y) = a filter(x) + b filter(y) on 500 samples of two random signals, up to
  // roundoff of the (2m+1)-term sums, bounded via the noise gain.
  const SavitzkyGolayOptions options{9, 5};
  const double dt = 0.005, a = 2.5, b = -0.75;
  const int n = 500;
  Draws draws(kSeed, 3);
  std::vector<double> t(n);
  std::vector<Vec2> x(n), y(n), z(n);
  for (int k = 0; k < n; ++k) {
    t[k] = 3.0 + k * dt;
    x[k] = Vec2(std::sin(3.0 * t[k]), std::cos(t[k])) + 0.01 * draws.uniform2(-1.0, 1.0);
    y[k] = draws.angles();
    z[k] = a * x[k] + b * y[k];
  }
  const DerivativeEstimate fx = ident::savitzky_golay(t, x, options);
  const DerivativeEstimate fy = ident::savitzky_golay(t, y, options);
  const DerivativeEstimate fz = ident::savitzky_golay(t, z, options);
  const Eigen::Vector3d gain = ident::savitzky_golay_noise_gain(options, dt);
  const double input_scale = std::abs(a) * 1.01 + std::abs(b) * kPi;
  const DerivativeEstimate* f[3] = {&fx, &fy, &fz};
  for (int d = 0; d < 3; ++d) {
    const auto& get = [d](const DerivativeEstimate& e) -> const std::vector<Vec2>& {
      return d == 0 ? e.q : (d == 1 ? e.dq : e.ddq);
    };
    // Edge weights are larger than centred ones: bound them by the worst offset's gain.
    double worst = 0.0;
    for (int offset = -options.half_window; offset <= options.half_window; ++offset) {
      worst = std::max(worst, ident::savitzky_golay_weights(options, d, offset).lpNorm<1>());
    }
    const double tol = kTolRoundoff * worst * std::pow(dt, -d) * input_scale;
    EXPECT_GT(worst, gain[d] * std::pow(dt, d) - 1e-15);
    for (int k = 0; k < n; ++k) {
      const Vec2 lhs = get(*f[2])[k], rhs = a * get(*f[0])[k] + b * get(*f[1])[k];
      ASSERT_LE((lhs - rhs).cwiseAbs().maxCoeff(), tol) << "d " << d << ", k " << k;
    }
  }
}

TEST(SavitzkyGolay, NonUniformSamplingIsAnInputErrorNamingTheSample) {
  const SavitzkyGolayOptions options{4, 2};
  const int n = 80;
  const double dt = 0.01;
  std::vector<double> t(n);
  std::vector<Vec2> q(n, Vec2(0.1, 0.2));
  for (int k = 0; k < n; ++k) t[k] = 1.0 + k * dt;
  // Jitter of 1e-7 dt is within the 1e-6 tolerance.
  std::vector<double> jittered = t;
  jittered[37] += 1e-7 * dt;
  EXPECT_NO_THROW(ident::savitzky_golay(jittered, q, options));
  // 1e-5 dt on sample 37 breaks the rule first at step 36 -> 37.
  std::vector<double> bad = t;
  bad[37] += 1e-5 * dt;
  const std::string message = expect_input_error(
      [&] { ident::savitzky_golay(bad, q, options); }, "t[37]", "savitzky_golay");
  EXPECT_NE(message.find("t[37] = " + format_number(bad[37])), std::string::npos) << message;
  EXPECT_NE(message.find("must be uniform"), std::string::npos) << message;
  // A missing sample (a gap of 2 dt) is named by the sample after the gap, t[50] = 1.51.
  std::vector<double> gap;
  std::vector<Vec2> q_gap;
  for (int k = 0; k < n; ++k) {
    if (k == 50) continue;
    gap.push_back(t[k]);
    q_gap.push_back(q[k]);
  }
  const std::string gap_message =
      expect_input_error([&] { ident::savitzky_golay(gap, q_gap, options); }, "t[50]");
  EXPECT_NE(gap_message.find("t[50] = " + format_number(gap[50])), std::string::npos);
}

TEST(SavitzkyGolay, EveryValidateRuleNamesTheField) {
  const std::vector<double> t = {0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6};
  const std::vector<Vec2> q(t.size(), Vec2::Zero());
  expect_input_error([] { SavitzkyGolayOptions{5, 1}.validate("sg"); }, "order", "sg");
  expect_input_error([] { SavitzkyGolayOptions{20, 11}.validate("sg"); }, "order", "sg");
  expect_input_error([] { SavitzkyGolayOptions{2, 4}.validate("sg"); }, "half_window", "sg");
  expect_input_error([] { SavitzkyGolayOptions{1, 2}.validate("sg"); }, "half_window", "sg");
  expect_input_error([] { SavitzkyGolayOptions{1001, 4}.validate("sg"); }, "half_window", "sg");
  EXPECT_NO_THROW((SavitzkyGolayOptions{3, 4}.validate("sg")));
  EXPECT_NO_THROW((SavitzkyGolayOptions{2, 3}.validate("sg")));
  EXPECT_NO_THROW(SavitzkyGolayOptions{}.validate("sg"));
  // The filter functions validate their options and arguments.
  expect_input_error([&] { ident::savitzky_golay(t, q, {4, 2}); }, "samples", "savitzky_golay");
  EXPECT_NO_THROW(ident::savitzky_golay(t, q, {3, 2}));
  expect_input_error([&] { ident::savitzky_golay(t, q, {3, 1}); }, "order");
  expect_input_error([] { ident::savitzky_golay_noise_gain({}, 0.0); }, "dt");
  expect_input_error([] { ident::savitzky_golay_bias({}, 0.01, 3, 1.0); }, "derivative");
  expect_input_error([] { ident::savitzky_golay_bias({}, 0.01, 1, 0.0); }, "omega");
  expect_input_error([] { ident::savitzky_golay_bias({}, -1.0, 1, 1.0); }, "dt");
  expect_input_error([] { ident::savitzky_golay_weights({}, 1, 13); }, "offset");
}

// ---- measured logs (ident/measured_log.hpp) ------------------------------------------------

/// A log of `rows` rows: stamps t_k = t0 + k h + jitter(k), angles linear in the stamp
/// (q = (0.5 + 0.1 t, -0.25 + 0.2 t)), torques torque(k) [N m].
template <class Jitter, class Torque>
std::string log_csv(int rows, double h, Jitter jitter, Torque torque, double t0 = 0.0) {
  std::string s = "t,q1,q2,tau1,tau2\n";
  for (int k = 0; k < rows; ++k) {
    const double t = t0 + k * h + jitter(k);
    const Vec2 tau = torque(k);
    s += format_number(t) + "," + format_number(0.5 + 0.1 * t) + "," + format_number(-0.25 + 0.2 * t) + "," +
         format_number(tau[0]) + "," + format_number(tau[1]) + "\n";
  }
  return s;
}
double no_jitter(int) { return 0.0; }
Vec2 small_torque(int k) { return Vec2(1e-3 + 1e-6 * k, -2e-3); }

/// A digital controller of period ts (one-sample delay) whose held command is the torque column.
ident::LogFormat digital(double ts, double log_period = 0.0) {
  ident::LogFormat f;
  f.chain.sample_period = ts;
  f.chain.delay_samples = 1;
  f.chain.torque = ident::TorqueSignal::command;
  f.log_period = log_period;
  return f;
}

std::string log_error(const std::string& text, const ident::LogFormat& f) {
  try {
    ident::parse_measured_log(text, "log.csv", f);
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    return e.what();
  }
  return {};
}

bool has(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }
bool any_note(const ident::MeasuredLog& log, const std::string& part) {
  return std::any_of(log.notes.begin(), log.notes.end(), [&](const std::string& n) { return has(n, part); });
}

TEST(MeasuredLog, WithoutAPeriodReadsTheDatasetFormatUnchanged) {
  const std::string text = "# c\nt,q1,q2,tau1,tau2\n" + valid_rows(30);
  const ident::MeasuredLog log = ident::parse_measured_log(text, "a.csv", ident::LogFormat{});
  EXPECT_TRUE(same_bits(log.data, ident::parse_dataset_csv(text, "a.csv")));
  EXPECT_EQ(log.timestamps, ident::LogTimestamps::as_logged);
  EXPECT_TRUE(log.notes.empty());
  EXPECT_TRUE(log.ignored_columns.empty());
  EXPECT_EQ(log.rows_read, 30u);
}

TEST(MeasuredLog, JitterWithinTheToleranceUsesTheNominalGrid) {
  const double h = 1e-3, t0 = 0.5;
  const auto jitter = [h](int k) { return 0.05 * h * std::sin(k); };
  const ident::MeasuredLog log = ident::parse_measured_log(log_csv(100, h, jitter, small_torque, t0), "log.csv", digital(h));
  ASSERT_EQ(log.data.size(), 100u);
  for (std::size_t k = 0; k < 100; ++k) EXPECT_EQ(log.data.t[k], t0 + static_cast<double>(k) * h) << k;
  EXPECT_EQ(log.timestamps, ident::LogTimestamps::nominal);
  EXPECT_GT(log.max_jitter, 0.04);
  EXPECT_LE(log.max_jitter, 0.05 + 1e-9);
  EXPECT_EQ(log.rows_per_sample, 1);
  EXPECT_TRUE(any_note(log, "the nominal grid is used")) << log.notes.size();
  // The angles are the logged ones.
  EXPECT_EQ(log.data.q[3][0], std::stod(format_number(0.5 + 0.1 * (t0 + 3 * h + jitter(3)))));
}

TEST(MeasuredLog, AStampBeyondTheToleranceNamesItsLineAndTheRule) {
  const double h = 1e-3;
  const auto jitter = [h](int k) { return k == 40 ? 0.3 * h : 0.0; };
  const std::string text = log_csv(100, h, jitter, small_torque);
  const std::string m = log_error(text, digital(h));
  EXPECT_EQ(m.rfind("log.csv:42: t = ", 0), 0u) << m;  // row 40 is line 42 (header at line 1)
  EXPECT_TRUE(has(m, "0.3 periods off the nominal grid")) << m;
  EXPECT_TRUE(has(m, "identification.data_jitter")) << m;
  EXPECT_TRUE(has(m, "identification.data_resample = true")) << m;
  ident::LogFormat wider = digital(h);
  wider.jitter = 0.35;
  EXPECT_EQ(ident::parse_measured_log(text, "log.csv", wider).data.t[40], 40 * h);
}

TEST(MeasuredLog, AMissingRowIsNamed) {
  const double h = 1e-3;
  const auto jitter = [h](int k) { return k >= 50 ? h : 0.0; };  // row 50 (t = 0.05) is missing
  const std::string m = log_error(log_csv(100, h, jitter, small_torque), digital(h));
  EXPECT_EQ(m.rfind("log.csv:52: t = 0.051", 0), 0u) << m;
  EXPECT_TRUE(has(m, ": 1 periods off the nominal grid t_0 + k h = 0.05 (h = 0.001 s)")) << m;
  EXPECT_TRUE(has(m, "a step of 2 periods from line 51: missing rows?")) << m;
}

TEST(MeasuredLog, ResamplingInterpolatesOntoTheNominalGrid) {
  const double h = 1e-3, drift = 0.003;  // the logger's clock runs 0.3 % fast: 0.6 periods off at the end
  const auto jitter = [&](int k) { return drift * k * h; };
  const auto torque = [](int k) { return Vec2(1e-3 * k, -1e-3 * k); };
  const std::string text = log_csv(200, h, jitter, torque);
  EXPECT_TRUE(has(log_error(text, digital(h)), "periods off the nominal grid"));
  ident::LogFormat f = digital(h);
  f.resample = true;
  const ident::MeasuredLog log = ident::parse_measured_log(text, "log.csv", f);
  EXPECT_EQ(log.timestamps, ident::LogTimestamps::resampled);
  ASSERT_EQ(log.data.size(), 200u);  // grid times up to the last stamp, 199 * 1.003 h
  EXPECT_NEAR(log.max_jitter, 199 * drift, 1e-9);
  for (std::size_t k = 0; k < log.data.size(); ++k) {
    const double t = static_cast<double>(k) * h;
    EXPECT_EQ(log.data.t[k], t);
    // Linear in the stamp, so linear interpolation is exact but for roundoff.
    EXPECT_NEAR(log.data.q[k][0], 0.5 + 0.1 * t, 1e-12) << k;
    EXPECT_NEAR(log.data.q[k][1], -0.25 + 0.2 * t, 1e-12) << k;
    // A held command is not interpolated: the nearest row's.
    int nearest = 0;
    for (int r = 1; r < 200; ++r)
      if (std::abs(r * h * (1 + drift) - t) < std::abs(nearest * h * (1 + drift) - t)) nearest = r;
    EXPECT_EQ(log.data.tau[k], torque(nearest)) << k;
  }
  EXPECT_TRUE(any_note(log, "resampled to the nominal period 0.001 s"));
  EXPECT_TRUE(any_note(log, "held command taken from the nearest row"));
  // An applied torque is interpolated.
  f.chain.torque = ident::TorqueSignal::applied;
  const ident::MeasuredLog applied = ident::parse_measured_log(text, "log.csv", f);
  EXPECT_NEAR(applied.data.tau[100][0], 1e-3 * 100 / (1 + drift), 1e-12);
}

TEST(MeasuredLog, ResamplingRefusesAGapLongerThanTwoPeriods) {
  const double h = 1e-3;
  const auto jitter = [h](int k) { return k >= 60 ? 2 * h : 0.0; };  // rows 60 and 61 missing
  ident::LogFormat f = digital(h);
  f.resample = true;
  const std::string m = log_error(log_csv(100, h, jitter, small_torque), f);
  EXPECT_EQ(m.rfind("log.csv:62: t = ", 0), 0u) << m;
  EXPECT_TRUE(has(m, "a step of 3 periods from line 61")) << m;
  EXPECT_TRUE(has(m, "resampling interpolates only across steps up to 2 periods")) << m;
}

TEST(MeasuredLog, AMedianStepThatIsNotThePeriodIsRefusedWithAUnitHint) {
  const std::string wrong = log_error(log_csv(50, 2e-3, no_jitter, small_torque), digital(1e-3));
  EXPECT_EQ(wrong.rfind("log.csv: median time step = 0.002 s: must be the log period 0.001 s (controller.sample_period)", 0), 0u)
      << wrong;
  const std::string ms = log_error(log_csv(30, 1.0, no_jitter, small_torque), digital(1e-3));  // q within 2 pi
  EXPECT_TRUE(has(ms, "time stamps in milliseconds? t must be in seconds")) << ms;
  const std::string whole = log_error(log_csv(50, 1e-3, no_jitter, small_torque), digital(1.0));
  EXPECT_TRUE(has(whole, "must be the log period 1 s")) << whole;
  EXPECT_TRUE(has(whole, "whole number: were whole milliseconds meant (0.001 s)?")) << whole;
  const std::string faster = log_error(log_csv(50, 1e-4, no_jitter, small_torque), digital(1e-3));
  EXPECT_TRUE(has(faster, "the log is 10 times faster than the controller: give identification.data_period")) << faster;
  ident::LogFormat stated = digital(1e-3, 1e-4);
  EXPECT_TRUE(has(log_error(log_csv(50, 2e-4, no_jitter, small_torque), stated), "(identification.data_period)"));
}

TEST(MeasuredLog, TheControllerPeriodMustBeAnIntegerMultipleOfTheLogPeriod) {
  const std::string m = log_error(log_csv(50, 3e-4, no_jitter, small_torque), digital(1e-3, 3e-4));
  EXPECT_TRUE(has(m, "must be an integer multiple of it")) << m;
  ident::LogFormat f = digital(1e-3, 2.5e-4);
  f.chain.torque = ident::TorqueSignal::applied;
  EXPECT_EQ(ident::parse_measured_log(log_csv(50, 2.5e-4, no_jitter, small_torque), "log.csv", f).rows_per_sample, 4);
}

TEST(MeasuredLog, AHeldCommandMayChangeOnlyOncePerControllerPeriod) {
  const double ts = 1e-3, h = 1e-4;
  // Changes at rows 3, 13, 23, ...: the controller's samples fall between the logger's.
  const auto held = [](int k) { return Vec2(1e-3 * ((k + 7) / 10), 2e-3 * ((k + 7) / 10)); };
  const ident::MeasuredLog ok = ident::parse_measured_log(log_csv(200, h, no_jitter, held), "log.csv", digital(ts, h));
  EXPECT_EQ(ok.rows_per_sample, 10);
  EXPECT_EQ(ok.command_phase, 3);
  // Row 57 changes inside the period of rows 53..62.
  const auto broken = [&](int k) { return k == 57 ? Vec2(held(k)[0], 9e-3) : held(k); };
  const std::string text = log_csv(200, h, no_jitter, broken);
  const std::string m = log_error(text, digital(ts, h));
  EXPECT_EQ(m.rfind("log.csv:59: tau2 = 0.009 (line 58: 0.012): a held command", 0), 0u) << m;
  EXPECT_TRUE(has(m, "must be constant over each controller period, changing only every 10 rows (as at line 5)")) << m;
  // A torque sensor's reading need not be constant.
  ident::LogFormat sensor = digital(ts, h);
  sensor.chain.torque = ident::TorqueSignal::applied;
  EXPECT_EQ(ident::parse_measured_log(text, "log.csv", sensor).data.size(), 200u);
}

TEST(MeasuredLog, AHeldCommandNeedsTheControllersPeriod) {
  ident::LogFormat f;
  f.chain.torque = ident::TorqueSignal::command;
  const std::string m = log_error(log_csv(50, 1e-3, no_jitter, small_torque), f);
  EXPECT_EQ(m.rfind("log.csv: the torque is declared the held command", 0), 0u) << m;
  EXPECT_TRUE(has(m, "controller.sample_period > 0")) << m;
}

TEST(MeasuredLog, AnglesBeyondTwoPiAskForRadians) {
  std::string text = "t,q1,q2,tau1,tau2\n" + valid_rows(5) + "0.05,60,-0.25,0.001,-0.002\n" + valid_rows(20, 6);
  const std::string m = log_error(text, ident::LogFormat{});
  EXPECT_EQ(m, "log.csv:7: q1 = 60: beyond 2 pi: angles must be in radians (did you give degrees?)");
  text = "t,q1,q2,tau1,tau2\n" + valid_rows(5) + "0.05,0.5,-6.3,0.001,-0.002\n" + valid_rows(20, 6);
  EXPECT_TRUE(has(log_error(text, ident::LogFormat{}), "log.csv:7: q2 = -6.3: beyond 2 pi"));
}

TEST(MeasuredLog, ExtraColumnsAreIgnoredWithANote) {
  std::string text = "t,status,q1,q2,tau1,tau2,e1\n";
  for (int k = 0; k < 30; ++k) text += format_number(1e-3 * k) + ",ok," + format_number(0.1 * k) + ",0.2,1e-3,2e-3,x\n";
  const ident::MeasuredLog log = ident::parse_measured_log(text, "log.csv", digital(1e-3));
  EXPECT_EQ(log.ignored_columns, (std::vector<std::string>{"status", "e1"}));
  EXPECT_TRUE(any_note(log, "ignored: status, e1"));
  EXPECT_EQ(log.data.q[29][0], 0.1 * 29);
  EXPECT_FALSE(log.data.has_velocities());
  // Without a column of the format the unknown ones are named.
  const std::string m = log_error("t,q1,q2,tau1,torque2\n" + valid_rows(30), ident::LogFormat{});
  EXPECT_EQ(m.rfind("log.csv:1: missing required column tau2", 0), 0u) << m;
  EXPECT_TRUE(has(m, "ignored: torque2")) << m;
}

TEST(MeasuredLog, ImplausiblyLargeTorquesGetANote) {
  const auto milli = [](int k) { return Vec2(k == 7 ? 30.0 : 1.0, 0.5); };  // mN m written as N m
  const ident::MeasuredLog log = ident::parse_measured_log(log_csv(30, 1e-3, no_jitter, milli), "log.csv", ident::LogFormat{});
  EXPECT_TRUE(any_note(log, "tau1 reaches 30 N m at line 9"));
  EXPECT_TRUE(any_note(log, "did you give mN m?"));
  const ident::MeasuredLog fine =
      ident::parse_measured_log(log_csv(30, 1e-3, no_jitter, small_torque), "log.csv", ident::LogFormat{});
  EXPECT_TRUE(fine.notes.empty());
}

TEST(MeasuredLog, NonMonotonicAndDuplicatedStampsAreRefusedOnADigitalLog) {
  const double h = 1e-3;
  const auto back = [h](int k) { return k == 30 ? -2 * h : 0.0; };
  EXPECT_EQ(log_error(log_csv(60, h, back, small_torque), digital(h)).rfind("log.csv:32: t = 0.02", 0), 0u);
  EXPECT_TRUE(has(log_error(log_csv(60, h, back, small_torque), digital(h)), "must be strictly increasing (previous t = 0.029"));
  // Row 30 repeats row 29's line.
  std::vector<std::string> lines;
  std::istringstream in(log_csv(60, h, no_jitter, small_torque));
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  lines[31] = lines[30];
  std::string text;
  for (const std::string& line : lines) text += line + "\n";
  const std::string m = log_error(text, digital(h));
  EXPECT_EQ(m.rfind("log.csv:32: t = 0.029", 0), 0u) << m;
  EXPECT_TRUE(has(m, "must be strictly increasing (previous t = 0.029 at line 31)")) << m;
}

}  // namespace
}  // namespace flgrip
