// Tests of remarl/nn/grow_matrix.hpp: the storage keeps its largest size (no allocation when a
// workspace shrinks or grows back), views are contiguous rows × cols matrices over it, aligned
// as a Matrix, and code written through nn::view and resize runs on a Matrix and a GrowMatrix alike.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <cstdint>

#include "alloc_counter.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/types.hpp"
#include "remarl/nn/grow_matrix.hpp"

using remarl::Index;
using remarl::nn::GrowMatrix;

TEST_CASE("GrowMatrix keeps its largest storage; views are contiguous and aligned", "[unit][nn]") {
  GrowMatrix<float> m;
  CHECK(m.rows() == 0);
  CHECK(m.capacity() == 0);
  m.resize(7, 300);
  REQUIRE(m.capacity() == 2100);
  const float* storage = m.data();
  // Aligned as Eigen aligns a Matrix (the view claims AlignedMax).
  CHECK(reinterpret_cast<std::uintptr_t>(storage) % EIGEN_MAX_ALIGN_BYTES == 0);
  auto v = m.view();
  for (Index j = 0; j < v.cols(); ++j)
    for (Index i = 0; i < v.rows(); ++i) v(i, j) = static_cast<float>(i + 10 * j);
  // Column-major with leading dimension = rows: entry (i, j) at data()[i + rows·j].
  CHECK(m.data()[3 + 7 * 200] == 2003.0f);
  CHECK(v.outerStride() == 7);
  {
    const remarl_test::LargeAllocationScope scope(1);
    const remarl_test::AllocationScope news;
    m.resize(5, 100);   // smaller: the same storage
    m.resize(3, 700);   // as large as the largest: the same storage
    m.setZero(10, 50);  // smaller again, zeroed
    CHECK(news.count() == 0);
    if (remarl_test::counts_malloc()) CHECK(scope.count() == 0);
  }
  CHECK(m.data() == storage);
  CHECK(m.capacity() == 2100);
  CHECK(m.rows() == 10);
  CHECK(m.cols() == 50);
  CHECK(m.view().isZero());
  m.resize(30, 100);  // larger: grows
  CHECK(m.capacity() == 3000);
  CHECK(m.view().rows() == 30);
  m.release();
  CHECK(m.capacity() == 0);
  CHECK(m.size() == 0);
  CHECK_THROWS_WITH(m.resize(-1, 3), Catch::Contains("expected non-negative sizes"));
}

TEST_CASE("GrowMatrix views give a Matrix's results; nn::view serves both types", "[unit][nn]") {
  remarl::Matrix a = remarl::Matrix::Random(9, 37);
  GrowMatrix<float> g(20, 40);  // larger first: the view below is over part of the storage
  g.resize(9, 37);
  g.view() = a;
  // Element-wise transcendental functions and reductions run the same code on both.
  const remarl::Matrix ta = a.array().tanh().matrix(), tg = g.view().array().tanh().matrix();
  CHECK(ta == tg);
  CHECK(a.sum() == g.view().sum());
  CHECK(a.colwise().sum() == g.view().colwise().sum());
  const auto write = [](auto& m) {
    m.resize(4, 6);
    auto&& v = remarl::nn::view(m);
    v.setConstant(2.0f);
    v(3, 5) = 7.0f;
  };
  remarl::Matrix dense;
  GrowMatrix<float> grow;
  write(dense);
  write(grow);
  CHECK(dense == grow.view());
  const GrowMatrix<float>& cg = grow;
  CHECK(remarl::nn::view(cg)(3, 5) == 7.0f);
}
