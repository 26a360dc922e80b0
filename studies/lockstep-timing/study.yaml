# Issue 58's wall-time check: a six-task 3000-step row (MAE-ACT U, seed 0: its committed timing in
# studies/six-tasks/mae_act_u_six/seed0 is one uninterrupted run, 1 thread, reported evaluation at batch 1) trained
# again with lockstep selection rollouts (G 8) and reported at G 8, the same recipe, seed, precision and threads.
# The reported evaluation is then replayed at G 1 on the same checkpoint, on this machine, for a same-machine pair.
# Not measured yet: started once beside three engineers' work, it reached step 950 in 50 min and was stopped and
# discarded (wall times under such load say nothing); run it on a quiet machine, training + eval ~1 h + G 1 replay:
#   maeact study run studies/lockstep-timing --slots 1
#   maeact eval --ckpt runs/lockstep-timing/mae_act_u_six/seed0/best_success.pt --episodes 50 --seeds 2 \
#     --temporal-ensemble both --group 1 --workers 1 --out runs/lockstep-timing/mae_act_u_six/seed0/eval_g1
name: lockstep-timing
question: How much of a six-task 3000-step row's wall time does lockstep evaluation (G 8) save?
runs: runs/lockstep-timing
seeds: [0]
data:
  state: {root: data, episodes: 50, seed: 0, cameras: []}
rows:
  mae_act_u_six: {label: "MAE-ACT U (six tasks, 3000 steps)", recipe: ../six-tasks/recipes/mae_act_u_six.yaml}
protocol:
  report: {checkpoints: [best_success], episodes: 50, seed_groups: 2, temporal_ensemble: both, workers: 1, group: 8}
jobs: {precision: fp32, threads: 1}
