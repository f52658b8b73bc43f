// Tests of nn/gemm.hpp and remarl/detail/sgemm_avx512.hpp: every layout and edge shape against a
// naive double triple loop, the fused epilogues against their definitions, and the float Mlp
// (which runs on the AVX-512 kernel when the build targets it) against the double Mlp (Eigen).
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <vector>

#include "gradient_check.hpp"
#include "remarl/nn/gemm.hpp"
#include "remarl/nn/mlp.hpp"

using remarl::Index;
using remarl::Rng;

namespace {

/// A stored m × n matrix with leading dimension ld (>= its inner size) in either order; the
/// padding holds a sentinel so a kernel that reads or writes outside the matrix shows.
struct Stored {
  Index rows, cols, ld;
  bool row_major;
  std::vector<float> data;
  Stored(Index r, Index c, bool rm, Index pad, Rng& rng)
      : rows(r), cols(c), ld((rm ? c : r) + pad), row_major(rm),
        data(static_cast<std::size_t>(ld * (rm ? r : c)), 1e30f) {
    for (Index i = 0; i < r; ++i)
      for (Index j = 0; j < c; ++j) at(i, j) = static_cast<float>(rng.uniform(-1.0, 1.0));
  }
  float& at(Index i, Index j) { return data[static_cast<std::size_t>(row_major ? i * ld + j : i + j * ld)]; }
  [[nodiscard]] float get(Index i, Index j) const {
    return data[static_cast<std::size_t>(row_major ? i * ld + j : i + j * ld)];
  }
};

template <int LhsOrder, int RhsOrder>
void check_gemm(Index m, Index n, Index k, Rng& rng) {
  const bool a_rm = LhsOrder == Eigen::RowMajor, b_rm = RhsOrder == Eigen::RowMajor;
  const Stored a(m, k, a_rm, 3, rng), b(k, n, b_rm, 5, rng);
  Stored c(m, n, false, 2, rng);  // C starts non-zero: gemm accumulates
  std::vector<double> ref(static_cast<std::size_t>(m * n)), scale(static_cast<std::size_t>(m * n));
  for (Index i = 0; i < m; ++i)
    for (Index j = 0; j < n; ++j) {
      double s = c.get(i, j), abs = std::abs(static_cast<double>(c.get(i, j)));
      for (Index p = 0; p < k; ++p) {
        s += 0.5 * static_cast<double>(a.get(i, p)) * b.get(p, j);
        abs += 0.5 * std::abs(static_cast<double>(a.get(i, p)) * b.get(p, j));
      }
      ref[static_cast<std::size_t>(i + j * m)] = s;
      scale[static_cast<std::size_t>(i + j * m)] = abs;
    }
  const auto [sa, sb] = remarl::nn::detail::gemm_workspace<float>(m, n, k);
  Eigen::VectorXf wa(std::max<Index>(sa, 1)), wb(std::max<Index>(sb, 1));
  remarl::nn::detail::gemm<float, LhsOrder, RhsOrder>(m, n, k, a.data.data(), a.ld, b.data.data(), b.ld,
                                                      c.data.data(), c.ld, 0.5f, wa.data(), sa, wb.data(), sb);
  double worst = 0.0;
  for (Index i = 0; i < m; ++i)
    for (Index j = 0; j < n; ++j) {
      const auto q = static_cast<std::size_t>(i + j * m);
      worst = std::max(worst, std::abs(c.get(i, j) - ref[q]) / (scale[q] + 1e-30));
    }
  INFO("m = " << m << ", n = " << n << ", k = " << k << ", A " << (a_rm ? "row" : "col") << "-major, B "
              << (b_rm ? "row" : "col") << "-major");
  CHECK(worst < 1e-5);
  // The padding of C was not written.
  for (Index j = 0; j < n; ++j)
    for (Index i = m; i < c.ld; ++i) CHECK(c.data[static_cast<std::size_t>(i + j * c.ld)] == 1e30f);
}

}  // namespace

