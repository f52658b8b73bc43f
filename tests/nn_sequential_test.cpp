// nn::Sequential: compositions of layers against nn::Mlp / nn::DenseGruDense bit for bit, and against
// central finite differences (remarl::check_gradients) where no equivalent exists.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <cmath>

#include "remarl/concepts/network.hpp"
#include "remarl/concepts/sequence_network.hpp"
#include "remarl/core/error.hpp"
#include "remarl/nn/dense_gru_dense.hpp"
#include "remarl/nn/flops.hpp"
#include "remarl/nn/gradient_check.hpp"
#include "remarl/nn/mlp.hpp"
#include "remarl/nn/sequential.hpp"

using remarl::FlagMatrix;
using remarl::Index;
using remarl::Matrix;
using remarl::Rng;
using remarl::Vector;
using remarl::nn::Activation;
namespace layers = remarl::nn::layers;
namespace nn = remarl::nn;

namespace {

bool seq_bit_equal(const Matrix& a, const Matrix& b) {
  return a.rows() == b.rows() && a.cols() == b.cols() && (a.array() == b.array()).all();
}

Matrix seq_random(Index rows, Index cols, Rng& rng) {
  Matrix m(rows, cols);
  for (Index i = 0; i < m.size(); ++i) m.data()[i] = static_cast<float>(rng.uniform(-1.0, 1.0));
  return m;
}

template <class T>
Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic> seq_random_t(Index rows, Index cols, Rng& rng) {
  return seq_random(rows, cols, rng).cast<T>();
}

}  // namespace

TEST_CASE("Sequential of nn::Mlp's shape starts at, computes and differentiates as nn::Mlp bit for bit",
          "[unit][nn]") {
  // 600 columns: two column blocks of Mlp's default 512, the second partial.
  for (const Index batch : {Index{7}, Index{600}}) {
    INFO("batch " << batch);
    const auto seq = nn::sequential(10, layers::Dense{64}, layers::Tanh{}, layers::Dense{64}, layers::Tanh{},
                                    layers::Dense{5});
    const nn::Mlp mlp({10, 64, 64, 5}, Activation::kTanh);
    REQUIRE(seq.num_parameters() == mlp.num_parameters());
    REQUIRE(seq.dense_segments().size() == 1);  // one Mlp segment: Mlp's kernels
    Vector ts(seq.num_parameters()), tm(mlp.num_parameters());
    Rng r1(3), r2(3);
    seq.init(ts, r1, 0.01f);
    mlp.init(tm, r2, 0.01f);
    CHECK(seq_bit_equal(ts, tm));
    Rng rng(5);
    const Matrix x = seq_random(10, batch, rng), dy = seq_random(5, batch, rng);
    decltype(seq)::Cache cs;
    nn::Mlp::Cache cm;
    CHECK(seq_bit_equal(seq.forward(ts, x, cs), mlp.forward(tm, x, cm)));
    Vector gs = Vector::Zero(ts.size()), gm = Vector::Zero(tm.size());
    Matrix dxs, dxm;
    seq.backward(ts, cs, dy, gs, &dxs);
    mlp.backward(tm, cm, dy, gm, &dxm);
    CHECK(seq_bit_equal(gs, gm));
    CHECK(seq_bit_equal(dxs, dxm));
    CHECK(seq.multiply_adds() == mlp.multiply_adds());
    CHECK(remarl::detail::forward_backward_flops(seq) == remarl::detail::forward_backward_flops(mlp));
  }
}

