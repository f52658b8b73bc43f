// Tests of compute_gae against hand-computed advantages (termination vs truncation).
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include "remarl/objectives/gae.hpp"

using remarl::FlagMatrix;
using remarl::Index;
using remarl::Matrix;
using remarl::Vector;

TEST_CASE("GAE on a hand-computed 5-step case with a termination and a truncation", "[unit][objectives]") {
  // gamma 0.9, lambda 0.5 (gamma*lambda = 0.45); terminated after step 1, truncated after step 3.
  Matrix r(1, 5), v(1, 5), b = Matrix::Zero(1, 5);
  r << 1, 2, 3, 4, 5;
  v << 0.5, 1.0, 1.5, 2.0, 2.5;
  b(0, 3) = 10.0f;  // V(final observation) of the truncated episode
  b(0, 1) = 1000.0f;  // must be ignored: step 1 terminated, it does not bootstrap
  Vector last(1);
  last << 3.0f;
  FlagMatrix term = FlagMatrix::Zero(1, 5), trunc = FlagMatrix::Zero(1, 5);
  term(0, 1) = 1;
  trunc(0, 3) = 1;
  Matrix adv, ret;
  remarl::compute_gae(r, v, b, last, term, trunc, {.gamma = 0.9, .lambda = 0.5}, adv, ret);
  // By hand:
  // t=4: d = 5 + 0.9*3 - 2.5 = 5.2;            A = 5.2
  // t=3: truncated, d = 4 + 0.9*10 - 2 = 11;   A = 11 (no trace across the boundary)
  // t=2: d = 3 + 0.9*2 - 1.5 = 3.3;            A = 3.3 + 0.45*11 = 8.25
  // t=1: terminated, d = 2 - 1 = 1;            A = 1
  // t=0: d = 1 + 0.9*1 - 0.5 = 1.4;            A = 1.4 + 0.45*1 = 1.85
  const double expect_adv[5] = {1.85, 1.0, 8.25, 11.0, 5.2};
  const double expect_ret[5] = {2.35, 2.0, 9.75, 13.0, 7.7};
  for (int t = 0; t < 5; ++t) {
    CHECK(adv(0, t) == Approx(expect_adv[t]).epsilon(1e-6));
    CHECK(ret(0, t) == Approx(expect_ret[t]).epsilon(1e-6));
  }
}

TEST_CASE("GAE groups per-agent sequences by copy and gives Monte-Carlo returns at lambda 1", "[unit][objectives]") {
  // 2 copies x 2 agents (sequence c = e*2 + i), 3 steps, gamma = lambda = 1: A + V = return to the end.
  const Index E = 2, N = 2, T = 3;
  Matrix r(E * N, T), v = Matrix::Constant(E * N, T, 0.25f), b = Matrix::Zero(E * N, T);
  r << 1, 2, 3,   // copy 0 agent 0
      10, 20, 30,  // copy 0 agent 1
      1, 1, 1,     // copy 1 agent 0
      2, 2, 2;     // copy 1 agent 1
  Vector last = Vector::Constant(E * N, 100.0f);
  FlagMatrix term = FlagMatrix::Zero(E, T), trunc = FlagMatrix::Zero(E, T);
  term(0, 0) = 1;  // copy 0 ends after step 0; copy 1 runs on and bootstraps from last = 100
  Matrix adv, ret;
  remarl::compute_gae(r, v, b, last, term, trunc, {.gamma = 1.0, .lambda = 1.0}, adv, ret);
  CHECK(ret(0, 0) == Approx(1.0));
  CHECK(ret(0, 1) == Approx(2 + 3 + 100));
  CHECK(ret(1, 0) == Approx(10.0));
  CHECK(ret(1, 2) == Approx(130.0));
  CHECK(ret(2, 0) == Approx(103.0));
  CHECK(ret(3, 0) == Approx(106.0));
  CHECK(adv(3, 0) == Approx(106.0 - 0.25));
}

TEST_CASE("GAE rejects bad shapes and settings naming them", "[unit][objectives]") {
  Matrix r = Matrix::Zero(3, 4), v = Matrix::Zero(3, 4), b = Matrix::Zero(3, 4), adv, ret;
  Vector last = Vector::Zero(3);
  FlagMatrix f = FlagMatrix::Zero(2, 4);
  CHECK_THROWS_WITH(remarl::compute_gae(r, v, b, last, f, f, {}, adv, ret),
                    Catch::Contains("cannot be grouped over 2"));
  FlagMatrix g = FlagMatrix::Zero(3, 4);
  CHECK_THROWS_WITH(remarl::compute_gae(r, v, b, last, g, g, {.gamma = 1.5}, adv, ret),
                    Catch::Contains("gamma"));
  Matrix v2 = Matrix::Zero(3, 5);
  CHECK_THROWS_WITH(remarl::compute_gae(r, v2, b, last, g, g, {}, adv, ret), Catch::Contains("values"));
}
