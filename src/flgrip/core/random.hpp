#pragma once
// Counter-based random numbers: every draw is a pure function of (seed, stream, index), so any
// sample can be replayed alone and results do not depend on thread or rank counts. The transforms
// are our own (not std:: distributions, which differ between standard libraries).
#include <algorithm>
#include <cmath>
#include <cstdint>

namespace flgrip {

/// SplitMix64 finalizer: a bijective 64-bit mix with good avalanche.
constexpr std::uint64_t mix64(std::uint64_t z) {
  z += 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

/// A stream of draws keyed by (seed, stream); draw k is a pure function of (seed, stream, k).
class CounterRng {
 public:
  constexpr CounterRng(std::uint64_t seed, std::uint64_t stream)
      : key_(mix64(seed ^ mix64(stream + 0x632be59bd9b4e019ULL))) {}

  /// The k-th raw 64-bit draw.
  constexpr std::uint64_t bits(std::uint64_t k) const { return mix64(key_ ^ mix64(k)); }
  /// The k-th uniform draw in the open interval (0, 1).
  double uniform(std::uint64_t k) const {
    // (m + 0.5) 2^-53 rounds to 1.0 for the largest m; clamp to the largest double below 1.
    return std::min((static_cast<double>(bits(k) >> 11) + 0.5) * 0x1.0p-53, 1.0 - 0x1.0p-53);
  }
  /// A standard normal draw from the uniform pair (2k, 2k+1) by Box-Muller (cosine branch).
  double normal(std::uint64_t k) const {
    const double u1 = uniform(2 * k), u2 = uniform(2 * k + 1);
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
  }

 private:
  std::uint64_t key_;
};

}  // namespace flgrip
