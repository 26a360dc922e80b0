#!/usr/bin/env bash
# The paper-scale reproduction on one GPU: collect the 480x640 datasets, train the paper's rows at the reference
# configuration, evaluate them with the paper's protocol, and build the table + figure.
#
#   bash scripts/paper_scale.sh [row ...]        # default: every Table 3 row
#   DATA=/data/aloha WORKERS=16 bash scripts/paper_scale.sh mae_act_ukh act_unified
#
# Time per row = steps x step time. Steps: 2000 ACT epochs with 40 training episodes per task and batch 8 per
# task = 10,000 optimiser steps for every row (separate and unified alike; maeact.training.total_steps). Step
# time: measure it first on the GPU with `python bench/train.py` (the reference case; on this project's 2-core
# CPU it is 7.6-20 s, i.e. 1-2 days a row, which is why this is GPU work). Evaluation: tasks x 2 modes x
# EPISODES x SEEDS episodes of 400 steps, dominated by rendering (~25 ms a 480x640 frame in software GL here;
# `python bench/eval.py` prints episodes/min) and spread over WORKERS processes.
# Every step is resumable: collect skips finished episodes, train continues from last.pt (resume=true).
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=.venv/bin
DATA=${DATA:-data}
WORKERS=${WORKERS:-8}
EPISODES=${EPISODES:-50}
SEEDS=${SEEDS:-3}
ROWS=("$@")
[ ${#ROWS[@]} -gt 0 ] || ROWS=(act_separate_transfer_cube act_separate_insertion act_unified
  ae_act_u ae_act_uk ae_act_uh ae_act_ukh mae_act_u mae_act_uk mae_act_uh mae_act_ukh)

make setup
# The tasks the rows train on (their recipes' data.tasks): the reference data, 480x640 top camera, shadows on.
TASKS=$($BIN/python -c 'import sys; from maeact.config import load_recipe as r
print(*dict.fromkeys(t for row in sys.argv[1:] for t in r(row).data.tasks))' "${ROWS[@]}")
for task in $TASKS; do
  $BIN/maeact collect --task "$task" --episodes 50 --out "$DATA/sim_${task}_scripted" --workers "$WORKERS"
done

for row in "${ROWS[@]}"; do
  run="runs/paper/$row"
  resume=false; [ -f "$run/last.pt" ] && resume=true
  t0=$(date +%s)
  $BIN/maeact train recipe="$row" data.root="$DATA" out="$run" train.device=cuda resume=$resume
  t1=$(date +%s)
  $BIN/maeact eval --ckpt "$run/best.pt" --episodes "$EPISODES" --seeds "$SEEDS" --temporal-ensemble both \
    --workers "$WORKERS" --record 2 --out "$run/eval"
  t2=$(date +%s)
  echo "$row: train $((t1 - t0)) s, eval $((t2 - t1)) s" | tee -a runs/paper/timing.txt
done

$BIN/python viz/results.py runs/paper/*/eval/eval.json --out results/paper-scale
