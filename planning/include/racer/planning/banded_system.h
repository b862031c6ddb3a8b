#pragma once
// Banded linear system A x = b with LU factorisation without pivoting (Golub & Van Loan,
// Matrix Computations, Alg. 4.3.1 and 4.3.2). Storage and work are O(N (p + q)) and O(N p q).
// No pivoting: valid for the MINCO matrices, whose row ordering keeps the pivots non-zero.
// The bandwidths are template parameters so that the inner loops unroll. After
// analyzePattern(), factorisation and solves visit only the structural non-zeros of the factors
// (the MINCO factors fill about a third of the band), which roughly halves the work.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <vector>

namespace racer::planning {

template <int kLower, int kUpper>
class BandedSystem {
 public:
  static constexpr int kWidth = kLower + kUpper + 1;

  /// n x n matrix, zero-initialised.
  void resize(int n) {
    n_ = n;
    has_pattern_ = false;
    data_.assign(static_cast<std::size_t>(n) * kWidth, 0.0);
    inv_diag_.assign(n, 0.0);
  }
  void setZero() { std::fill(data_.begin(), data_.end(), 0.0); }
  int size() const { return n_; }

  /// Element (i, j), |i - j| inside the band (unchecked).
  double& operator()(int i, int j) { return data_[i * kWidth + (j - i + kLower)]; }
  double operator()(int i, int j) const { return data_[i * kWidth + (j - i + kLower)]; }

  /// Records the non-zero pattern of the current LU factors. Call after factorize() on values
  /// with generic (non-cancelling) entries; later matrices must have the same structure.
  void analyzePattern() {
    // For each a, the b with nonzero(a, b), and the band position of that entry.
    auto build = [&](auto&& nonzero, auto&& position, auto&& begin, auto&& end, SparseList* list) {
      list->ptr.assign(1, 0);
      list->idx.clear();
      list->flat.clear();
      for (int a = 0; a < n_; ++a) {
        for (int b = begin(a); b < end(a); ++b) {
          if (!nonzero(a, b)) continue;
          list->idx.push_back(b);
          list->flat.push_back(position(a, b));
        }
        list->ptr.push_back(static_cast<int>(list->idx.size()));
      }
      list->val.assign(list->idx.size(), 0.0);
    };
    auto at = [](int i, int j) { return i * kWidth + (j - i + kLower); };
    auto lo = [&](int a) { return std::max(0, a - std::max(kLower, kUpper)); };
    auto hi = [&](int a) { return std::min(n_, a + std::max(kLower, kUpper) + 1); };
    auto in_band = [](int i, int j) { return j - i <= kUpper && i - j <= kLower; };
    // L by columns (rows below k), U by rows (cols right of k), L by rows, U by columns.
    build([&](int k, int i) { return i > k && in_band(i, k) && (*this)(i, k) != 0.0; },
          [&](int k, int i) { return at(i, k); }, lo, hi, &lcol_);
    build([&](int k, int j) { return j > k && in_band(k, j) && (*this)(k, j) != 0.0; },
          [&](int k, int j) { return at(k, j); }, lo, hi, &urow_);
    build([&](int i, int j) { return j < i && in_band(i, j) && (*this)(i, j) != 0.0; },
          [&](int i, int j) { return at(i, j); }, lo, hi, &lrow_);
    build([&](int i, int j) { return j < i && in_band(j, i) && (*this)(j, i) != 0.0; },
          [&](int i, int j) { return at(j, i); }, lo, hi, &ucol_);
    has_pattern_ = true;
    gatherFactorValues();
  }

  /// In-place LU. Returns false when a pivot is zero or not finite.
  bool factorize() {
    if (has_pattern_) return factorizeWithPattern();
    for (int k = 0; k < n_; ++k) {
      const double pivot = (*this)(k, k);
      if (pivot == 0.0 || !std::isfinite(pivot)) return false;
      const double inv_pivot = inv_diag_[k] = 1.0 / pivot;
      const int i1 = std::min(k + kLower, n_ - 1);
      const int j1 = std::min(k + kUpper, n_ - 1);
      const double* row_k = &(*this)(k, k);
      for (int i = k + 1; i <= i1; ++i) {
        double* row_i = &(*this)(i, k);  // row_i[d] = A(i, k + d)
        if (row_i[0] == 0.0) continue;
        const double lik = (row_i[0] *= inv_pivot);
        for (int d = 1; d <= j1 - k; ++d) row_i[d] -= lik * row_k[d];
      }
    }
    return true;
  }

  /// Solves A X = B in place; B is n x C row-major (C columns contiguous per row).
  template <int C>
  void solve(double* b) const {
    if (has_pattern_) {
      solveWithPattern<C>(b);
      return;
    }
    for (int i = 0; i < n_; ++i) {  // L y = b (unit lower)
      const int j0 = std::max(0, i - kLower);
      double s[C];
      for (int c = 0; c < C; ++c) s[c] = b[C * i + c];
      for (int j = j0; j < i; ++j) {
        const double a = (*this)(i, j);
        for (int c = 0; c < C; ++c) s[c] -= a * b[C * j + c];
      }
      for (int c = 0; c < C; ++c) b[C * i + c] = s[c];
    }
    for (int i = n_ - 1; i >= 0; --i) {  // U x = y
      const int j1 = std::min(n_ - 1, i + kUpper);
      double s[C];
      for (int c = 0; c < C; ++c) s[c] = b[C * i + c];
      for (int j = i + 1; j <= j1; ++j) {
        const double a = (*this)(i, j);
        for (int c = 0; c < C; ++c) s[c] -= a * b[C * j + c];
      }
      const double inv = inv_diag_[i];
      for (int c = 0; c < C; ++c) b[C * i + c] = s[c] * inv;
    }
  }

