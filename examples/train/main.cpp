// remarl-train: `remarl-train --algo remappo --env smax:3m --steps 2e6 --seeds 0-2 --out runs`.
// SPDX-License-Identifier: MIT
#include "harness.hpp"

// Algorithms and environment families register themselves into Registry::global() from their
// own source files (ppo_smax_plugin.cpp, ...): this file never changes when one is added.
int main(int argc, char** argv) {
  return remarl_train::run_cli(argc, argv, remarl_train::Registry::global());
}
