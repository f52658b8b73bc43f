// Tests of nn/adam.hpp, nn/clip_grad_norm.hpp and nn/linear_schedule.hpp against hand computations.
// SPDX-License-Identifier: MIT
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#endif
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>

#include "alloc_counter.hpp"
#include "remarl/nn/adam.hpp"
#include "remarl/nn/clip_grad_norm.hpp"
#include "remarl/nn/linear_schedule.hpp"

using remarl::Vector;
using remarl::nn::Adam;
using remarl::nn::AdamConfig;

TEST_CASE("Adam matches a hand-computed two-step sequence", "[unit][nn][adam]") {
  // lr = 0.1, β1 = 0.9, β2 = 0.999, eps = 1e-8, θ0 = (1, -2), g1 = (0.5, -1), g2 = (0.1, 0.2).
  Adam adam(2, AdamConfig{.lr = 0.1, .beta1 = 0.9, .beta2 = 0.999, .eps = 1e-8});
  Vector theta(2), g1(2), g2(2);
  theta << 1.0f, -2.0f;
  g1 << 0.5f, -1.0f;
  g2 << 0.1f, 0.2f;
  // Step 1: m = 0.1 g1 = (0.05, -0.1); v = 0.001 g1² = (0.00025, 0.001);
  //   m̂ = m / (1 - 0.9) = (0.5, -1); v̂ = v / (1 - 0.999) = (0.25, 1); √v̂ = (0.5, 1);
  //   θ1 = θ0 - 0.1 · m̂ / (√v̂ + 1e-8) = (1 - 0.1·0.99999998, -2 + 0.1·0.99999999) = (0.9, -1.9).
  adam.step(theta, g1);
  CHECK(adam.state().step == 1);
  CHECK(adam.state().m(0) == Approx(0.05).epsilon(1e-6));
  CHECK(adam.state().m(1) == Approx(-0.1).epsilon(1e-6));
  CHECK(adam.state().v(0) == Approx(0.00025).epsilon(1e-6));
  CHECK(adam.state().v(1) == Approx(0.001).epsilon(1e-6));
  CHECK(theta(0) == Approx(0.9).epsilon(1e-6));
  CHECK(theta(1) == Approx(-1.9).epsilon(1e-6));
  // Step 2: m = 0.9 (0.05, -0.1) + 0.1 (0.1, 0.2) = (0.055, -0.07);
  //   v = 0.999 (0.00025, 0.001) + 0.001 (0.01, 0.04) = (0.00025975, 0.001039);
  //   m̂ = m / (1 - 0.81) = m / 0.19 = (0.289473684, -0.368421053);
  //   v̂ = v / (1 - 0.998001) = v / 0.001999 = (0.129939970, 0.519759880);
  //   √v̂ = (0.360471871, 0.720943743);
  //   θ2 = θ1 - 0.1 · m̂ / √v̂ = (0.9 - 0.080304094, -1.9 + 0.051102606) = (0.819695906, -1.848897394).
  adam.step(theta, g2);
  CHECK(adam.state().step == 2);
  CHECK(adam.state().m(0) == Approx(0.055).epsilon(1e-6));
  CHECK(adam.state().m(1) == Approx(-0.07).epsilon(1e-6));
  CHECK(adam.state().v(0) == Approx(0.00025975).epsilon(1e-5));
  CHECK(adam.state().v(1) == Approx(0.001039).epsilon(1e-5));
  CHECK(theta(0) == Approx(0.819695906).epsilon(1e-6));
  CHECK(theta(1) == Approx(-1.848897394).epsilon(1e-6));
}