TEST_CASE("gemm matches a naive double product for every layout and edge shape", "[unit][nn]") {
  Rng rng(5);
  // Rows around the kernel's 16/32-row tiles and 256-row block, columns around its 12-column
  // tile, depths around its 256-deep block; 1 everywhere.
  for (Index m : {1, 9, 15, 16, 17, 31, 32, 33, 64, 128, 270})
    for (Index n : {1, 11, 12, 13, 40})
      for (Index k : {0, 1, 9, 35, 256, 300}) {
        check_gemm<Eigen::ColMajor, Eigen::ColMajor>(m, n, k, rng);
        check_gemm<Eigen::RowMajor, Eigen::ColMajor>(m, n, k, rng);
        check_gemm<Eigen::ColMajor, Eigen::RowMajor>(m, n, k, rng);
        check_gemm<Eigen::RowMajor, Eigen::RowMajor>(m, n, k, rng);
      }
}

TEST_CASE("sgemm blocking follows the cache sizes", "[unit][nn]") {
  using remarl::detail::sgemm_blocking_for;
  // kc: largest multiple of 16 with (32 + 12) * 4 * kc <= 15/16 of L1, clamped to [64, 256];
  // mc: largest multiple of 32 with 4 * kc * mc <= L2 / 2, clamped to [32, 1024].
  CHECK(sgemm_blocking_for(48 * 1024, 2048 * 1024).kc == 256);   // 46080 / 176 = 261.8
  CHECK(sgemm_blocking_for(48 * 1024, 2048 * 1024).mc == 1024);  // 1048576 / 1024 = 1024
  CHECK(sgemm_blocking_for(32 * 1024, 1024 * 1024).kc == 160);   // 30720 / 176 = 174.5
  CHECK(sgemm_blocking_for(32 * 1024, 1024 * 1024).mc == 800);   // 524288 / 640 = 819.2
  CHECK(sgemm_blocking_for(8 * 1024, 64 * 1024).kc == 64);       // 43.6, clamped up
  CHECK(sgemm_blocking_for(8 * 1024, 64 * 1024).mc == 128);      // 32768 / 256 = 128
  CHECK(sgemm_blocking_for(8 * 1024, 8 * 1024).mc == 32);         // 16, clamped up
}

#if REMARL_HAS_SGEMM_AVX512
TEST_CASE("sgemm epilogues: overwrite, bias, ReLU and the ReLU gate as defined", "[unit][nn]") {
  Rng rng(8);
  for (Index m : {16, 20, 33, 128})
    for (Index n : {7, 12, 30})
      for (Index k : {0, 5, 128, 260}) {  // k = 0: the epilogue alone
        INFO("m = " << m << ", n = " << n << ", k = " << k);
        const Stored a(m, k, false, 1, rng), b(k, n, false, 0, rng), gate(m, n, false, 0, rng);
        std::vector<float> bias(static_cast<std::size_t>(m));
        for (float& v : bias) v = static_cast<float>(rng.uniform(-1.0, 1.0));
        std::vector<double> prod(static_cast<std::size_t>(m * n));
        for (Index i = 0; i < m; ++i)
          for (Index j = 0; j < n; ++j) {
            double s = 0.0;
            for (Index p = 0; p < k; ++p) s += static_cast<double>(a.get(i, p)) * b.get(p, j);
            prod[static_cast<std::size_t>(i + j * m)] = s;
          }
        Eigen::VectorXf work(remarl::detail::sgemm_workspace(m, k));
        const double tol = 1e-5 * static_cast<double>(k);
        // Overwrite with bias and ReLU: C's old contents (NaN) must not leak in.
        std::vector<float> c(static_cast<std::size_t>(m * n), std::numeric_limits<float>::quiet_NaN());
        remarl::detail::sgemm(m, n, k, a.data.data(), a.ld, false, b.data.data(), b.ld, false, c.data(), m, 1.0f,
                              work.data(), {.accumulate = false, .bias = bias.data(), .relu = true});
        for (Index i = 0; i < m; ++i)
          for (Index j = 0; j < n; ++j) {
            const double want = std::max(0.0, prod[static_cast<std::size_t>(i + j * m)] + bias[static_cast<std::size_t>(i)]);
            REQUIRE(std::abs(c[static_cast<std::size_t>(i + j * m)] - want) <= tol);
          }
        // Overwrite with the gate: C = P where gate > 0, exactly 0 elsewhere.
        remarl::detail::sgemm(m, n, k, a.data.data(), a.ld, false, b.data.data(), b.ld, false, c.data(), m, 1.0f,
                              work.data(), {.accumulate = false, .gate = gate.data.data(), .ldgate = gate.ld});
        for (Index i = 0; i < m; ++i)
          for (Index j = 0; j < n; ++j) {
            const float got = c[static_cast<std::size_t>(i + j * m)];
            if (gate.get(i, j) > 0.0f) REQUIRE(std::abs(got - prod[static_cast<std::size_t>(i + j * m)]) <= tol);
            else REQUIRE(got == 0.0f);
          }
      }
}

