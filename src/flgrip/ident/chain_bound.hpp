#pragma once
// The Cramer-Rao bound of one experiment through the measurement chain of a rig (chain.hpp): the
// logged command is known exactly, the actuator adds noise a_k = u_(k-d) + w_k held over
// [t_k, t_(k+1)), and the only measurement is the logged angle y_k = q(t_k) + v_k (quantization
// as uniform noise of variance r^2/12, plus any Gaussian angle noise). Linearized about the true
// trajectory x_k = (q, dq)(t_k), the chain is the linear time-varying Gaussian model
//   dx_(k+1) = Phi_k dx_k + Gamma_k w_k + Theta_k dtheta,   y_k = H dx_k + v_k,
// with Phi, Gamma, Theta the Jacobians of the one-period map (RK4 sub-steps of the true dynamics
// under the held torque, on dual numbers) w.r.t. x, a and theta. Its Fisher information comes from
// the Kalman predictor's innovations and their sensitivities Psi_k = d xhat_(k|k-1) / d theta:
//   F = sum_k Psi_k^T H^T S_k^-1 H Psi_k                                   (the mean term)
//     + 1/2 sum_k tr(S_k^-1 dS_k/dtheta_i S_k^-1 dS_k/dtheta_j)            (the covariance term).
// The covariance term is optional (central differences of the Riccati recursion in theta); the
// bound is CramerRaoBound's, in the relative coordinates of cramer_rao.hpp.
#include <cstddef>
#include <span>
#include <string_view>

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include "flgrip/core/types.hpp"
#include "flgrip/ident/cramer_rao.hpp"
#include "flgrip/ident/linear_ls.hpp"
#include "flgrip/model/parameters.hpp"

namespace flgrip::ident {

/// The Fisher information of dtheta (p <= MaxP parameters) in the linear time-varying Gaussian
/// state-space model above, from the Kalman predictor: call measure() at each measurement instant
/// and propagate() between them. Fixed-size workspace, no allocation after construction.
template <int Nx, int Ny, int Nw, int MaxP>
class KalmanFisher {
 public:
  using StateMatrix = Eigen::Matrix<double, Nx, Nx>;
  using OutputMatrix = Eigen::Matrix<double, Ny, Nx>;
  using OutputCovariance = Eigen::Matrix<double, Ny, Ny>;
  using NoiseGain = Eigen::Matrix<double, Nx, Nw>;
  using NoiseCovariance = Eigen::Matrix<double, Nw, Nw>;
  using Sensitivity = Eigen::Matrix<double, Nx, Eigen::Dynamic, 0, Nx, MaxP>;
  using Information = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, MaxP, MaxP>;

  /// p parameters; P0 = the covariance of the initial state (which does not depend on theta).
  KalmanFisher(int p, const StateMatrix& P0) : P_(P0), Psi_(Sensitivity::Zero(Nx, p)), F_(Information::Zero(p, p)) {}

  /// The measurement y = H x + v, v ~ N(0, R): adds its information, then the Kalman update of
  /// P (Joseph form) and Psi. Returns false (and changes nothing) unless S = H P H^T + R is
  /// positive definite.
  bool measure(const OutputMatrix& H, const OutputCovariance& R) {
    S_.noalias() = H * P_ * H.transpose();
    S_ += R;
    llt_.compute(S_);
    if (llt_.info() != Eigen::Success) return false;
    HPsi_.noalias() = H * Psi_;
    W_ = llt_.matrixL().solve(HPsi_);  // L^-1 H Psi: F += (H Psi)^T S^-1 (H Psi)
    F_.noalias() += W_.transpose() * W_;
    PHt_.noalias() = P_ * H.transpose();
    K_ = llt_.solve(PHt_.transpose()).transpose();  // K = P H^T S^-1
    IKH_.setIdentity();
    IKH_.noalias() -= K_ * H;
    Psi_ = IKH_ * Psi_;
    T_.noalias() = IKH_ * P_;
    P_.noalias() = T_ * IKH_.transpose();
    P_.noalias() += K_ * R * K_.transpose();
    return true;
  }

