# Issue 55: the six-task verdict measured where the two-task one was, on a schedule long enough for every row
# (12000 steps: the second study showed 3000 too short for unified policies, and the separate stack-cube and
# cube-to-bin policies were still rising at their last point). State-only, D 256, cosine + EMA over 12000
# steps, selection every 1000 steps on the selection seeds, 100 reported episodes a cell with and without TE.
# One precision for every row (fp32), one thread a job.
#   maeact study run studies/six-tasks-long --seeds 0 --slots 2   # the separate seed 0 and the screens first
#   maeact study run studies/six-tasks-long --slots 2             # then the separate baselines' seeds 1-2
# The screens' selection curves decide which two multi-task rows to replicate to 3 seeds (add their seeds here).
# Every MAE-ACT row's selected checkpoint is also played with the true task routing (task_oracle: the rows
# <row>@oracle, TE): how much of a row's gap to the separate policies is task identification.
name: six-tasks-long
question: >-
  Trained 12000 steps, does one six-task policy with no task label at inference match the per-task ACT policies
  trained as long (mean success over the six tasks with TE, no task lost outright)?
runs: runs/six-tasks-long
seeds: [0, 1, 2]
data:
  state: {root: data, episodes: 50, seed: 0, cameras: []}
rows:
  act_separate_six_long:
    label: ACT (Separate), 12000 steps
    parts: [mini/act_separate_insertion_six, mini/act_separate_transfer_cube_six, mini/act_separate_transfer_cube_mirror_six,
            mini/act_separate_insertion_mirror_six, mini/act_separate_stack_cube_six, mini/act_separate_cube_to_bin_six]
    overrides: [train.steps=12000, train.eval_every=1000]
  mae_act_ukh_detach_six_long:
    label: MAE-ACT U+K+H, prototype detached
    recipe: ../six-tasks/recipes/mae_act_ukh_detach_long_six.yaml
    seeds: [0]
    task_oracle: true
  mae_act_ukh_start_presence_six_long:
    label: MAE-ACT U+K+H, start-scene prototype with presence flags
    recipe: ../six-tasks/recipes/mae_act_ukh_start_presence_six.yaml
    overrides: [train.steps=12000, train.eval_every=1000]
    seeds: [0]
    task_oracle: true
  mae_act_ukh_six_long:
    label: MAE-ACT U+K+H
    recipe: mini/mae_act_ukh_six
    overrides: [train.steps=12000, train.eval_every=1000]
    seeds: [0]
    task_oracle: true
  act_unified_six_long:
    label: ACT (Unified)
    recipe: mini/act_unified_six
    overrides: [train.steps=12000, train.eval_every=1000]
    seeds: [0]
  mae_act_ukh_detach_d512_six_long:
    label: MAE-ACT U+K+H, prototype detached, D 512
    recipe: ../six-tasks/recipes/mae_act_ukh_detach_d512_six.yaml
    overrides: [train.steps=12000, train.eval_every=1000]
    seeds: [0]
    task_oracle: true
protocol:
  # lockstep groups of 8 (2.02x the episodes a minute of batch 1 for a six-task policy here). The first job's
  # selection rollouts (separate insertion, seed 0) ran at batch 1, the code of its start; every later job's at G 8.
  report: {checkpoints: [best_success, last], episodes: 50, seed_groups: 2, temporal_ensemble: both, workers: 1, group: 8}
jobs: {precision: fp32, threads: 1}
comparisons:
  - [act_separate_six_long, mae_act_ukh_detach_six_long]
  - [act_separate_six_long, mae_act_ukh_start_presence_six_long]
  - [act_separate_six_long, mae_act_ukh_six_long]
  - [act_separate_six_long, act_unified_six_long]
  - [act_separate_six_long, mae_act_ukh_detach_d512_six_long]
  - [mae_act_ukh_six_long, mae_act_ukh_detach_six_long]
  - [mae_act_ukh_detach_six_long, mae_act_ukh_detach_d512_six_long]
  - [mae_act_ukh_detach_six_long, mae_act_ukh_detach_six_long@oracle]
  - [mae_act_ukh_start_presence_six_long, mae_act_ukh_start_presence_six_long@oracle]
  - [mae_act_ukh_six_long, mae_act_ukh_six_long@oracle]
  - [mae_act_ukh_detach_d512_six_long, mae_act_ukh_detach_d512_six_long@oracle]
