// Tests of nn/mlp.hpp: hand-computed forward, finite-difference gradients (double), shapes,
// errors, initialisers and the no-allocation guarantee.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <string>

#include "alloc_counter.hpp"
#include "gradient_check.hpp"
#include "remarl/nn/mlp.hpp"

using remarl::Index;
using remarl::Rng;
using remarl::nn::Activation;
using remarl::nn::Mlp;
using remarl::nn::MlpD;

namespace {

Eigen::MatrixXd uniform_matrix(Index r, Index c, Rng& rng) {
  Eigen::MatrixXd m(r, c);
  for (Index i = 0; i < m.size(); ++i) m.data()[i] = rng.uniform(-1.0, 1.0);
  return m;
}

}  // namespace

TEST_CASE("Mlp forward matches a hand computation", "[unit][nn]") {
  // 2 -> 2 (relu) -> 1 (identity). W1 = [[1, -1], [2, 0.5]], b1 = [0.5, -1], W2 = [[3, -2]], b2 = [0.25].
  Mlp net({2, 2, 1});
  REQUIRE(net.num_parameters() == 2 * 2 + 2 + 1 * 2 + 1);
  remarl::Vector theta(9);
  // Layout: W1 column-major (w11, w21, w12, w22), b1, W2 (1 x 2), b2.
  theta << 1, 2, -1, 0.5, 0.5, -1, 3, -2, 0.25;
  CHECK(net.weight(0, theta)(0, 1) == -1.0f);
  CHECK(net.bias(1, theta)(0) == 0.25f);
  remarl::Matrix x(2, 2);
  x << 1, -1,   // column 0 = (1, 2), column 1 = (-1, 0)
      2, 0;
  Mlp::Cache cache;
  const remarl::Matrix& y = net.forward(theta, x, cache);
  // col 0: z1 = (1-2+0.5, 2+1-1) = (-0.5, 2) -> relu (0, 2) -> 3*0 - 2*2 + 0.25 = -3.75
  // col 1: z1 = (-1-0+0.5, -2+0-1) = (-0.5, -3) -> (0, 0) -> 0.25
  REQUIRE(y.rows() == 1);
  REQUIRE(y.cols() == 2);
  CHECK(y(0, 0) == Approx(-3.75f));
  CHECK(y(0, 1) == Approx(0.25f));
}

TEST_CASE("Mlp gradients match finite differences in double for every activation", "[unit][nn][gradient]") {
  const Activation acts[] = {Activation::kIdentity, Activation::kRelu, Activation::kTanh};
  // {.., 1}: the one-row output layer (a value head) runs as a matrix-vector product.
  const std::vector<std::vector<Index>> shapes = {{3, 2}, {3, 5, 2}, {4, 6, 5, 3}, {3, 1}, {4, 6, 1}};
  Rng rng(7);
  for (const auto& sizes : shapes) {
    for (Activation hidden : acts) {
      for (Activation output : acts) {
        INFO("layers " << sizes.size() - 1 << " hidden " << to_string(hidden) << " output " << to_string(output));
        MlpD net(sizes, hidden, output);
        const Index batch = 6;
        Eigen::VectorXd theta = Eigen::VectorXd::Zero(net.num_parameters());
        net.init_uniform(theta, rng, 1.5);
        const Eigen::MatrixXd x = uniform_matrix(net.input_size(), batch, rng);
        // remarl::check_gradients: L = Σ R ⊙ y for a random R, central differences in double.
        const remarl::GradientReport rep = remarl::check_gradients(net, theta, x);
        INFO(rep.describe());
        CHECK(rep.dtheta_error < 1e-6);
        REQUIRE(rep.analytic_dx.rows() == x.rows());
        REQUIRE(rep.analytic_dx.cols() == x.cols());
        CHECK(rep.dx_error < 1e-6);
        MlpD::Cache cache;
        net.forward(theta, x, cache);
        // Identity-only networks have a gradient that does not depend on where it is taken;
        // make sure the relu case exercised both sides of the kink.
        if (hidden == Activation::kRelu && sizes.size() > 2) {
          const auto h = cache.act[1].view();
          CHECK((h.array() == 0).any());
          CHECK((h.array() > 0).any());
        }
      }
    }
  }
}

