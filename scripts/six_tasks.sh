#!/usr/bin/env bash
# The six-task study (issue 14) at mini scale: ACT separate on each task, ACT unified and MAE-ACT U+K+H on all six
# (recipes/mini/*_six: state-only, D 256, FF 1024, cosine + EMA, 3000 steps, selection rollouts), each from
# several training seeds, every cell 50 episodes x 2 evaluation seeds with and without temporal ensemble.
#
#   bash scripts/six_tasks.sh                                    # prints the plan
#   bash scripts/six_tasks.sh collect                            # 50 scripted episodes per task into data/
#   bash scripts/six_tasks.sh reuse                              # link the runs another study already made
#   bash scripts/six_tasks.sh row <recipe> <seed> [key=value ...]  # one row x training seed
#   bash scripts/six_tasks.sh run [seed ...]                     # collect, reuse, every row x seed (default 0 1)
#                                                                # as two queues side by side, then the figures
#   bash scripts/six_tasks.sh figures                            # study.md, curves, bars, confusion heat maps
#
# The tasks are the recipes' (the registry's), never named here. Every step is resumable: collect skips finished
# episodes, a row continues from its last.pt. A row's results (eval.json with the prototype's confusion matrix,
# table.md, config.yaml, the metrics CSVs, wall times) go to results/six-tasks/<row>/seed<k>/ (no checkpoints).
# A row x seed whose exact configuration another study already ran (REUSE_FROM, default results/cpu-study-2: the
# separate rows of its two tasks, a separate policy seeing only its own objects) is a symlink to that run, not a
# retraining (scripts/reuse_runs.py compares the recorded config.yaml); study_row.sh then skips it as done.
set -euo pipefail
SELF="$(cd "$(dirname "$0")" && pwd)/$(basename "$0")"
cd "$(dirname "$0")/.."
BIN=.venv/bin
OUT=${OUT:-results/six-tasks}
RUNS=${RUNS:-runs/six-tasks}
REUSE_FROM=${REUSE_FROM:-results/cpu-study-2}
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1  # one core per job; two jobs side by side on 2 cores

tasks() { $BIN/python -c "from maeact.config import load_recipe; print(*load_recipe('mini/act_unified_six').data.tasks)"; }

rows() {  # the study's recipes: one separate row per task, then the two unified ones
  local t
  for t in $(tasks); do echo "mini/act_separate_${t}_six"; done
  echo mini/act_unified_six; echo mini/mae_act_ukh_six
}

collect() {  # as the second study's data: 50 episodes per task, seeds 0-49, no rendering (state-only policies)
  # shellcheck disable=SC2046
  bash scripts/collect_state.sh $(tasks)
}

reuse() {  # every row's runs that another study made with the same configuration, linked into this study
  # shellcheck disable=SC2046
  $BIN/python scripts/reuse_runs.py $(rows) "$REUSE_FROM" --into "$OUT"
}

row() {  # one row x training seed: the second study's row script, into this study's folders
  OUT="$OUT" RUNS="$RUNS" COMMAND="bash scripts/six_tasks.sh row" bash scripts/study_row.sh "$@"
}

figures() {
  # the verdict's differences (per task and over the six, bootstrap over training seeds and episodes)
  $BIN/python viz/study.py "$OUT" --out "$OUT/figures" --pending \
    --compare act_unified_six mae_act_ukh_six --compare act_separate_six mae_act_ukh_six \
    --compare act_separate_six act_unified_six --compare act_unified_six act_unified_proto_six \
    --compare mae_act_ukh_six mae_act_ukh_detach_six --compare act_separate_six mae_act_ukh_detach_six \
    --compare mae_act_ukh_detach_six mae_act_ukh_objects_six --compare act_separate_six mae_act_ukh_objects_six \
    --compare mae_act_ukh_objects_six mae_act_ukh_start_six --compare mae_act_ukh_detach_six mae_act_ukh_start_six \
    --compare act_separate_six mae_act_ukh_start_six --compare mae_act_ukh_start_six mae_act_ukh_start_presence_six \
    --compare mae_act_ukh_detach_six mae_act_ukh_start_presence_six --compare act_separate_six mae_act_ukh_start_presence_six
  local report
  for report in "$OUT"/*/seed*/eval.json; do  # the prototype's confusion, for the rows that have a prototype
    if $BIN/python -c "import json, sys; sys.exit('confusion' not in json.load(open(sys.argv[1])))" "$report"; then
      $BIN/python viz/confusion.py "$report" --out "$(dirname "$report")/confusion.png"
    fi
  done
}

queue() {  # one job: "<recipe> <seed>" items one after another, each its own process (a failure stops only it)
  local item
  for item in "$@"; do
    # shellcheck disable=SC2086
    bash "$SELF" row $item || echo "FAILED: $item"
  done
}

plan() {  # every row x seed, the longest (unified) first, alternating between the two queues
  local seed recipe i=0
  A=(); B=()
  for recipe in mini/mae_act_ukh_six mini/act_unified_six $(rows | grep act_separate); do
    for seed in "$@"; do
      if [ $((i % 2)) -eq 0 ]; then A+=("$recipe $seed"); else B+=("$recipe $seed"); fi
      i=$((i + 1))
    done
  done
}

case "${1:-}" in
  collect) collect ;;
  reuse) reuse ;;
  row) shift; row "$@" ;;
  figures) figures ;;
  run)
    shift; seeds=("$@"); [ ${#seeds[@]} -gt 0 ] || seeds=(0 1)
    collect
    reuse
    plan "${seeds[@]}"
    mkdir -p logs
    queue "${A[@]}" > logs/six_tasks_a.log 2>&1 &
    queue "${B[@]}" > logs/six_tasks_b.log 2>&1 &
    wait
    figures ;;
  "")
    plan 0 1
    echo "tasks: $(tasks)"; printf 'queue A: %s\n' "${A[@]}"; printf 'queue B: %s\n' "${B[@]}"
    for done in "$OUT"/*/seed*/eval.json; do  # what is already there (run or reused) is skipped by the queues
      [ -f "$done" ] && echo "done: $(dirname "$done")$([ -L "$(dirname "$done")" ] && echo " (reused: $(readlink "$(dirname "$done")"))")"
    done ;;
  *) echo "usage: bash scripts/six_tasks.sh [collect | reuse | row <recipe> <seed> [key=value ...] | run [seed ...] | figures]" >&2
     exit 2 ;;
esac
