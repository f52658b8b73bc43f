#!/usr/bin/env bash
# The test job: installs what is missing, then builds and runs the whole test suite three times:
#  1. Release (warnings as errors, every optional part on, the compiled mode remarl::compiled, header self-containment check);
#  2. Debug with AddressSanitizer and UndefinedBehaviorSanitizer (the unit tests in one process,
#     the MuJoCo and abi tests through ctest);
#  3. Release configured without MuJoCo and without MPI, which must still configure, build and
#     pass: stage 1's build tree reconfigured, so only what differs without them is rebuilt;
#  4. the libFuzzer targets (tests/fuzz/run.sh: clang++-16, ASan/UBSan, the regression inputs, then
#     a fixed number of inputs per target from the committed seeds); skipped with one message
#     without clang-16 and libfuzzer-16-dev, or with REMARL_FUZZ=0.
# Stages 1 and 3 build the Python module and run its pytest suites (label python) when pybind11 is
# installed; stage 2 skips it (an instrumented module would need a sanitizer-preloaded python3).
# Stage 1 runs the mpi-labelled tests (mpirun -np 2 on this machine) when Open MPI is installed.
# Build time is what CI pays for; docs/architecture.md#build-time says where it goes.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/deps.sh
jobs=$(nproc)
stage_start=$SECONDS
stage_done() { echo "== $1 took $((SECONDS - stage_start)) s (whole command so far $SECONDS s) =="; stage_start=$SECONDS; }
stage_done "installing what is missing"
ctest_args=(--output-on-failure -j "$jobs" --timeout 900)

echo "== remarl tests: Release =="
cmake -S . -B build/ci-release -DCMAKE_BUILD_TYPE=Release -DREMARL_WERROR=ON -DREMARL_COMPILED=ON
cmake --build build/ci-release -j "$jobs"
ctest --test-dir build/ci-release "${ctest_args[@]}"
stage_done "Release"

echo "== remarl tests: Debug + ASan/UBSan =="
# -g1: line tables are all a sanitizer's stack trace needs (full -g costs a third more to build);
# -O0: the instrumented build compiles in 40 % of -O1's CPU time and its tests run in about a minute.
cmake -S . -B build/ci-sanitize -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG="-g1 -O0" -DREMARL_SANITIZE=ON -DREMARL_WERROR=ON \
  -DREMARL_HEADER_CHECK=OFF -DREMARL_BUILD_BENCHMARKS=OFF -DREMARL_BUILD_EXAMPLES=OFF -DREMARL_BUILD_LEARNING_TESTS=OFF \
  -DREMARL_WITH_PYTHON=OFF
cmake --build build/ci-sanitize -j "$jobs"
export ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1
# The unit tests run in ONE process of their binary, not one per case as ctest runs them: each
# start of the instrumented 390 MB binary costs about 0.65 CPU-seconds, which made 215 of the
# stage's 242 test CPU-seconds (all 296 cases: 31 CPU-seconds in one process). Stage 1 still runs
# them a case per process, so a case that depends on another's leftovers fails one of the two.
# compile_fail cases are stage 1's alone: the same compiler on the same sources gives the same error.
ctest --test-dir build/ci-sanitize "${ctest_args[@]}" -LE "package|learning|compile_fail" -E "^unit:"
(cd build/ci-sanitize/tests && timeout 1800 ./remarl_tests)
unset ASAN_OPTIONS UBSAN_OPTIONS
stage_done "Debug + ASan/UBSan"

echo "== remarl tests: Release without MuJoCo and MPI =="
cmake -S . -B build/ci-release -DREMARL_WITH_MUJOCO=OFF -DREMARL_WITH_MPI=OFF
cmake --build build/ci-release -j "$jobs"
ctest --test-dir build/ci-release "${ctest_args[@]}" -LE 'learning|compile_fail'
stage_done "Release without MuJoCo and MPI"

echo "== remarl tests: fuzz targets (libFuzzer + ASan/UBSan) =="
if [ "${REMARL_FUZZ:-1}" = 0 ]; then
  echo "== fuzz stage skipped: REMARL_FUZZ=0 =="
else
  bash tests/fuzz/run.sh
fi
stage_done "fuzz targets"
