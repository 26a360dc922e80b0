# The second CPU study (README.md here: the question, the verdict, the caveats). Exactly the rows and training
# seeds it holds; every job below is done, so `maeact study run studies/cpu-study-2` has nothing to do and
# `maeact study report studies/cpu-study-2` rewrites results.md and figures/ from the committed files.
# Precision: the D 256 state rows trained in fp32; the rows whose recipes include _rows/bf16.yaml (MAE-ACT U and
# U+H at 12000 steps) and the one-seed screens marked bf16 in bf16 autocast, which learns the same for state
# rows (results/precision-state); the image rows in bf16 + channels-last on a CPU with native bf16. The D 128
# rows ran seed 0 in bf16 and seeds 1-2 in fp32 (each run's config.yaml records it): `auto` below describes
# that, and a new study should state one precision instead.
name: cpu-study-2
question: >-
  At equal and adequate capacity, does one policy for both tasks (no task label at inference) match per-task
  ACT, and do MAE-ACT's mechanisms add anything once training is stable and selection is fair?
runs: runs/cpu-study-2
seeds: [0, 1, 2]
data:
  state: {root: data, episodes: 50, seed: 0, cameras: []}
  images: {root: data/images_120x160, episodes: 50, seed: 0, cameras: [top], image_size: [120, 160], shadows: false, workers: 2}
rows:
  # D 256, 3000 steps (stable training: warm-up + cosine + weight EMA), selection every 500 steps
  act_separate_d256:
    label: ACT (Separate)
    parts: [recipes/act_separate_insertion_d256.yaml, recipes/act_separate_transfer_cube_d256.yaml]
  act_unified_d256: {label: ACT (Unified), recipe: recipes/act_unified_d256.yaml}
  mae_act_ukh_d256: {label: MAE-ACT U+K+H, recipe: recipes/mae_act_ukh_d256.yaml}
  # hypothesis 1: capacity (D 128)
  act_separate_d128:
    parts: [recipes/act_separate_insertion_d128.yaml, recipes/act_separate_transfer_cube_d128.yaml]
    precision: auto
  act_unified_d128: {recipe: recipes/act_unified_d128.yaml, precision: auto}
  mae_act_ukh_d128: {recipe: recipes/mae_act_ukh_d128.yaml, precision: auto}
  # hypothesis 2: training length (12000 steps, selection every 1000)
  act_separate_d256_long:
    parts: [recipes/act_separate_insertion_d256_long.yaml, recipes/act_separate_transfer_cube_d256_long.yaml]
  act_unified_d256_long: {recipe: recipes/act_unified_d256_long.yaml}
  mae_act_ukh_d256_long: {recipe: recipes/mae_act_ukh_d256_long.yaml}
  mae_act_u_d256_long: {recipe: recipes/mae_act_u_d256_long.yaml, precision: bf16}
  mae_act_uh_d256_long: {recipe: recipes/mae_act_uh_d256_long.yaml, precision: bf16}
  # stable training's ablation (ACT's constant rate, no EMA)
  act_separate_d256_unstable: {parts: [recipes/act_separate_insertion_d256_unstable.yaml]}
  act_unified_d256_unstable: {recipe: recipes/act_unified_d256_unstable.yaml}
  # hypotheses 3-5 and the upper bound: screens (one seed) and presence flags (3 seeds; 2 at 12000 steps)
  act_unified_d256_pcgrad: {recipe: recipes/act_unified_d256_pcgrad.yaml, seeds: [0], precision: bf16}
  act_unified_d256_presence: {recipe: recipes/act_unified_d256_presence.yaml, seeds: [0], precision: bf16}
  mae_act_ukh_d256_pcgrad: {recipe: recipes/mae_act_ukh_d256_pcgrad.yaml, seeds: [0]}
  mae_act_ukh_d256_free_bits: {recipe: recipes/mae_act_ukh_d256_free_bits.yaml, seeds: [0], precision: bf16}
  mae_act_ukh_d256_teacher: {recipe: recipes/mae_act_ukh_d256_teacher.yaml, seeds: [0]}
  mae_act_ukh_d256_presence: {recipe: recipes/mae_act_ukh_d256_presence.yaml}
  mae_act_ukh_d256_presence_long: {recipe: recipes/mae_act_ukh_d256_presence_long.yaml, seeds: [0, 1]}
  # the image variant: 60x80 top camera (rendered at 120x160), 12000 steps, one seed per row
  act_separate_images:
    parts: [recipes/act_separate_insertion_images.yaml, recipes/act_separate_transfer_cube_images.yaml]
    data: images
    seeds: [0]
    precision: bf16
  act_unified_images: {recipe: recipes/act_unified_images.yaml, data: images, seeds: [0], precision: bf16}
  mae_act_ukh_images: {recipe: recipes/mae_act_ukh_images.yaml, data: images, seeds: [0], precision: bf16}
protocol:
  selection: {}  # each recipe's own: every 500 steps (3000-step rows), 1000 (12000), 2000 (images); 10 episodes a task
  report:
    checkpoints: [best_success, last]  # last.pt into last/ where the selection picked an earlier step (TE only)
    episodes: 50
    seed_groups: 2
    temporal_ensemble: both
    last_temporal_ensemble: "on"
    workers: 1
    group: 1  # batch 1: how every row was evaluated (lockstep groups change the episodes' sums)
jobs: {precision: fp32, threads: 1}  # one core per job: two side by side on 2 cores
comparisons:
  - [act_separate_d256_long, mae_act_ukh_d256_long]
  - [act_unified_d256_long, mae_act_ukh_d256_long]
  - [act_separate_d256_long, act_unified_d256_long]
  - [act_separate_d256_long@last, mae_act_ukh_d256_long@last]
  - [act_unified_d256_long@last, mae_act_ukh_d256_long@last]
  - [act_separate_d256, mae_act_ukh_d256]
  - [act_unified_d256, mae_act_ukh_d256]
  - [mae_act_ukh_d256_long, mae_act_uh_d256_long]
  - [mae_act_ukh_d256_long, mae_act_u_d256_long]
  - [act_unified_d256_long, mae_act_u_d256_long]
  - [act_separate_d256_long, mae_act_u_d256_long]
  - [act_unified_d256_long@last, mae_act_u_d256_long]
  - [act_separate_d256_long, mae_act_uh_d256_long]
  - [mae_act_u_d256_long, mae_act_uh_d256_long]
  - [act_separate_d128, act_separate_d256]
  - [act_unified_d128, act_unified_d256]
  - [mae_act_ukh_d128, mae_act_ukh_d256]
  - [act_separate_d128, act_unified_d128]
  - [act_separate_d128, mae_act_ukh_d128]
  - [act_unified_d128, mae_act_ukh_d128]
  - [act_separate_d256, act_separate_d256_unstable]
  - [act_unified_d256, act_unified_d256_unstable]
  - [mae_act_ukh_d256, mae_act_ukh_d256_presence]
  - [act_separate_d256, mae_act_ukh_d256_presence]
  - [mae_act_ukh_d256_long, mae_act_ukh_d256_presence_long]
  - [mae_act_ukh_d256_long@last, mae_act_ukh_d256_presence_long@last]
  - [act_separate_d256_long, mae_act_ukh_d256_presence_long]
  - [act_separate_images, act_unified_images]
  - [act_separate_images, mae_act_ukh_images]
  - [act_unified_images, mae_act_ukh_images]
