#!/usr/bin/env bash
# Issue 15's reproduction study: every training run behind docs/results.md, its figures and CSVs.
# SPDX-License-Identifier: MIT
#
# Usage (from anywhere; paths are relative to the current directory unless absolute):
#   bash scripts/study.sh list  [ARM...]            jobs, their state and the estimated compute
#   bash scripts/study.sh run   [ARM...]            train every job of the arms that is not finished:
#                                                   fresh where no run directory exists, --resume
#                                                   where a killed run left a checkpoint;
#                                                   $STUDY_JOBS at a time, never two heavy ones
#                                                   (heavy(): fig3-smax's 3s5z_vs_3s6z runs), and
#                                                   a finished run's previous.ckpt is removed
#   bash scripts/study.sh plot  [ARM...]            figures + CSVs (tools/study.py) into $STUDY_FIGS
#   bash scripts/study.sh all                       build, run every arm, plot
#   bash scripts/study.sh collect [ARM...]          copy every finished run into
#                                                   $STUDY_RESULTS/<arm>/runs (to commit)
#   bash scripts/study.sh restore [ARM...]          copy the committed finished runs back into
#                                                   $STUDY_RUNS, so that `run` skips them
#
# Environment:
#   STUDY_RUNS  run directories (default: study-runs)            one subdirectory per arm
#   STUDY_BIN   the remarl-train binary for arms that have none yet (default: build it in
#               build/study). Each arm keeps a copy in $STUDY_RUNS/<arm>/bin/remarl-train and
#               always runs that one: a run resumes only with the binary that started it (its
#               metrics columns and settings fingerprint are in the checkpoint), and rebuilds of
#               the tree never change a running binary.
#   STUDY_JOBS  concurrent runs (default 2; each runs with --threads 1 under nice -n 19, in a
#               session of its own whose autogroup nice is 19, so that it yields to other work)
#   STUDY_PIDS  a file that holds the PID of every running remarl-train, one per line
#               (default: none), so another process can pause them with kill -STOP / -CONT
#   STUDY_FIGS  where `plot` writes (default: $STUDY_RUNS/figures)
#   STUDY_RESULTS  the committed run data (default: docs/results of this tree): `collect` writes
#               <arm>/runs there, `restore` reads it. item4-fig4's HalfCheetah-2x3 runs predate
#               the arm and are committed as offpolicy/runs/{facmac,refacmac}/seed-N.
#   STUDY_K_MAP, STUDY_VARIANT_MAP  the maps of item3-k and item8-variant (default: picked from
#               item1-paper's finished runs by tools/study.py pick: where ReMAPPO and MAPPO
#               differ most, and where ReMAPPO is furthest behind MAPPO)
#
# Arms (ARM names; default: all, in this order, which is the order they were started in):
#   item1-paper   issue 15 item 1, the paper's section 5.1 settings (remarl-train's defaults):
#                 64 copies x 128 steps, 2 epochs x 2 minibatches, lr 4e-3 annealed to 0, hidden
#                 128 x 2 ReLU, grad norm 0.5, clip 0.2, GAE 0.95, vf 0.5, no entropy bonus;
#                 1e7 env steps, 512 greedy evaluation episodes every 5 %.
#                 ReMAPPO (K = 2) and MAPPO on 2s3z, 3s5z, 5m_vs_6m, seeds 0-2; IPPO seed 0.
#                 (Started with the binary of commit c317b57, before the joint-ratio health
#                 columns existed: these runs do not log them.)
#   item2-27m     item 2: ReMAPPO vs MAPPO on 27m_vs_30m, seeds 0-1, paper settings, 2e6 env
#                 steps (1e7 does not fit: about 4.4 core-hours per ReMAPPO seed), 128 evaluation
#                 episodes; logs the joint ratio's health.
#   item8-variant item 8: ReMAPPO with our ratio_clip = self variant (factor_clip 0.2), paper
#                 settings, 1e7 steps, seeds 0-2, on the item-1 map where ReMAPPO did worst.
#   item3-k       item 3: ReMAPPO K = 3, 4, 5, paper settings, 1e7 steps, seeds 0-2, on the item-1
#                 map where K = 2 and K = 1 differed most (K = 1 and 2 are item1-paper's runs).
#   item1-recipe  item 1's second arm: the maps, seeds and budget of item1-paper with the tuned
#                 smax:3m recipe (examples/train/smax3m_*.json: 4 epochs x 32 minibatches, lr
#                 2e-3, no entropy bonus); the most expensive SMAX arm.
#   item4-fig4    item 4, the paper's Figure 4: FACMAC and ReFACMAC (K = 2) on the multi-agent
#                 MuJoCo tasks HalfCheetah-2x3 (3e5 env steps), Ant-2x4, Walker2d-2x3 and
#                 Hopper-3x1 (1e5 env steps each: the budget cut), seeds 0-2, the settings of
#                 examples/train/hc2x3_{facmac,refacmac}.json (400-300 networks, QMIX mixer,
#                 batch 100, tau 0.001), 10 test episodes every 5000 steps. Needs a remarl-train
#                 built with MuJoCo.
#   item4-maddpg  item 4: MADDPG and ReMADDPG (K = 2) on HalfCheetah-2x3, seeds 0-2, 1e5 env
#                 steps, the same settings (FACMAC's cooperative MADDPG: one centralised critic).
#   item4-k       item 4, Figure 8: ReFACMAC K = 3, 4, 5 on HalfCheetah-2x3, seeds 0-2 (seed 0
#                 first: it ran alone at first), 1e5 env steps, as item4-fig4 (K = 1 and 2 are
#                 item4-fig4's runs, read at 1e5).
#   item8-27m     beyond item 8, last in the queue: the ratio_clip = self variant on 27m_vs_30m,
#                 seeds 0-1, as item2-27m (2e6 env steps, 128 evaluation episodes), the map where
#                 55-70 % of the level-2 samples lay outside eq. 8's clip range (about a third got
#                 no gradient) and ReMAPPO trailed MAPPO.
#   item1-baselines  item 4's last sentence on item 1's maps: HAPPO (the reviewers' comparator)
#                 on 2s3z, 3s5z, 5m_vs_6m, seeds 0-2 (seed 0 first; seeds 1-2 were added when
#                 it had run in 4-8 minutes per map), paper settings, 1e7 env steps, as IPPO in
#                 item1-paper; and IPPO's seeds 1-2 on the same maps (its seed 0 is
#                 item1-paper's, binary of c317b57: the same algorithm). POLA (about 1k env
#                 steps/s on 3s5z, 2.8 core-hours per 1e7-step run) and QMIX/VDN/IQL (under
#                 700 steps/s) do not fit: they stay on smax:3m.
#   row2-5seeds   issue 37 item 3: row 2's maps to 5 seeds, MAPPO and ReMAPPO (K = 2) seeds 3-4, as
#                 item1-paper (paper settings, 1e7 env steps, 512 evaluation episodes).
#   row5-1e7      issue 37 item 3: row 5 (27m_vs_30m) at the paper's 1e7 env steps, MAPPO and
#                 ReMAPPO (K = 2), seeds 0-1, paper settings, 128 evaluation episodes every 5 %.
#                 (Issue 37's other arms wait for issue 36's code: docs/results.md#compute.)
# Estimated compute (one thread per run, from steps/s measured on this 2-core VM under a load of
# about 2; `list` prints each job's figure): item1-paper 3.3 core-hours, item2-27m 2.9,
# item8-variant 0.4-0.8, item3-k 2.5-3.9 (by map), item1-recipe 5.4; in all about 15-16
# core-hours, 7.5-8 hours of wall time with 2 runs at a time on an otherwise idle machine. The
# MuJoCo arms (estimated from the HalfCheetah-2x3 runs: FACMAC about 35 minutes per 3e5-step run
# on a free core, ReFACMAC K = 2 about 70, higher K and MADDPG scaled by their iteration FLOPs):
# item4-fig4 10.6 (its HalfCheetah-2x3 runs exist: 5.3), item4-maddpg 1.4, item4-k 2.2 core-hours,
# after the cuts of docs/results.md#compute (they were 21, 4.1 and 19.6 at 3e5 steps, 3 seeds). Other
# jobs on the cores stretch the wall time (nice 19 yields to them): at a load of 7-8 the runs
# went about 8x slower.
set -euo pipefail

