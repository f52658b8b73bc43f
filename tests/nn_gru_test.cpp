// Tests of nn/gru.hpp: a one-unit step against its closed form, backpropagation through time
// against finite differences (double) with resets inside the window, shapes, errors, init and
// the no-allocation guarantee.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>
#include <cmath>
#include <limits>
#include <vector>

#include "alloc_counter.hpp"
#include "gradient_check.hpp"
#include "remarl/concepts/network.hpp"
#include "remarl/concepts/sequence_network.hpp"
#include "remarl/nn/gru.hpp"
#include "remarl/nn/mlp.hpp"

using remarl::FlagMatrix;
using remarl::Index;
using remarl::Rng;
using remarl::nn::Gru;
using remarl::nn::GruD;

static_assert(remarl::SequenceNetwork<Gru>);
static_assert(!remarl::Network<Gru>, "a GRU takes h0 and resets: it is a SequenceNetwork, not a Network");
static_assert(!remarl::SequenceNetwork<remarl::nn::Mlp>);

namespace {

Eigen::MatrixXd gru_uniform(Index r, Index c, Rng& rng, double scale = 1.0) {
  Eigen::MatrixXd m(r, c);
  for (Index i = 0; i < m.size(); ++i) m.data()[i] = rng.uniform(-scale, scale);
  return m;
}

double gru_sigmoid(double v) { return 1.0 / (1.0 + std::exp(-v)); }

}  // namespace

TEST_CASE("Gru one unit, one step matches the closed form, with and without a reset", "[unit][nn][gru]") {
  GruD net(1, 1);
  REQUIRE(net.num_parameters() == 12);
  // θ = [W_ih (r, z, n) | b_ih | W_hh | b_hh], one unit: 12 scalars.
  const double w_ir = 0.5, w_iz = -0.3, w_in = 0.8, b_ir = 0.1, b_iz = 0.2, b_in = -0.1;
  const double w_hr = 0.4, w_hz = 0.6, w_hn = -0.7, b_hr = 0.05, b_hz = -0.05, b_hn = 0.3;
  Eigen::VectorXd theta(12);
  theta << w_ir, w_iz, w_in, b_ir, b_iz, b_in, w_hr, w_hz, w_hn, b_hr, b_hz, b_hn;
  CHECK(net.w_ih(theta)(2, 0) == w_in);
  CHECK(net.b_hh(theta)(2) == b_hn);
  // Two sequences of one step: column 0 continues from h0 = 0.2, column 1 is reset (h' = 0).
  const double x0 = 1.5, x1 = -0.6, h00 = 0.2, h01 = -0.9;
  Eigen::MatrixXd x(1, 2), h0(1, 2);
  x << x0, x1;
  h0 << h00, h01;
  FlagMatrix resets(2, 1);
  resets << 0, 1;
  GruD::Cache cache;
  const Eigen::MatrixXd y = net.forward(theta, x, h0, resets, cache);
  REQUIRE(y.rows() == 1);
  REQUIRE(y.cols() == 2);
  struct Closed {
    double r, z, hn, n, h;
  };
  auto cell = [&](double xv, double hv) {
    Closed c{};
    c.r = gru_sigmoid(w_ir * xv + b_ir + w_hr * hv + b_hr);
    c.z = gru_sigmoid(w_iz * xv + b_iz + w_hz * hv + b_hz);
    c.hn = w_hn * hv + b_hn;
    c.n = std::tanh(w_in * xv + b_in + c.r * c.hn);
    c.h = (1 - c.z) * c.n + c.z * hv;
    return c;
  };
  const Closed c0 = cell(x0, h00), c1 = cell(x1, 0.0);
  CHECK(y(0, 0) == Approx(c0.h).epsilon(1e-14));
  CHECK(y(0, 1) == Approx(c1.h).epsilon(1e-14));
  CHECK(net.final_state(cache)(0, 1) == y(0, 1));

  // L = h_1 of both columns (dy = 1): the derivatives written out by hand.
  Eigen::VectorXd dtheta = Eigen::VectorXd::Zero(12);
  Eigen::MatrixXd dx, dh0;
  net.backward(theta, cache, Eigen::MatrixXd::Ones(1, 2), dtheta, &dx, &dh0);
  Eigen::VectorXd expect = Eigen::VectorXd::Zero(12);
  auto add = [&](const Closed& c, double xv, double hv, double& dxv, double& dhv) {
    const double an = (1 - c.z) * (1 - c.n * c.n);   // ∂h/∂(pre-tanh n)
    const double az = (hv - c.n) * c.z * (1 - c.z);  // ∂h/∂(pre-σ z)
    const double ar = an * c.hn * c.r * (1 - c.r);   // ∂h/∂(pre-σ r)
    // W_ih (r, z, n), b_ih, W_hh, b_hh: the hidden side of n carries the factor r.
    const double per_entry[12] = {ar * xv, az * xv, an * xv,       ar, az, an,
                                  ar * hv, az * hv, an * c.r * hv, ar, az, an * c.r};
    for (Index i = 0; i < 12; ++i) expect(i) += per_entry[i];
    dxv = w_ir * ar + w_iz * az + w_in * an;
    dhv = c.z + w_hr * ar + w_hz * az + w_hn * c.r * an;
  };
  double dx0 = 0, dx1 = 0, dh0_0 = 0, dh0_1 = 0;
  add(c0, x0, h00, dx0, dh0_0);
  add(c1, x1, 0.0, dx1, dh0_1);
  for (Index i = 0; i < 12; ++i) {
    INFO("theta entry " << i);
    CHECK(dtheta(i) == Approx(expect(i)).epsilon(1e-13).margin(1e-15));
  }
  CHECK(dx(0, 0) == Approx(dx0).epsilon(1e-13));
  CHECK(dx(0, 1) == Approx(dx1).epsilon(1e-13));
  CHECK(dh0(0, 0) == Approx(dh0_0).epsilon(1e-13));
  CHECK(dh0(0, 1) == 0.0);  // reset before step 0: h0 of column 1 does not matter
}

