# Issue 58's wall-time check: a six-task 3000-step row (MAE-ACT U, seed 0) trained twice side by side on one
# machine. Its committed timing in studies/six-tasks/mae_act_u_six/seed0 is no "before": train_s 1276 s there is
# the last launch's segment of a run trained in several (its metrics.csv logs ~5 samples/s, i.e. ~10 s a step, for
# most of the run, beside other jobs). Both rows: the same recipe, seed, precision and threads; once with
# lockstep groups of 8 (selection rollouts and reported evaluation, today's default) and once at G 1 everywhere
# (train.eval_group=1, group: 1), as every run was before lockstep groups. The weights are the same in both (the
# training does not depend on G); the rows' timing.json records say what G saves:
#   maeact study run studies/lockstep-timing --slots 2
name: lockstep-timing
question: How much of a six-task 3000-step row's wall time does lockstep evaluation (G 8) save?
runs: runs/lockstep-timing
seeds: [0]
data:
  state: {root: data, episodes: 50, seed: 0, cameras: []}
rows:
  mae_act_u_six: {label: "MAE-ACT U, G 8", recipe: ../six-tasks/recipes/mae_act_u_six.yaml}
  mae_act_u_six_g1:
    label: "MAE-ACT U, G 1 (before lockstep)"
    recipe: ../six-tasks/recipes/mae_act_u_six.yaml
    overrides: [train.eval_group=1]
    group: 1
protocol:
  report: {checkpoints: [best_success], episodes: 50, seed_groups: 2, temporal_ensemble: both, workers: 1, group: 8}
jobs: {precision: fp32, threads: 1}
