// benchmarks/common/fma_peak.hpp — the machine's yardstick: float32 FMA peak of one core, measured.
// SPDX-License-Identifier: MIT
#ifndef REMARL_BENCHMARKS_COMMON_FMA_PEAK_HPP
#define REMARL_BENCHMARKS_COMMON_FMA_PEAK_HPP

#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <string>

#if defined(__AVX512F__) || defined(__AVX2__) || defined(__FMA__)
#include <immintrin.h>
#endif

namespace remarl_bench {

/// The widest float FMA this build issues (the vectors the project's kernels use).
inline std::string fma_isa() {
#if defined(__AVX512F__)
  return "avx512 (16 floats)";
#elif defined(__FMA__)
  return "avx2+fma (8 floats)";
#else
  return "scalar (no FMA unit targeted; build with -march=native)";
#endif
}

/// Runs `iters` iterations of 24 independent FMA chains on the widest vectors of the build and
/// returns the FLOPs done (2 per multiply-add per lane). 24 chains cover the FMA latency (4
/// cycles) times the FMA ports (2) with room to spare on every x86 core of the last decade, so
/// the loop runs at the core's FMA throughput: what a perfect GEMM kernel could reach.
inline double fma_loop(std::int64_t iters) {
#if defined(__AVX512F__)
  using V = __m512;
  constexpr int kLanes = 16;
  const auto fma = [](V a, V b, V c) { return _mm512_fmadd_ps(a, b, c); };
  const auto set1 = [](float x) { return _mm512_set1_ps(x); };
#elif defined(__FMA__)
  using V = __m256;
  constexpr int kLanes = 8;
  const auto fma = [](V a, V b, V c) { return _mm256_fmadd_ps(a, b, c); };
  const auto set1 = [](float x) { return _mm256_set1_ps(x); };
#else
  using V = float;
  constexpr int kLanes = 1;
  const auto fma = [](V a, V b, V c) { return a * b + c; };
  const auto set1 = [](float x) { return x; };
#endif
  constexpr int kChains = 24;
  V acc[kChains];
  for (int i = 0; i < kChains; ++i) acc[i] = set1(0.001f * static_cast<float>(i));
  V mul = set1(0.9999f), add = set1(1e-7f);
  benchmark::DoNotOptimize(mul);
  benchmark::DoNotOptimize(add);
  for (std::int64_t it = 0; it < iters; ++it) {
#pragma GCC unroll 24
    for (int i = 0; i < kChains; ++i) acc[i] = fma(acc[i], mul, add);
  }
  for (int i = 0; i < kChains; ++i) benchmark::DoNotOptimize(acc[i]);
  return 2.0 * kLanes * kChains * static_cast<double>(iters);
}

/// The FMA peak of the calling core in GFLOP/s, measured once per process and cached: the best
/// of 12 windows of 25 ms (about 0.3 s), so a short disturbance from another process or VM does
/// not lower it. Every case of a benchmark program reads its rate as a fraction of this
/// (`peak_fraction` counters), and the run's header prints it (`fma_peak_gflops`).
inline double fma_peak_gflops() {
  static const double peak = [] {
    using Clock = std::chrono::steady_clock;
    double best = 0.0;
    fma_loop(1 << 18);  // warm-up: lets the core reach its vector clock
    for (int rep = 0; rep < 12; ++rep) {
      double flops = 0.0, seconds = 0.0;
      const auto t0 = Clock::now();
      while (seconds < 0.025) {
        flops += fma_loop(1 << 12);
        seconds = std::chrono::duration<double>(Clock::now() - t0).count();
      }
      best = std::max(best, flops / seconds * 1e-9);
    }
    return best;
  }();
  return peak;
}

/// Measured before the first benchmark runs and printed in the run's context lines, so a reader
/// of any output (console or JSON) sees the yardstick of the machine it came from.
inline const bool kFmaPeakInContext = [] {
  char text[96];
  std::snprintf(text, sizeof text, "%.1f GFLOP/s per core, %s", fma_peak_gflops(), fma_isa().c_str());
  benchmark::AddCustomContext("fma_peak", text);
  return true;
}();

/// `BM_FmaPeak`: the yardstick as a benchmark case of its own (GFLOP/s of one core, and the ISA).
inline void BM_FmaPeak(benchmark::State& state) {
  double flops = 0.0;
  for (auto _ : state) flops += fma_loop(1 << 20);
  state.counters["GFLOP/s"] = benchmark::Counter(flops * 1e-9, benchmark::Counter::kIsRate);
  state.SetLabel(fma_isa());
}

/// Adds `peak_fraction` = this case's GFLOP/s (per CPU second) over the measured FMA peak.
inline void add_peak_fraction(benchmark::State& state, double flops_per_iteration) {
  state.counters["peak_fraction"] = benchmark::Counter(flops_per_iteration * 1e-9 / fma_peak_gflops(),
                                                       benchmark::Counter::kIsIterationInvariantRate);
}

}  // namespace remarl_bench

#endif  // REMARL_BENCHMARKS_COMMON_FMA_PEAK_HPP
