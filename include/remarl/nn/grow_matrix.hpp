// remarl/nn/grow_matrix.hpp — a matrix workspace whose storage keeps the largest size it has held.
// SPDX-License-Identifier: MIT
#ifndef REMARL_NN_GROW_MATRIX_HPP
#define REMARL_NN_GROW_MATRIX_HPP

#include <Eigen/Core>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE::nn {

/// A column-major rows × cols workspace over storage that only grows: `resize` to a shape no
/// larger than the largest one held so far reuses the storage, so a workspace sized per batch
/// (e.g. to the batch's longest episode) allocates only when a batch is larger than every
/// earlier one. Eigen::Matrix::resize frees and allocates on every change of size, and glibc
/// serves and returns blocks above its mmap threshold with mmap and munmap, so a workspace whose
/// size changes every iteration writes to fresh pages each time
/// (docs/architecture.md#freed-memory).
///
/// `view()` is the current rows × cols matrix, contiguous (leading dimension = rows, as a
/// Matrix's, so raw-pointer GEMMs take `data()` unchanged) and aligned as Eigen aligns a
/// Matrix (an Eigen::Map with AlignedMax over Eigen-allocated storage: Eigen runs the same
/// code on it as on a Matrix, so results are bit-identical). Contents after a `resize` are
/// unspecified, as Matrix::resize's.
/// @tparam T the element type (float, double, std::uint8_t flags).
template <class T>
class GrowMatrix {
 public:
  using Scalar = T;
  using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  using View = Eigen::Map<Matrix, Eigen::AlignedMax>;
  using ConstView = Eigen::Map<const Matrix, Eigen::AlignedMax>;

  GrowMatrix() = default;
  GrowMatrix(Index rows, Index cols) { resize(rows, cols); }

  /// Makes the workspace rows × cols, growing the storage only beyond its capacity.
  void resize(Index rows, Index cols) {
    REMARL_CHECK(rows >= 0 && cols >= 0, "remarl::nn::GrowMatrix::resize: ", rows, " x ", cols,
                 ", expected non-negative sizes");
    const Index need = rows * cols;
    if (need > storage_.size()) storage_.resize(need);
    rows_ = rows;
    cols_ = cols;
  }
  /// resize, then every entry 0.
  void setZero(Index rows, Index cols) {
    resize(rows, cols);
    view().setZero();
  }
  /// Gives the storage back (capacity 0).
  void release() {
    storage_.resize(0);
    rows_ = cols_ = 0;
  }

  [[nodiscard]] Index rows() const noexcept { return rows_; }
  [[nodiscard]] Index cols() const noexcept { return cols_; }
  [[nodiscard]] Index size() const noexcept { return rows_ * cols_; }
  /// Entries the storage holds (the largest rows·cols so far).
  [[nodiscard]] Index capacity() const noexcept { return storage_.size(); }
  [[nodiscard]] T* data() noexcept { return storage_.data(); }
  [[nodiscard]] const T* data() const noexcept { return storage_.data(); }

  /// The current rows × cols matrix (valid until the next resize that grows the storage).
  [[nodiscard]] View view() noexcept { return View(storage_.data(), rows_, cols_); }
  [[nodiscard]] ConstView view() const noexcept { return ConstView(storage_.data(), rows_, cols_); }

 private:
  Eigen::Matrix<T, Eigen::Dynamic, 1> storage_;
  Index rows_ = 0, cols_ = 0;
};

/// A workspace as a matrix expression: `view(m)` is m itself for an Eigen matrix and
/// m.view() for a GrowMatrix (code written for either).
template <class M>
[[nodiscard]] M& view(M& m) noexcept {
  return m;
}
template <class T>
[[nodiscard]] typename GrowMatrix<T>::View view(GrowMatrix<T>& m) noexcept {
  return m.view();
}
template <class T>
[[nodiscard]] typename GrowMatrix<T>::ConstView view(const GrowMatrix<T>& m) noexcept {
  return m.view();
}

}  // namespace remarl::nn

#endif  // REMARL_NN_GROW_MATRIX_HPP