TEST_CASE("Adam lr override, snapshot and restore", "[unit][nn][adam]") {
  Adam a(3, AdamConfig{.lr = 0.01});
  Vector theta = Vector::Constant(3, 1.0f), g(3);
  g << 1.0f, -2.0f, 0.5f;
  // With lr overridden to 0 the parameters stay but the moments and step count advance.
  a.step(theta, g, 0.0f);
  CHECK(theta == Vector::Constant(3, 1.0f));
  CHECK(a.state().step == 1);
  // The first step moves each parameter by lr · sign(g) (m̂ = g, √v̂ = |g|).
  Adam b(3, AdamConfig{.lr = 0.01});
  Vector t2 = Vector::Constant(3, 1.0f);
  b.step(t2, g);
  CHECK(t2(0) == Approx(0.99f));
  CHECK(t2(1) == Approx(1.01f));
  CHECK(t2(2) == Approx(0.99f));
  // Snapshot, take two steps, restore, take the same two steps: bit-identical.
  const Adam::State snap = b.state();
  const Vector t_snap = t2;
  b.step(t2, g);
  b.step(t2, g * 0.3f);
  const Vector after = t2;
  b.restore(snap);
  t2 = t_snap;
  b.step(t2, g);
  b.step(t2, g * 0.3f);
  CHECK(t2 == after);
  CHECK(b.state().step == 3);
  // Wrong sizes are rejected with both shapes in the message.
  Adam::State bad{Vector::Zero(2), Vector::Zero(2), 0};
  CHECK_THROWS_WITH(b.restore(bad), Catch::Contains("state m has shape 2 x 1, expected 3 x 1"));
  Vector short_grad = Vector::Zero(2);
  CHECK_THROWS_WITH(b.step(t2, short_grad), Catch::Contains("grad has shape 2 x 1, expected 3 x 1"));
}

TEST_CASE("AdamConfig validation names the bad field", "[unit][nn][adam][errors]") {
  CHECK_THROWS_WITH(Adam(2, AdamConfig{.lr = -1}), Catch::Contains("lr = -1"));
  CHECK_THROWS_WITH(Adam(2, AdamConfig{.lr = 1e-3, .beta1 = 1.0}), Catch::Contains("beta1 = 1"));
  CHECK_THROWS_WITH(Adam(2, AdamConfig{.lr = 1e-3, .beta2 = -0.1}), Catch::Contains("beta2 = -0.1"));
  CHECK_THROWS_WITH(Adam(2, AdamConfig{.lr = 1e-3, .eps = 0}), Catch::Contains("eps = 0"));
  CHECK_NOTHROW(AdamConfig{}.validate());
}

TEST_CASE("Adam step allocates nothing", "[unit][nn][adam][no-malloc]") {
  Adam a(50000, AdamConfig{.lr = 1e-3});
  Vector theta = Vector::Zero(50000), g = Vector::Ones(50000);
  a.step(theta, g);
  remarl_test::AllocationScope scope;
#ifdef EIGEN_RUNTIME_NO_MALLOC
  Eigen::internal::set_is_malloc_allowed(false);  // also catches Eigen's own mallocs
#endif
  for (int i = 0; i < 3; ++i) a.step(theta, g);
#ifdef EIGEN_RUNTIME_NO_MALLOC
  Eigen::internal::set_is_malloc_allowed(true);
#endif
  CHECK(scope.count() == 0);
}

TEST_CASE("clip_grad_norm scales by max_norm over the global norm", "[unit][nn][clip]") {
  // ‖(3, 0, 0, 4)‖ = 5 over two vectors; max_norm 1 scales both by 1 / (5 + 1e-6).
  Vector a(2), b(2);
  a << 3.0f, 0.0f;
  b << 0.0f, 4.0f;
  const double n = remarl::nn::clip_grad_norm({a, b}, 1.0);
  CHECK(n == Approx(5.0).epsilon(1e-12));
  CHECK(a(0) == Approx(0.6f).epsilon(1e-6));
  CHECK(b(1) == Approx(0.8f).epsilon(1e-6));
  CHECK(a(1) == 0.0f);
  // Below the threshold nothing changes.
  Vector c(3);
  c << 1.0f, 2.0f, 2.0f;  // norm 3
  CHECK(remarl::nn::clip_grad_norm({c}, 10.0) == Approx(3.0));
  CHECK(c(1) == 2.0f);
  // Segments of one joint vector clip in place; double gradients work too.
  remarl::VectorD d(4);
  d << 0.0, 6.0, 8.0, 0.0;
  CHECK(remarl::nn::clip_grad_norm({d.head(2), d.tail(2)}, 5.0) == Approx(10.0));
  CHECK(d(1) == Approx(3.0).epsilon(1e-6));
  CHECK(d(2) == Approx(4.0).epsilon(1e-6));
  // A non-finite norm is reported and the gradients are left alone.
  Vector e(2);
  e << std::numeric_limits<float>::infinity(), 1.0f;
  CHECK(std::isinf(remarl::nn::clip_grad_norm({e}, 1.0)));
  CHECK(e(1) == 1.0f);
  CHECK_THROWS_WITH(remarl::nn::clip_grad_norm({c}, 0.0), Catch::Contains("max_norm = 0"));
}

