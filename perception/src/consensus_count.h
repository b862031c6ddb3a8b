#pragma once
// Inlier counting of a RANSAC hypothesis that stops once it cannot win.

namespace racer::perception {

/// Number of k in [0, n) with inlier(k), except that the count stops early (checked every 64
/// items) once the items left cannot lift it above `best`: the result is then at most `best`,
/// so a caller keeping only counts > best picks the same winner as a full count.
template <typename Inlier>
int countUnlessBeaten(int n, int best, Inlier&& inlier) {
  int count = 0;
  for (int k = 0; k < n; ++k) {
    if ((k & 63) == 0 && count + (n - k) <= best) break;
    if (inlier(k)) ++count;
  }
  return count;
}

}  // namespace racer::perception