here=$(cd "$(dirname "$0")/.." && pwd)
self=$(readlink -f "$0")
runs=${STUDY_RUNS:-study-runs}
jobs_n=${STUDY_JOBS:-2}
pids=${STUDY_PIDS:-}
figs=${STUDY_FIGS:-$runs/figures}
results=${STUDY_RESULTS:-$here/docs/results}
maps1="2s3z 3s5z 5m_vs_6m"

# Measured single-thread env steps/s (see docs/results.md#compute), for the estimates only.
sps() {  # arm map algo k
  case "$1:$2:$3:$4" in
    item1-paper:2s3z:mappo:*) echo 29500 ;; item1-paper:2s3z:remappo:*) echo 15900 ;;
    item1-paper:2s3z:ippo:*) echo 23100 ;;
    item1-paper:3s5z:mappo:*) echo 16800 ;; item1-paper:3s5z:remappo:*) echo 10900 ;;
    item1-paper:3s5z:ippo:*) echo 12000 ;;
    item1-paper:5m_vs_6m:mappo:*) echo 34400 ;; item1-paper:5m_vs_6m:remappo:*) echo 19100 ;;
    item1-paper:5m_vs_6m:ippo:*) echo 19300 ;;
    item1-recipe:2s3z:mappo:*) echo 17500 ;; item1-recipe:2s3z:remappo:*) echo 10100 ;;
    item1-recipe:3s5z:mappo:*) echo 9400 ;; item1-recipe:3s5z:remappo:*) echo 5300 ;;
    item1-recipe:5m_vs_6m:mappo:*) echo 15300 ;; item1-recipe:5m_vs_6m:remappo:*) echo 7300 ;;
    item2-27m:*:mappo:*) echo 1100 ;; item2-27m:*:remappo:*) echo 630 ;; item8-27m:*) echo 630 ;;
    item1-baselines:2s3z:*) echo 15900 ;; item1-baselines:3s5z:*) echo 11800 ;;
    item1-baselines:5m_vs_6m:*) echo 19100 ;;
    row2-5seeds:2s3z:mappo:*) echo 29500 ;; row2-5seeds:2s3z:remappo:*) echo 15900 ;;
    row2-5seeds:3s5z:mappo:*) echo 16800 ;; row2-5seeds:3s5z:remappo:*) echo 10900 ;;
    row2-5seeds:5m_vs_6m:mappo:*) echo 34400 ;; row2-5seeds:5m_vs_6m:remappo:*) echo 19100 ;;
    row5-1e7:*:mappo:*) echo 3300 ;; row5-1e7:*:remappo:*) echo 1800 ;;  # the Zen 5 runs' wall rates
    item8-variant:2s3z:*) echo 15900 ;; item8-variant:3s5z:*) echo 10900 ;; item8-variant:5m_vs_6m:*) echo 19100 ;;
    item3-k:2s3z:*:3) echo 10900 ;; item3-k:2s3z:*:4) echo 8300 ;; item3-k:2s3z:*:5) echo 6700 ;;
    item3-k:3s5z:*:3) echo 8000 ;; item3-k:3s5z:*:4) echo 6400 ;; item3-k:3s5z:*:5) echo 5300 ;;
    item3-k:5m_vs_6m:*:3) echo 13200 ;; item3-k:5m_vs_6m:*:4) echo 10100 ;; item3-k:5m_vs_6m:*:5) echo 8200 ;;
    item4-*:*:facmac:*) echo 143 ;; item4-*:*:refacmac:3) echo 50 ;; item4-*:*:refacmac:4) echo 38 ;;
    item4-*:*:refacmac:5) echo 31 ;; item4-*:*:refacmac:*) echo 71 ;;
    item4-*:*:maddpg:*) echo 175 ;; item4-*:*:remaddpg:*) echo 95 ;;
    maddpg-policy:*:maddpg:*) echo 305 ;; maddpg-policy:*:remaddpg:*) echo 192 ;;  # item4-maddpg's Zen 5 rates
    levelstep-hc-*) echo 129 ;;  # ReFACMAC K = 2 on Walker2d-2x3 (item4-fig4, Zen 5), the same networks
    # fig3-smax: the long runs' own rates on an idle Zen 5 (docs/results.md#compute, 2026-12-25 12:49-12:59;
    # the plan's 10240-step runs had given 460 / 207 / 725 / 375)
    fig3-smax:3s5z_vs_3s6z:facmac:*) echo 650 ;; fig3-smax:3s5z_vs_3s6z:refacmac:*) echo 440 ;;
    fig3-smax:6h_vs_8z:facmac:*) echo 850 ;; fig3-smax:6h_vs_8z:refacmac:*) echo 456 ;;
    *) echo 10000 ;;
  esac
}