TEST_CASE("Sequential with mixed activations and a module: backward matches finite differences in double",
          "[unit][nn][gradient]") {
  // Not an Mlp: ReLU then tanh hidden layers (two Mlp segments), then an nn::MlpD module, then a
  // linear Dense head; no hand-written backward anywhere.
  const nn::MlpD module({6, 5, 4}, Activation::kTanh, Activation::kRelu);
  const auto net = nn::sequential<double>(3, layers::Dense{8}, layers::Relu{}, layers::Dense{6}, layers::Tanh{},
                                          module, layers::Dense{2});
  static_assert(remarl::HasNetworkBackward<nn::Sequential<layers::Dense, layers::Relu, nn::Mlp, layers::Dense>>);
  // Stages: one Mlp segment (ReLU hidden, tanh output) | the module | a linear Dense.
  REQUIRE(net.num_stages() == 3);
  REQUIRE(net.dense_segments().size() == 2);
  CHECK(net.num_parameters() == 8 * 4 + 6 * 9 + module.num_parameters() + 2 * 5);
  Rng rng(11);
  Eigen::VectorXd theta(net.num_parameters());
  net.init(theta, rng, 1.0);
  theta += 0.1 * seq_random_t<double>(theta.size(), 1, rng);  // non-zero biases
  const Eigen::MatrixXd x = seq_random_t<double>(3, 9, rng);
  const remarl::GradientReport rep = remarl::check_gradients(net, theta, x);
  INFO(rep.describe());
  CHECK(rep.dtheta_error < 1e-7);
  CHECK(rep.dx_error < 1e-7);
  CHECK(rep.worst_abs_error < 1e-7);
  // The ReLU layer was on both sides of its kink.
  decltype(net)::Cache c;
  net.forward(theta, x, c);
  const auto h = c.dense[0].act[1].view();
  CHECK((h.array() == 0).any());
  CHECK((h.array() > 0).any());
}

TEST_CASE("check_gradients finds a wrong backward and names its worst parameter", "[unit][nn][gradient]") {
  // The mutant: a network whose backward forgets the bias gradient of its single layer.
  struct NoBiasGradient {
    nn::MlpD mlp{{3, 2}};
    using Cache = nn::MlpD::Cache;
    Index num_parameters() const { return mlp.num_parameters(); }
    Index input_size() const { return 3; }
    Index output_size() const { return 2; }
    void init(Eigen::Ref<Eigen::VectorXd> t, Rng& rng, double g) const { mlp.init(t, rng, g); }
    const Eigen::MatrixXd& forward(Eigen::Ref<const Eigen::VectorXd> t, const Eigen::Ref<const Eigen::MatrixXd>& x,
                                   Cache& c) const {
      return mlp.forward(t, x, c);
    }
    void backward(Eigen::Ref<const Eigen::VectorXd> t, Cache& c, const Eigen::Ref<const Eigen::MatrixXd>& dy,
                  Eigen::Ref<Eigen::VectorXd> dt, Eigen::MatrixXd* dx) const {
      mlp.backward(t, c, dy, dt, dx);
      dt.tail(2).setZero();
    }
  };
  const NoBiasGradient net;
  Rng rng(2);
  Eigen::VectorXd theta(net.num_parameters());
  net.init(theta, rng, 1.0);
  const remarl::GradientReport rep = remarl::check_gradients(net, theta, seq_random_t<double>(3, 4, rng));
  CHECK(!rep.ok(1e-3));
  CHECK(rep.worst_parameter >= 6);  // a bias entry: θ = [W (2 × 3) ; b (2)]
  CHECK(rep.worst_analytic == 0.0);
  CHECK(rep.dx_error < 1e-8);  // the input gradient is right
}

