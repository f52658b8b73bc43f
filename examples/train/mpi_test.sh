#!/usr/bin/env bash
# remarl-train under mpirun (docs/distributed.md) against one process, on this machine (loopback).
# Usage: mpi_test.sh MODE path/to/remarl-train SCRATCH_DIR MPIRUN
#   identity ALGO K: `mpirun -np 2` one run (data-parallel) vs one process: metrics.csv rows
#                    (all but wall_seconds) and the final learner state bit-identical.
#   offpolicy ALGO K ENV: the same for an off-policy algorithm (replicated replay buffer, gradient
#                    chunks over the ranks; docs/distributed.md#off-policy) on ENV (smax:3m, mujoco:...).
#   valuebased ALGO: the same for iql / vdn / qmix on smax:3m (replicated episode buffer, episode
#                    chunks of the TD step over the ranks; docs/distributed.md#value-based).
#   valuebased_resume ALGO: a one-process run of ALGO killed with SIGKILL mid-run, resumed by
#                    `mpirun -np 2`, ends with the rows and learner and buffer of an uninterrupted run.
#   ranks_change:    a one-process run killed with SIGKILL mid-run, resumed by `mpirun -np 2`
#                    (data-parallel), ends with the rows and learner state of an uninterrupted run:
#                    a checkpoint does not depend on the rank count that wrote it.
#   sweep:           4 seeds over 2 ranks leave the same four run directories as one process.
#   kill:            rank 1 killed with SIGKILL mid-run: mpirun ends the job naming the rank (no
#                    hang), and `mpirun -np 2 remarl-train --resume` completes it with the rows
#                    and learner state of an uninterrupted run.
# As root, Open MPI needs OMPI_ALLOW_RUN_AS_ROOT(_CONFIRM)=1: the ctest sets them for this test only.
set -euo pipefail
mode=$1
bin=$2
dir=$3
mpirun=$4
shift 4
here=$(dirname "$0")
rm -rf "$dir"
mkdir -p "$dir"
# Two ranks on a shared 2-core box: no core binding, oversubscription allowed, shared memory.
mpi=("$mpirun" -np 2 --oversubscribe --bind-to none --mca btl self,vader --mca btl_vader_single_copy_mechanism none)
small=(--env smax:3m --num-envs 4 --rollout-length 16 --hidden 16 --minibatches 2 --gradient-chunks 4
       --eval-episodes 4 --progress none)
# The value-based family on smax:3m: tiny networks, a 60-episode buffer, batches of 4 episodes in
# 2 chunks, 2 copies (P = 2 divides both).
valuebased=(--env smax:3m --num-envs 2 --gradient-chunks 2 --rollout-length 32 --hidden 16 --mixer-embed 8
            --mixer-hidden 16 --buffer-episodes 60 --batch-episodes 4 --epochs 2 --ql-learning-starts 128
            --epsilon-decay-fraction 0.2 --target-update-interval 2 --eval-episodes 2 --progress none)
compare() { python3 "$here/compare_runs.py" "$@"; }
# Waits (up to 60 s) until FILE holds at least N lines: a run in the background has written rows.
wait_rows() {
  for _ in $(seq 1 1200); do
    [ -f "$1" ] && [ "$(wc -l < "$1")" -ge "$2" ] && return 0
    sleep 0.05
  done
}