# One job per line: ARM MAP ALGO K SEED STEPS EVAL_EPISODES EXTRA_FLAGS... (MAP is a SMAX map, or
# a whole FAMILY:TASK such as mujoco:Ant-2x4)
# Seed-major order, so that partial results are balanced across maps and algorithms.
jobs_of() {
  local arm=$1 s m a
  case "$arm" in
    item1-paper)
      for s in 0 1 2; do for m in 3s5z 2s3z 5m_vs_6m; do for a in remappo mappo; do
        echo "$arm $m $a 0 $s 1e7 512"
      done; done; done
      for m in 3s5z 2s3z 5m_vs_6m; do echo "$arm $m ippo 0 0 1e7 512"; done ;;
    item1-recipe)
      for s in 0 1 2; do for m in 3s5z 2s3z 5m_vs_6m; do for a in remappo mappo; do
        echo "$arm $m $a 0 $s 1e7 512 --epochs 4 --minibatches 32 --lr 2e-3 --critic-lr 2e-3 --ent-coef 0"
      done; done; done ;;
    item2-27m)
      for s in 0 1; do for a in remappo mappo; do
        echo "$arm 27m_vs_30m $a 0 $s 2e6 128"
      done; done ;;
    item8-variant)
      m=$(pick_map STUDY_VARIANT_MAP worst)
      for s in 0 1 2; do echo "$arm $m remappo 0 $s 1e7 512 --ratio-clip self --factor-clip 0.2"; done ;;
    item3-k)
      m=$(pick_map STUDY_K_MAP largest)
      for s in 0 1 2; do for k in 3 4 5; do echo "$arm $m remappo $k $s 1e7 512"; done; done ;;
    item4-fig4)  # HalfCheetah-2x3 for 3e5 steps (its runs exist); the other three tasks for 1e5
      for s in 0 1 2; do for t in HalfCheetah-2x3 Ant-2x4 Walker2d-2x3 Hopper-3x1; do for a in refacmac facmac; do
        n=1e5; [ "$t" = HalfCheetah-2x3 ] && n=3e5
        echo "$arm mujoco:$t $a 0 $s $n 10 --config $here/examples/train/hc2x3_$a.json"
      done; done; done ;;
    item1-baselines)
      for s in 0 1 2; do for m in 3s5z 2s3z 5m_vs_6m; do echo "$arm $m happo 0 $s 1e7 512"; done; done
      # IPPO's seeds 1-2 (its seed 0 is item1-paper's), so that IPPO gets an interval too.
      for s in 1 2; do for m in 3s5z 2s3z 5m_vs_6m; do echo "$arm $m ippo 0 $s 1e7 512"; done; done ;;
    item8-27m)
      for s in 0 1; do echo "$arm 27m_vs_30m remappo 0 $s 2e6 128 --ratio-clip self --factor-clip 0.2"; done ;;
    item4-k)  # 1e5 steps (the cut is explained in docs/results.md#compute); seed 0 first, then 1-2
      for s in 0 1 2; do for k in 3 4 5; do
        echo "$arm mujoco:HalfCheetah-2x3 refacmac $k $s 1e5 10 --config $here/examples/train/hc2x3_refacmac.json"
      done; done ;;
    row2-5seeds)
      for s in 3 4; do for m in 3s5z 2s3z 5m_vs_6m; do for a in remappo mappo; do
        echo "$arm $m $a 0 $s 1e7 512"
      done; done; done ;;
    row5-1e7)
      for s in 0 1; do for a in remappo mappo; do echo "$arm 27m_vs_30m $a 0 $s 1e7 128"; done; done ;;
    maddpg-policy)  # row 10c with the others' current policy actions: recursion is the only difference
      for s in 0 1 2; do for a in remaddpg maddpg; do
        echo "$arm mujoco:HalfCheetah-2x3 $a 0 $s 1e5 10 --config $here/examples/train/hc2x3_facmac.json --maddpg-others policy"
      done; done ;;
    levelstep-hc-1e-2|levelstep-hc-3e-2)  # eq. 2's level step at eta_look = the arm's suffix, row 10's budget
      for s in 0 1 2; do
        echo "$arm mujoco:HalfCheetah-2x3 refacmac 0 $s 3e5 10 --config $here/examples/train/hc2x3_refacmac.json --level-step gradient --level-lr ${arm#levelstep-hc-}"
      done ;;
    fig3-smax)  # the paper's Figure 3 on SMAX, recurrent agents, the paper's SMAC settings, 1e6 of the
                # paper's 2e6 steps (the cut: docs/results.md#compute); a checkpoint every 100 updates,
                # not 10: each boundary cuts the copies' episodes, and each checkpoint holds the buffer
      for s in 0 1 2; do for m in 3s5z_vs_3s6z 6h_vs_8z; do for a in refacmac facmac; do
        echo "$arm $m $a 0 $s 1e6 32 --config $here/examples/train/smax_${a}_paper.json --recurrent true --checkpoint-every 100"
      done; done; done ;;
    item4-maddpg)
      for s in 0 1 2; do for a in remaddpg maddpg; do
        echo "$arm mujoco:HalfCheetah-2x3 $a 0 $s 1e5 10 --config $here/examples/train/hc2x3_facmac.json"
      done; done ;;
    *) echo "study.sh: unknown arm '$arm' (known: $all_arms)" >&2; exit 2 ;;
  esac
}

