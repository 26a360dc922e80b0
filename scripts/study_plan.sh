#!/usr/bin/env bash
# The second study's remaining runs (issue 9), in priority order, as two queues for a 2-core machine:
#
#   bash scripts/study_plan.sh           # prints the plan
#   bash scripts/study_plan.sh run       # runs it (two queues side by side; resumable: rerun to continue)
#   bash scripts/study_plan.sh start     # `run` in the background, past the terminal's end (logs/study_plan_*.log)
#   bash scripts/study_plan.sh stop      # SIGTERM to all of it: every training writes last.pt at its step and stops
#   bash scripts/study_plan.sh images    # the image variant: 120x160 episodes, then its rows (seed 0) as two queues
#   bash scripts/study_plan.sh figures   # figures/study.md (with the verdict's row differences), curves, bars
#   bash scripts/study_plan.sh status    # each row done / evaluating / training / stopped / queued, then `maeact status --active`
#
# Done so far (results/cpu-study-2/README.md): the D 256 core rows, 3 training seeds each; the teacher-selection
# screen; the 12000-step rows of unified ACT, MAE-ACT U+K+H and separate ACT, 3 seeds each, every last.pt
# evaluated; MAE-ACT U and U+H at 12000 steps, 3 seeds each; the free-bits screen of MAE-ACT, the presence and
# PCGrad screens of unified ACT, the D 128 rows (seed 0) and the stable-training ablation of separate insertion.
# A row whose results are already in results/cpu-study-2 is skipped, on a fresh machine too (study_row.sh;
# FORCE=1 reruns it); an interrupted row continues training from last.pt and evaluation from its episode journal.
# Done 2026-12-17: the unified twin of the stable-training ablation (seeds 0, 1: 0.53, 0.01), the MAE-ACT
# presence screen (seeds 0, 1, 2: 0.69, 0.40, 0.18) and D 128 seeds 1-2 (the goal's 3 seeds); since then the
# twin's third seed and the MAE-ACT PCGrad screen; 2026-12-24 presence flags at 12000 steps, seeds 0 and 1 side by
# side (~1.3-2 s a step each on one core of a 2-core AVX2 EPYC, four launches over four sessions; the D 256 rows
# in fp32 as the rows they are compared with: bf16 would be 1.6x faster a step on a CPU with AMX/AVX512-BF16 and
# learns the same, results/fastpath-state, but an AVX2-only CPU emulates it, ~5x slower). Next: their
# evaluations (~80 min for best_success.pt, ~40 min for last.pt, per seed, there; resumable), then the image
# variant's four rows (seed 0; an estimated ~7 h a separate and ~14 h a unified row there), one queue per core;
# then presence flags' third seed and, in queue B, the screen of ACT (Unified) + task heads at 12000 steps (MAE-ACT
# U+H keeps insertion and U does not: do the heads do it without the mixture queries?).
# Done 2026-12-24 on a 2-core Zen 5 (bf16 + channels-last): the image variant's four rows (seed 0), results in
# results/cpu-study-2/README.md. Left: MAE-ACT images' last.pt, presence flags' third seed, the ACT + H screen.
# Every row also evaluates last.pt when the selection picked an earlier step (ALSO_LAST=1).
set -euo pipefail
cd "$(dirname "$0")/.."
LOGS=${LOGS:-logs}  # the queues' logs, the plan lock and its process group (tests point it elsewhere)
export ALSO_LAST=1
ALREADY_RUNNING="the study plan is already running (bash scripts/study_plan.sh status shows it)"
held() { [ -e "$1" ] && ! flock -n "$1" true 2> /dev/null; }  # a live process holds the lock on this file or folder
hold_plan_lock() {  # one running plan: a second `run` or `images` would start every row's training twice
  mkdir -p "$LOGS"
  exec 8> "$LOGS/.study_plan.lock"  # inherited by the queues and their jobs: held while any of them runs
  flock -n 8 || { echo "$ALREADY_RUNNING" >&2; exit 2; }
  # `stop` signals the plan's process group, so it is recorded only when the plan leads one (as `start` makes it;
  # a plain `... &` from a script shares its caller's group, which `stop` must not kill)
  if [ "$(ps -o pgid= -p $$ | tr -d ' ')" = "$$" ]; then echo $$ > "$LOGS/.study_plan.pid"; else rm -f "$LOGS/.study_plan.pid"; fi
}
plan_running() { held "$LOGS/.study_plan.lock"; }
if [ "${1:-}" = start ]; then  # earlier logs are kept as .prev<N>, N the first number no log has yet
  plan_running && { echo "$ALREADY_RUNNING" >&2; exit 2; }
  mkdir -p "$LOGS"
  n=1
  while compgen -G "$LOGS/study_plan_*.log.prev$n" > /dev/null || { [ "$n" = 1 ] && compgen -G "$LOGS/study_plan_*.log.prev" > /dev/null; }; do
    n=$((n + 1))
  done
  for log in "$LOGS"/study_plan_{run,a,b}.log; do
    if [ -f "$log" ]; then mv "$log" "$log.prev$n"; fi
  done
  # its own session: a terminal's Ctrl-C or hang-up does not reach it, and `stop` signals the whole group
  rm -f "$LOGS/.study_plan.pid"
  setsid nohup bash scripts/study_plan.sh run > "$LOGS/study_plan_run.log" 2>&1 < /dev/null &
  for _ in $(seq 50); do [ -s "$LOGS/.study_plan.pid" ] && break; sleep 0.1; done  # written once it holds the lock
  echo "study plan started (process group $(cat "$LOGS/.study_plan.pid" 2>/dev/null || echo "$!"); $LOGS/study_plan_{run,a,b}.log, earlier ones *.prev$n)"
  echo "watch: bash scripts/study_plan.sh status    stop: bash scripts/study_plan.sh stop"
  exit 0
