# Does bf16 autocast + channels-last learn the same as fp32? The image mini trained in fp32 and in bf16 autocast + channels-last
# from the same training seeds, each evaluated on the same reported episodes. The runs made before studies were
# manifests are in results/precision-images/ (seeds 0-2, README there); this manifest is how to run the comparison again,
# on any machine (a CPU without native bf16 emulates it, ~5x slower: run it where bf16 is native, or on a GPU):
#   maeact study run studies/precision --slots 2 && maeact study report studies/precision
name: precision
question: Does bf16 autocast + channels-last train an image policy to the same success as fp32?
runs: runs/precision
seeds: [0, 1, 2]
data:
  images: {root: data/images, episodes: 50, seed: 0, cameras: [top], image_size: [480, 640]}
rows:
  fp32:
    recipe: mini/act_separate_transfer_cube_images
    precision: fp32
    overrides: [train.channels_last=false, train.steps=2000, train.eval_every=500]
  bf16_channels_last:
    recipe: mini/act_separate_transfer_cube_images
    precision: bf16
    overrides: [train.channels_last=true, train.steps=2000, train.eval_every=500]
protocol:
  report: {checkpoints: [best_success], episodes: 50, seed_groups: 2, temporal_ensemble: both, workers: 1}
jobs: {precision: fp32, threads: 1}
comparisons: [[fp32, bf16_channels_last]]