all_arms="item1-paper item2-27m item8-variant item3-k item1-recipe item4-fig4 item4-maddpg item4-k item8-27m item1-baselines row2-5seeds row5-1e7 maddpg-policy levelstep-hc-1e-2 levelstep-hc-3e-2 fig3-smax"

env_of() { case "$1" in *:*) echo "$1" ;; *) echo "smax:$1" ;; esac; }  # MAP -> FAMILY:TASK

# The map of item3-k / item8-variant: $1 names the override variable, $2 the pick criterion.
pick_map() {
  local v=${!1:-}
  if [ -n "$v" ]; then echo "$v"; return; fi
  local py=/usr/bin/python3
  [ -x "$py" ] || py=python3
  "$py" "$here/tools/study.py" pick "$runs/item1-paper" --criterion "$2" 2>/dev/null ||
    { echo "study.sh: no finished item1-paper runs to pick the map from; set $1" >&2; echo "pending"; }
}

run_dir() {  # arm map algo k seed [job flags] (as remarl-train names it: <out>/<family>-<task>/<label>/seed-<seed>)
  local label=$3 env
  [ "$4" != 0 ] && label="$3-k$4"
  case " ${*:6} " in *" --recurrent true "*) label="$label-rnn" ;; esac   # remarl-train's run_label
  env=$(env_of "$2")
  echo "$runs/$1/${env//:/-}/$label/seed-$5"
}

