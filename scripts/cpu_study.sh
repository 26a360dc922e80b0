#!/usr/bin/env bash
# The CPU reproduction study (issue 6): train and evaluate Table 3 rows at the mini (state-only) scale.
#
#   bash scripts/cpu_study.sh [row ...]          # default: the four core rows
#
# Each row: `maeact train recipe=mini/<row>` (resumable: rerun after an interruption continues from last.pt),
# then `maeact eval` of best.pt (lowest validation loss, the reference's choice) and of last.pt on 25 episodes x
# 2 seeds per task (50 per task), with and without temporal ensemble.
# Wall times go to results/cpu-study/<row>/timing.txt; eval.json, table.md, config.yaml and the metrics CSV
# are copied into results/cpu-study/<row>/ (no checkpoints in git).
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=.venv/bin
OUT=results/cpu-study
ROWS=("$@")
[ ${#ROWS[@]} -gt 0 ] || ROWS=(act_separate_transfer_cube act_separate_insertion act_unified mae_act_ukh)
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1  # one core per run; run two rows side by side on 2 cores
D128="model.hidden_dim=128 model.ff_dim=512"  # the first study's width (the mini's until the second study)

for row in "${ROWS[@]}"; do
  dest="$OUT/$row"; mkdir -p "$dest"
  run="runs/cpu-study/$row"
  t0=$(date +%s)
  resume=false; [ -f "$run/last.pt" ] && resume=true
  $BIN/maeact train recipe="mini/$row" out="$run" train.num_threads=1 resume=$resume $D128
  t1=$(date +%s)
  $BIN/maeact eval --ckpt "$run/best.pt" --episodes 25 --seeds 2 --temporal-ensemble both --workers 1 \
    --record 1 --out "$run/eval"
  t2=$(date +%s)
  # The last checkpoint too: at this scale the lowest-validation-loss checkpoint is a poor selector (README).
  $BIN/maeact eval --ckpt "$run/last.pt" --episodes 25 --seeds 2 --temporal-ensemble both --workers 1 \
    --out "$run/eval_last"
  cp "$run/eval/eval.json" "$run/eval/table.md" "$run/config.yaml" "$dest/"
  mkdir -p "$dest/last"; cp "$run/eval_last/eval.json" "$run/eval_last/table.md" "$dest/last/"
  rm -rf "$dest/metrics"; cp -r "$run/metrics/scalars" "$dest/metrics"  # training + validation curves (CSV)
  printf 'row %s\ntrain_s %d\neval_s %d\ncommand maeact train recipe=mini/%s out=%s train.num_threads=1 %s; maeact eval --ckpt %s/best.pt --episodes 25 --seeds 2 --temporal-ensemble both\n' \
    "$row" $((t1 - t0)) $((t2 - t1)) "$row" "$run" "$D128" "$run" > "$dest/timing.txt"
  echo "$row: train $((t1 - t0)) s, eval $((t2 - t1)) s"
done
