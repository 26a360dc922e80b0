#!/usr/bin/env bash
# One row x training seed of the second CPU study (issue 9), from one command:
#
#   bash scripts/study_row.sh <recipe> <train seed> [key=value ...]
#   e.g. bash scripts/study_row.sh study/act_unified_d256 0
#
# 1. `maeact train` (resumable: rerun after an interruption continues from last.pt), with selection rollouts
#    on the SELECTION seeds every train.eval_every steps, which keep best_success.pt;
# 2. `maeact eval` of best_success.pt on the REPORTED seeds (disjoint from the selection ones): 50 episodes x
#    2 seeds = 100 episodes per task, with and without temporal ensemble;
# 3. copies eval.json, table.md, config.yaml, the metrics CSVs (training, validation and selection-rollout
#    curves) and the wall times into results/cpu-study-2/<recipe name>/seed<k>/ (no checkpoints in git).
# With ALSO_LAST=1 it also evaluates last.pt (temporal ensemble, the same 100 episodes) into .../seed<k>/last/
# when the selection picked an earlier step: what the run's final weights do, beside what the selection picked.
# Rerunning a finished row skips training (once best_success.pt's evaluation is newer than last.pt) and any
# evaluation already newer than its checkpoint; a row whose results are in OUT but whose run folder is gone (a
# fresh machine) is skipped unless FORCE=1.
#
# Another study reuses it through the environment: OUT (results root, default results/cpu-study-2), RUNS (run
# root, default runs/cpu-study-2), COMMAND (how timing.txt names the command, default this script). WORKERS
# (default 1: two rows side by side on 2 cores) sets the evaluation's worker processes, recorded in timing.txt
# beside the wall times; a row running alone can take WORKERS=2 (the episodes are the same for any number of
# workers, tests/test_evaluate.py).
set -euo pipefail
cd "$(dirname "$0")/.."
recipe=$1; seed=$2; shift 2
BIN=.venv/bin
# ckpt_value <checkpoint> <expression of its payload c>: one field of a checkpoint, printed
ckpt_value() { $BIN/python -c "from maeact.checkpoint import read_checkpoint as r; c = r('$1'); print($2)"; }
OUT=${OUT:-results/cpu-study-2}
RUNS=${RUNS:-runs/cpu-study-2}
COMMAND=${COMMAND:-bash scripts/study_row.sh}
WORKERS=${WORKERS:-1}
name=${recipe#*/}
run="$RUNS/$name/seed$seed"
dest="$OUT/$name/seed$seed"
if [ -L "$dest" ] && [ -n "${FORCE:-}" ]; then  # scripts/reuse_runs.py's link: writing through it edits the other study
  echo "$recipe seed $seed: $dest links to another study's run ($(readlink "$dest")); remove the link to retrain it here" >&2
  exit 2
fi
if [ -f "$dest/eval.json" ] && [ -f "$dest/timing.txt" ] && [ ! -d "$run" ] && [ -z "${FORCE:-}" ]; then
  echo "$recipe seed $seed: done (results in $dest; its run folder is not on this machine); FORCE=1 reruns it"
  exit 0
fi
mkdir -p "$dest"
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1  # one core per job; two jobs side by side on 2 cores
t0=$(date +%s)
resume=false; [ -d "$run" ] && resume=true  # from last.pt; a run killed before its first checkpoint starts over
if [ "$run/eval/eval.json" -nt "$run/last.pt" ]; then  # trained and evaluated: a rerun only refreshes the copies
  echo "$recipe seed $seed: trained (its evaluation is newer than last.pt); skipping training"
else
  $BIN/maeact train recipe="$recipe" out="$run" train.seed="$seed" train.num_threads=1 resume=$resume "$@"
fi
t1=$(date +%s)
if [ ! "$run/eval/eval.json" -nt "$run/best_success.pt" ]; then
  $BIN/maeact eval --ckpt "$run/best_success.pt" --episodes 50 --seeds 2 --temporal-ensemble both --workers "$WORKERS" \
    --out "$run/eval"
  t2=$(date +%s)
  # the run's own clock (last.pt's wall_s: every launch of a run resumed across sessions), from the step it
  # started at (0, or where a run resumed a checkpoint written before runs kept one); this launch's clock for
  # checkpoints written before then
  read -r train_s from_step <<< "$(ckpt_value "$run/last.pt" \
    "round(c['extra'].get('wall_s') or -1), c['extra'].get('wall_s_from_step', 0)")"  # one read of last.pt
  clock=run; [ "$from_step" -gt 0 ] && clock="run from step $from_step (earlier launches kept no clock)"
  [ "$train_s" -lt 0 ] && { train_s=$((t1 - t0)); clock="this launch only"; }
  printf 'recipe %s\nseed %s\noverrides %s\ntrain_s %d\ntrain_clock %s\neval_s %d\neval_workers %s\ncommand %s %s %s %s\n' \
    "$recipe" "$seed" "$*" "$train_s" "$clock" $((t2 - t1)) "$WORKERS" "$COMMAND" "$recipe" "$seed" "$*" > "$dest/timing.txt"
  echo "$recipe seed $seed: train $train_s s ($clock), eval $((t2 - t1)) s"
fi
cp "$run/eval/eval.json" "$run/eval/table.md" "$run/config.yaml" "$dest/"
if [ -n "${ALSO_LAST:-}" ] && [ ! "$run/eval_last/eval.json" -nt "$run/last.pt" ] \
  && [ "$(ckpt_value "$run/last.pt" "c['step']")" != "$(ckpt_value "$run/best_success.pt" "c['step']")" ]; then
  t2=$(date +%s)
  $BIN/maeact eval --ckpt "$run/last.pt" --episodes 50 --seeds 2 --temporal-ensemble on --workers "$WORKERS" \
    --out "$run/eval_last"
  printf 'eval_last_s %d\neval_workers %s\ncommand ALSO_LAST=1 %s %s %s %s\n' $(($(date +%s) - t2)) "$WORKERS" \
    "$COMMAND" "$recipe" "$seed" "$*" > "$dest/timing_last.txt"
fi
if [ -f "$run/eval_last/eval.json" ]; then mkdir -p "$dest/last"; cp "$run/eval_last/"{eval.json,table.md} "$dest/last/"; fi
rm -rf "$dest/metrics"; cp -r "$run/metrics/scalars" "$dest/metrics"