TEST_CASE("Gru backprop through time matches finite differences, across resets",
          "[unit][nn][gru][gradient]") {
  // I = 3, H = 4, B = 3, T = 5. Column 0 is reset at step 2, column 1 at steps 0 and 4, column 2 never.
  const Index in = 3, hid = 4, batch = 3, steps = 5;
  GruD net(in, hid);
  Rng rng(17);
  Eigen::VectorXd theta(net.num_parameters());
  net.init_uniform(theta, rng);
  theta *= 2.5;  // gates away from 0.5, tanh away from linear
  const Eigen::MatrixXd x = gru_uniform(in, batch * steps, rng, 1.5);
  const Eigen::MatrixXd h0 = gru_uniform(hid, batch, rng, 0.9);
  FlagMatrix resets = FlagMatrix::Zero(batch, steps);
  resets(0, 2) = 1;
  resets(1, 0) = 1;
  resets(1, 4) = 1;
  const Eigen::MatrixXd r_all = gru_uniform(hid, batch * steps, rng);  // L = Σ r ⊙ y
  // Backward chunks: the whole window, one step at a time, and 2 + 2 + 1 steps.
  for (const Index chunk : {Index{0}, batch, 2 * batch}) {
    for (const bool last_only : {false, true}) {
      INFO((last_only ? "loss on the last step only" : "loss on every step") << ", backward chunk " << chunk);
      net.set_backward_chunk(chunk);
      Eigen::MatrixXd r = r_all;
      if (last_only) r.leftCols(batch * (steps - 1)).setZero();
      auto loss = [&](const Eigen::VectorXd& th, const Eigen::MatrixXd& xx, const Eigen::MatrixXd& hh) {
        GruD::Cache c;
        return net.forward(th, xx, hh, resets, c).cwiseProduct(r).sum();
      };
      GruD::Cache cache;
      net.forward(theta, x, h0, resets, cache);
      Eigen::VectorXd dtheta = Eigen::VectorXd::Zero(net.num_parameters());
      Eigen::MatrixXd dx, dh0;
      net.backward(theta, cache, r, dtheta, &dx, &dh0);
      const Eigen::VectorXd fd_theta =
          remarl_test::numerical_gradient([&](const Eigen::VectorXd& th) { return loss(th, x, h0); }, theta);
      const Eigen::MatrixXd fd_x = remarl_test::numerical_gradient_matrix(
          [&](const Eigen::MatrixXd& xx) { return loss(theta, xx, h0); }, x);
      const Eigen::MatrixXd fd_h0 = remarl_test::numerical_gradient_matrix(
          [&](const Eigen::MatrixXd& hh) { return loss(theta, x, hh); }, h0);
      CHECK(remarl_test::relative_error(dtheta, fd_theta) < 1e-7);
      REQUIRE(dx.rows() == in);
      REQUIRE(dx.cols() == batch * steps);
      CHECK(remarl_test::relative_error(dx, fd_x) < 1e-7);
      REQUIRE(dh0.rows() == hid);
      REQUIRE(dh0.cols() == batch);
      CHECK(remarl_test::relative_error(dh0, fd_h0) < 1e-7);
      // Column 1 is reset at step 0: exactly no gradient reaches its h0. Column 0's h0 reaches the
      // loss through steps 0-1 only (when the loss is on every step) and not at all from step 4.
      CHECK(dh0.col(1).cwiseAbs().maxCoeff() == 0.0);
      CHECK(dh0.col(2).cwiseAbs().maxCoeff() > 0.0);
      if (last_only)
        CHECK(dh0.col(0).cwiseAbs().maxCoeff() == 0.0);
      else
        CHECK(dh0.col(0).cwiseAbs().maxCoeff() > 0.0);
      // Inputs before column 1's reset at step 4 do not affect its last-step loss.
      if (last_only) CHECK(dx.col(3 * batch + 1).cwiseAbs().maxCoeff() == 0.0);
    }
  }
}