  /// Solves A^T X = B in place; B is n x C row-major.
  template <int C>
  void solveTranspose(double* b) const {
    if (has_pattern_) {
      solveTransposeWithPattern<C>(b);
      return;
    }
    for (int i = 0; i < n_; ++i) {  // U^T z = b
      const int j0 = std::max(0, i - kUpper);
      double s[C];
      for (int c = 0; c < C; ++c) s[c] = b[C * i + c];
      for (int j = j0; j < i; ++j) {
        const double a = (*this)(j, i);
        for (int c = 0; c < C; ++c) s[c] -= a * b[C * j + c];
      }
      const double inv = inv_diag_[i];
      for (int c = 0; c < C; ++c) b[C * i + c] = s[c] * inv;
    }
    for (int i = n_ - 1; i >= 0; --i) {  // L^T x = z
      const int j1 = std::min(n_ - 1, i + kLower);
      double s[C];
      for (int c = 0; c < C; ++c) s[c] = b[C * i + c];
      for (int j = i + 1; j <= j1; ++j) {
        const double a = (*this)(j, i);
        for (int c = 0; c < C; ++c) s[c] -= a * b[C * j + c];
      }
      for (int c = 0; c < C; ++c) b[C * i + c] = s[c];
    }
  }

 private:
  bool factorizeWithPattern() {
    for (int k = 0; k < n_; ++k) {
      const double pivot = (*this)(k, k);
      if (pivot == 0.0 || !std::isfinite(pivot)) return false;
      const double inv_pivot = inv_diag_[k] = 1.0 / pivot;
      for (int a = lcol_.ptr[k]; a < lcol_.ptr[k + 1]; ++a) {
        const int i = lcol_.idx[a];
        const double lik = ((*this)(i, k) *= inv_pivot);
        for (int b = urow_.ptr[k]; b < urow_.ptr[k + 1]; ++b) {
          const int j = urow_.idx[b];
          (*this)(i, j) -= lik * (*this)(k, j);
        }
      }
    }
    gatherFactorValues();
    return true;
  }

  // Copies the factor entries into the lists so that the solves stream contiguous values.
  void gatherFactorValues() {
    for (SparseList* list : {&lcol_, &urow_, &lrow_, &ucol_})
      for (std::size_t a = 0; a < list->flat.size(); ++a) list->val[a] = data_[list->flat[a]];
  }

  /// Compressed list of factor entries: for each a, entries ptr[a]..ptr[a+1]-1 with the other
  /// index idx, the band position flat and the value val (refreshed by gatherFactorValues()).
  struct SparseList {
    std::vector<int> ptr, idx, flat;
    std::vector<double> val;
  };

  // s -= sum over list entries of a: val * b[idx].
  template <int C>
  static void accumulate(const SparseList& list, int a, const double* b, double* s) {
    for (int e = list.ptr[a]; e < list.ptr[a + 1]; ++e) {
      const double v = list.val[e];
      const double* bj = b + C * list.idx[e];
      for (int c = 0; c < C; ++c) s[c] -= v * bj[c];
    }
  }

  template <int C>
  void solveWithPattern(double* b) const {
    for (int i = 0; i < n_; ++i) {
      double s[C];
      for (int c = 0; c < C; ++c) s[c] = b[C * i + c];
      accumulate<C>(lrow_, i, b, s);
      for (int c = 0; c < C; ++c) b[C * i + c] = s[c];
    }
    for (int i = n_ - 1; i >= 0; --i) {
      double s[C];
      for (int c = 0; c < C; ++c) s[c] = b[C * i + c];
      accumulate<C>(urow_, i, b, s);
      const double inv = inv_diag_[i];
      for (int c = 0; c < C; ++c) b[C * i + c] = s[c] * inv;
    }
  }

  template <int C>
  void solveTransposeWithPattern(double* b) const {
    for (int i = 0; i < n_; ++i) {  // U^T z = b: column i of U above the diagonal
      double s[C];
      for (int c = 0; c < C; ++c) s[c] = b[C * i + c];
      accumulate<C>(ucol_, i, b, s);
      const double inv = inv_diag_[i];
      for (int c = 0; c < C; ++c) b[C * i + c] = s[c] * inv;
    }
    for (int i = n_ - 1; i >= 0; --i) {  // L^T x = z: column i of L below the diagonal
      double s[C];
      for (int c = 0; c < C; ++c) s[c] = b[C * i + c];
      accumulate<C>(lcol_, i, b, s);
      for (int c = 0; c < C; ++c) b[C * i + c] = s[c];
    }
  }

  int n_ = 0;
  std::vector<double> data_;
  std::vector<double> inv_diag_;  // 1 / U(i, i), kept by factorize() so solves do not divide
  bool has_pattern_ = false;
  // L by columns, U by rows (factorisation, L^T solve), L by rows, U by columns (solves).
  SparseList lcol_, urow_, lrow_, ucol_;
};

}  // namespace racer::planning