TEST_CASE("Mlp column blocking changes nothing but rounding, including a partial last block", "[unit][nn][gradient]") {
  Rng rng(21);
  for (Activation output : {Activation::kIdentity, Activation::kTanh}) {
    MlpD whole({4, 7, 6, 3}, Activation::kRelu, output), blocked = whole;
    whole.set_batch_block(0);
    blocked.set_batch_block(3);  // batch 10 = 3 + 3 + 3 + 1
    Eigen::VectorXd theta(whole.num_parameters());
    whole.init_uniform(theta, rng);
    const Eigen::MatrixXd x = uniform_matrix(4, 10, rng), dy = uniform_matrix(3, 10, rng);
    MlpD::Cache c1, c2;
    const Eigen::MatrixXd y1 = whole.forward(theta, x, c1);
    const Eigen::MatrixXd y2 = blocked.forward(theta, x, c2);
    CHECK(remarl_test::relative_error(y1, y2) < 1e-14);
    Eigen::VectorXd g1 = Eigen::VectorXd::Zero(theta.size()), g2 = g1;
    Eigen::MatrixXd dx1, dx2;
    whole.backward(theta, c1, dy, g1, &dx1);
    blocked.backward(theta, c2, dy, g2, &dx2);
    CHECK(remarl_test::relative_error(g1, g2) < 1e-14);
    CHECK(remarl_test::relative_error(dx1, dx2) < 1e-14);
    // And the blocked gradient against finite differences.
    auto loss = [&](const Eigen::VectorXd& th) {
      MlpD::Cache c;
      return blocked.forward(th, x, c).cwiseProduct(dy).sum();
    };
    CHECK(remarl_test::relative_error(g2, remarl_test::numerical_gradient(loss, theta)) < 1e-6);
  }
  CHECK_THROWS_WITH(MlpD({2, 2}).set_batch_block(-1), Catch::Contains("block = -1"));
}

TEST_CASE("Mlp backward accumulates into dtheta and leaves the cache reusable", "[unit][nn]") {
  MlpD net({3, 4, 2}, Activation::kTanh);
  Rng rng(3);
  Eigen::VectorXd theta(net.num_parameters());
  net.init_orthogonal(theta, rng);
  const Eigen::MatrixXd x = uniform_matrix(3, 5, rng), dy = uniform_matrix(2, 5, rng);
  MlpD::Cache cache;
  net.forward(theta, x, cache);
  Eigen::VectorXd once = Eigen::VectorXd::Zero(net.num_parameters());
  net.backward(theta, cache, dy, once);
  Eigen::VectorXd twice = Eigen::VectorXd::Zero(net.num_parameters());
  net.backward(theta, cache, dy, twice);
  net.backward(theta, cache, dy, twice);
  CHECK(remarl_test::relative_error(twice, 2.0 * once) < 1e-14);
}

TEST_CASE("Mlp backward_input gives the input gradient alone (finite differences, and backward's dx)", "[unit][nn]") {
  // Double: ∂(Σ dy ⊙ net(x))/∂x against central differences, ReLU hidden and tanh output.
  MlpD net({3, 6, 5, 2}, Activation::kRelu, Activation::kTanh);
  Rng rng(5);
  Eigen::VectorXd theta(net.num_parameters());
  net.init_uniform(theta, rng);
  const Eigen::MatrixXd x = uniform_matrix(3, 4, rng), dy = uniform_matrix(2, 4, rng);
  MlpD::Cache cache;
  net.forward(theta, x, cache);
  Eigen::MatrixXd dx;
  net.backward_input(theta, cache, dy, dx);
  const Eigen::MatrixXd fd = remarl_test::numerical_gradient_matrix(
      [&](const Eigen::MatrixXd& xx) {
        MlpD::Cache c;
        return net.forward(theta, xx, c).cwiseProduct(dy).sum();
      },
      x, 1e-6);
  CHECK(remarl_test::relative_error(dx, fd) < 1e-7);
  // Float at widths that take the fused AVX-512 kernels: the same dx as backward's, bit for bit.
  Mlp wide({20, 160, 130, 3}, Activation::kRelu, Activation::kTanh);
  Eigen::VectorXf tf(wide.num_parameters());
  wide.init_uniform(tf, rng);
  const Eigen::MatrixXf xf = uniform_matrix(20, 37, rng).cast<float>(), dyf = uniform_matrix(3, 37, rng).cast<float>();
  Mlp::Cache cf;
  wide.forward(tf, xf, cf);
  Eigen::MatrixXf dx_only, dx_full;
  wide.backward_input(tf, cf, dyf, dx_only);
  Eigen::VectorXf g = Eigen::VectorXf::Zero(wide.num_parameters());
  wide.backward(tf, cf, dyf, g, &dx_full);
  CHECK(dx_only == dx_full);
}

