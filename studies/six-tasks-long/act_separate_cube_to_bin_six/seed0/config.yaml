name: mini/act_separate_cube_to_bin_six
description: ACT (Separate) on Cube to Bin, the six-task study's baseline - study
  scale (state-only, D 256, FF 1024, cosine + EMA, 3000 steps, selection rollouts)
paper_row: act_separate
base: []
out: runs/six-tasks-long/act_separate_cube_to_bin_six/seed0
logger: csv
resume: false
data:
  tasks:
  - cube_to_bin
  root: data
  cameras:
  - top
  image_size: null
  max_episodes: null
  val_fraction: 0.2
  seed: 0
  normalization: pooled
  qpos_normalization: pooled
  presence_flags: false
  cache_dir: null
model:
  observation: state
  cameras:
  - top
  hidden_dim: 256
  ff_dim: 1024
  nheads: 8
  enc_layers: 2
  cvae_layers: 2
  decoder_layers: 1
  chunk_size: 100
  latent_dim: 32
  dropout: 0.1
  qpos_dim: 14
  action_dim: 14
  env_state_dim: 14
  num_tasks: 1
  queries: positional
  heads: shared
  selection: prototype
  prototype: null
  prototype_detach: false
  prototype_input: memory
  backbone:
    name: resnet18
    weights: null
loss:
  recon: true
  recon_weight: 1.0
  kl: true
  kl_weight: 10.0
  kl_free_bits: 0.0
  latent: false
  latent_weight: 1.0
  symkl_weight: 1.0
  symkl_max: 10.0
  prototype: null
  prototype_weight: 1.0
  extra: []
train:
  steps: 12000
  epochs: 2000
  batch_size: 8
  lr: 0.0001
  lr_backbone: 0.0001
  weight_decay: 0.0001
  grad_clip: null
  lr_schedule: cosine
  warmup_steps: 200
  lr_min_ratio: 0.0
  ema: 0.998
  grad_method: sum
  grad_cosine_every: 0
  seed: 0
  device: auto
  log_every: 50
  val_every: 250
  ckpt_every: 250
  val_batches: 4
  eval_every: 1000
  eval_episodes: 10
  eval_max_steps: null
  eval_group: null
  rerun: file
  rerun_port: 9876
  compile: false
  amp: false
  channels_last: false
  num_threads: 1
  deterministic: true
