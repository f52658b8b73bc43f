#!/usr/bin/env bash
# remarl-env's argument errors are the project's clear messages with exit 2 (not CLI11's raw texts).
# Usage: cli_errors_test.sh path/to/remarl-env
set -uo pipefail
bin=$1
check() {  # check EXPECTED_TEXT ARGS...
  local want=$1
  shift
  local err rc
  err=$("$bin" "$@" 2>&1 >/dev/null)
  rc=$?
  [ "$rc" -eq 2 ] || { echo "remarl-env $*: exit $rc, expected 2 ($err)" >&2; exit 1; }
  [[ "$err" == *"$want"* ]] || { echo "remarl-env $*: '$err' lacks '$want'" >&2; exit 1; }
  # No raw validator text (CLI11 printed a 300-digit range bound for --random-episodes -1).
  if [[ "$err" =~ [0-9]{30} ]]; then echo "remarl-env $*: raw range text: $err" >&2; exit 1; fi
}
check 'remarl-env: --random-episodes = "-1" is invalid; expected a whole number in [0, 1000000000]' \
  smax:3m --random-episodes -1
check 'remarl-env: --num-envs = "0" is invalid; expected a whole number in [1, 65536]' smax:3m --random-episodes 2 --num-envs 0
check 'remarl-env: --threads = "two" is invalid' smax:3m --info --threads two
check 'remarl-env: --seed = "-3" is invalid' smax:3m --info --seed -3
check 'remarl-env: The following argument was not expected: --bogus; see remarl-env --help' smax:3m --bogus
# Families and tasks come from examples/common/env_families.hpp (shared with remarl-train).
check "remarl-env: \"nope:3m\" names an unknown environment family 'nope'; expected FAMILY:TASK with FAMILY one of: smax:TASK" \
  nope:3m --info
check 'remarl-env: "smax:99m" names an unknown smax task; expected one of: smax:' smax:99m --info
check "remarl-env: nothing to do" smax:3m
# A --record file that cannot be written: exit 2 with the prefix (was 1).
check "remarl-env: cannot write '/nonexistent-dir/x.jsonl'" smax:3m --record /nonexistent-dir/x.jsonl
echo "cli_errors_test: every bad argument gave a clear message and exit 2"
