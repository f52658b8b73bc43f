#!/usr/bin/env bash
# The fuzz stage of scripts/test.sh (tests/fuzz/README.md): builds the libFuzzer targets with
# clang++-16 under ASan + UBSan, replays every input of tests/fuzz/regressions/<target>/ (inputs
# that once crashed: each must now pass), then fuzzes each target from its seed corpus
# (tests/fuzz/corpus/<target>/) for a fixed number of inputs with a fixed seed, so the stage is
# deterministic (nproc targets at a time). Any crash, leak, hang (> 30 s), out-of-memory or
# uncaught exception fails it.
# Skips with one message when clang++-16 or libFuzzer is not installed.
# Environment: REMARL_FUZZ_BUILD (build directory, default build/ci-fuzz), REMARL_FUZZ_SCALE
# (multiplies every target's input count, default 1), REMARL_FUZZ_TARGETS (names, default all).
set -euo pipefail
cd "$(dirname "$0")/../.."
cxx=clang++-16
if ! command -v "$cxx" > /dev/null || ! ls /usr/lib/llvm-16/lib/clang/16/lib/linux/libclang_rt.fuzzer-*.a > /dev/null 2>&1; then
  echo "== fuzz stage skipped: clang++-16 and libFuzzer are not installed (Debian 12: apt-get install clang-16 libfuzzer-16-dev; scripts/deps.sh lists them) =="
  exit 0
fi
build=${REMARL_FUZZ_BUILD:-build/ci-fuzz}
scale=${REMARL_FUZZ_SCALE:-1}
mkdir -p "$build"
build=$(cd "$build" && pwd) root=$PWD
cmake -S tests/fuzz -B "$build" -DCMAKE_CXX_COMPILER="$cxx" > "$build/configure.log" 2>&1 || { cat "$build/configure.log"; exit 1; }
grep "remarl" "$build/configure.log" || true
cmake --build "$build" -j "$(nproc)"

# target:inputs, the fixed budget of each target (-runs, not wall time, so the stage's work and
# result are the same on every run); the counts are set for about 5-15 s of CPU each on this
# machine (AMD Zen 5; tests/fuzz/README.md has the measured figures). Targets run $(nproc) at a time.
plan=(checkpoint_reader:30000 train_config:500 train_resume:600 remarl_env:4000 smax_replay:300 mujoco_replay:300)
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
export ASAN_OPTIONS=detect_leaks=1:allocator_may_return_null=0 UBSAN_OPTIONS=print_stacktrace=1
# Reproducible runs: without address-space randomisation (libFuzzer's comparison tracing puts the
# values a target compares, pointers included, into its mutations, so with ASLR two runs of one
# seed diverge), and -reload=0 (no rereading of the corpus on a wall-clock interval).
norand=()
if setarch "$(uname -m)" -R true 2> /dev/null; then norand=(setarch "$(uname -m)" -R); fi

# One target: replays its regressions (and, for train_resume, its seeds, each of which must match
# a configs/*.json file), then fuzzes. Writes $scratch/$t.result, or $scratch/$t.failed with the
# lines to print. Runs in a subshell of its own.
fuzz_one() {
  local t=$1 runs=$2 bin=$build/${1}_fuzz start=$SECONDS r
  local regressions=()
  # The targets run in the scratch directory: MuJoCo appends its warnings (a fuzzed replay's NaN
  # state) to MUJOCO_LOG.TXT in the working directory, which must not be the source tree.
  mkdir -p "$scratch/$t.cwd" && cd "$scratch/$t.cwd"
  for r in "$root"/tests/fuzz/regressions/$t/*; do
    [ -e "$r" ] || continue
    if [[ $r == *.recipe ]]; then  # a hostile checkpoint written as "BASE KEY FORMAT VALUE"
      /usr/bin/python3 "$root/tests/fuzz/set_entry.py" --recipe "$r" "$root/tests/fuzz/corpus/$t" "$scratch/$(basename "$r" .recipe).ckpt"
      r=$scratch/$(basename "$r" .recipe).ckpt
    fi
    regressions+=("$r")
  done
  if [ "$t" = train_resume ]; then regressions+=("$root"/tests/fuzz/corpus/train_resume/*); fi
  if [ ${#regressions[@]} -gt 0 ] &&
    ! REMARL_FUZZ_REQUIRE_CONFIG=1 "$bin" -close_fd_mask=3 -timeout=30 -rss_limit_mb=4096 "${regressions[@]}" > "$scratch/$t.replay.log" 2>&1; then
    { tail -n 60 "$scratch/$t.replay.log"; echo "== fuzz $t: a regression or seed input fails (above) =="; } > "$scratch/$t.failed"
    return
  fi
  mkdir -p "$scratch/$t"
  # New inputs go to the scratch corpus (first directory); the committed seeds are only read.
  if ! "${norand[@]}" "$bin" -seed=1 -runs="$runs" -reload=0 -close_fd_mask=3 -timeout=30 -rss_limit_mb=4096 -print_final_stats=1 \
    -artifact_prefix="$scratch/$t-" "$scratch/$t" "$root/tests/fuzz/corpus/$t" > "$scratch/$t.log" 2>&1; then
    { tail -n 60 "$scratch/$t.log"; for a in "$scratch/$t"-*; do [ -e "$a" ] && { echo "input: $a"; xxd "$a" | head -n 40; }; done
      echo "== fuzz $t: FAILED (above; the input's hex dump is printed; tests/fuzz/README.md says how to reproduce) =="; } > "$scratch/$t.failed"
    return
  fi
  local last eps
  last=$(grep -o 'cov: [0-9]* ft: [0-9]* corp: [0-9]*' "$scratch/$t.log" | tail -n 1 || true)
  eps=$(grep -o 'average_exec_per_sec: *[0-9]*' "$scratch/$t.log" | grep -o '[0-9]*$' || true)
  echo "== fuzz $t: ${#regressions[@]} regression/seed inputs pass; $runs inputs: ${last:-cov: ?}, ${eps:-?} exec/s, $((SECONDS - start)) s ==" > "$scratch/$t.result"
}

targets=()
for entry in "${plan[@]}"; do
  t=${entry%%:*}
  if [ -n "${REMARL_FUZZ_TARGETS:-}" ] && [[ " $REMARL_FUZZ_TARGETS " != *" $t "* ]]; then continue; fi
  if [ ! -x "$build/${t}_fuzz" ]; then
    echo "== fuzz $t: not built (needs MuJoCo) =="
    continue
  fi
  while [ "$(jobs -rp | wc -l)" -ge "$(nproc)" ]; do wait -n || true; done
  fuzz_one "$t" $((${entry##*:} * scale)) &
  targets+=("$t")
done
wait
status=0
for t in "${targets[@]}"; do
  if [ -e "$scratch/$t.failed" ]; then cat "$scratch/$t.failed"; status=1
  elif [ -e "$scratch/$t.result" ]; then cat "$scratch/$t.result"
  else echo "== fuzz $t: no result (the harness of run.sh failed) =="; status=1; fi
done
exit $status
