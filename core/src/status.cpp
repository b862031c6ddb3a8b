#include "racer/core/status.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <sstream>

namespace racer::core {

std::string formatFixed(double v, int digits) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(digits) << v;
  return s.str();
}

TimingStats TimingStats::of(std::vector<double> values) {
  TimingStats s;
  s.count = static_cast<int>(values.size());
  if (values.empty()) return s;
  std::sort(values.begin(), values.end());
  const std::size_t n = values.size();
  s.median = n % 2 ? values[n / 2] : 0.5 * (values[n / 2 - 1] + values[n / 2]);
  const std::size_t i95 = static_cast<std::size_t>(std::ceil(0.95 * n)) - 1;
  s.p95 = values[std::min(i95, n - 1)];
  s.max = values.back();
  return s;
}

}  // namespace racer::core
