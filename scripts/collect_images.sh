#!/usr/bin/env bash
# The study's image episodes (recipes/_base/study_images.yaml): 50 scripted episodes per task, top camera at
# 120x160 without shadows, into data/images_120x160/sim_<task>_scripted.
#
#   bash scripts/collect_images.sh            # both tasks, WORKERS=2 worker processes (default)
#
# Safe to call from both study queues at once: the first caller collects under a lock, the second waits on it
# and then finds every episode present (collection resumes: files already there with the right seed are skipped).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=data/images_120x160
WORKERS=${WORKERS:-2}
mkdir -p "$ROOT"
exec 9> "$ROOT/.collect.lock"
flock 9
for task in insertion transfer_cube; do
  .venv/bin/maeact collect --task "$task" --episodes 50 --image-size 120x160 --no-shadows --workers "$WORKERS" \
    --out "$ROOT/sim_${task}_scripted"
done