state_of() {  # run dir -> done | partial | todo
  # done: its metrics reached the budget (a finished run restored from docs/results/ has no
  # checkpoint, and needs none); partial: a killed run's checkpoint is there to resume.
  local d=$1 steps=$2 last
  last=$(tail -n 1 "$d/metrics.csv" 2>/dev/null | cut -d, -f1)
  if [ -n "$last" ] && [ "$last" -eq "$last" ] 2>/dev/null && [ "$last" -ge "$(printf '%.0f' "$steps")" ]; then
    echo done
  elif [ -f "$d/checkpoints/latest.ckpt" ]; then
    echo partial
  else
    echo todo
  fi
}

ensure_bin() {  # arm -> its pinned binary
  local bin=$runs/$1/bin/remarl-train
  if [ ! -x "$bin" ]; then
    local src=${STUDY_BIN:-}
    if [ -z "$src" ]; then
      cmake -S "$here" -B "$here/build/study" -DCMAKE_BUILD_TYPE=Release -DREMARL_BUILD_TESTS=OFF \
        -DREMARL_BUILD_BENCHMARKS=OFF -DREMARL_WITH_MPI=OFF >/dev/null   # MuJoCo on when installed
      cmake --build "$here/build/study" -j 2 --target remarl-train >&2
      src=$here/build/study/examples/train/remarl-train
    fi
    mkdir -p "$runs/$1/bin"
    cp "$src" "$bin"
  fi
  echo "$bin"
}

