#!/usr/bin/env bash
# Run study rows one after another (one job): bash scripts/study_queue.sh "<recipe> <seed>" ... [collect-<data>]
# Start two queues side by side on a 2-core machine (each job uses one core). An item `collect-<data>` collects the
# episodes the rows after it need, with scripts/collect_<data>.sh: `collect-images` the image rows' 120x160 episodes,
# `collect-state` the state-only ones a fresh machine lacks (both locked, so both queues may name them; the later
# caller waits, then finds every episode present).
# A row that fails is run once more (it resumes from last.pt and its evaluation's journal: a transient failure,
# such as a checkout changed under a running row, costs a few steps, not the row), then reported (FAILED) and the
# queue goes on. A row stopped by SIGTERM or Ctrl-C (exit 143 / 130: `kill -TERM <its training>` writes last.pt
# and stops it) stops the queue too, rather than start the next row. ROW (default scripts/study_row.sh) is the
# command a row runs.
cd "$(dirname "$0")/.."
ROW=${ROW:-scripts/study_row.sh}
for item in "$@"; do
  if [[ "$item" == collect-* ]]; then
    bash "scripts/collect_${item#collect-}.sh" || echo "FAILED: $item"
    continue
  fi
  for attempt in 1 2; do
    # shellcheck disable=SC2086
    bash "$ROW" $item
    status=$?
    if [ "$status" = 130 ] || [ "$status" = 143 ]; then
      echo "STOPPED: $item (exit $status, a signal); the queue stops here: rerun it to resume"
      exit "$status"
    fi
    [ "$status" = 0 ] && break
    if [ "$attempt" = 1 ]; then echo "FAILED: $item (exit $status); running it once more (it resumes)"
    else echo "FAILED: $item (exit $status, twice); the queue goes on"; fi
  done
done
