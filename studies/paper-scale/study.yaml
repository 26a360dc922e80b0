# The paper's Table 3 at the reference configuration (480x640 top camera, ResNet18, D 512, chunk 100, 10000
# steps): GPU work. On one GPU:       maeact study run studies/paper-scale --slots 1
# On a Slurm cluster, a job per row:  maeact study run studies/paper-scale --executor slurm --partition <p> \
#                                       --gpus-per-job 1 --time 1440 --mem 64
# Time per row: 10000 steps x the step time (`python -m bench.train` on the GPU first; 7.6-20 s a step on this
# project's 2-core CPU, 1-2 days a row). Evaluation: 2 tasks x 2 modes x 50 episodes x 3 seeds, dominated by
# rendering, over `workers` processes. Nothing here has run yet: no results are committed.
name: paper-scale
question: Do the paper's Table 3 rows reproduce at the paper's scale (success with and without temporal ensemble)?
runs: runs/paper-scale
seeds: [0]
data:
  reference: {root: data, episodes: 50, seed: 0, cameras: [top], image_size: [480, 640], workers: 8}
rows:
  act_separate:
    label: ACT (Separate)
    parts: [act_separate_transfer_cube, act_separate_insertion]
  act_unified: {label: ACT (Unified), recipe: act_unified}
  ae_act_u: {recipe: ae_act_u}
  ae_act_uk: {recipe: ae_act_uk}
  ae_act_uh: {recipe: ae_act_uh}
  ae_act_ukh: {recipe: ae_act_ukh}
  mae_act_u: {recipe: mae_act_u}
  mae_act_uk: {recipe: mae_act_uk}
  mae_act_uh: {recipe: mae_act_uh}
  mae_act_ukh: {label: MAE-ACT U+K+H, recipe: mae_act_ukh}
protocol:
  report:
    checkpoints: [best]  # the reference's choice: the lowest validation loss (its recipes run no selection rollouts)
    episodes: 50
    seed_groups: 3
    temporal_ensemble: both
    workers: 8
jobs: {precision: fp32, threads: 8}
comparisons:
  - [act_unified, mae_act_ukh]
  - [act_separate, mae_act_ukh]
  - [act_separate, act_unified]
  - [ae_act_ukh, mae_act_ukh]