pid_add() { [ -n "$pids" ] && flock "$pids.lock" sh -c "echo $1 >> '$pids'"; return 0; }
pid_del() {
  [ -n "$pids" ] || return 0
  flock "$pids.lock" sh -c "grep -vx '$1' '$pids' > '$pids.tmp' || true; mv '$pids.tmp' '$pids'"
}

# Drop PIDs of runs that are gone (a killed `run` leaves its lines), so nobody signals a reused PID.
pid_prune() {
  [ -n "$pids" ] && [ -f "$pids" ] || return 0
  flock "$pids.lock" sh -c "for p in \$(cat '$pids'); do
      case \$(readlink /proc/\$p/exe 2>/dev/null) in *remarl-train*) echo \$p ;; esac
    done > '$pids.tmp'; mv '$pids.tmp' '$pids'"
}

# Run a trainer so that it yields the cores to other work. `nice -n 19` alone does not on kernels
# with autogroup scheduling (/proc/sys/kernel/sched_autogroup_enabled = 1, as on this project's
# Debian VMs): the scheduler first shares the cores fairly between sessions, whatever the nice
# values inside them, so a build in another shell got only its session's share. So the trainer
# gets a session (hence an autogroup) of its own, whose nice is set to 19 as well where the kernel
# has autogroups (elsewhere the write fails quietly and nice -n 19 does the job). $! stays the
# trainer's PID: the function runs in the background subshell, which execs setsid; setsid does
# not fork (a background job of a script is not a process-group leader); sh and nice exec too.
yielding() {  # (always called with &: the exec replaces the background subshell)
  # (the kernel lets an unprivileged user write the autogroup nice only once per 100 ms: retry)
  exec setsid sh -c 'for _ in 1 2 3 4 5; do echo 19 2>/dev/null > /proc/self/autogroup && break; sleep 0.2; done
                exec nice -n 19 "$0" "$@"' "$@"
}

# Runs that need more than half of this machine's memory at a checkpoint (docs/results.md#compute:
# a recurrent smax:3s5z_vs_3s6z run holds 6-7 GB, and writing its 3-4 GB checkpoint copies the
# buffer once more): two of them side by side were killed by the kernel on 23 GiB, so `run`
# never starts one while another is training (the lock $runs/.heavy.lock; an orphaned trainer
# of an earlier `run` still holds it, and the next heavy job waits for it).
heavy() { case "$1:$2" in fig3-smax:3s5z_vs_3s6z) return 0 ;; esac; return 1; }

# Job lines on stdin -> $jobs_n workers that each take the first line they may run (a heavy one
# only while no other heavy one runs), in order, until none is left.
pool() {
  local q
  q=$(mktemp "${TMPDIR:-/tmp}/study-queue.XXXXXX")
  cat > "$q"
  local w
  for w in $(seq "$jobs_n"); do worker "$q" & done
  wait
  rm -f "$q" "$q.lock"
}
take() {  # queue -> prints and removes the first line this worker may run; fails when none is
  local q=$1 n=0 found="" l
  exec 7>"$q.lock"
  flock 7
  while IFS= read -r l; do
    n=$((n + 1))
    # shellcheck disable=SC2086
    set -- $l
    if heavy "$1" "$2"; then flock -n 8 || continue; fi   # held on fd 8 for the whole job
    found=$n
    break
  done < "$q"
  [ -n "$found" ] && { sed -n "${found}p" "$q"; sed -i "${found}d" "$q"; }
  exec 7>&-
  [ -n "$found" ]
}
worker() {
  local q=$1 line
  mkdir -p "$runs"
  exec 8>"$runs/.heavy.lock"
  while [ -s "$q" ]; do
    if line=$(take "$q"); then
      # shellcheck disable=SC2086
      set -- $line
      heavy "$1" "$2" || flock -u 8   # (a wait below may have left it held)
      # shellcheck disable=SC2086
      bash "$self" _job $line || true   # (its trainer inherits fd 8: an orphan keeps a heavy lock)
      flock -u 8
    else
      flock 8   # only heavy jobs are left and one runs: wait for it, then look again
    fi
  done
}