TEST_CASE("Gru without resets: the overload, and gradients against finite differences",
          "[unit][nn][gru][gradient]") {
  GruD net(2, 3);
  Rng rng(5);
  Eigen::VectorXd theta(net.num_parameters());
  net.init_orthogonal(theta, rng, 1.3, 1.1);
  theta.segment(net.offset_b_ih(), 9) = gru_uniform(9, 1, rng, 0.5);
  theta.segment(net.offset_b_hh(), 9) = gru_uniform(9, 1, rng, 0.5);
  const Eigen::MatrixXd x = gru_uniform(2, 2 * 4, rng), h0 = gru_uniform(3, 2, rng);
  const Eigen::MatrixXd r = gru_uniform(3, 2 * 4, rng);
  GruD::Cache c1, c2;
  const Eigen::MatrixXd y1 = net.forward(theta, x, h0, c1);
  const Eigen::MatrixXd y2 = net.forward(theta, x, h0, FlagMatrix::Zero(2, 4), c2);
  CHECK(y1 == y2);
  Eigen::VectorXd dtheta = Eigen::VectorXd::Zero(net.num_parameters());
  Eigen::MatrixXd dh0;
  net.backward(theta, c1, r, dtheta, nullptr, &dh0);
  auto loss = [&](const Eigen::VectorXd& th, const Eigen::MatrixXd& hh) {
    GruD::Cache c;
    return net.forward(th, x, hh, c).cwiseProduct(r).sum();
  };
  CHECK(remarl_test::relative_error(
            dtheta, remarl_test::numerical_gradient([&](const Eigen::VectorXd& th) { return loss(th, h0); },
                                                    theta)) < 1e-7);
  CHECK(remarl_test::relative_error(
            dh0, remarl_test::numerical_gradient_matrix(
                     [&](const Eigen::MatrixXd& hh) { return loss(theta, hh); }, h0)) < 1e-7);
}