TEST_CASE("Mlp float forward and backward agree with double", "[unit][nn]") {
  MlpD netd({5, 16, 16, 3});
  Mlp netf({5, 16, 16, 3});
  Rng rng(11);
  Eigen::VectorXd thd(netd.num_parameters());
  netd.init_orthogonal(thd, rng);
  const Eigen::MatrixXd x = uniform_matrix(5, 33, rng), dy = uniform_matrix(3, 33, rng);
  MlpD::Cache cd;
  Mlp::Cache cf;
  const Eigen::MatrixXd yd = netd.forward(thd, x, cd);
  const remarl::Vector thf = thd.cast<float>();
  const remarl::Matrix yf = netf.forward(thf, x.cast<float>(), cf);
  CHECK(remarl_test::relative_error(yf, yd) < 1e-5);
  Eigen::VectorXd gd = Eigen::VectorXd::Zero(thd.size());
  remarl::Vector gf = remarl::Vector::Zero(thf.size());
  netd.backward(thd, cd, dy, gd);
  netf.backward(thf, cf, dy.cast<float>(), gf);
  CHECK(remarl_test::relative_error(gf, gd) < 1e-5);
}

TEST_CASE("Mlp binds a column block of the input without changing the result", "[unit][nn]") {
  Mlp net({4, 8, 2});
  Rng rng(5);
  remarl::Vector theta(net.num_parameters());
  net.init_uniform(theta, rng);
  const remarl::Matrix big = uniform_matrix(4, 20, rng).cast<float>();
  Mlp::Cache c1, c2;
  const remarl::Matrix block_copy = big.middleCols(5, 7);
  const remarl::Matrix y1 = net.forward(theta, big.middleCols(5, 7), c1);
  const remarl::Matrix& y2 = net.forward(theta, block_copy, c2);
  CHECK(y1 == y2);
  // theta may itself be a segment of a bigger (joint) vector.
  remarl::Vector joint = remarl::Vector::Zero(net.num_parameters() + 10);
  joint.segment(10, net.num_parameters()) = theta;
  CHECK(net.forward(joint.segment(10, net.num_parameters()), block_copy, c1) == y2);
}

TEST_CASE("Mlp shape errors name both shapes", "[unit][nn][errors]") {
  Mlp net({3, 4, 2});
  remarl::Vector theta = remarl::Vector::Zero(net.num_parameters());
  Mlp::Cache cache;
  remarl::Matrix x(5, 7);
  x.setZero();
  CHECK_THROWS_AS(net.forward(theta, x, cache), remarl::Error);
  CHECK_THROWS_WITH(net.forward(theta, x, cache),
                    Catch::Contains("input x has shape 5 x 7, expected 3 x any"));
  remarl::Vector short_theta = remarl::Vector::Zero(4);
  CHECK_THROWS_WITH(net.forward(short_theta, remarl::Matrix::Zero(3, 2), cache),
                    Catch::Contains("theta has shape 4 x 1, expected 26 x 1"));
  remarl::Vector dtheta = remarl::Vector::Zero(net.num_parameters());
  CHECK_THROWS_WITH(net.backward(theta, cache, remarl::Matrix::Zero(2, 2), dtheta),
                    Catch::Contains("no forward pass"));
  net.forward(theta, remarl::Matrix::Zero(3, 2), cache);
  CHECK_THROWS_WITH(net.backward(theta, cache, remarl::Matrix::Zero(2, 3), dtheta),
                    Catch::Contains("dy has shape 2 x 3, expected 2 x 2"));
  remarl::Vector small = remarl::Vector::Zero(3);
  CHECK_THROWS_WITH(net.backward(theta, cache, remarl::Matrix::Zero(2, 2), small),
                    Catch::Contains("dtheta has shape 3 x 1, expected 26 x 1"));
  CHECK_THROWS_WITH(Mlp({3}), Catch::Contains("at least 2"));
  CHECK_THROWS_WITH(Mlp({3, 0, 2}), Catch::Contains("layer_sizes[1] = 0"));
}

TEST_CASE("Mlp rejects a non-finite input", "[unit][nn][errors]") {
  Mlp net({2, 3, 1});
  remarl::Vector theta = remarl::Vector::Zero(net.num_parameters());
  Mlp::Cache cache;
  remarl::Matrix x = remarl::Matrix::Zero(2, 4);
  x(1, 2) = std::numeric_limits<float>::quiet_NaN();
  CHECK_THROWS_WITH(net.forward(theta, x, cache), Catch::Contains("input x holds 1 non-finite"));
}

