#!/usr/bin/env bash
# Run study rows one after another (one job): bash scripts/study_queue.sh "<recipe> <seed>" ... [collect-images]
# Start two queues side by side on a 2-core machine (each job uses one core). The item `collect-images` collects
# the image rows' episodes (scripts/collect_images.sh: locked, so both queues may name it; the later one waits).
cd "$(dirname "$0")/.."
for item in "$@"; do
  if [ "$item" = collect-images ]; then
    bash scripts/collect_images.sh || echo "FAILED: $item"
    continue
  fi
  # shellcheck disable=SC2086
  bash scripts/study_row.sh $item || echo "FAILED: $item"
done