TEST_CASE("Adam's fused pass equals clip-then-step written as whole-vector expressions", "[unit][nn][adam][clip]") {
  // 5000 parameters span three of the step's 2048-float blocks (the last one partial). The
  // reference is Adam's update and torch's clip written out over whole vectors; the fused pass
  // must reproduce it bit for bit (same per-element arithmetic), clipping or not.
  const remarl::Index n = 5000;
  const AdamConfig cfg{.lr = 1e-3, .beta1 = 0.9, .beta2 = 0.999, .eps = 0.01};
  for (const double max_norm : {1e9, 0.5}) {
    Adam fused(n, cfg);
    Vector theta = Vector::LinSpaced(n, -1.0f, 1.0f), theta_ref = theta;
    Vector m = Vector::Zero(n), v = Vector::Zero(n);
    for (int t = 1; t <= 3; ++t) {
      Vector g(n);
      for (remarl::Index i = 0; i < n; ++i) g(i) = std::sin(0.37f * static_cast<float>(i * t)) * 0.01f * static_cast<float>(t);
      // Reference: torch.nn.utils.clip_grad_norm_, then Adam (nn/adam.hpp's documented formula).
      Vector g_ref = g;
      const double norm_ref = std::sqrt(g_ref.cast<double>().squaredNorm());
      double factor = 0.0;
      const double norm = remarl::nn::clip_grad_norm_factor({g}, max_norm, factor);
      // The norm agrees to double rounding (its own summation order); the factor is torch's.
      CHECK(norm == Approx(norm_ref).epsilon(1e-13));
      CHECK(factor == (max_norm / (norm + 1e-6) < 1.0 ? max_norm / (norm + 1e-6) : 1.0));
      CHECK((max_norm > 1e6 ? factor == 1.0 : factor < 1.0));
      if (factor != 1.0) g_ref *= static_cast<float>(factor);
      const float b1 = 0.9f, b2 = 0.999f, omb1 = static_cast<float>(1.0 - 0.9), omb2 = static_cast<float>(1.0 - 0.999);
      const float step = static_cast<float>(static_cast<double>(1e-3f) / (1.0 - std::pow(0.9, t)));
      const float isb = static_cast<float>(1.0 / std::sqrt(1.0 - std::pow(0.999, t)));
      m = b1 * m + omb1 * g_ref;
      v = b2 * v + omb2 * g_ref.cwiseAbs2();
      theta_ref.array() -= step * m.array() / (v.array().sqrt() * isb + 0.01f);
      // Fused: the factor applied inside Adam's pass.
      fused.step_scaled(theta, g, static_cast<float>(cfg.lr), static_cast<float>(factor));
      CHECK((g.array() == g_ref.array()).all());  // the gradient is left clipped, as clip_grad_norm leaves it
      CHECK((theta.array() == theta_ref.array()).all());
      CHECK((fused.state().m.array() == m.array()).all());
      CHECK((fused.state().v.array() == v.array()).all());
    }
  }
}

TEST_CASE("LinearSchedule interpolates and clamps", "[unit][nn][schedule]") {
  const remarl::nn::LinearSchedule s{.start = 3e-4, .end = 1e-4, .total_steps = 4};
  CHECK(s.at(0) == Approx(3e-4));
  CHECK(s.at(1) == Approx(2.5e-4));
  CHECK(s.at(2) == Approx(2e-4));
  CHECK(s.at(4) == Approx(1e-4));
  CHECK(s.at(100) == Approx(1e-4));
  CHECK_THROWS_WITH(s.at(-1), Catch::Contains("step = -1"));
  const remarl::nn::LinearSchedule bad{.start = 1.0, .end = 0.0, .total_steps = 0};
  CHECK_THROWS_WITH(bad.at(0), Catch::Contains("total_steps = 0"));
}