TEST_CASE("Gru backward chunks change nothing but rounding", "[unit][nn][gru][gradient]") {
  const Index in = 4, hid = 5, batch = 3, steps = 7;
  GruD whole(in, hid), chunked = whole;
  whole.set_backward_chunk(0);
  chunked.set_backward_chunk(2 * batch + 1);  // 2 steps a chunk: 2 + 2 + 2 + 1
  REQUIRE(chunked.backward_chunk_steps(batch, steps) == 2);
  REQUIRE(GruD(in, hid).backward_chunk() == GruD::kDefaultBackwardChunk);
  Rng rng(41);
  Eigen::VectorXd theta(whole.num_parameters());
  whole.init_uniform(theta, rng);
  const Eigen::MatrixXd x = gru_uniform(in, batch * steps, rng), h0 = gru_uniform(hid, batch, rng);
  const Eigen::MatrixXd dy = gru_uniform(hid, batch * steps, rng);
  FlagMatrix resets = FlagMatrix::Zero(batch, steps);
  resets(1, 3) = 1;
  GruD::Cache c1, c2;
  whole.forward(theta, x, h0, resets, c1);
  chunked.forward(theta, x, h0, resets, c2);
  Eigen::VectorXd g1 = Eigen::VectorXd::Zero(theta.size()), g2 = g1;
  Eigen::MatrixXd dx1, dx2, dh1, dh2;
  whole.backward(theta, c1, dy, g1, &dx1, &dh1);
  chunked.backward(theta, c2, dy, g2, &dx2, &dh2);
  CHECK(remarl_test::relative_error(g1, g2) < 1e-14);
  CHECK(remarl_test::relative_error(dx1, dx2) < 1e-14);
  CHECK(remarl_test::relative_error(dh1, dh2) < 1e-14);
  // A network with another chunk reuses a cache sized by this one (the workspaces follow).
  Eigen::VectorXd g3 = Eigen::VectorXd::Zero(theta.size());
  whole.backward(theta, c2, dy, g3);
  CHECK(remarl_test::relative_error(g1, g3) < 1e-14);
}

TEST_CASE("Gru window equals step-by-step calls, and a reset equals a fresh start", "[unit][nn][gru]") {
  const Index in = 5, hid = 6, batch = 4, steps = 6;
  GruD net(in, hid);
  Rng rng(23);
  Eigen::VectorXd theta(net.num_parameters());
  net.init_uniform(theta, rng);
  const Eigen::MatrixXd x = gru_uniform(in, batch * steps, rng);
  const Eigen::MatrixXd h0 = gru_uniform(hid, batch, rng);
  FlagMatrix resets = FlagMatrix::Zero(batch, steps);
  resets(2, 3) = 1;
  GruD::Cache window;
  const Eigen::MatrixXd y = net.forward(theta, x, h0, resets, window);
  // Step by step with T = 1, carrying the state (the rollout's way of calling it).
  Eigen::MatrixXd h = h0;
  GruD::Cache step;
  for (Index t = 0; t < steps; ++t) {
    const FlagMatrix rt = resets.col(t);
    const Eigen::MatrixXd& ht = net.forward(theta, x.middleCols(t * batch, batch), h, rt, step);
    CHECK(remarl_test::relative_error(ht, y.middleCols(t * batch, batch)) < 1e-14);
    h = net.final_state(step);
  }
  CHECK(remarl_test::relative_error(net.final_state(window), h) < 1e-14);
  // Column 2 from step 3 on equals a new window started there from h0 = 0.
  Eigen::MatrixXd x2(in, steps - 3);
  for (Index t = 3; t < steps; ++t) x2.col(t - 3) = x.col(t * batch + 2);
  GruD::Cache fresh;
  const Eigen::MatrixXd y2 = net.forward(theta, x2, Eigen::MatrixXd::Zero(hid, 1), fresh);
  for (Index t = 3; t < steps; ++t)
    CHECK(remarl_test::relative_error(y2.col(t - 3), y.col(t * batch + 2)) < 1e-14);
}

