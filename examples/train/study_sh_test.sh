#!/usr/bin/env bash
# Test of scripts/study.sh with a stand-in remarl-train: `list` states and estimates, `run`
# starting fresh runs, resuming partial ones with --resume, skipping finished ones, and the PID file.
# Usage: study_sh_test.sh path/to/scripts/study.sh SCRATCH_DIR
# SPDX-License-Identifier: MIT
set -euo pipefail
study=$1
scratch=$2
rm -rf "$scratch"
mkdir -p "$scratch"
cd "$scratch"
fail=0
check() { if ! eval "$1"; then echo "study_sh_test: FAILED: $2"; fail=1; fi; }

# The stand-in: records its arguments; a fresh run writes a finished run directory, a resume
# appends the missing final row. Its PID must be in the PID file while it runs.
cat > fake-train <<'FAKE'
#!/usr/bin/env bash
echo "$*" >> "$FAKE_LOG"
# study.sh writes the PID just after starting the run: allow it 5 s to appear.
for _ in $(seq 50); do grep -qsx "$$" "$FAKE_PIDS" && break; sleep 0.1; done
grep -qsx "$$" "$FAKE_PIDS" || echo "pid $$ not in the PID file" >> "$FAKE_LOG"
# It yields: nice 19, and (where the kernel has autogroups) an autogroup of its own at nice 19.
[ "$(nice)" = 19 ] || echo "niceness $(nice), not 19" >> "$FAKE_LOG"
if [ -n "$TEST_AUTOGROUP" ]; then
  ag=$(cat /proc/self/autogroup)
  case $ag in *" nice 19") ;; *) echo "autogroup '$ag' not at nice 19" >> "$FAKE_LOG" ;; esac
  [ "${ag%% *}" != "${TEST_AUTOGROUP%% *}" ] || echo "autogroup '$ag' shared with the caller" >> "$FAKE_LOG"
fi
if [ "$1" = --resume ]; then
  echo "10000000,1" >> "$2/metrics.csv"
  exit 0