# One job (called by `run`'s workers).
job() {
  local arm=$1 map=$2 algo=$3 k=$4 seed=$5 steps=$6 eps=$7
  shift 7
  [ "$map" = pending ] && return 0
  local bin d st
  bin=$(ensure_bin "$arm")
  d=$(run_dir "$arm" "$map" "$algo" "$k" "$seed" "$@")
  mkdir -p "$(dirname "$d")"
  # One trainer per run directory, even across `run` invocations: the lock's descriptor is
  # inherited by remarl-train, so it is held until the run exits.
  exec 9>"$d.lock"
  flock -n 9 || { echo "study.sh: $d is being trained by another process; skipped" >&2; return 0; }
  st=$(state_of "$d" "$steps")
  [ "$st" = done ] && return 0   # (resuming a finished run would do nothing either)
  mkdir -p "$runs/$arm/logs"
  local log="$runs/$arm/logs/$map-$algo-k$k-seed$seed.log"
  if [ "$st" = partial ]; then
    yielding "$bin" --resume "$d" --threads 1 --progress plain >>"$log" 2>&1 &
  else
    rm -rf "$d"   # a run killed before its first checkpoint: start it again
    yielding "$bin" --algo "$algo" --k "$k" --env "$(env_of "$map")" --steps "$steps" --seeds "$seed" \
      --eval-episodes "$eps" --threads 1 --progress plain --out "$runs/$arm" "$@" >>"$log" 2>&1 &
  fi
  local pid=$!
  # The trainer has a session of its own: a Ctrl-C of `run` must still stop it.
  trap 'kill "$pid" 2>/dev/null' INT TERM HUP
  pid_add "$pid"
  local rc=0
  wait "$pid" || rc=$?
  pid_del "$pid"
  echo "study.sh: $arm $map $algo k=$k seed $seed exited with $rc ($(date -u +%FT%TZ))" >>"$log"
  # A finished run keeps latest.ckpt (to extend it) but not previous.ckpt: an off-policy
  # checkpoint holds the replay buffer (up to 4 GB on fig3-smax), and 12 runs' pairs would not
  # fit the disk.
  [ "$(state_of "$d" "$steps")" = done ] && rm -f "$d/checkpoints/previous.ckpt"
  return 0
}