TEST_CASE("Gru float agrees with double, on the kernel path (3H >= 8) and below it", "[unit][nn][gru]") {
  for (const Index hid : {2, 16}) {
    INFO("hidden " << hid);
    const Index in = 12, batch = 7, steps = 5;
    GruD netd(in, hid);
    Gru netf(in, hid);
    Rng rng(31);
    Eigen::VectorXd thd(netd.num_parameters());
    netd.init_orthogonal(thd, rng);
    const Eigen::MatrixXd x = gru_uniform(in, batch * steps, rng), h0 = gru_uniform(hid, batch, rng);
    const Eigen::MatrixXd dy = gru_uniform(hid, batch * steps, rng);
    FlagMatrix resets = FlagMatrix::Zero(batch, steps);
    resets(3, 2) = 1;
    GruD::Cache cd;
    Gru::Cache cf;
    const Eigen::MatrixXd yd = netd.forward(thd, x, h0, resets, cd);
    const remarl::Vector thf = thd.cast<float>();
    const remarl::Matrix yf = netf.forward(thf, x.cast<float>(), h0.cast<float>(), resets, cf);
    CHECK(remarl_test::relative_error(yf, yd) < 1e-5);
    Eigen::VectorXd gd = Eigen::VectorXd::Zero(thd.size());
    remarl::Vector gf = remarl::Vector::Zero(thf.size());
    Eigen::MatrixXd dxd, dhd;
    remarl::Matrix dxf, dhf;
    netd.backward(thd, cd, dy, gd, &dxd, &dhd);
    netf.backward(thf, cf, dy.cast<float>(), gf, &dxf, &dhf);
    CHECK(remarl_test::relative_error(gf, gd) < 1e-5);
    CHECK(remarl_test::relative_error(dxf, dxd) < 1e-5);
    CHECK(remarl_test::relative_error(dhf, dhd) < 1e-5);
  }
}

TEST_CASE("Gru backward accumulates into dtheta and leaves the cache reusable", "[unit][nn][gru]") {
  GruD net(3, 4);
  Rng rng(3);
  Eigen::VectorXd theta(net.num_parameters());
  net.init_uniform(theta, rng);
  const Eigen::MatrixXd x = gru_uniform(3, 2 * 3, rng), h0 = gru_uniform(4, 2, rng);
  const Eigen::MatrixXd dy = gru_uniform(4, 2 * 3, rng);
  GruD::Cache cache;
  net.forward(theta, x, h0, cache);
  Eigen::VectorXd once = Eigen::VectorXd::Zero(net.num_parameters());
  net.backward(theta, cache, dy, once);
  Eigen::VectorXd twice = Eigen::VectorXd::Zero(net.num_parameters());
  net.backward(theta, cache, dy, twice);
  net.backward(theta, cache, dy, twice);
  CHECK(remarl_test::relative_error(twice, 2.0 * once) < 1e-14);
  // A segment of a bigger joint vector binds as θ and dθ.
  Eigen::VectorXd joint = Eigen::VectorXd::Zero(net.num_parameters() + 5), gjoint = joint;
  joint.tail(net.num_parameters()) = theta;
  net.forward(joint.tail(net.num_parameters()), x, h0, cache);
  net.backward(joint.tail(net.num_parameters()), cache, dy, gjoint.tail(net.num_parameters()));
  CHECK(gjoint.tail(net.num_parameters()) == once);
}

