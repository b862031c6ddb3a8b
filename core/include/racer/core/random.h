#pragma once
// Seeded random draws whose order does not depend on the compiler. C++ leaves the order in
// which function arguments are evaluated unspecified: `Vector3d(d(rng), d(rng), d(rng))` draws
// z first under GCC and x first under clang, so the same seed gave different runs. Every
// recorded result was made with GCC, so these helpers fix GCC's order for every compiler.

#include <Eigen/Core>

namespace racer::core {

/// Three draws of `dist` as (x, y, z), drawn z first, then y, then x.
template <class Distribution, class Generator>
Eigen::Vector3d drawVector3(Distribution& dist, Generator& rng) {
  const double z = dist(rng);
  const double y = dist(rng);
  const double x = dist(rng);
  return Eigen::Vector3d(x, y, z);
}

}  // namespace racer::core
