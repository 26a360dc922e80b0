#!/usr/bin/env bash
# Does the fast path learn the same as fp32 (issue 11)? One image mini row trained twice from the same seed,
# fp32 (train.amp=false train.channels_last=false) and with the defaults (auto: bf16 + channels-last on a CPU
# with AMX-BF16 / AVX512-BF16), each evaluated on the reported seeds with its own default inference settings
# (the fp32 run in fp32, the fast run with the evaluation fast path), then the overlay figure and the success
# table with Wilson 95% intervals:
#
#   bash scripts/fastpath_equivalence.sh            # ~2 h on a 2-core CPU: collect, train x 2, eval x 2
#   bash scripts/fastpath_equivalence.sh state      # the multi-task state-only case (where bf16 gains 1.6x a
#                                                   # step, bench/train.py --study): study/mae_act_ukh_d256 seed 0
#                                                   # with train.amp=true beside its fp32 run of the second study
#
# One training seed of each is a coin flip against the other (a run's success varies with its seed more than a
# 100-episode evaluation's interval), so the comparison takes several: SEED=<k> trains and evaluates the pair of
# training seed k (runs fp32 / fast for seed 0, fp32_seed<k> / fast_seed<k> otherwise), and the table and figure
# cover every pair with both runs evaluated:
#   SEED=1 bash scripts/fastpath_equivalence.sh; SEED=2 bash scripts/fastpath_equivalence.sh
#
# Environment knobs (defaults are the study's): EPISODES (demonstrations, 50), STEPS (train.steps, 2000),
# EVAL_EPISODES (per evaluation seed, 50; 2 seeds), EVAL_EVERY (selection rollouts, 500), OUT
# (results/fastpath), RUNS (runs/fastpath), DATA (data/images: top-camera episodes, kept apart from the
# state-only data/ of the studies), IMAGE_SIZE (collection, 480x640), MAX_STEPS (episode length of every
# rollout, default the task's 400), SHADOWS (1: the reference's lighting; 0 renders without shadows, as the second
# study's image episodes, which DATA=data/images_120x160 IMAGE_SIZE=120x160 SHADOWS=0 reuses). Resumable: rerun
# to continue (collection, training and evaluation skip what is done). A smoke run of the whole script in a few minutes:
#   EPISODES=2 STEPS=4 EVAL_EPISODES=1 EVAL_EVERY=2 IMAGE_SIZE=48x64 MAX_STEPS=8 OUT=/tmp/fp RUNS=/tmp/fp/runs \
#     DATA=/tmp/fp/data bash scripts/fastpath_equivalence.sh
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=.venv/bin
if [ "${1:-}" = state ]; then  # ~45 min beside another job: train 3000 steps in bf16, evaluate 100 episodes x 2 modes
  out=${OUT:-results/fastpath-state}
  OUT="$out" RUNS=${RUNS:-runs/fastpath-state} COMMAND="bash scripts/fastpath_equivalence.sh state; study_row.sh" \
    bash scripts/study_row.sh study/mae_act_ukh_d256 0 train.amp=true
  $BIN/python viz/fastpath.py results/cpu-study-2/mae_act_ukh_d256/seed0 "$out/mae_act_ukh_d256/seed0" --out "$out"
  exit 0
fi
EPISODES=${EPISODES:-50}
STEPS=${STEPS:-2000}
EVAL_EPISODES=${EVAL_EPISODES:-50}
EVAL_EVERY=${EVAL_EVERY:-500}
OUT=${OUT:-results/fastpath}
RUNS=${RUNS:-runs/fastpath}
DATA=${DATA:-data/images}
IMAGE_SIZE=${IMAGE_SIZE:-480x640}
MAX_STEPS=${MAX_STEPS:-}
SEED=${SEED:-0}
suffix=""; [ "$SEED" = 0 ] || suffix="_seed$SEED"
SHADOWS=${SHADOWS:-1}
collect_flags=(); [ "$SHADOWS" = 0 ] && collect_flags=(--no-shadows)
train_steps=(); eval_steps=()
if [ -n "$MAX_STEPS" ]; then train_steps=(train.eval_max_steps="$MAX_STEPS"); eval_steps=(--max-steps "$MAX_STEPS"); fi
RECIPE=mini/act_separate_transfer_cube_images
mkdir -p "$OUT"
log() { echo "[$(date +%H:%M:%S)] $*" | tee -a "$OUT/timing.txt"; }

folder="$DATA/sim_transfer_cube_scripted"
log "collect $EPISODES episodes into $folder (skips those already there)"
$BIN/maeact collect --task transfer_cube --episodes "$EPISODES" --out "$folder" --image-size "$IMAGE_SIZE" \
  "${collect_flags[@]}"

train_and_eval() {  # <name> "<eval flags>" [train overrides...]
  local name=$1 eval_flags=$2; shift 2
  local run="$RUNS/$name"
  local resume=false; [ -f "$run/last.pt" ] && resume=true
  log "train $name ($*)"
  OMP_NUM_THREADS=1 $BIN/maeact train recipe=$RECIPE out="$run" data.root="$DATA" train.steps="$STEPS" \
    train.eval_every="$EVAL_EVERY" train.seed="$SEED" resume=$resume "${train_steps[@]}" "$@"
  if [ ! -f "$run/eval/eval.json" ]; then
    log "evaluate $name"
    # shellcheck disable=SC2086
    $BIN/maeact eval --ckpt "$run/last.pt" --episodes "$EVAL_EPISODES" --seeds 2 --temporal-ensemble both \
      --workers 1 --out "$run/eval" "${eval_steps[@]}" $eval_flags
  fi
  mkdir -p "$OUT/$name"
  cp "$run/config.yaml" "$run/eval/eval.json" "$run/eval/table.md" "$OUT/$name/"
  rm -rf "$OUT/$name/metrics"; cp -r "$run/metrics/scalars" "$OUT/$name/metrics"
}
train_and_eval "fp32$suffix" "--amp off --channels-last off" train.amp=false train.channels_last=false
train_and_eval "fast$suffix" ""
fp32_runs=(); fast_runs=()  # every training seed whose two runs are both evaluated, in seed order
for fp32 in "$OUT/fp32" "$OUT"/fp32_seed*; do
  fast="$OUT/fast${fp32#"$OUT/fp32"}"
  if [ -f "$fp32/eval.json" ] && [ -f "$fast/eval.json" ]; then fp32_runs+=("$fp32"); fast_runs+=("$fast"); fi
done
$BIN/python viz/fastpath.py --fp32 "${fp32_runs[@]}" --fast "${fast_runs[@]}" --out "$OUT"
log "done: $OUT/fastpath.md, $OUT/curves.png"
