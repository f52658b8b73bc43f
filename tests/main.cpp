// Test runner: prints the versions under test, then runs Catch2.
// SPDX-License-Identifier: MIT
#define CATCH_CONFIG_RUNNER
#include <catch2/catch.hpp>

#include <Eigen/Core>
#include <cstdio>

#include "remarl/version.hpp"

int main(int argc, char* argv[]) {
  std::fprintf(stderr, "remarl %s, Eigen %d.%d.%d, Catch2 %d.%d.%d\n", remarl::kVersion,
               EIGEN_WORLD_VERSION, EIGEN_MAJOR_VERSION, EIGEN_MINOR_VERSION, CATCH_VERSION_MAJOR,
               CATCH_VERSION_MINOR, CATCH_VERSION_PATCH);
  return Catch::Session().run(argc, argv);
}