fi
if [ "${1:-}" = stop ]; then  # the queues die at once; each training finishes its step and writes last.pt there
  plan_running || { echo "the study plan is not running"; exit 0; }
  group=$(cat "$LOGS/.study_plan.pid" 2>/dev/null || true)
  if [ -z "$group" ] || ! kill -0 -- "-$group" 2>/dev/null; then
    echo "the study plan runs but does not lead a process group (not started by 'start'): stop it with" \
      "kill -TERM -- -<its process group> (ps -o pgid= -p <pid of study_plan.sh run>)" >&2
    exit 2
  fi
  kill -TERM -- "-$group"
  echo "sent SIGTERM to the study plan (process group $group): trainings write last.pt at their step and stop;" \
    "bash scripts/study_plan.sh start resumes"
  exit 0
fi
case "${1:-}" in run | images) hold_plan_lock ;; esac
# The D 128 rows' seed 0 ran in bf16 (train.amp=true, which learns the same for state rows, results/fastpath-state);
# their other seeds do too where bf16 is native, and in fp32 where a CPU would only emulate it (~5x slower).
native_bf16="from maeact.fastpath import cpu_has_native_bf16 as n; print(str(n()).lower())"
D128_AMP=train.amp=auto  # `status` and `figures` name rows by recipe and seed only (no torch import)
case "${1:-}" in status | figures) ;; *) D128_AMP=train.amp=$(.venv/bin/python -c "$native_bf16") ;; esac
# The image variant (seed 0), each queue's separate row first: a unified row needs both tasks' episodes, which
# `collect-images` (scripts/collect_images.sh, locked) collects for both queues before either queue's first row;
# `collect-state` (scripts/collect_state.sh) likewise the state-only episodes, before the state rows still to run.
IMAGES_A=("study/act_separate_insertion_images 0" "study/act_unified_images 0")
IMAGES_B=("study/act_separate_transfer_cube_images 0" "study/mae_act_ukh_images 0")
QUEUE_A=(
  "study/mae_act_uh_d256_long 2" "study/act_separate_insertion_d256_unstable 2"  # skipped once their results exist
  "study/act_unified_d256_unstable 0" "study/act_unified_d256_unstable 1"                 # stable training
  # H1: the goal's 3 seeds at D 128, the short (separate) rows first
  "study/act_separate_insertion_d128 1 $D128_AMP" "study/act_separate_transfer_cube_d128 1 $D128_AMP"
  "study/act_unified_d128 1 $D128_AMP" "study/mae_act_ukh_d128 1 $D128_AMP"
  "study/mae_act_ukh_d256_presence 1"                                       # H4 for MAE-ACT: the third seed
  "study/mae_act_ukh_d256_pcgrad 0"                                                       # H3 for MAE-ACT
  "study/mae_act_ukh_d256_presence_long 1"                                          # H4 x H2 (seed 0: queue B)
  collect-images "${IMAGES_A[@]}"      # the image variant (seed 0) on both cores once presence seeds 0-1 are done
  collect-state                             # the state-only episodes, which a fresh machine lacks
  "study/mae_act_ukh_d256_presence_long 2"  # H4 x H2's third seed, after the image rows (which the issue asks
)                                          # for; this seed replicates a lever the verdict does not rest on)
QUEUE_B=(
  "study/mae_act_u_d256_long 2" "study/act_separate_insertion_d256_unstable 1"
  "study/mae_act_ukh_d256_presence 0" "study/mae_act_ukh_d256_presence 2"                 # H4 for MAE-ACT
  "study/act_separate_insertion_d128 2 $D128_AMP" "study/act_separate_transfer_cube_d128 2 $D128_AMP"
  "study/act_unified_d128 2 $D128_AMP" "study/mae_act_ukh_d128 2 $D128_AMP"
  "study/act_unified_d256_unstable 2"                                        # the third seed (0.53, 0.01 so far)
  "study/mae_act_ukh_d256_presence_long 0"   # H4 x H2: flags lift MAE-ACT at 3000 steps; do they at 12000 (~5 h)?
  collect-images "${IMAGES_B[@]}" collect-state
  "study/act_unified_h_d256_long 0"  # a screen: are the task heads alone (plain ACT + H) what keeps insertion?
)
figures() {  # the verdict's comparisons: each pair b - a with a bootstrap interval over seeds and episodes
  # (--pending: a pair whose row is still queued is listed as pending until that row has results)
  .venv/bin/python viz/study.py results/cpu-study-2 --out results/cpu-study-2/figures --pending \
    --compare act_separate_d256_long mae_act_ukh_d256_long --compare act_unified_d256_long mae_act_ukh_d256_long \
    --compare act_separate_d256_long act_unified_d256_long \
    --compare act_separate_d256_long@last mae_act_ukh_d256_long@last \
    --compare act_unified_d256_long@last mae_act_ukh_d256_long@last \
    --compare act_separate_d256 mae_act_ukh_d256 --compare act_unified_d256 mae_act_ukh_d256 \
    --compare mae_act_ukh_d256_long mae_act_uh_d256_long --compare mae_act_ukh_d256_long mae_act_u_d256_long \
    --compare act_unified_d256_long mae_act_u_d256_long --compare act_separate_d256_long mae_act_u_d256_long \
    --compare act_unified_d256_long@last mae_act_u_d256_long \
    --compare act_separate_d256_long mae_act_uh_d256_long --compare mae_act_u_d256_long mae_act_uh_d256_long \
    --compare act_separate_d128 act_separate_d256 --compare act_unified_d128 act_unified_d256 \
    --compare mae_act_ukh_d128 mae_act_ukh_d256 --compare act_separate_d128 act_unified_d128 \
    --compare act_separate_d128 mae_act_ukh_d128 --compare act_unified_d128 mae_act_ukh_d128 \
    --compare act_separate_d256 act_separate_d256_unstable \
    --compare act_unified_d256 act_unified_d256_unstable --compare mae_act_ukh_d256 mae_act_ukh_d256_presence \
    --compare act_separate_d256 mae_act_ukh_d256_presence \
    --compare mae_act_ukh_d256_long mae_act_ukh_d256_presence_long \
    --compare mae_act_ukh_d256_long@last mae_act_ukh_d256_presence_long@last \
    --compare act_separate_d256_long mae_act_ukh_d256_presence_long \
    --compare act_separate_images act_unified_images --compare act_separate_images mae_act_ukh_images \
    --compare act_unified_images mae_act_ukh_images \
    --compare act_unified_d256_long act_unified_h_d256_long --compare mae_act_uh_d256_long act_unified_h_d256_long \
    --compare act_separate_d256_long act_unified_h_d256_long
}
if [ "${1:-}" = figures ]; then figures; exit 0; fi
if [ "${1:-}" = images ]; then  # recipes/_base/study_images.yaml: where its episodes go and why 120x160
  bash scripts/collect_images.sh
  mkdir -p "$LOGS"
  bash scripts/study_queue.sh "${IMAGES_A[@]}" > "$LOGS/study_images_a.log" 2>&1 &
  bash scripts/study_queue.sh "${IMAGES_B[@]}" > "$LOGS/study_images_b.log" 2>&1 &
  wait
  figures
  exit 0