TEST_CASE("sgemm ReLU propagates NaN instead of hiding it", "[unit][nn]") {
  const Index m = 32, n = 12, k = 4;
  std::vector<float> a(static_cast<std::size_t>(m * k), 1.0f), b(static_cast<std::size_t>(k * n), -1.0f);
  a[3] = std::numeric_limits<float>::quiet_NaN();  // row 3 of A
  std::vector<float> c(static_cast<std::size_t>(m * n), 0.0f);
  Eigen::VectorXf work(remarl::detail::sgemm_workspace(m, k));
  remarl::detail::sgemm(m, n, k, a.data(), m, false, b.data(), k, false, c.data(), m, 1.0f, work.data(),
                        {.accumulate = false, .relu = true});
  for (Index j = 0; j < n; ++j) {
    CHECK(std::isnan(c[static_cast<std::size_t>(3 + j * m)]));
    CHECK(c[static_cast<std::size_t>(4 + j * m)] == 0.0f);  // -4 clipped to 0
  }
}
TEST_CASE("sgemm with other blockings (several depth and row blocks) matches a naive double product",
          "[unit][nn]") {
  Rng rng(11);
  for (const remarl::detail::SgemmBlocking bl : {remarl::detail::SgemmBlocking{160, 64},
                                                 remarl::detail::SgemmBlocking{64, 32}})
    for (Index m : {33, 100, 270})
      for (Index n : {13, 40})
        for (Index k : {65, 300})
          for (int layout = 0; layout < 4; ++layout) {
            const bool a_rm = (layout & 1) != 0, b_rm = (layout & 2) != 0;
            const Stored a(m, k, a_rm, 3, rng), b(k, n, b_rm, 2, rng);
            Stored c(m, n, false, 1, rng);
            std::vector<double> want(static_cast<std::size_t>(m * n));
            for (Index i = 0; i < m; ++i)
              for (Index j = 0; j < n; ++j) {
                double sum = c.get(i, j);
                for (Index p = 0; p < k; ++p) sum += 0.5 * static_cast<double>(a.get(i, p)) * b.get(p, j);
                want[static_cast<std::size_t>(i + j * m)] = sum;
              }
            Eigen::VectorXf work(remarl::detail::sgemm_workspace(m, k, bl));
            remarl::detail::sgemm(m, n, k, a.data.data(), a.ld, a_rm, b.data.data(), b.ld, b_rm, c.data.data(), c.ld,
                                  0.5f, work.data(), {}, bl);
            INFO("kc = " << bl.kc << ", mc = " << bl.mc << ", m = " << m << ", n = " << n << ", k = " << k
                         << ", layout " << layout);
            double worst = 0.0;
            for (Index i = 0; i < m; ++i)
              for (Index j = 0; j < n; ++j)
                worst = std::max(worst, std::abs(c.get(i, j) - want[static_cast<std::size_t>(i + j * m)]));
            CHECK(worst < 1e-4 * static_cast<double>(k));
          }
}

