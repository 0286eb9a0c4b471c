#include "flgrip/ident/chain.hpp"

#include "flgrip/ident/dataset.hpp"

namespace flgrip::ident {

Dataset align_to_applied_torque(const Dataset& data, const MeasurementChain& chain) {
  const double offset = chain.reading_offset();
  const std::size_t d = chain.torque == TorqueSignal::command ? static_cast<std::size_t>(chain.delay_samples) : 0;
  if (offset == 0.0 && d == 0) return data;
  Dataset out;
  const std::size_t n = data.size() > d ? data.size() - d : 0;
  out.t.reserve(n);
  out.q.reserve(n);
  out.tau.reserve(n);
  for (std::size_t j = d; j < data.size(); ++j) {
    out.t.push_back(data.t[j]);
    out.q.push_back(data.q[j] + Vec2::Constant(offset));
    out.tau.push_back(data.tau[j - d]);
    if (data.has_velocities()) out.dq.push_back(data.dq[j]);
    if (data.has_accelerations()) out.ddq.push_back(data.ddq[j]);
  }
  return out;
}

}  // namespace flgrip::ident
