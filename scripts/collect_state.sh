#!/usr/bin/env bash
# The studies' state-only episodes: 50 scripted episodes per task, no cameras (a state-only policy needs no
# frames, so nothing is rendered), into data/sim_<task>_scripted, the recipes' default data.root:
#
#   bash scripts/collect_state.sh                 # the second study's tasks (its unified recipe's)
#   bash scripts/collect_state.sh <task> ...      # other tasks (scripts/six_tasks.sh collect: all six)
#
# A fresh machine has none of them: the study plan names this step (queue item `collect-state`) before its first
# state-only row that still has to run. Safe to call from both queues at once, like scripts/collect_images.sh: the
# first caller collects under a lock, the second waits and then finds every episode present (collection resumes:
# files already there with the right seed are skipped, in about a second). ROOT (default data) and EPISODES
# (default 50) move and shrink it (tests).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=${ROOT:-data}
EPISODES=${EPISODES:-50}
study_tasks="from maeact.config import load_recipe; print(*load_recipe('study/act_unified_d256').data.tasks)"
tasks=("$@"); [ "${#tasks[@]}" -gt 0 ] || read -ra tasks <<< "$(.venv/bin/python -c "$study_tasks")"
mkdir -p "$ROOT"
exec 9> "$ROOT/.collect_state.lock"
flock 9
for task in "${tasks[@]}"; do
  .venv/bin/maeact collect --task "$task" --episodes "$EPISODES" --cameras "" --out "$ROOT/sim_${task}_scripted"
done