fi
while [ $# -gt 0 ]; do
  case $1 in --algo) a=$2 ;; --k) k=$2 ;; --env) e=${2//:/-} ;; --seeds) s=$2 ;; --out) o=$2 ;; --steps) st=$2 ;; esac
  shift
done
label=$a; [ "$k" != 0 ] && label=$a-k$k
d=$o/$e/$label/seed-$s
mkdir -p "$d/checkpoints"
echo '{}' > "$d/config.json"; : > "$d/checkpoints/latest.ckpt"
printf 'env_steps,x\n0,0\n%.0f,1\n' "$st" > "$d/metrics.csv"
FAKE
chmod +x fake-train
export FAKE_LOG=$scratch/calls.log FAKE_PIDS=$scratch/pids STUDY_RUNS=runs STUDY_BIN=$scratch/fake-train
export STUDY_PIDS=$scratch/pids STUDY_K_MAP=2s3z STUDY_VARIANT_MAP=3s5z
# The autogroup checks only where the kernel has autogroups and lets us set one's nice (probed
# in a throwaway session, so that the test's own session keeps its priority).
TEST_AUTOGROUP=""
if setsid -w sh -c 'echo 19 2>/dev/null > /proc/self/autogroup' 2>/dev/null; then
  TEST_AUTOGROUP=$(cat /proc/self/autogroup)
else
  echo "study_sh_test: this kernel has no settable autogroups; their checks skipped"
fi
export TEST_AUTOGROUP
: > "$FAKE_LOG"

out=$(bash "$study" list item1-paper)
check '[ "$(grep -c "item1-paper" <<<"$out")" = 21 ]' "21 item1-paper jobs (3 maps x 2 algorithms x 3 seeds + 3 IPPO)"
check 'grep -q "estimated compute: 3 core-hours" <<<"$out"' "item1-paper estimate: $out"
# A partial run (checkpoint, not at its budget) and a finished one, made by hand.
p=runs/item1-paper/smax-2s3z/mappo/seed-1
mkdir -p $p/checkpoints && : > $p/checkpoints/latest.ckpt && echo '{}' > $p/config.json && printf 'env_steps,x\n0,0\n500000,1\n' > $p/metrics.csv
f=runs/item1-paper/smax-3s5z/remappo/seed-0
mkdir -p $f/checkpoints && : > $f/checkpoints/latest.ckpt && echo '{}' > $f/config.json && printf 'env_steps,x\n0,0\n10002432,1\n' > $f/metrics.csv
out=$(bash "$study" list item1-paper)
check 'grep -q "2s3z  *mappo  *k=0 seed 1 .*partial" <<<"$out"' "partial state"
check 'grep -q "3s5z  *remappo  *k=0 seed 0 .*done" <<<"$out"' "done state"
check 'grep -q "5m_vs_6m  *ippo .*todo" <<<"$out"' "todo state"

bash "$study" run item1-paper item8-variant
check '[ "$(grep -c -- "--resume" calls.log)" = 1 ]' "one resume"
check 'grep -q -- "--resume runs/item1-paper/smax-2s3z/mappo/seed-1 --threads 1" calls.log' "the partial run resumed"
check '! grep -q -- "--algo remappo --k 0 --env smax:3s5z --steps 1e7 --seeds 0 .*--out runs/item1-paper" calls.log' "the finished run not started again"
check '[ "$(grep -c -- "--algo" calls.log)" = $((21 - 2 + 3)) ]' "19 fresh item1-paper runs and 3 variant runs"
check 'grep -q -- "--algo remappo --k 0 --env smax:3s5z --steps 1e7 --seeds 2 --eval-episodes 512 --threads 1 --progress plain --out runs/item8-variant --ratio-clip self --factor-clip 0.2" calls.log' "variant flags and map"
check '! grep -q "not in the PID file" calls.log' "every run's PID in the PID file while it runs"
check '! grep -q "not 19\|not at nice 19\|shared with the caller" calls.log' "every run yields (nice 19, its own autogroup at 19): $(grep "nice\|autogroup" calls.log | head -3)"
check '[ ! -s pids ]' "PID file empty afterwards"
check '[ -x runs/item1-paper/bin/remarl-train ] && [ -x runs/item8-variant/bin/remarl-train ]' "a pinned binary per arm"
out=$(bash "$study" list item1-paper item8-variant)
check '! grep -q "todo\|partial" <<<"$out"' "everything done after run: $out"
# A second run does nothing.
: > calls.log
bash "$study" run item1-paper
check '[ ! -s calls.log ]' "nothing to do the second time"

# The MuJoCo arms (issue 15 item 4): whole FAMILY:TASK names, the shipped configs, K in the label.
out=$(bash "$study" list item4-fig4 item4-k item4-maddpg)
check '[ "$(grep -c "^item4-fig4 " <<<"$out")" = 24 ]' "24 item4-fig4 jobs (4 tasks x 2 algorithms x 3 seeds)"
# A finished run restored from docs/results/ (metrics and config, no checkpoint) counts as done.
h=runs/item4-fig4/mujoco-HalfCheetah-2x3/facmac/seed-2
mkdir -p $h && echo '{}' > $h/config.json && printf 'env_steps,x\n0,0\n300000,1\n' > $h/metrics.csv
out=$(bash "$study" list item4-fig4 item4-k item4-maddpg)
check 'grep -q "mujoco:HalfCheetah-2x3 facmac *k=0 seed 2 3e5 steps .*done" <<<"$out"' "restored run done: $out"
check '[ "$(grep -c "^item4-k " <<<"$out")" = 9 ] && [ "$(grep -c "^item4-maddpg " <<<"$out")" = 6 ]' "item4-k, item4-maddpg jobs"
check '[ "$(grep -c "^item4-fig4 *mujoco:HalfCheetah-2x3 .* 3e5 steps" <<<"$out")" = 6 ] &&
       [ "$(grep -c "^item4-fig4 *mujoco:.* 1e5 steps" <<<"$out")" = 18 ]' "item4-fig4 budgets: HalfCheetah-2x3 3e5, the rest 1e5"
check 'grep -q "mujoco:Hopper-3x1 facmac .*todo" <<<"$out"' "a MuJoCo task by its full name: $out"
: > calls.log
bash "$study" run item4-k
check '[ "$(grep -c -- "--algo refacmac --k [345] --env mujoco:HalfCheetah-2x3 --steps 1e5 --seeds [012] " calls.log)" = 9 ]' "item4-k flags"
check 'grep -q -- "--out runs/item4-k --config .*examples/train/hc2x3_refacmac.json" calls.log' "the shipped config passed"
check '[ -f runs/item4-k/mujoco-HalfCheetah-2x3/refacmac-k4/seed-0/metrics.csv ]' "run directory named as remarl-train names it"
out=$(bash "$study" list item4-k)
check '! grep -q "todo\|partial" <<<"$out"' "item4-k done after run: $out"
out=$(bash "$study" list item8-27m)
check '[ "$(grep -c "^item8-27m *27m_vs_30m *remappo *k=0 seed [01] 2e6 steps" <<<"$out")" = 2 ]' "item8-27m jobs: $out"
out=$(bash "$study" list item1-baselines)
check '[ "$(grep -c "^item1-baselines *\(2s3z\|3s5z\|5m_vs_6m\) *happo *k=0 seed [012] 1e7 steps" <<<"$out")" = 9 ]' "item1-baselines jobs: $out"
check '[ "$(grep "^item1-baselines" <<<"$out" | head -n 3 | grep -c " seed 0 ")" = 3 ]' "item1-baselines: seed 0 first: $out"
check '[ "$(grep -c "^item1-baselines *\(2s3z\|3s5z\|5m_vs_6m\) *ippo *k=0 seed [12] 1e7 steps" <<<"$out")" = 6 ] && ! grep -q "ippo .*seed 0" <<<"$out"' "item1-baselines: IPPO seeds 1-2: $out"
# Issue 37's arms that run with today's code: row 2's maps to 5 seeds, row 5 at 1e7 steps.
out=$(bash "$study" list row2-5seeds row5-1e7)
check '[ "$(grep -c "^row2-5seeds *\(2s3z\|3s5z\|5m_vs_6m\) *\(mappo\|remappo\) *k=0 seed [34] 1e7 steps" <<<"$out")" = 12 ] &&
       [ "$(grep -c "^row2-5seeds" <<<"$out")" = 12 ]' "row2-5seeds: MAPPO and ReMAPPO seeds 3-4 on 3 maps: $out"
check '[ "$(grep -c "^row5-1e7 *27m_vs_30m *\(mappo\|remappo\) *k=0 seed [01] 1e7 steps" <<<"$out")" = 4 ] &&
       [ "$(grep -c "^row5-1e7" <<<"$out")" = 4 ]' "row5-1e7: 2 seeds each at 1e7: $out"
check 'grep -q "estimated compute: 6 core-hours 35 min" <<<"$out"' "issue 37 arms' estimate (docs/results.md#compute: 6.6): $out"
: > calls.log
bash "$study" run row5-1e7   # (row2-5seeds' jobs have item1-paper's form, whose run is checked above)
check '[ "$(grep -c -- "--algo \(mappo\|remappo\) --k 0 --env smax:27m_vs_30m --steps 1e7 --seeds [01] --eval-episodes 128 --threads 1 --progress plain --out runs/row5-1e7$" calls.log)" = 4 ]' "row5-1e7 flags: $(head -2 calls.log)"
# A TERM to `run`'s process group (what a kill of the group, or a Ctrl-C's INT, delivers) stops its
# trainers, although each runs in a session of its own.
printf '#!/bin/sh\necho $$ >> "$SLEEPER_PID"\nexec sleep 60\n' > sleeper && chmod +x sleeper
: > sleeper.pid
( STUDY_RUNS=runs-term STUDY_BIN=$scratch/sleeper STUDY_PIDS= SLEEPER_PID=$scratch/sleeper.pid \
    setsid bash "$study" run item1-baselines > /dev/null 2>&1 & echo $! > term.lead )
alive() { for p in $(cat sleeper.pid); do kill -0 "$p" 2>/dev/null && return 0; done; return 1; }
for _ in $(seq 50); do [ "$(wc -l < sleeper.pid)" = 2 ] && break; sleep 0.1; done
check '[ "$(wc -l < sleeper.pid)" = 2 ] && alive' "two trainers started under run (STUDY_JOBS = 2)"
kill -TERM -- "-$(cat term.lead)" 2>/dev/null || true
for _ in $(seq 50); do alive || break; sleep 0.1; done
check '! alive' "TERM to run's process group stopped both trainers"
kill $(cat sleeper.pid) 2>/dev/null || true
# collect / restore: the committed run data round trip (a new machine starts from the repository).
export STUDY_RESULTS=$scratch/results
out=$(bash "$study" collect item1-paper item4-k)
check '[ "$(find results/item1-paper/runs -name metrics.csv | wc -l)" = 21 ]' "collect: 21 finished item1-paper runs: $out"
check '[ "$(find results/item4-k/runs -name metrics.csv | wc -l)" = 9 ]' "collect: item4-k's runs"
check 'grep -q "\"out\": \"runs\"" results/item1-paper/runs/smax-2s3z/mappo/seed-0/config.json' "collected config's out"
check '[ ! -e results/item1-paper/runs/bin ] && [ ! -e results/item1-paper/runs/logs ]' "no binary or logs collected"
mkdir -p runs/item4-fig4/mujoco-Ant-2x4/facmac/seed-0 && echo '{}' > runs/item4-fig4/mujoco-Ant-2x4/facmac/seed-0/config.json &&
  printf 'env_steps,x\n0,0\n100000,1\n' > runs/item4-fig4/mujoco-Ant-2x4/facmac/seed-0/metrics.csv
bash "$study" collect item4-fig4 > /dev/null
check '[ -f results/item4-fig4/runs/mujoco-Ant-2x4/facmac/seed-0/metrics.csv ] &&
       [ ! -e results/item4-fig4/runs/mujoco-HalfCheetah-2x3 ]' "item4-fig4 collected without its HalfCheetah-2x3 runs"
# On a "new machine": an empty STUDY_RUNS, plus one partial run of its own that restore keeps.
mkdir -p results/offpolicy/runs/refacmac/seed-1 && echo '{}' > results/offpolicy/runs/refacmac/seed-1/config.json &&
  printf 'env_steps,x\n0,0\n300000,1\n' > results/offpolicy/runs/refacmac/seed-1/metrics.csv
export STUDY_RUNS=runs2
q=runs2/item1-paper/smax-2s3z/mappo/seed-1
mkdir -p $q/checkpoints && : > $q/checkpoints/latest.ckpt && printf 'env_steps,x\n0,0\n500000,1\n' > $q/metrics.csv
out=$(bash "$study" restore item1-paper item4-fig4)
check 'grep -q "restored 20 finished run(s) of item1-paper" <<<"$out" &&
       grep -q "restored 2 finished run(s) of item4-fig4" <<<"$out"' "restore counts: $out"
check 'grep -q "^500000,1" $q/metrics.csv' "restore leaves a run of this machine alone"
out=$(bash "$study" list item1-paper item4-fig4)
check '[ "$(grep -c " done" <<<"$out")" = 22 ] && grep -q "2s3z  *mappo  *k=0 seed 1 .*partial" <<<"$out" &&
       grep -q "HalfCheetah-2x3 refacmac k=0 seed 1 3e5 steps .*done" <<<"$out"' "restored runs are done: $out"

# Issue 37's off-policy arms: job counts, the flags that make them what they are, and the
# recurrent arm's run directories (remarl-train labels its runs facmac-rnn / refacmac-rnn).
out=$(bash "$study" list maddpg-policy levelstep-hc-1e-2 levelstep-hc-3e-2 fig3-smax)
check '[ "$(grep -c "^maddpg-policy " <<<"$out")" = 6 ] && [ "$(grep -c "^levelstep-hc-1e-2 " <<<"$out")" = 3 ] &&
       [ "$(grep -c "^levelstep-hc-3e-2 " <<<"$out")" = 3 ] && [ "$(grep -c "^fig3-smax " <<<"$out")" = 12 ]' "new arms' jobs: $out"
r=runs2/fig3-smax/smax-6h_vs_8z/refacmac-rnn/seed-1
mkdir -p $r/checkpoints && : > $r/checkpoints/latest.ckpt && printf 'env_steps,x\n0,0\n20000,1\n' > $r/metrics.csv
out=$(bash "$study" list fig3-smax)
check 'grep -q "6h_vs_8z  *refacmac  *k=0 seed 1 1e6 steps .*partial" <<<"$out" &&
       [ "$(grep -c "todo" <<<"$out")" = 11 ]' "fig3-smax finds its -rnn run directories: $out"
: > calls.log
bash "$study" run levelstep-hc-3e-2 maddpg-policy fig3-smax
check 'grep -q -- "--algo refacmac --k 0 --env mujoco:HalfCheetah-2x3 --steps 3e5 --seeds 2 .*--out runs2/levelstep-hc-3e-2 --config .*hc2x3_refacmac.json --level-step gradient --level-lr 3e-2$" calls.log' "level-step flags: $(head -2 calls.log)"
check '[ "$(grep -c -- "--maddpg-others policy$" calls.log)" = 6 ]' "maddpg-policy flags"
check '[ "$(grep -c -- "--env smax:\(3s5z_vs_3s6z\|6h_vs_8z\) --steps 1e6 .*smax_\(re\)\?facmac_paper.json --recurrent true --checkpoint-every 100$" calls.log)" = 11 ] &&
       grep -q -- "--resume runs2/fig3-smax/smax-6h_vs_8z/refacmac-rnn/seed-1 " calls.log' "fig3-smax flags (11 fresh, 1 resumed): $(grep smax calls.log | head -2)"
# Consecutive arms share the two slots: the next arm's first run starts as soon as a slot is free,
# not when the last run of the arm before it ends. Seed s sleeps (0.1 + 0.4 s²) seconds: levelstep-hc-3e-2's
# seeds 0 and 1 start at once, seed 2 at 0.1 s (it ends at 1.8 s), and levelstep-hc-1e-2's seed 0 at 0.5 s.
cat > timed <<'TIMED'
#!/usr/bin/env bash
s=""; lr=""
while [ $# -gt 0 ]; do case $1 in --seeds) s=$2 ;; --level-lr) lr=$2 ;; esac; shift; done
echo "start $lr $s" >> "$ORDER_LOG"
sleep "$(awk "BEGIN { print 0.1 + 0.4 * $s * $s }")"
echo "end $lr $s" >> "$ORDER_LOG"
TIMED
chmod +x timed
: > order.log
STUDY_RUNS=runs-order STUDY_BIN=$scratch/timed STUDY_PIDS= ORDER_LOG=$scratch/order.log \
  bash "$study" run levelstep-hc-3e-2 levelstep-hc-1e-2 > /dev/null 2>&1
check '[ "$(grep -c start order.log)" = 6 ] &&
       [ "$(grep -n "start 1e-2 0" order.log | cut -d: -f1)" -lt "$(grep -n "end 3e-2 2" order.log | cut -d: -f1)" ]' \
  "the next arm starts in a free slot before the arm before it has finished: $(tr '\n' ' ' < order.log)"

# Never two heavy runs at once (fig3-smax's smax:3s5z_vs_3s6z: two side by side were killed for
# memory), while light ones fill the other slot; a finished run keeps latest.ckpt, not previous.ckpt.
cat > mem <<'MEM'
#!/usr/bin/env bash
e=""; a=""; s=""; o=""; st=""; r=""
while [ $# -gt 0 ]; do case $1 in --env) e=${2//:/-} ;; --algo) a=$2 ;; --seeds) s=$2 ;; --out) o=$2 ;; --steps) st=$2 ;; --recurrent) r=-rnn ;; esac; shift; done
id=$e/$a/$s
echo "start $(date +%s.%N) $id" >> "$MEM_LOG"
case $e in *3s5z_vs_3s6z) sleep 0.3 ;; *) sleep 0.1 ;; esac
d=$o/$e/$a$r/seed-$s
mkdir -p "$d/checkpoints" && : > "$d/checkpoints/latest.ckpt" && : > "$d/checkpoints/previous.ckpt"
printf 'env_steps,x\n0,0\n%.0f,1\n' "$st" > "$d/metrics.csv"
echo "end $(date +%s.%N) $id" >> "$MEM_LOG"
MEM
chmod +x mem
most() {  # log -> the largest number of runs (heavy ones with $2 = heavy) running at one time
  sort -k2,2n "$1" | awk -v h="${2:-}" '{ if (h == "" || $3 ~ /3s5z_vs_3s6z/) { n += ($1 == "start") ? 1 : -1; if (n > m) m = n } } END { print m + 0 }'
}
# One pool run, STUDY_JOBS = 2, that starts while a heavy lock is held elsewhere (as by an orphaned
# trainer of an earlier run): this shell holds it (fd 5) until the ten light runs have ended, then
# lets go; the six heavy runs then run one at a time.
: > mem.log
mkdir -p runs-mem
exec 5> runs-mem/.heavy.lock
flock 5
STUDY_RUNS=runs-mem STUDY_BIN=$scratch/mem STUDY_PIDS= STUDY_JOBS=2 MEM_LOG=$scratch/mem.log \
  bash "$study" run fig3-smax row5-1e7 > /dev/null 2>&1 5>&- &
for _ in $(seq 300); do [ "$(grep -c "end .*\(6h_vs_8z\|27m_vs_30m\)" mem.log)" = 10 ] && break; sleep 0.1; done
check '[ "$(grep -c "start .*3s5z_vs_3s6z" mem.log)" = 0 ] && [ "$(grep -c "end .*\(6h_vs_8z\|27m_vs_30m\)" mem.log)" = 10 ]' \
  "heavy runs wait for a heavy lock held elsewhere, light ones run: $(grep start mem.log | cut -d' ' -f3 | tr '\n' ' ')"
flock -u 5
exec 5>&-
wait
# (that the pool runs jobs side by side is the free-slot check's above; here: never more than 2)
check '[ "$(grep -c start mem.log)" = 16 ] && [ "$(most mem.log heavy)" = 1 ] && [ "$(most mem.log)" -le 2 ]' \
  "16 runs, at most 2 at a time, one heavy at a time: $(grep -c start mem.log) runs, at most $(most mem.log) together, $(most mem.log heavy) heavy"
check '[ "$(find runs-mem -name latest.ckpt | wc -l)" = 16 ] && [ "$(find runs-mem -name previous.ckpt | wc -l)" = 0 ]' \
  "finished runs keep latest.ckpt and lose previous.ckpt: $(find runs-mem -name '*.ckpt' | wc -l) checkpoints"

[ "$fail" = 0 ] && echo "study_sh_test: all checks passed"
exit "$fail"
