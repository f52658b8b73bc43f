// Tests of core/: errors, the RNG and the deterministic parallel-for.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <numeric>
#include <string>
#include <vector>

#include "remarl/core.hpp"

using remarl::Index;

TEST_CASE("REMARL_CHECK throws remarl::Error with the values in its message", "[unit][core]") {
  const int got = 12, expected = 10;
  try {
    REMARL_CHECK(got == expected, "remarl::Thing: size is ", got, ", expected ", expected);
    FAIL("no throw");
  } catch (const remarl::Error& e) {
    CHECK(std::string(e.what()) == "remarl::Thing: size is 12, expected 10");
  }
  // remarl::Error is a std::runtime_error.
  auto check = [](bool ok) { REMARL_CHECK(ok, "x"); };
  CHECK_THROWS_AS(check(false), std::runtime_error);
  CHECK_NOTHROW(check(true));
}

TEST_CASE("check_shape names both shapes and the reason", "[unit][core]") {
  remarl::Matrix m(3, 5);
  CHECK_NOTHROW(remarl::check_shape(m, 3, 5, "w", "m"));
  CHECK_NOTHROW(remarl::check_shape(m, 3, -1, "w", "m"));
  try {
    remarl::check_shape(m, 4, -1, "remarl::Mlp::forward", "input", "rows = input size 4");
    FAIL("no throw");
  } catch (const remarl::Error& e) {
    CHECK(std::string(e.what()) ==
          "remarl::Mlp::forward: input has shape 3 x 5, expected 4 x any (rows = input size 4)");
  }
}

TEST_CASE("check_finite counts the non-finite entries", "[unit][core]") {
  remarl::Vector v = remarl::Vector::Ones(6);
  CHECK_NOTHROW(remarl::check_finite(v, "w", "v"));
  v[2] = std::numeric_limits<float>::quiet_NaN();
  v[4] = std::numeric_limits<float>::infinity();
  CHECK_THROWS_WITH(remarl::check_finite(v, "w", "logits"),
                    Catch::Contains("logits holds 2 non-finite value(s)"));
}

TEST_CASE("xoshiro256** matches the reference sequence", "[unit][core][rng]") {
  // Reference: the authors' C code seeded with s = {1, 2, 3, 4}; first outputs computed by hand
  // from the definition result = rotl(s1 * 5, 7) * 9.
  remarl::Rng rng(0);
  rng.set_state({1, 2, 3, 4}, 0);
  const std::uint64_t first = rng();
  CHECK(first == ((((2ULL * 5) << 7) | ((2ULL * 5) >> 57)) * 9));
  CHECK(first == 11520ULL);
  // Second output: after one update s = {7, 0, 262146, 211106232532992}: rotl(0*5, 7)*9 = 0.
  CHECK(rng() == 0ULL);
  // Third: s1 becomes 7 ^ 262146 ... computed independently below by re-running the recurrence.
  std::uint64_t s[4] = {1, 2, 3, 4};
  auto next = [&] {
    auto rotl = [](std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); };
    const std::uint64_t r = rotl(s[1] * 5, 7) * 9, t = s[1] << 17;
    s[2] ^= s[0]; s[3] ^= s[1]; s[1] ^= s[2]; s[0] ^= s[3]; s[2] ^= t; s[3] = rotl(s[3], 45);
    return r;
  };
  next();
  next();
  for (int i = 0; i < 100; ++i) CHECK(rng() == next());
}

TEST_CASE("Rng streams are reproducible and distinct", "[unit][core][rng]") {
  remarl::Rng a = remarl::Rng::stream(7, 3), b = remarl::Rng::stream(7, 3);
  remarl::Rng c = remarl::Rng::stream(7, 4), d = remarl::Rng::stream(8, 3);
  CHECK(a == b);
  CHECK(remarl::Rng(7).split(3) == a);
  int same_c = 0, same_d = 0;
  for (int i = 0; i < 1000; ++i) {
    const auto x = a();
    same_c += (x == c());
    same_d += (x == d());
  }
  CHECK(same_c == 0);
  CHECK(same_d == 0);
}

TEST_CASE("Rng distributions have the right moments", "[unit][core][rng]") {
  remarl::Rng rng(123);
  const int n = 200000;
  double su = 0, su2 = 0, sn = 0, sn2 = 0, sg = 0;
  std::vector<int> counts(7, 0);
  for (int i = 0; i < n; ++i) {
    const double u = rng.uniform();
    REQUIRE(u >= 0.0);
    REQUIRE(u < 1.0);
    su += u;
    su2 += u * u;
    const double z = rng.normal();
    sn += z;
    sn2 += z * z;
    sg += rng.gumbel();
    ++counts[rng.below(7)];
  }
  // Standard errors: uniform mean 1/sqrt(12 n) ~ 6.5e-4; normal mean 1/sqrt(n) ~ 2.2e-3.
  CHECK(std::abs(su / n - 0.5) < 4e-3);
  CHECK(std::abs(su2 / n - 1.0 / 3.0) < 4e-3);
  CHECK(std::abs(sn / n) < 1.2e-2);
  CHECK(std::abs(sn2 / n - 1.0) < 1.5e-2);
  CHECK(std::abs(sg / n - 0.5772156649) < 1.5e-2);  // Euler–Mascheroni constant
  for (int c : counts) CHECK(std::abs(c - n / 7.0) < 5 * std::sqrt(n / 7.0));
}

