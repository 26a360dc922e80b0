#!/usr/bin/env bash
# Run study rows one after another (one job): bash scripts/study_queue.sh "<recipe> <seed>" ...
# Start two queues side by side on a 2-core machine (each job uses one core).
cd "$(dirname "$0")/.."
for item in "$@"; do
  # shellcheck disable=SC2086
  bash scripts/study_row.sh $item || echo "FAILED: $item"
done