TEST_CASE("Orthogonal init gives W W^T = gain^2 I or W^T W = gain^2 I and zero biases", "[unit][nn][init]") {
  Mlp net({6, 16, 16, 3});
  Rng rng(42);
  remarl::Vector theta = remarl::Vector::Constant(net.num_parameters(), 7.0f);
  const float hidden_gain = std::sqrt(2.0f), output_gain = 0.01f;
  net.init_orthogonal(theta, rng, hidden_gain, output_gain);
  for (Index l = 0; l < net.num_layers(); ++l) {
    const Eigen::MatrixXd w = net.weight(l, theta).cast<double>();
    const double gain = l + 1 == net.num_layers() ? output_gain : hidden_gain;
    // out >= in: orthonormal columns; out < in: orthonormal rows.
    const Eigen::MatrixXd gram = w.rows() >= w.cols() ? Eigen::MatrixXd(w.transpose() * w)
                                                      : Eigen::MatrixXd(w * w.transpose());
    const Eigen::MatrixXd expected = gain * gain * Eigen::MatrixXd::Identity(gram.rows(), gram.cols());
    INFO("layer " << l);
    CHECK((gram - expected).cwiseAbs().maxCoeff() < 1e-5 * gain * gain);
    CHECK(net.bias(l, theta).cwiseAbs().maxCoeff() == 0.0f);
  }
  // Different seeds give different weights; the same seed the same.
  remarl::Vector again(net.num_parameters());
  Rng rng2(42);
  net.init_orthogonal(again, rng2, hidden_gain, output_gain);
  CHECK(again == theta);
}

TEST_CASE("Uniform init draws W and b within gain / sqrt(fan_in)", "[unit][nn][init]") {
  Mlp net({100, 50, 4});
  Rng rng(1);
  remarl::Vector theta(net.num_parameters());
  net.init_uniform(theta, rng, 2.0f);
  for (Index l = 0; l < net.num_layers(); ++l) {
    const double bound = 2.0 / std::sqrt(static_cast<double>(net.layer_sizes()[l]));
    const auto w = net.weight(l, theta);
    CHECK(w.cwiseAbs().maxCoeff() <= bound);
    CHECK(net.bias(l, theta).cwiseAbs().maxCoeff() <= bound);
    if (l == 0) {
      // 5000 draws of U(-b, b): mean 0 (sd b/sqrt(3·5000)), variance b²/3.
      const double mean = w.cast<double>().mean();
      const double var = (w.cast<double>().array() - mean).square().mean();
      CHECK(std::abs(mean) < 4 * bound / std::sqrt(3.0 * 5000));
      CHECK(var == Approx(bound * bound / 3).epsilon(0.05));
      CHECK(w.cwiseAbs().maxCoeff() > 0.95 * bound);
    }
  }
}

TEST_CASE("Mlp forward and backward allocate nothing after warm-up", "[unit][nn][no-malloc]") {
  // Sizes large enough that Eigen's own `A * B` would heap-allocate its GEMM packing buffers
  // (> EIGEN_STACK_ALLOCATION_LIMIT): the network must use the cache's workspaces instead.
  // Batch 1500 = two full column blocks of 512 and a partial one.
  for (const Index outputs : {9, 1}) {  // 1: the value-head path (matrix-vector products)
    INFO("outputs " << outputs);
    Mlp net({32, 128, 128, outputs});
    Rng rng(9);
    remarl::Vector theta(net.num_parameters());
    net.init_orthogonal(theta, rng);
    const remarl::Matrix x = uniform_matrix(32, 1500, rng).cast<float>();
    const remarl::Matrix dy = uniform_matrix(outputs, 1500, rng).cast<float>();
    remarl::Vector dtheta = remarl::Vector::Zero(net.num_parameters());
    remarl::Matrix dx;
    Mlp::Cache cache;
    net.forward(theta, x, cache);
    net.backward(theta, cache, dy, dtheta, &dx);
    std::vector<const float*> buffers;
    for (const auto& m : cache.act) buffers.push_back(m.data());
    for (const auto& m : cache.grad) buffers.push_back(m.data());
    buffers.push_back(cache.pack_a.data());
    buffers.push_back(cache.pack_b.data());
    buffers.push_back(dx.data());
    remarl_test::AllocationScope scope;
#ifdef EIGEN_RUNTIME_NO_MALLOC
    // Catches Eigen's internal mallocs (which bypass operator new) when the test binary is built
    // with EIGEN_RUNTIME_NO_MALLOC and assertions on.
    Eigen::internal::set_is_malloc_allowed(false);
#endif
    for (int i = 0; i < 3; ++i) {
      net.forward(theta, x.middleCols(0, 1500), cache);
      net.backward(theta, cache, dy, dtheta, &dx);
      net.backward(theta, cache, dy, dtheta);
    }
#ifdef EIGEN_RUNTIME_NO_MALLOC
    Eigen::internal::set_is_malloc_allowed(true);
#endif
    CHECK(scope.count() == 0);
    // No buffer was reallocated behind operator new's back (Eigen allocates with malloc).
    std::vector<const float*> after;
    for (const auto& m : cache.act) after.push_back(m.data());
    for (const auto& m : cache.grad) after.push_back(m.data());
    after.push_back(cache.pack_a.data());
    after.push_back(cache.pack_b.data());
    after.push_back(dx.data());
    CHECK(after == buffers);
  }
}