  /// x_(k+1) = Phi x_k + Gamma w_k + Theta dtheta, w_k ~ N(0, Q).
  void propagate(const StateMatrix& Phi, const NoiseGain& Gamma, const NoiseCovariance& Q, const Sensitivity& Theta) {
    Psi_ = Phi * Psi_;
    Psi_ += Theta;
    T_.noalias() = Phi * P_;
    P_.noalias() = T_ * Phi.transpose();
    G_.noalias() = Gamma * Q;
    P_.noalias() += G_ * Gamma.transpose();
  }

  /// The information (mean term) of the measurements so far, p x p.
  const Information& information() const { return F_; }
  /// S = H P H^T + R of the latest measure().
  const OutputCovariance& innovation_covariance() const { return S_; }
  /// The predicted (after propagate) or filtered (after measure) state covariance.
  const StateMatrix& state_covariance() const { return P_; }

 private:
  StateMatrix P_, IKH_, T_;
  Sensitivity Psi_;
  Information F_;
  OutputCovariance S_;
  Eigen::LLT<OutputCovariance> llt_;
  Eigen::Matrix<double, Ny, Eigen::Dynamic, 0, Ny, MaxP> HPsi_, W_;
  Eigen::Matrix<double, Nx, Ny> PHt_, K_;
  Eigen::Matrix<double, Nx, Nw> G_;
};

/// The noise of the chain per joint.
struct ChainNoise {
  Vec2 angle_variance = Vec2::Zero();  ///< of the logged angle [rad^2]: r^2/12 + Gaussian angle noise^2
  Vec2 actuator_std = Vec2::Zero();    ///< sigma_w [N m] of the actuator noise, held per interval

  /// An encoder of resolution r [rad] (0 = none) plus Gaussian angle noise of std angle_std [rad].
  static ChainNoise of(double encoder_resolution, const Vec2& angle_std, const Vec2& actuator_std);
  /// Throws InputError "<where>: <field> = <value>: <rule>" unless every entry is finite and >= 0
  /// and each joint has angle_variance > 0 or actuator_std > 0.
  void validate(std::string_view where) const;
};

/// How the chain's information is computed.
struct ChainBoundOptions {
  int substeps = 1;  ///< RK4 sub-steps per sample period of the one-period map
  /// Std of the initial state (q1, q2 [rad], dq1, dq2 [rad/s]) before the first reading: a
  /// nearly diffuse prior, as nothing but the readings tells the state.
  Eigen::Vector4d initial_std = Eigen::Vector4d(1e-2, 1e-2, 1.0, 1.0);
  /// Also compute the covariance term 1/2 sum tr(S^-1 dS_i S^-1 dS_j), dS by central differences
  /// of the Riccati recursion (Jacobians at the true states) with relative step covariance_step.
  bool covariance_term = false;
  double covariance_step = 1e-3;

  /// Throws InputError naming `where` and the field for substeps outside [1, 1000], a non-finite or
  /// non-positive initial_std, or covariance_step outside (0, 0.1].
  void validate(std::string_view where) const;
};

/// The information of one experiment through the chain, in parameter_names(unknowns) order [SI].
struct ChainInformation {
  Eigen::MatrixXd mean_term;        ///< sum Psi^T H^T S^-1 H Psi, p x p
  Eigen::MatrixXd covariance_term;  ///< 1/2 sum tr(...), p x p; zero unless options.covariance_term
  CramerRaoBound bound;             ///< of mean_term + covariance_term (relative coordinates)
  std::size_t samples = 0;          ///< readings used (N + 1)
  bool ok = true;                   ///< false: S was not positive definite at some reading
  std::string message;              ///< why not ok
};

/// The linearized-chain information of the parameters `unknowns` of `truth` for the readings at
/// t_k = k Ts, k = 0..N: q, dq the true state at t_k (N + 1 each), applied[k] the torque acting
/// over [t_k, t_(k+1)) without the actuator noise (at least N entries; a further one is ignored).
/// Throws InputError for invalid arguments (sizes, non-finite values, Ts <= 0, invalid noise or
/// options); a filter that fails numerically is returned with ok = false. No allocation per step.
ChainInformation chain_information(const model::Parameters& truth, const Unknowns& unknowns, double sample_period,
                                   std::span<const Vec2> q, std::span<const Vec2> dq, std::span<const Vec2> applied,
                                   const ChainNoise& noise, const ChainBoundOptions& options = {});

}  // namespace flgrip::ident