TEST_CASE("static_block partitions 0..n contiguously", "[unit][core][parallel]") {
  for (Index n : {0, 1, 5, 64, 1001})
    for (int threads : {1, 2, 3, 8}) {
      Index next = 0;
      for (int t = 0; t < threads; ++t) {
        const auto b = remarl::static_block(n, threads, t);
        CHECK(b.begin == next);
        CHECK(b.end - b.begin <= n / threads + 1);
        next = b.end;
      }
      CHECK(next == n);
    }
}

TEST_CASE("parallel_for results do not depend on the thread count", "[unit][core][parallel]") {
  const Index n = 1000;
  auto run = [&](int threads) {
    remarl::ThreadPool pool(threads);
    std::vector<double> out(n);
    for (int rep = 0; rep < 50; ++rep)  // many runs: exercises the pool's wake-up path
      remarl::parallel_for(&pool, n, [&](Index b, Index e) {
        for (Index i = b; i < e; ++i) {
          remarl::Rng rng = remarl::Rng::stream(99, static_cast<std::uint64_t>(i));
          out[static_cast<std::size_t>(i)] = rng.normal() + rep;
        }
      });
    return out;
  };
  const auto one = run(1), two = run(2), three = run(3);
  CHECK(one == two);
  CHECK(one == three);
  remarl::parallel_for(nullptr, 3, [](Index b, Index e) { CHECK(e - b == 3); });
}

TEST_CASE("parallel_for rethrows a worker's exception", "[unit][core][parallel]") {
  remarl::ThreadPool pool(2);
  CHECK_THROWS_AS(remarl::parallel_for(&pool, 10,
                                       [](Index b, Index) {
                                         if (b > 0) throw remarl::Error("boom in a worker");
                                       }),
                  remarl::Error);
  // The pool stays usable afterwards.
  std::vector<int> hit(10, 0);
  remarl::parallel_for(&pool, 10, [&](Index b, Index e) {
    for (Index i = b; i < e; ++i) hit[static_cast<std::size_t>(i)] = 1;
  });
  CHECK(std::accumulate(hit.begin(), hit.end(), 0) == 10);
  CHECK_THROWS_AS(remarl::ThreadPool(0), remarl::Error);
}

#include "alloc_counter.hpp"

TEST_CASE("the allocation counter sees heap allocations", "[unit][core][no-malloc]") {
  remarl_test::AllocationScope scope;
  std::vector<int> v(1000, 3);  // one allocation the optimiser cannot elide (it escapes below)
  CHECK(scope.count() == 1);
  CHECK(v[999] == 3);
  remarl::ThreadPool pool(2);
  std::vector<double> out(100);
  remarl::parallel_for(&pool, 100, [&](Index b, Index e) {  // warm-up
    for (Index i = b; i < e; ++i) out[static_cast<std::size_t>(i)] = 1.0;
  });
  remarl_test::AllocationScope steady;
  for (int rep = 0; rep < 100; ++rep)
    remarl::parallel_for(&pool, 100, [&](Index b, Index e) {
      for (Index i = b; i < e; ++i) out[static_cast<std::size_t>(i)] += 1.0;
    });
  CHECK(steady.count() == 0);  // parallel_for itself never allocates
}

TEST_CASE("sum_of_squares and squared_distance accumulate floats in double", "[unit][core][norm]") {
  // x_i = i for i = 1..n: sum = n(n + 1)(2n + 1) / 6, exact in double for n = 1007 (odd, so the
  // 32-lane loop leaves a tail of 15).
  const remarl::Index n = 1007;
  remarl::Vector x(n), a(n), b(n);
  for (remarl::Index i = 0; i < n; ++i) {
    x(i) = static_cast<float>(i + 1);
    a(i) = static_cast<float>(i) + 0.5f;
    b(i) = static_cast<float>(i) - 0.25f;
  }
  CHECK(remarl::sum_of_squares(x.data(), n) == 1007.0 * 1008.0 * 2015.0 / 6.0);
  CHECK(remarl::squared_distance(a.data(), b.data(), n) == 1007.0 * 0.5625);
  // Squared in double, x = 2^12 + 2^-11 (exact in float) gives x² = 2^24 + 4 + 2^-22, which a
  // float square would round to 2^24 + 4; 32 of them sum exactly in double.
  remarl::Vector y = remarl::Vector::Constant(32, 4096.0f + 0.00048828125f);
  CHECK(remarl::sum_of_squares(y.data(), 32) == 32.0 * (16777216.0 + 4.0 + 1.0 / 4194304.0));
  CHECK(remarl::sum_of_squares(x.data(), 0) == 0.0);
  remarl::VectorD d(3);
  d << 1.0, -2.0, 2.0;
  CHECK(remarl::sum_of_squares(d.data(), 3) == 9.0);
}
