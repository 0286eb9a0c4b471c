#pragma once
// How a dataset was logged on a rig: the measurement chain between the gripper and the file.
//
// The digital controller samples at t_k = k Ts. At t_k it reads the encoder,
//   count_k = R(q(t_k) / r + o),  reading q_k = r count_k,
// with R = round or floor and o in [-1/2, 1/2) the offset of the count grid from the joint's zero,
// in counts (a real rig does not know it). From the reading it computes the command u_k, which is
// held over [t_(k+d), t_(k+d+1)) for a delay of d = delay_samples samples. The actuator adds its
// own error: the torque acting on [t_j, t_(j+1)) is a_j = u_(j-d) + w_j, w_j the actuator noise.
//
// A logged torque column is either the command u_k at the row of t_k (TorqueSignal::command, known
// exactly, the usual log of a digital controller), or what a torque sensor read at t_k: the torque
// applied over [t_k, t_(k+1)) plus sensor noise (TorqueSignal::applied).
#include <string_view>
#include <vector>

#include "flgrip/control/controller.hpp"
#include "flgrip/core/enum_names.hpp"
#include "flgrip/core/types.hpp"

namespace flgrip::ident {

enum class TorqueSignal { command, applied };
inline constexpr EnumNames<TorqueSignal, 2> kTorqueSignalNames{
    {{TorqueSignal::command, "command"}, {TorqueSignal::applied, "applied"}}};

using control::EncoderRounding;

/// The chain of one dataset (see above). sample_period == 0: a continuous-time controller, the
/// torque column is the torque at t_k and delay_samples is 0.
struct MeasurementChain {
  double sample_period = 0.0;       ///< Ts [s] of the controller; 0 = continuous
  int delay_samples = 0;            ///< d: 0 or 1
  double encoder_resolution = 0.0;  ///< r [rad]; 0 = the angles are not quantized
  EncoderRounding rounding = EncoderRounding::round;
  TorqueSignal torque = TorqueSignal::applied;

  bool digital() const { return sample_period > 0.0; }
  /// What to add to a reading for the centre of its count cell: r/2 for floor, 0 for round [rad].
  double reading_offset() const { return rounding == EncoderRounding::floor ? 0.5 * encoder_resolution : 0.0; }
};

struct Dataset;

/// The dataset in the estimators' convention: row j holds the best estimate of q(t_j) (the reading
/// plus reading_offset()) and the known part of the torque acting over [t_j, t_(j+1)): for a
/// `command` column under delay d, u_(j-d), so the first d rows (whose torque was computed before
/// the log began) are dropped. dq and ddq, if present, are kept on the rows kept. A continuous
/// chain returns `data` unchanged. `data` must be consistent (Dataset's sizes).
Dataset align_to_applied_torque(const Dataset& data, const MeasurementChain& chain);

}  // namespace flgrip::ident