TEST_CASE("Gru shape errors name what was wrong", "[unit][nn][gru][errors]") {
  Gru net(3, 2);  // num_parameters = 3·2·(3 + 2 + 2) = 42
  REQUIRE(net.num_parameters() == 42);
  remarl::Vector theta = remarl::Vector::Zero(42), dtheta = theta;
  Gru::Cache cache;
  const remarl::Matrix x = remarl::Matrix::Zero(3, 8), h0 = remarl::Matrix::Zero(2, 4);
  CHECK_THROWS_AS(net.forward(theta, remarl::Matrix::Zero(5, 8), h0, cache), remarl::Error);
  CHECK_THROWS_WITH(net.forward(theta, remarl::Matrix::Zero(5, 8), h0, cache),
                    Catch::Contains("input x has shape 5 x 8, expected 3 x any"));
  CHECK_THROWS_WITH(net.forward(remarl::Vector::Zero(40), x, h0, cache),
                    Catch::Contains("theta has shape 40 x 1, expected 42 x 1"));
  CHECK_THROWS_WITH(net.forward(theta, x, remarl::Matrix::Zero(3, 4), cache),
                    Catch::Contains("initial state h0 has shape 3 x 4, expected 2 x any"));
  CHECK_THROWS_WITH(net.forward(theta, remarl::Matrix::Zero(3, 10), h0, cache),
                    Catch::Contains("input x has 10 columns for a batch of 4"));
  CHECK_THROWS_WITH(net.forward(theta, remarl::Matrix::Zero(3, 0), h0, cache),
                    Catch::Contains("input x has 0 columns for a batch of 4"));
  CHECK_THROWS_WITH(net.forward(theta, x, h0, FlagMatrix::Zero(4, 3), cache),
                    Catch::Contains("resets has shape 4 x 3, expected 4 x 2"));
  CHECK_THROWS_WITH(net.backward(theta, cache, remarl::Matrix::Zero(2, 8), dtheta),
                    Catch::Contains("no forward pass"));
  CHECK_THROWS_WITH(net.final_state(cache), Catch::Contains("no forward pass"));
  net.forward(theta, x, h0, cache);
  CHECK_THROWS_WITH(net.backward(theta, cache, remarl::Matrix::Zero(2, 4), dtheta),
                    Catch::Contains("dy has shape 2 x 4, expected 2 x 8"));
  remarl::Vector small = remarl::Vector::Zero(3);
  CHECK_THROWS_WITH(net.backward(theta, cache, remarl::Matrix::Zero(2, 8), small),
                    Catch::Contains("dtheta has shape 3 x 1, expected 42 x 1"));
  CHECK_THROWS_WITH(Gru(0, 2), Catch::Contains("input_size = 0"));
  CHECK_THROWS_WITH(net.set_backward_chunk(-1), Catch::Contains("columns = -1"));
  CHECK_THROWS_WITH(Gru(3, -1), Catch::Contains("hidden_size = -1"));
  // Non-finite data raise where they enter.
  remarl::Matrix bad_x = x;
  bad_x(1, 5) = std::numeric_limits<float>::quiet_NaN();
  CHECK_THROWS_WITH(net.forward(theta, bad_x, h0, cache), Catch::Contains("input x holds 1 non-finite"));
  remarl::Matrix bad_h = h0;
  bad_h(0, 0) = std::numeric_limits<float>::infinity();
  CHECK_THROWS_WITH(net.forward(theta, x, bad_h, cache),
                    Catch::Contains("initial state h0 holds 1 non-finite"));
  // A failed forward leaves no forward behind.
  CHECK_THROWS_WITH(net.backward(theta, cache, remarl::Matrix::Zero(2, 8), dtheta),
                    Catch::Contains("no forward pass"));
}

