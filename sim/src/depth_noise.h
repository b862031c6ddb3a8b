#pragma once
// Noise primitives the renderer and its stereo depth model share (sim-internal).

#include <cstdint>
#include <vector>

namespace racer::sim::detail {

/// SplitMix64 (Steele, Lea & Flood 2014): a stateless, well-mixed hash of the pixel counter, so
/// noise is a pure function of (seed, pixel) and independent of the thread schedule.
inline std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

/// Inverse standard-normal CDF sampled at the midpoints of kNormalTableSize equal-probability
/// bins, so a uniform 14-bit index gives a standard normal variate (inverse-transform sampling,
/// Devroye 1986 §II.2) at a few ns instead of a log + sqrt + cos per pixel. The discretisation
/// truncates the tails at +-3.8 sigma (0.1 % of the variance).
constexpr int kNormalTableBits = 14;
constexpr int kNormalTableSize = 1 << kNormalTableBits;
const std::vector<float>& normalTable();

}  // namespace racer::sim::detail
