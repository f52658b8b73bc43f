// Tests of core/communicator.hpp and of ChunkedGradient spread over ranks (threads stand in for
// MPI processes: tests/thread_communicator.hpp; the MPI runs are the ctest label mpi).
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <cstdint>
#include <string>
#include <vector>

#include "remarl/algorithms/chunked_gradient.hpp"
#include "remarl/core/communicator.hpp"
#include "thread_communicator.hpp"

namespace core_communicator_test {

using remarl::Index;
using remarl_test::ThreadCommunicator;

TEST_CASE("SingleProcessCommunicator is rank 0 of 1 and leaves data as it is", "[unit][core][mpi]") {
  remarl::SingleProcessCommunicator c;
  CHECK(c.rank() == 0);
  CHECK(c.size() == 1);
  const std::vector<double> in = {1.5, -2.0};
  std::vector<double> out(2);
  c.all_gather(std::span<const double>(in), std::span<double>(out));
  CHECK(out == in);
  std::vector<float> x = {3.0f, 4.0f};
  c.all_reduce_sum(std::span<float>(x));
  CHECK(x == std::vector<float>{3.0f, 4.0f});
  c.broadcast(std::span<float>(x), 0);
  CHECK(x == std::vector<float>{3.0f, 4.0f});
  c.barrier();
  std::vector<double> wrong(3);
  CHECK_THROWS_WITH(c.all_gather(std::span<const double>(in), std::span<double>(wrong)),
                    Catch::Contains("3 output elements for 2 input elements on 1 ranks"));
  CHECK_THROWS_WITH(c.broadcast(std::span<float>(x), 1), Catch::Contains("root is 1, expected in [0, 1)"));
}

TEST_CASE("RankBlock splits items into contiguous blocks in rank order", "[unit][core][mpi]") {
  // 10 items over 4 ranks: 3, 3, 2, 2.
  const std::vector<std::pair<std::ptrdiff_t, std::ptrdiff_t>> want = {{0, 3}, {3, 6}, {6, 8}, {8, 10}};
  for (int r = 0; r < 4; ++r) {
    const auto b = remarl::RankBlock::of(10, r, 4);
    CHECK(b.begin == want[static_cast<std::size_t>(r)].first);
    CHECK(b.end == want[static_cast<std::size_t>(r)].second);
  }
}

TEST_CASE("Three ranks gather in rank order and sum in rank order", "[unit][core][mpi]") {
  // float: (1e8 + 1) - 1e8 = 0 (1e8 + 1 rounds to 1e8), while 1e8 - 1e8 + 1 = 1: the rank
  // order 0, 1, 2 gives exactly 0 on every rank.
  std::vector<std::vector<float>> gathered(3), reduced(3), bcast(3);
  ThreadCommunicator::run(3, [&](remarl::Communicator& c) {
    const auto r = static_cast<std::size_t>(c.rank());
    const std::vector<float> mine = {static_cast<float>(10 * r), static_cast<float>(10 * r + 1)};
    gathered[r].resize(6);
    c.all_gather(std::span<const float>(mine), std::span<float>(gathered[r]));
    const float v[3] = {1e8f, 1.0f, -1e8f};
    reduced[r] = {v[r]};
    c.all_reduce_sum(std::span<float>(reduced[r]));
    bcast[r] = {static_cast<float>(r), 7.0f};
    c.broadcast(std::span<float>(bcast[r]), 2);
  });
  for (std::size_t r = 0; r < 3; ++r) {
    CHECK(gathered[r] == std::vector<float>{0, 1, 10, 11, 20, 21});
    CHECK(reduced[r][0] == 0.0f);
    CHECK(bcast[r] == std::vector<float>{2.0f, 7.0f});
  }
}

// Chunk c of the quadratic L(θ) = ½ Σ_j (θ_j − t_cj)² · w_c has gradient w_c (θ − t_c).
void quadratic_chunk(const remarl::Vector& theta, Index c, remarl::Vector& g) {
  for (Index j = 0; j < theta.size(); ++j) {
    const float t = 0.37f * static_cast<float>(c + 1) - 0.11f * static_cast<float>(j);
    g(j) += (1.0f + 0.25f * static_cast<float>(c)) * (theta(j) - t);
  }
}

std::vector<float> train_quadratic(remarl::Communicator* comm, int chunks, int steps) {
  remarl::Vector theta = remarl::Vector::LinSpaced(5, -1.0f, 1.0f);
  remarl::nn::Adam adam(theta.size(), {});
  remarl::ChunkedGradient step(theta.size(), chunks);
  step.set_communicator(comm);
  struct Record {
    double loss;
    std::int64_t chunk;
  };
  std::vector<Record> records(static_cast<std::size_t>(chunks));
  std::vector<float> out;
  for (int s = 0; s < steps; ++s) {
    const double norm = step.step(
        nullptr,
        [&](Index c, remarl::Vector& g) {
          quadratic_chunk(theta, c, g);
          records[static_cast<std::size_t>(c)] = {static_cast<double>(g.squaredNorm()), c};
        },
        theta, adam, 0.05f, 1.0);
    step.share(records);
    for (const Record& r : records) out.push_back(static_cast<float>(r.loss + static_cast<double>(r.chunk)));
    out.push_back(static_cast<float>(norm));
  }
  out.insert(out.end(), theta.data(), theta.data() + theta.size());
  return out;
}

TEST_CASE("ChunkedGradient over 2 and 4 ranks is bit-identical to one process", "[unit][core][mpi]") {
  const std::vector<float> one = train_quadratic(nullptr, 4, 6);
  // The first step by hand: θ0 = (-1, -0.5, 0, 0.5, 1), gradient Σ_c w_c (θ0 − t_c) in chunk order;
  // its pre-clip norm is the sixth value (after the 4 chunk records).
  remarl::Vector theta = remarl::Vector::LinSpaced(5, -1.0f, 1.0f), g = remarl::Vector::Zero(5);
  for (Index c = 0; c < 4; ++c) {
    remarl::Vector gc = remarl::Vector::Zero(5);
    quadratic_chunk(theta, c, gc);
    g += gc;
  }
  CHECK(one[4] == Approx(g.cast<double>().norm()).epsilon(1e-6));
  for (int p : {2, 4}) {
    std::vector<std::vector<float>> got(static_cast<std::size_t>(p));
    ThreadCommunicator::run(p, [&](remarl::Communicator& c) {
      got[static_cast<std::size_t>(c.rank())] = train_quadratic(&c, 4, 6);
    });
    for (const auto& g_r : got) CHECK(g_r == one);
  }
  std::string error;
  ThreadCommunicator::run(3, [&](remarl::Communicator& c) {
    remarl::ChunkedGradient step(5, 4);
    try {
      step.set_communicator(&c);
    } catch (const remarl::Error& e) {
      if (c.rank() == 0) error = e.what();
    }
  });
  CHECK_THAT(error, Catch::Contains("4 gradient chunks over 3 ranks, expected the rank count to divide"));
}

}  // namespace core_communicator_test