TEST_CASE("Gru init: orthogonal gate blocks with zero biases; PyTorch's uniform bound",
          "[unit][nn][gru][init]") {
  Gru net(6, 8);
  Rng rng(42);
  remarl::Vector theta = remarl::Vector::Constant(net.num_parameters(), 7.0f);
  net.init_orthogonal(theta, rng, 1.0f, 2.0f);
  for (Index g = 0; g < 3; ++g) {
    INFO("gate " << g);
    // W_ih block: 8 × 6, orthonormal columns (gain 1); W_hh block: 8 × 8 orthogonal (gain 2).
    const Eigen::MatrixXd wi = net.w_ih(theta).middleRows(g * 8, 8).cast<double>();
    const Eigen::MatrixXd wh = net.w_hh(theta).middleRows(g * 8, 8).cast<double>();
    CHECK((wi.transpose() * wi - Eigen::MatrixXd::Identity(6, 6)).cwiseAbs().maxCoeff() < 1e-5);
    CHECK((wh.transpose() * wh - 4.0 * Eigen::MatrixXd::Identity(8, 8)).cwiseAbs().maxCoeff() < 4e-5);
    CHECK((wh * wh.transpose() - 4.0 * Eigen::MatrixXd::Identity(8, 8)).cwiseAbs().maxCoeff() < 4e-5);
  }
  CHECK(net.b_ih(theta).cwiseAbs().maxCoeff() == 0.0f);
  CHECK(net.b_hh(theta).cwiseAbs().maxCoeff() == 0.0f);
  remarl::Vector again(net.num_parameters());
  Rng rng2(42);
  net.init(again, rng2);  // the contract's init: orthogonal with gains 1
  CHECK(again.head(net.offset_b_ih()) == theta.head(net.offset_b_ih()));
  net.init_uniform(theta, rng);
  const double bound = 1.0 / std::sqrt(8.0);
  CHECK(theta.cwiseAbs().maxCoeff() <= bound * (1 + 1e-6));  // float rounding of a draw just below the bound
  CHECK(theta.cwiseAbs().maxCoeff() > 0.95 * bound);
}

TEST_CASE("Gru forward and backward allocate nothing after warm-up", "[unit][nn][gru][no-malloc]") {
  // 3H = 192 rows: the float products run on the AVX-512 kernel where it is compiled in, on
  // Eigen's with the cache's workspaces elsewhere.
  Gru net(32, 64);
  const Index batch = 24, steps = 7;
  Rng rng(9);
  remarl::Vector theta(net.num_parameters());
  net.init(theta, rng);
  const remarl::Matrix x = gru_uniform(32, batch * steps, rng).cast<float>();
  const remarl::Matrix h0 = gru_uniform(64, batch, rng).cast<float>();
  const remarl::Matrix dy = gru_uniform(64, batch * steps, rng).cast<float>();
  FlagMatrix resets = FlagMatrix::Zero(batch, steps);
  resets(5, 3) = 1;
  remarl::Vector dtheta = remarl::Vector::Zero(net.num_parameters());
  remarl::Matrix dx, dh0;
  Gru::Cache cache;
  net.set_backward_chunk(2 * batch);  // backward in chunks of 2 + 2 + 2 + 1 steps
  net.forward(theta, x, h0, resets, cache);
  net.backward(theta, cache, dy, dtheta, &dx, &dh0);
  const std::vector<const void*> buffers = {cache.x.data(),   cache.gates.data(), cache.h.data(),
                                            cache.dgi.data(), cache.dgh.data(),   cache.pack_a.data(),
                                            dx.data(),        dh0.data()};
  remarl_test::AllocationScope scope;
#ifdef EIGEN_RUNTIME_NO_MALLOC
  Eigen::internal::set_is_malloc_allowed(false);
#endif
  for (int i = 0; i < 3; ++i) {
    net.forward(theta, x, h0, resets, cache);
    net.backward(theta, cache, dy, dtheta, &dx, &dh0);
    net.forward(theta, x.middleCols(0, batch * steps), h0, cache);
    net.backward(theta, cache, dy, dtheta);
  }
#ifdef EIGEN_RUNTIME_NO_MALLOC
  Eigen::internal::set_is_malloc_allowed(true);
#endif
  CHECK(scope.count() == 0);
  const std::vector<const void*> after = {cache.x.data(),   cache.gates.data(), cache.h.data(),
                                          cache.dgi.data(), cache.dgh.data(),   cache.pack_a.data(),
                                          dx.data(),        dh0.data()};
  CHECK(after == buffers);
}