TEST_CASE("sgemm_packed: an A packed once gives its product by definition, and sgemm's bits",
          "[unit][nn]") {
  // Several row and depth blocks (m > mc, k > kc) and a partial last panel, both layouts of A and
  // of B, with the bias epilogue: the products a recurrent network's steps take (nn/gru.hpp).
  Rng rng(12);
  for (const remarl::detail::SgemmBlocking bl : {remarl::detail::SgemmBlocking{64, 32},
                                                 remarl::detail::SgemmBlocking{160, 64}})
    for (Index m : {9, 100})
      for (Index k : {30, 200})
        for (int layout = 0; layout < 4; ++layout) {
          const Index n = 17;
          const bool a_rm = (layout & 1) != 0, b_rm = (layout & 2) != 0;
          const Stored a(m, k, a_rm, 3, rng), b(k, n, b_rm, 2, rng);
          std::vector<float> bias(static_cast<std::size_t>(m));
          for (float& v : bias) v = static_cast<float>(rng.uniform(-1.0, 1.0));
          const remarl::detail::SgemmEpilogue ep{.accumulate = false, .bias = bias.data()};
          Eigen::VectorXf packed(remarl::detail::sgemm_packed_size(m, k) + 16);
          packed.setConstant(1e30f);  // only what sgemm_pack writes may be read
          remarl::detail::sgemm_pack(m, k, a.data.data(), a.ld, a_rm, packed.data(), bl);
          Stored c1(m, n, false, 1, rng), c2 = c1;
          remarl::detail::sgemm_packed(m, n, k, packed.data(), b.data.data(), b.ld, b_rm, c1.data.data(), c1.ld,
                                       0.5f, ep, bl);
          Eigen::VectorXf work(remarl::detail::sgemm_workspace(m, k, bl));
          remarl::detail::sgemm(m, n, k, a.data.data(), a.ld, a_rm, b.data.data(), b.ld, b_rm, c2.data.data(),
                                c2.ld, 0.5f, work.data(), ep, bl);
          INFO("kc = " << bl.kc << ", mc = " << bl.mc << ", m = " << m << ", k = " << k << ", layout " << layout);
          double worst = 0.0;
          bool same_bits = true;
          for (Index i = 0; i < m; ++i)
            for (Index j = 0; j < n; ++j) {
              double want = bias[static_cast<std::size_t>(i)];
              for (Index p = 0; p < k; ++p) want += 0.5 * static_cast<double>(a.get(i, p)) * b.get(p, j);
              worst = std::max(worst, std::abs(c1.get(i, j) - want));
              same_bits = same_bits && c1.get(i, j) == c2.get(i, j);
            }
          CHECK(worst < 1e-4 * static_cast<double>(k));
          CHECK(same_bits);
          CHECK(c1.data[static_cast<std::size_t>(m)] == 1e30f);  // the padding row after column 0 untouched
        }
}
#endif

TEST_CASE("float Mlp on the fused kernel agrees with the double Mlp on wide layers", "[unit][nn]") {
  // 128-wide hidden layers and a 20-row output use the AVX-512 kernel's fused epilogues in float
  // (when built for AVX-512); a 9-row output runs transposed (Mlp::thin_forward); the double
  // network runs on Eigen and is checked against finite differences in nn_mlp_test.cpp.
  // 1100 columns = two 512-column blocks and a partial one.
  using remarl::nn::Activation;
  for (const Index n_out : {20, 9})
  for (Activation hidden : {Activation::kRelu, Activation::kTanh})
    for (Activation out : {Activation::kIdentity, Activation::kRelu, Activation::kTanh}) {
      INFO("hidden " << remarl::nn::to_string(hidden) << ", output " << remarl::nn::to_string(out) << " x " << n_out);
      remarl::nn::MlpD netd({35, 128, 128, n_out}, hidden, out);
      remarl::nn::Mlp netf({35, 128, 128, n_out}, hidden, out);
      Rng rng(21);
      Eigen::VectorXd thd(netd.num_parameters());
      netd.init_orthogonal(thd, rng);
      for (Index l = 0; l < netd.num_layers(); ++l)  // non-zero biases, so the fused bias shows
        for (Index i = 0; i < netd.bias(l, thd).size(); ++i) netd.bias(l, thd)(i) = rng.uniform(-0.5, 0.5);
      Eigen::MatrixXd x(35, 1100), dy(n_out, 1100);
      for (Index i = 0; i < x.size(); ++i) x.data()[i] = rng.uniform(-1.0, 1.0);
      for (Index i = 0; i < dy.size(); ++i) dy.data()[i] = rng.uniform(-1.0, 1.0);
      remarl::nn::MlpD::Cache cd;
      remarl::nn::Mlp::Cache cf;
      const Eigen::MatrixXd yd = netd.forward(thd, x, cd);
      const remarl::Vector thf = thd.cast<float>();
      const remarl::Matrix yf = netf.forward(thf, x.cast<float>(), cf);
      CHECK(remarl_test::relative_error(yf, yd) < 1e-5);
      Eigen::VectorXd gd = Eigen::VectorXd::Zero(thd.size());
      remarl::Vector gf = remarl::Vector::Zero(thf.size());
      Eigen::MatrixXd dxd;
      remarl::Matrix dxf;
      netd.backward(thd, cd, dy, gd, &dxd);
      netf.backward(thf, cf, dy.cast<float>(), gf, &dxf);
      CHECK(remarl_test::relative_error(gf, gd) < 1e-5);
      CHECK(remarl_test::relative_error(dxf, dxd) < 1e-5);
    }
}
