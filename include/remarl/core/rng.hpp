// remarl/core/rng.hpp — seeded, splittable random number generator (xoshiro256**).
// SPDX-License-Identifier: MIT
#ifndef REMARL_CORE_RNG_HPP
#define REMARL_CORE_RNG_HPP

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>

#include "remarl/core/abi.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

namespace detail {
/// SplitMix64 (Steele, Lea, Flood 2014): expands one 64-bit word into well-mixed words.
constexpr std::uint64_t splitmix64(std::uint64_t& x) noexcept {
  std::uint64_t z = (x += 0x9E3779B97F4A7C15ULL);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}
__extension__ typedef unsigned __int128 Uint128;  // GCC/Clang extension, silences -Wpedantic
constexpr std::uint64_t rotl(std::uint64_t x, int k) noexcept { return (x << k) | (x >> (64 - k)); }
}  // namespace detail

/// xoshiro256** (Blackman & Vigna 2018): fast, 256 bits of state, passes BigCrush.
///
/// Randomness in remarl only ever comes from an explicit `Rng&`; there is no global generator.
/// One 64-bit run seed derives every stream: `Rng(seed).split(id)` or `Rng::stream(seed, id)`
/// gives a generator whose sequence depends only on `(seed, id)`, so env copy `c` can own
/// `Rng::stream(seed, c)` and results do not depend on how copies are spread over threads.
/// Satisfies std::uniform_random_bit_generator.
class Rng {
 public:
  using result_type = std::uint64_t;
  using State = std::array<std::uint64_t, 4>;

  /// Seeds the 256-bit state from `seed` through SplitMix64 (never all-zero).
  constexpr explicit Rng(std::uint64_t seed = 0) noexcept : seed_(seed) {
    std::uint64_t x = seed;
    for (auto& w : s_) w = detail::splitmix64(x);
  }

  /// Stream `id` of run seed `seed`: independent of every other (seed, id) pair in practice.
  [[nodiscard]] static constexpr Rng stream(std::uint64_t seed, std::uint64_t id) noexcept {
    std::uint64_t x = seed ^ 0x6A09E667F3BCC909ULL;
    const std::uint64_t a = detail::splitmix64(x);
    std::uint64_t y = id ^ 0xBB67AE8584CAA73BULL;
    const std::uint64_t b = detail::splitmix64(y);
    return Rng(a ^ detail::rotl(b, 29) ^ (b * 0x9E3779B97F4A7C15ULL));
  }

  /// A child stream `id` of this generator's seed (does not advance this generator).
  [[nodiscard]] constexpr Rng split(std::uint64_t id) const noexcept { return stream(seed_, id); }

  static constexpr result_type min() noexcept { return 0; }
  static constexpr result_type max() noexcept { return std::numeric_limits<result_type>::max(); }

  constexpr result_type operator()() noexcept {
    const std::uint64_t result = detail::rotl(s_[1] * 5, 7) * 9;
    const std::uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = detail::rotl(s_[3], 45);
    return result;
  }

  /// Uniform double in [0, 1) with 53 random bits.
  double uniform() noexcept { return static_cast<double>((*this)() >> 11) * 0x1.0p-53; }
  /// Uniform double in [lo, hi).
  double uniform(double lo, double hi) noexcept { return lo + (hi - lo) * uniform(); }
  /// Uniform float in [0, 1) with 24 random bits.
  float uniform_float() noexcept { return static_cast<float>((*this)() >> 40) * 0x1.0p-24f; }
  /// Uniform integer in [0, n), n >= 1 (Lemire's multiply-shift; bias < 2^-64 · n, negligible).
  std::uint64_t below(std::uint64_t n) noexcept {
    return static_cast<std::uint64_t>((static_cast<detail::Uint128>((*this)()) * n) >> 64);
  }
  /// Standard normal by the Box–Muller transform (one fresh pair per call; no cached state,
  /// so the generator's state alone defines its future).
  double normal() noexcept {
    const double u1 = 1.0 - uniform();  // (0, 1]
    const double u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586476925 * u2);
  }
  /// Standard Gumbel(0, 1): -log(-log U), U in (0, 1).
  double gumbel() noexcept {
    const double u = (static_cast<double>((*this)() >> 11) + 0.5) * 0x1.0p-53;
    return -std::log(-std::log(u));
  }

  /// Full state, for checkpoints; `set_state` restores it bit for bit.
  [[nodiscard]] constexpr const State& state() const noexcept { return s_; }
  [[nodiscard]] constexpr std::uint64_t seed() const noexcept { return seed_; }
  constexpr void set_state(const State& s, std::uint64_t seed) noexcept {
    s_ = s;
    seed_ = seed;
  }

  friend constexpr bool operator==(const Rng&, const Rng&) = default;

 private:
  State s_{};
  std::uint64_t seed_ = 0;
};

}  // namespace remarl

#endif  // REMARL_CORE_RNG_HPP