fi
if [ "${1:-}" = status ]; then  # each queue's rows: done, evaluating, training, stopped or queued
  OUT=${OUT:-results/cpu-study-2}; RUNS=${RUNS:-runs/cpu-study-2}  # as scripts/study_row.sh
  JOURNAL=episodes.journal.jsonl  # maeact/evaluation/progress.py's JOURNAL_NAME
  row_state() {  # row_state <recipe> <seed> [overrides]; the locks tell a live row from a stopped one
    local name=${1#*/} run dest folder
    run="$RUNS/$name/seed$2"; dest="$OUT/$name/seed$2"
    for folder in "$run/eval" "$run/eval_last"; do  # an episode journal without its eval.json
      if [ -f "$folder/$JOURNAL" ] && [ ! -f "$folder/eval.json" ]; then
        if held "$folder"; then echo "evaluating $1 $2"  # `maeact eval` locks its --out folder
        else echo "stopped    $1 $2  (evaluation interrupted: resumed from its journal when its queue reaches it)"; fi
        return
      fi
    done
    if [ -f "$dest/eval.json" ] && [ -f "$dest/timing.txt" ]; then echo "done       $1 $2"  # study_row.sh's test
    elif held "$run/.lock"; then echo "training   $1 $2"  # `maeact train` locks its run folder
    elif [ -d "$run" ]; then echo "stopped    $1 $2  (not training now: resumed from last.pt when its queue reaches it)"
    else echo "queued     $1 $2"; fi
  }
  for queue in A B; do
    declare -n items="QUEUE_$queue"
    echo "queue $queue:"
    for item in "${items[@]}"; do
      # shellcheck disable=SC2086
      [[ "$item" == collect-* ]] && echo "           $item" || { printf '  '; row_state $item; }
    done
  done
  if [ -d "$RUNS" ]; then echo; .venv/bin/maeact status "$RUNS" --active; fi
  exit 0
fi
if [ "${1:-}" != run ]; then
  printf 'queue A: %s\n' "${QUEUE_A[@]}"; printf 'queue B: %s\n' "${QUEUE_B[@]}"
  printf 'images A: %s\n' "${IMAGES_A[@]}"; printf 'images B: %s\n' "${IMAGES_B[@]}"; exit 0
fi
bash scripts/study_queue.sh "${QUEUE_A[@]}" > "$LOGS/study_plan_a.log" 2>&1 &
bash scripts/study_queue.sh "${QUEUE_B[@]}" > "$LOGS/study_plan_b.log" 2>&1 &
wait
figures