case "$mode" in
  identity)
    algo=$1
    k=$2
    args=(--algo "$algo" --k "$k" "${small[@]}" --steps 384 --eval-every 128 --checkpoint-every 2)
    label=$algo  # the run directory of the algorithm's default K (mappo 1, remappo 2)
    "$bin" "${args[@]}" --out "$dir/one"
    timeout 240 "${mpi[@]}" "$bin" "${args[@]}" --out "$dir/two"
    compare "$dir/one/smax-3m/$label/seed-0" "$dir/two/smax-3m/$label/seed-0" --label "mpi identity $algo K=$k"
    # Copies that do not split over the ranks: a remarl error naming both numbers, exit 2 on the ranks.
    set +e
    timeout 120 "${mpi[@]}" "$bin" --algo "$algo" --k "$k" --env smax:3m --num-envs 3 --rollout-length 16 \
      --hidden 16 --steps 96 --progress none --out "$dir/odd" > "$dir/odd.log" 2>&1
    rc=$?
    set -e
    [ "$rc" -ne 0 ] || { echo "mpi_test: --num-envs 3 over 2 ranks succeeded"; exit 1; }
    grep -q "num_envs = 3 copies over 2 ranks, expected the rank count to divide num_envs" "$dir/odd.log" ||
      { cat "$dir/odd.log"; echo "mpi_test: no clear error for --num-envs 3 over 2 ranks"; exit 1; }
    ;;
  offpolicy)
    algo=$1
    k=$2
    env=$3
    # 2 copies (one per rank), 2 gradient chunks; a short uniform phase, then training from 64
    # transitions on, so the rows after the first hold critic and actor steps.
    args=(--algo "$algo" --k "$k" --env "$env" --num-envs 2 --gradient-chunks 2 --actor-hidden 16,16
          --critic-hidden 16,16 --batch-size 16 --start-steps 64 --learning-starts 64 --collect-steps 64
          --steps 384 --eval-every 128 --eval-episodes 2 --checkpoint-every 2 --progress none)
    run="${env/:/-}/$algo/seed-0"
    "$bin" "${args[@]}" --out "$dir/one"
    timeout 240 "${mpi[@]}" "$bin" "${args[@]}" --out "$dir/two"
    compare "$dir/one/$run" "$dir/two/$run" --min-rows 3 --expect-key critic --label "mpi identity $algo K=$k $env"
    ;;
  valuebased)
    algo=$1
    # 2 copies (one per rank), 2 episode chunks (one per rank) of 4-episode batches; learning from
    # env step 128 on, a hard target copy every 2 updates, so most rows hold TD steps.
    args=(--algo "$algo" "${valuebased[@]}" --steps 1024 --eval-every 256 --checkpoint-every 2)
    run="smax-3m/$algo/seed-0"
    "$bin" "${args[@]}" --out "$dir/one"
    timeout 240 "${mpi[@]}" "$bin" "${args[@]}" --out "$dir/two"
    compare "$dir/one/$run" "$dir/two/$run" --min-rows 3 --expect-key buffer --expect-key target \
            --label "mpi identity $algo smax:3m"
    ;;
  valuebased_resume)
    algo=$1
    args=(--algo "$algo" "${valuebased[@]}" --steps 1e4 --eval-every 512 --checkpoint-every 4)
    run="smax-3m/$algo/seed-0"
    "$bin" "${args[@]}" --out "$dir/straight"
    "$bin" "${args[@]}" --out "$dir/killed" 2> "$dir/killed.err" &
    job=$!
    wait_rows "$dir/killed/$run/metrics.csv" 5
    kill -9 "$job" 2>/dev/null || { echo "mpi valuebased_resume: the one-process run finished before the kill"; exit 1; }
    wait "$job" || true
    echo "mpi valuebased_resume: one process killed after $(($(wc -l < "$dir/killed/$run/metrics.csv") - 1)) rows; resuming on 2 ranks"
    timeout 240 "${mpi[@]}" "$bin" --resume "$dir/killed/$run" --progress none
    compare "$dir/straight/$run" "$dir/killed/$run" --min-rows 10 --expect-key buffer --label "mpi $algo 1 -> 2 ranks resume"
    ;;
  sweep)
    args=(--algo mappo "${small[@]}" --steps 128 --eval-every 64 --checkpoint-every 2 --seeds 0-3)
    "$bin" "${args[@]}" --out "$dir/one"
    timeout 240 "${mpi[@]}" "$bin" "${args[@]}" --out "$dir/two"
    a=$(cd "$dir/one" && find . -name config.json | sort)
    b=$(cd "$dir/two" && find . -name config.json | sort)
    [ "$a" = "$b" ] || { echo "mpi sweep: run directories differ:"; echo "$a"; echo ---; echo "$b"; exit 1; }
    [ "$(echo "$a" | wc -l)" = 4 ] || { echo "mpi sweep: expected 4 runs, got: $a"; exit 1; }
    for s in 0 1 2 3; do
      compare "$dir/one/smax-3m/mappo/seed-$s" "$dir/two/smax-3m/mappo/seed-$s" --min-rows 1 --label "mpi sweep seed $s"
    done
    ;;
  kill)
    # 3e4 steps (~80 rows; under a second per 1e4 steps on a fast core): the kill after row 4
    # must land well before the end, or rank 1 is gone before it can be killed.
    args=(--algo remappo --k 2 "${small[@]}" --steps 3e4 --eval-every 384 --checkpoint-every 4)
    run=smax-3m/remappo/seed-0
    "$bin" "${args[@]}" --out "$dir/straight"
    timeout 240 "${mpi[@]}" "$bin" "${args[@]}" --out "$dir/killed" 2> "$dir/killed.err" &
    job=$!
    wait_rows "$dir/killed/$run/metrics.csv" 4
    # Rank 1: the remarl-train process whose environment says OMPI_COMM_WORLD_RANK=1.
    victim=""
    for p in $(pgrep -f -- "$dir/killed" || true); do
      if tr '\0' '\n' < "/proc/$p/environ" 2>/dev/null | grep -qx "OMPI_COMM_WORLD_RANK=1" &&
         [ "$(readlink "/proc/$p/exe" 2>/dev/null)" = "$(readlink -f "$bin")" ]; then
        victim=$p
      fi
    done
    [ -n "$victim" ] || { echo "mpi kill: rank 1 not found (did the run finish early?)"; cat "$dir/killed.err"; exit 1; }
    kill -9 "$victim" 2>/dev/null ||
      { echo "mpi kill: rank 1 finished before it could be killed; make the run longer"; exit 1; }
    rc=0
    wait "$job" || rc=$?
    [ "$rc" != 0 ] || { echo "mpi kill: mpirun exited 0 after rank 1 was killed"; exit 1; }
    [ "$rc" != 124 ] || { echo "mpi kill: the surviving rank hung (timeout)"; exit 1; }
    grep -q "rank 1" "$dir/killed.err" || { echo "mpi kill: the error does not name rank 1:"; cat "$dir/killed.err"; exit 1; }
    echo "mpi kill: mpirun exited $rc after $(($(wc -l < "$dir/killed/$run/metrics.csv") - 1)) rows: $(grep -m1 "rank 1" "$dir/killed.err")"
    timeout 240 "${mpi[@]}" "$bin" --resume "$dir/killed" --progress none
    compare "$dir/straight/$run" "$dir/killed/$run" --min-rows 5 --label "mpi kill + resume"
    ;;
  ranks_change)
    args=(--algo remappo --k 2 "${small[@]}" --steps 3e4 --eval-every 384 --checkpoint-every 4)
    run=smax-3m/remappo/seed-0
    "$bin" "${args[@]}" --out "$dir/straight"
    "$bin" "${args[@]}" --out "$dir/killed" 2> "$dir/killed.err" &
    job=$!
    wait_rows "$dir/killed/$run/metrics.csv" 4
    kill -9 "$job" 2>/dev/null || { echo "mpi ranks_change: the one-process run finished before the kill"; exit 1; }
    wait "$job" || true
    echo "mpi ranks_change: one process killed after $(($(wc -l < "$dir/killed/$run/metrics.csv") - 1)) rows; resuming on 2 ranks"
    timeout 240 "${mpi[@]}" "$bin" --resume "$dir/killed/$run" --progress none
    compare "$dir/straight/$run" "$dir/killed/$run" --min-rows 5 --label "mpi 1 -> 2 ranks resume"
    ;;
  *)
    echo "mpi_test.sh: unknown mode '$mode'" >&2
    exit 2
    ;;
esac
