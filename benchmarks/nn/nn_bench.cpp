// remarl-bench-nn: MLP forward+backward against plain Eigen GEMMs of the same shapes, the GRU over
// a window, Adam, and the categorical head. See benchmarks/README.md ("nn") for how to read the output.
// SPDX-License-Identifier: MIT
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#endif
#include <benchmark/benchmark.h>

#include <algorithm>
#include <vector>

#include "remarl/detail/sgemm_avx512.hpp"
#include "remarl/nn.hpp"
#include "../common/fma_peak.hpp"

namespace {

using remarl::Index;
using remarl::Matrix;
using remarl::Vector;
namespace nn = remarl::nn;

// The PPO actor shape of the issue: obs 32 -> 128 -> 128 -> 9.
const std::vector<Index> kSizes = {32, 128, 128, 9};

/// FLOPs of the GEMMs of one step, counting 2 per multiply-add: forward Σ in·out per sample,
/// weight gradient the same, input gradient Σ over layers >= 1 (plus layer 0 if `with_dx`).
/// Bias adds, activations and reductions are not counted (they are O(out·batch), not O(in·out·batch)).
double gemm_flops(const std::vector<Index>& sizes, Index batch, bool forward_only, bool with_dx) {
  double macs = 0;
  for (std::size_t l = 0; l + 1 < sizes.size(); ++l) {
    const double m = static_cast<double>(sizes[l] * sizes[l + 1]);
    macs += m;                                       // forward
    if (forward_only) continue;
    macs += m;                                       // dW
    if (l > 0 || with_dx) macs += m;                 // dX
  }
  return 2.0 * macs * static_cast<double>(batch);
}

void set_counters(benchmark::State& state, Index batch, double flops) {
  state.SetItemsProcessed(state.iterations() * batch);
  state.counters["GFLOP/s"] = benchmark::Counter(flops * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
  remarl_bench::add_peak_fraction(state, flops);
}

struct MlpFixture {
  nn::Mlp net{kSizes};
  Vector theta, dtheta;
  Matrix x, dy, dx;
  nn::Mlp::Cache cache;
  explicit MlpFixture(Index batch, Index block = nn::Mlp::kDefaultBatchBlock)
      : theta(net.num_parameters()), dtheta(Vector::Zero(net.num_parameters())),
        x(Matrix::Random(kSizes.front(), batch)), dy(Matrix::Random(kSizes.back(), batch)) {
    remarl::Rng rng(1);
    net.set_batch_block(block);
    net.init_orthogonal(theta, rng);
    net.forward(theta, x, cache);  // warm-up: sizes the cache
    net.backward(theta, cache, dy, dtheta, &dx);
  }
};

void BM_MlpForward(benchmark::State& state) {
  const Index batch = state.range(0);
  MlpFixture f(batch);
  for (auto _ : state) benchmark::DoNotOptimize(f.net.forward(f.theta, f.x, f.cache).data());
  set_counters(state, batch, gemm_flops(kSizes, batch, true, false));
}

/// What a PPO learner does per minibatch: forward, then backward into dtheta (no input gradient).
/// Second argument: samples per column block (0 = whole batch), see Mlp::set_batch_block.
void BM_MlpForwardBackward(benchmark::State& state) {
  const Index batch = state.range(0);
  MlpFixture f(batch, state.range(1));
  for (auto _ : state) {
    f.net.forward(f.theta, f.x, f.cache);
    f.dtheta.setZero();
    f.net.backward(f.theta, f.cache, f.dy, f.dtheta);
    benchmark::DoNotOptimize(f.dtheta.data());
  }
  set_counters(state, batch, gemm_flops(kSizes, batch, false, false));
}

/// Same with the input gradient dx (what DeterministicJointCritic needs for dQ/da).
void BM_MlpForwardBackwardDx(benchmark::State& state) {
  const Index batch = state.range(0);
  MlpFixture f(batch);
  for (auto _ : state) {
    f.net.forward(f.theta, f.x, f.cache);
    f.dtheta.setZero();
    f.net.backward(f.theta, f.cache, f.dy, f.dtheta, &f.dx);
    benchmark::DoNotOptimize(f.dx.data());
  }
  set_counters(state, batch, gemm_flops(kSizes, batch, false, true));
}

/// The same network composed from layers (nn/sequential.hpp): Dense-ReLU, Dense-ReLU, Dense, the
/// shape and activations of nn::Mlp(kSizes), run at the same batch and block as
/// BM_MlpForwardBackward/8192/512 (the ratio of the two is the composition's overhead).
void BM_SequentialForwardBackward(benchmark::State& state) {
  namespace layers = nn::layers;
  const Index batch = state.range(0);
  const auto net = nn::sequential(kSizes[0], layers::Dense{kSizes[1]}, layers::Relu{}, layers::Dense{kSizes[2]},
                                  layers::Relu{}, layers::Dense{kSizes[3]});
  Vector theta(net.num_parameters()), dtheta = Vector::Zero(net.num_parameters());
  const Matrix x = Matrix::Random(kSizes.front(), batch), dy = Matrix::Random(kSizes.back(), batch);
  remarl::Rng rng(1);
  net.init(theta, rng, 1.0f);
  decltype(net)::Cache cache;
  for (auto _ : state) {
    net.forward(theta, x, cache);
    dtheta.setZero();
    net.backward(theta, cache, dy, dtheta);
    benchmark::DoNotOptimize(dtheta.data());
  }
  set_counters(state, batch, gemm_flops(kSizes, batch, false, false));
}

/// The reference: the same GEMMs as BM_MlpForwardBackward (per layer Y = W X, dW += dY Xᵀ and,
/// for layers >= 1, dX = Wᵀ dY) as plain Eigen products on preallocated matrices, with no bias,
/// activation or bookkeeping. This is what Eigen's kernel reaches on these shapes.
void BM_PlainEigenGemm(benchmark::State& state) {
  const Index batch = state.range(0);
  const std::size_t layers = kSizes.size() - 1;
  std::vector<Matrix> w(layers), dw(layers), act(layers + 1), grad(layers + 1);
  for (std::size_t l = 0; l < layers; ++l) {
    w[l] = Matrix::Random(kSizes[l + 1], kSizes[l]);
    dw[l] = Matrix::Zero(kSizes[l + 1], kSizes[l]);
  }
  for (std::size_t l = 0; l <= layers; ++l) {
    act[l] = Matrix::Random(kSizes[l], batch);
    grad[l] = Matrix::Random(kSizes[l], batch);
  }
  for (auto _ : state) {
    for (std::size_t l = 0; l < layers; ++l) act[l + 1].noalias() = w[l] * act[l];
    for (std::size_t l = layers; l-- > 0;) {
      dw[l].noalias() += grad[l + 1] * act[l].transpose();
      if (l > 0) grad[l].noalias() = w[l].transpose() * grad[l + 1];
    }
    benchmark::DoNotOptimize(dw[0].data());
  }
  set_counters(state, batch, gemm_flops(kSizes, batch, false, false));
}

/// The kernel's best case on this machine: a square n × n × n float GEMM (no transposes).
void BM_EigenGemmSquare(benchmark::State& state) {
  const Index n = state.range(0);
  const Matrix a = Matrix::Random(n, n), b = Matrix::Random(n, n);
  Matrix c(n, n);
  for (auto _ : state) {
    c.noalias() = a * b;
    benchmark::DoNotOptimize(c.data());
  }
  state.counters["GFLOP/s"] = benchmark::Counter(2.0 * n * n * n * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
  remarl_bench::add_peak_fraction(state, 2.0 * n * n * n);
}

/// One layer product of a 512-column block, on Eigen's kernel (kernel:0) or remarl's AVX-512
/// kernel (kernel:1, when built for AVX-512; otherwise the case reports an error):
/// shape:0 forward Y += W X (m = out, k = in), shape:1 input gradient dX += Wᵀ G (W row-major
/// view), shape:2 weight gradient dW += G Xᵀ (k = columns). range(2) = out = in, range(3) = columns.
void BM_LayerGemm(benchmark::State& state) {
  const int shape = static_cast<int>(state.range(0));
  const bool own = state.range(1) != 0;
  const Index f = state.range(2), cols = state.range(3);
  const Index m = f, n = shape == 2 ? f : cols, k = shape == 2 ? cols : f;
  const Matrix w = Matrix::Random(f, f), x = Matrix::Random(f, cols);
  Matrix y = Matrix::Zero(f, cols), dw = Matrix::Zero(f, f);
  const auto [sa, sb] = nn::detail::eigen_gemm_workspace<float>(m, n, k);
  Vector wa(std::max<Index>(sa, remarl::detail::sgemm_workspace(m, k))), wb(std::max<Index>(sb, 1));
#if !REMARL_HAS_SGEMM_AVX512
  if (own) {
    state.SkipWithError("built without AVX-512: remarl's kernel is not compiled in");
    return;
  }
#endif
  for (auto _ : state) {
    if (own) {
#if REMARL_HAS_SGEMM_AVX512
      if (shape == 0) remarl::detail::sgemm(m, n, k, w.data(), f, false, x.data(), f, false, y.data(), f, 1.f, wa.data());
      if (shape == 1) remarl::detail::sgemm(m, n, k, w.data(), f, true, x.data(), f, false, y.data(), f, 1.f, wa.data());
      if (shape == 2) remarl::detail::sgemm(m, n, k, y.data(), f, false, x.data(), f, true, dw.data(), f, 1.f, wa.data());
#endif
    } else {
      using nn::detail::eigen_gemm;
      if (shape == 0)
        eigen_gemm<float, Eigen::ColMajor, Eigen::ColMajor>(m, n, k, w.data(), f, x.data(), f, y.data(), f, 1.f,
                                                            wa.data(), wa.size(), wb.data(), wb.size());
      if (shape == 1)
        eigen_gemm<float, Eigen::RowMajor, Eigen::ColMajor>(m, n, k, w.data(), f, x.data(), f, y.data(), f, 1.f,
                                                            wa.data(), wa.size(), wb.data(), wb.size());
      if (shape == 2)
        eigen_gemm<float, Eigen::ColMajor, Eigen::RowMajor>(m, n, k, y.data(), f, x.data(), f, dw.data(), f, 1.f,
                                                            wa.data(), wa.size(), wb.data(), wb.size());
    }
    benchmark::DoNotOptimize(y.data());
    benchmark::DoNotOptimize(dw.data());
  }
  state.counters["GFLOP/s"] =
      benchmark::Counter(2.0 * static_cast<double>(m * n * k) * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
  remarl_bench::add_peak_fraction(state, 2.0 * static_cast<double>(m * n * k));
}

/// nn::Gru in JaxMARL's recurrent-actor shape: input 128 (the embedding Dense's output) -> hidden
/// 128, a batch of B sequences (64 environment copies x 3 agents = 192) over a window of T steps,
/// with a few resets inside the window. Forward, then backward through time into dθ and dx (the
/// Dense layer below needs dx) and dh0: what a recurrent PPO minibatch costs.
/// FLOPs count the GEMMs (2 per multiply-add): 2·T·B·(3H(I + H) + 3H(2I + 2H)).
struct GruFixture {
  static constexpr Index kIn = 128, kHidden = 128;
  nn::Gru net{kIn, kHidden};
  Vector theta, dtheta;
  Matrix x, h0, dy, dx, dh0;
  remarl::FlagMatrix resets;
  nn::Gru::Cache cache;
  GruFixture(Index batch, Index steps)
      : theta(net.num_parameters()), dtheta(Vector::Zero(net.num_parameters())),
        x(Matrix::Random(kIn, batch * steps)), h0(Matrix::Random(kHidden, batch)),
        dy(Matrix::Random(kHidden, batch * steps)), resets(remarl::FlagMatrix::Zero(batch, steps)) {
    remarl::Rng rng(1);
    net.init(theta, rng);
    for (Index b = 0; b < batch; b += 7) resets(b, (b * 13) % steps) = 1;  // episode starts inside the window
    net.forward(theta, x, h0, resets, cache);  // warm-up: sizes the cache
    net.backward(theta, cache, dy, dtheta, &dx, &dh0);
  }
  [[nodiscard]] double flops(Index batch, Index steps, bool backward) const {
    const Index backward_macs = backward ? net.backward_multiply_adds(true) : 0;
    const double macs = static_cast<double>(net.multiply_adds() + backward_macs);
    return 2.0 * macs * static_cast<double>(batch * steps);
  }
};

void BM_GruForwardBackward(benchmark::State& state) {
  const Index batch = state.range(0), steps = state.range(1);
  GruFixture f(batch, steps);
  for (auto _ : state) {
    f.net.forward(f.theta, f.x, f.h0, f.resets, f.cache);
    f.dtheta.setZero();
    f.net.backward(f.theta, f.cache, f.dy, f.dtheta, &f.dx, &f.dh0);
    benchmark::DoNotOptimize(f.dtheta.data());
  }
  set_counters(state, batch * steps, f.flops(batch, steps, true));
}

/// Forward only over the window (evaluation, or recomputing log-probabilities).
void BM_GruForward(benchmark::State& state) {
  const Index batch = state.range(0), steps = state.range(1);
  GruFixture f(batch, steps);
  for (auto _ : state) benchmark::DoNotOptimize(f.net.forward(f.theta, f.x, f.h0, f.resets, f.cache).data());
  set_counters(state, batch * steps, f.flops(batch, steps, false));
}

/// One rollout step: T = 1 from the carried state (the rollout calls this once per env step).
void BM_GruStep(benchmark::State& state) {
  const Index batch = state.range(0);
  GruFixture f(batch, 1);
  for (auto _ : state) benchmark::DoNotOptimize(f.net.forward(f.theta, f.x, f.h0, f.resets, f.cache).data());
  set_counters(state, batch, f.flops(batch, 1, false));
}

/// Adam step on 50k parameters (items = parameters updated).
void BM_Adam(benchmark::State& state) {
  const Index n = state.range(0);
  nn::Adam adam(n, nn::AdamConfig{.lr = 3e-4});
  Vector theta = Vector::Random(n), grad = Vector::Random(n);
  for (auto _ : state) {
    adam.step(theta, grad);
    benchmark::DoNotOptimize(theta.data());
  }
  state.SetItemsProcessed(state.iterations() * n);
  state.SetBytesProcessed(state.iterations() * n * static_cast<Index>(sizeof(float)) * 5);  // θ, g, m, v read; θ, m, v written
}

/// Masked categorical head on the MLP's output: compute + sample + log_prob + both gradients.
void BM_CategoricalHead(benchmark::State& state) {
  const Index batch = state.range(0), n = kSizes.back();
  const Matrix logits = Matrix::Random(n, batch);
  remarl::FlagMatrix mask = remarl::FlagMatrix::Ones(n, batch);
  mask.row(3).setZero();
  nn::Categorical pi;
  remarl::Rng rng(3);
  remarl::VectorI a(batch);
  Vector lp(batch), w = Vector::Ones(batch);
  Matrix d = Matrix::Zero(n, batch);
  for (auto _ : state) {
    pi.compute(logits, mask);
    pi.sample(rng, a);
    pi.log_prob(a, lp);
    pi.log_prob_grad(a, w, d);
    pi.entropy_grad(w, d);
    benchmark::DoNotOptimize(d.data());
  }
  state.SetItemsProcessed(state.iterations() * batch);
}

}  // namespace

// The yardstick: one core's float FMA peak, measured in the same run (benchmarks/common/fma_peak.hpp).
BENCHMARK(remarl_bench::BM_FmaPeak)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_MlpForward)->Arg(8192)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_MlpForwardBackward)
    ->ArgNames({"batch", "block"})
    ->Args({4096, nn::Mlp::kDefaultBatchBlock})
    ->Args({8192, nn::Mlp::kDefaultBatchBlock})
    ->Args({8192, 0})
    ->Args({8192, 256})
    ->Args({8192, 1024})
    ->Args({8192, 2048})
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_SequentialForwardBackward)->ArgNames({"batch"})->Arg(8192)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_MlpForwardBackwardDx)->Arg(8192)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PlainEigenGemm)->Arg(4096)->Arg(8192)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_EigenGemmSquare)->Arg(512)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_LayerGemm)
    ->ArgNames({"shape", "kernel", "features", "cols"})
    ->ArgsProduct({{0, 1, 2}, {0, 1}, {128}, {512}})
    ->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_GruForwardBackward)
    ->ArgNames({"batch", "steps"})
    ->Args({192, 128})
    ->Args({64, 128})
    ->Args({192, 16})
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_GruForward)->ArgNames({"batch", "steps"})->Args({192, 128})->Unit(benchmark::kMillisecond);
BENCHMARK(BM_GruStep)->ArgNames({"batch"})->Arg(192)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Adam)->Arg(50000)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_CategoricalHead)->Arg(8192)->Unit(benchmark::kMillisecond);