TEST_CASE("Sequential with a Gru equals nn::DenseGruDense's PPO actor bit for bit and matches finite differences",
          "[unit][nn][gradient]") {
  const Index in = 5, hid = 8, out = 3, B = 3, T = 4;
  const auto seq = nn::sequential(in, layers::Dense{hid, std::sqrt(2.0)}, layers::Relu{}, layers::Gru{hid},
                                  layers::Dense{hid, 2.0}, layers::Relu{}, layers::Dense{out, 0.01});
  static_assert(remarl::SequenceNetwork<std::decay_t<decltype(seq)>>);
  static_assert(!remarl::Network<std::decay_t<decltype(seq)>>);
  const auto ref = nn::DenseGruDense::ppo_actor(in, hid, out);
  REQUIRE(seq.num_parameters() == ref.num_parameters());
  CHECK(seq.hidden_size() == hid);
  Vector ts(seq.num_parameters()), tr(ref.num_parameters());
  Rng r1(9), r2(9);
  seq.init(ts, r1);
  ref.init(tr, r2);
  CHECK(seq_bit_equal(ts, tr));
  Rng rng(4);
  const Matrix x = seq_random(in, T * B, rng), h0 = seq_random(hid, B, rng), dy = seq_random(out, T * B, rng);
  FlagMatrix resets = FlagMatrix::Zero(B, T);
  resets(1, 2) = 1;
  decltype(seq)::Cache cs;
  nn::DenseGruDense::Cache cr;
  CHECK(seq_bit_equal(seq.forward(ts, x, h0, resets, cs), ref.forward(tr, x, h0, resets, cr)));
  CHECK(seq_bit_equal(seq.final_state(cs), ref.final_state(cr)));
  Vector gs = Vector::Zero(ts.size()), gr = Vector::Zero(tr.size());
  Matrix dxs, dxr, dhs, dhr;
  seq.backward(ts, cs, dy, gs, &dxs, &dhs);
  ref.backward(tr, cr, dy, gr, &dxr, &dhr);
  CHECK(seq_bit_equal(gs, gr));
  CHECK(seq_bit_equal(dxs, dxr));
  CHECK(seq_bit_equal(dhs, dhr));
  CHECK(seq.multiply_adds() == ref.multiply_adds());
  CHECK(seq.backward_multiply_adds() == ref.backward_multiply_adds());

  // The double twin against central differences, through time, with a reset inside the window.
  const auto net = nn::sequential<double>(in, layers::Dense{hid}, layers::Tanh{}, layers::Gru{hid}, layers::Dense{out});
  Eigen::VectorXd theta(net.num_parameters());
  net.init(theta, rng);
  theta += 0.1 * seq_random_t<double>(theta.size(), 1, rng);
  const remarl::GradientReport rep =
      remarl::check_gradients(net, theta, x.cast<double>(), h0.cast<double>(), resets);
  INFO(rep.describe());
  CHECK(rep.dtheta_error < 1e-7);
  CHECK(rep.dx_error < 1e-7);
  CHECK(rep.dh0_error < 1e-7);
  CHECK(rep.analytic_dh0.col(1).norm() > 0);  // sequence 1 resets at step 2, after h0 has had its effect
}

TEST_CASE("Sequential reports wrong sizes with a remarl::Error naming the layer", "[unit][nn][errors]") {
  using Catch::Contains;
  CHECK_THROWS_WITH(nn::sequential(4, layers::Dense{0}), Contains("layer 0 (Dense) has size 0, expected >= 1"));
  CHECK_THROWS_WITH(nn::sequential(4, layers::Dense{3}, layers::Relu{}, nn::Mlp({5, 2})),
                    Contains("layer 2 (a network) takes 5 inputs, but the layers before it give 3"));
  const auto net = nn::sequential(4, layers::Dense{3}, layers::Relu{}, layers::Dense{2});
  Vector theta = Vector::Zero(net.num_parameters() + 1);
  decltype(net)::Cache c;
  CHECK_THROWS_WITH(net.forward(theta, Matrix::Zero(4, 2), c), Contains("theta has shape 24 x 1, expected 23 x 1"));
  theta.resize(net.num_parameters());
  CHECK_THROWS_WITH(net.forward(theta, Matrix::Zero(3, 2), c), Contains("input x"));
  Vector g = Vector::Zero(theta.size());
  CHECK_THROWS_WITH(net.backward(theta, c, Matrix::Zero(2, 2), g), Contains("holds no forward pass"));
}