cmd=${1:-list}
shift || true
arms=${*:-$all_arms}
case "$cmd" in
  list)
    total=0
    for arm in $arms; do
      while read -r a m al k s st ep rest; do
        steps=$(printf '%.0f' "$st")
        secs=$(( steps / $(sps "$a" "$m" "$al" "$k") ))
        total=$(( total + secs ))
        printf '%-13s %-11s %-8s k=%s seed %s %s steps ~%5d s  %s\n' "$a" "$m" "$al" "$k" "$s" "$st" \
          "$secs" "$(state_of "$(run_dir "$a" "$m" "$al" "$k" "$s" $rest)" "$st")"
      done < <(jobs_of "$arm")
    done
    echo "estimated compute: $(( total / 3600 )) core-hours $(( total % 3600 / 60 )) min; wall with $jobs_n at a time: about $(( total / jobs_n / 60 )) min"
    ;;
  run)
    pid_prune
    # The jobs of consecutive arms share one pool, so that no core idles at the end of an arm while
    # the next one waits; item3-k and item8-variant start after every arm before them has finished,
    # since they pick their map from item1-paper's finished runs (jobs_of runs when a batch starts).
    batch=""
    run_batch() {
      [ -n "$batch" ] || return 0
      for a in $batch; do jobs_of "$a"; done | pool
      batch=""
    }
    for arm in $arms; do
      case "$arm" in item3-k|item8-variant) run_batch ;; esac
      batch="$batch $arm"
    done
    run_batch
    ;;
  _job) job "$@" ;;
  plot)
    py=/usr/bin/python3
    [ -x "$py" ] || py=python3
    mkdir -p "$figs"
    for arm in $arms; do
      [ -d "$runs/$arm" ] || continue
      case "$arm" in
        item4-*|maddpg-policy|levelstep-hc-*)
          # MuJoCo: the test return; item4-k and the level-step arms beside item4-fig4's K = 1, 2
          # (its HalfCheetah-2x3 runs: `restore item4-fig4`), maddpg-policy beside item4-maddpg's
          base=facmac; case "$arm" in item4-maddpg|maddpg-policy) base=maddpg ;; esac
          extra=""
          case "$arm" in item4-k|levelstep-hc-*) [ -d "$runs/item4-fig4" ] && extra="$runs/item4-fig4" ;; esac
          [ "$arm" = maddpg-policy ] && [ -d "$runs/item4-maddpg" ] && extra="$runs/item4-maddpg"
          # shellcheck disable=SC2086
          "$py" "$here/tools/study.py" report "$runs/$arm" $extra --y eval_return --baseline "$base" \
            --out "$figs/$arm"
          continue ;;
      esac
      "$py" "$here/tools/study.py" report "$runs/$arm" --out "$figs/$arm"
      # How soon each group first wins 99 % of its evaluations (results.md row 4).
      "$py" "$here/tools/study.py" reach "$runs/$arm" --threshold 0.99 --out "$figs/$arm" >/dev/null
      # Items 3 and 8 against item 1's runs (K = 1 and 2, eq. 8's clip) on the same maps.
      case "$arm" in
        item3-k) [ -d "$runs/item1-paper" ] &&
          "$py" "$here/tools/study.py" report "$runs/item1-paper" "$runs/$arm" --out "$figs/$arm-with-item1" ;;
        item8-variant) [ -d "$runs/item1-paper" ] &&
          "$py" "$here/tools/study.py" report "$runs/item1-paper" "$runs/$arm" --baseline "ReMAPPO (K=2)" \
            --out "$figs/$arm-with-item1" ;;
        item1-baselines) [ -d "$runs/item1-paper" ] &&
          "$py" "$here/tools/study.py" report "$runs/item1-paper" "$runs/$arm" --baseline mappo \
            --out "$figs/$arm-with-item1" ;;
        row2-5seeds) [ -d "$runs/item1-paper" ] &&
          "$py" "$here/tools/study.py" report "$runs/item1-paper" "$runs/$arm" --out "$figs/$arm-with-item1" ;;
        item8-27m) [ -d "$runs/item2-27m" ] &&
          "$py" "$here/tools/study.py" report "$runs/item2-27m" "$runs/$arm" --out "$figs/$arm-with-item2" ;;
      esac
      # The joint ratio's health (issue 15 item 2), where the arm's runs log it.
      for col in clip_frac_1 clip_frac_2 no_grad_frac_1 no_grad_frac_2 max_abs_log_factor_2 nonfinite; do
        if grep -qs "$col" "$runs/$arm"/*/*/seed-*/metrics.csv; then
          "$py" "$here/tools/study.py" report "$runs/$arm" --y "$col" --out "$figs/$arm-$col" >/dev/null
        fi
      done
    done
    ;;
  collect)
    py=/usr/bin/python3
    [ -x "$py" ] || py=python3
    for arm in $arms; do
      [ -d "$runs/$arm" ] || continue
      ex=()
      [ "$arm" = item4-fig4 ] && ex=(--exclude mujoco-HalfCheetah-2x3)  # committed as offpolicy/runs
      "$py" "$here/tools/study.py" collect "$runs/$arm" --into "$results/$arm/runs" "${ex[@]}"
    done
    ;;
  restore)
    # A committed run goes back only where $STUDY_RUNS has no run of its own (finished or not).
    restore_one() {  # committed run dir -> run dir
      [ -f "$2/metrics.csv" ] && return 0
      mkdir -p "$2" && cp "$1/config.json" "$1/metrics.csv" "$2/" && n=$((n + 1))
    }
    for arm in $arms; do
      n=0
      if [ -d "$results/$arm/runs" ]; then
        while read -r m; do
          d=$(dirname "$m")
          restore_one "$d" "$runs/$arm/${d#"$results/$arm/runs/"}"
        done < <(find "$results/$arm/runs" -name metrics.csv | sort)
      fi
      if [ "$arm" = item4-fig4 ]; then
        for d in "$results"/offpolicy/runs/{facmac,refacmac}/seed-*; do
          [ -f "$d/metrics.csv" ] &&
            restore_one "$d" "$runs/$arm/mujoco-HalfCheetah-2x3/${d#"$results/offpolicy/runs/"}"
        done
      fi
      echo "study.sh: restored $n finished run(s) of $arm into $runs/$arm"
    done
    ;;
  all)
    bash "$0" run && bash "$0" plot ;;
  *) echo "usage: study.sh list|run|plot|all|collect|restore [ARM...]" >&2; exit 2 ;;
esac
