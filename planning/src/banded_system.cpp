#include "racer/planning/banded_system.h"

#include <algorithm>
#include <cmath>

namespace racer::planning {

void BandedSystem::resize(int n, int lower, int upper) {
  n_ = n;
  lower_ = lower;
  upper_ = upper;
  width_ = lower + upper + 1;
  data_.assign(static_cast<std::size_t>(n) * width_, 0.0);
}

void BandedSystem::setZero() { std::fill(data_.begin(), data_.end(), 0.0); }

bool BandedSystem::factorize() {
  for (int k = 0; k < n_; ++k) {
    const double pivot = (*this)(k, k);
    if (pivot == 0.0 || !std::isfinite(pivot)) return false;
    const int i1 = std::min(k + lower_, n_ - 1);
    const int j1 = std::min(k + upper_, n_ - 1);
    for (int i = k + 1; i <= i1; ++i) {
      double& lik = (*this)(i, k);
      if (lik == 0.0) continue;
      lik /= pivot;
      for (int j = k + 1; j <= j1; ++j) (*this)(i, j) -= lik * (*this)(k, j);
    }
  }
  return true;
}

}  // namespace racer::planning
