#pragma once
// Banded linear system A x = b with LU factorisation without pivoting (Golub & Van Loan,
// Matrix Computations, Alg. 4.3.1). Storage and work are O(N (p + q)) and O(N p q).
// No pivoting: valid for the MINCO matrices, whose row ordering keeps the pivots non-zero.

#include <Eigen/Core>
#include <vector>

namespace racer::planning {

class BandedSystem {
 public:
  /// n x n matrix with `lower` sub-diagonals and `upper` super-diagonals, zero-initialised.
  void resize(int n, int lower, int upper);
  void setZero();
  int size() const { return n_; }

  /// Element (i, j), |i - j| inside the band (unchecked).
  double& operator()(int i, int j) { return data_[i * width_ + (j - i + lower_)]; }
  double operator()(int i, int j) const { return data_[i * width_ + (j - i + lower_)]; }

  /// In-place LU. Returns false when a pivot is zero or not finite.
  bool factorize();
  /// Solves A X = B in place for B of n rows (any number of columns). Needs factorize().
  template <typename Derived>
  void solve(Eigen::MatrixBase<Derived>& b) const;
  /// Solves A^T X = B in place. Needs factorize().
  template <typename Derived>
  void solveTranspose(Eigen::MatrixBase<Derived>& b) const;

 private:
  int n_ = 0, lower_ = 0, upper_ = 0, width_ = 1;
  std::vector<double> data_;
};

template <typename Derived>
void BandedSystem::solve(Eigen::MatrixBase<Derived>& b) const {
  for (int i = 0; i < n_; ++i) {  // L y = b (unit lower)
    const int j0 = i - lower_ > 0 ? i - lower_ : 0;
    for (int j = j0; j < i; ++j) b.row(i) -= (*this)(i, j) * b.row(j);
  }
  for (int i = n_ - 1; i >= 0; --i) {  // U x = y
    const int j1 = i + upper_ < n_ - 1 ? i + upper_ : n_ - 1;
    for (int j = i + 1; j <= j1; ++j) b.row(i) -= (*this)(i, j) * b.row(j);
    b.row(i) /= (*this)(i, i);
  }
}

template <typename Derived>
void BandedSystem::solveTranspose(Eigen::MatrixBase<Derived>& b) const {
  for (int i = 0; i < n_; ++i) {  // U^T z = b
    const int j0 = i - upper_ > 0 ? i - upper_ : 0;
    for (int j = j0; j < i; ++j) b.row(i) -= (*this)(j, i) * b.row(j);
    b.row(i) /= (*this)(i, i);
  }
  for (int i = n_ - 1; i >= 0; --i) {  // L^T x = z
    const int j1 = i + lower_ < n_ - 1 ? i + lower_ : n_ - 1;
    for (int j = i + 1; j <= j1; ++j) b.row(i) -= (*this)(j, i) * b.row(j);
  }
}

}  // namespace racer::planning
