# CPU scale of any row (REFERENCE.md calibration): state-only tokens [latent, qpos, object state], D 128,
# FF 512, 2 encoder + 2 CVAE layers, 1 decoder layer, C 100, batch 8, AdamW lr 1e-4, 4000 steps
# (~6 min for one task, ~16 min for two, on a 2-core CPU).
model:
  observation: state
  hidden_dim: 128
  ff_dim: 512
  enc_layers: 2
  cvae_layers: 2
  decoder_layers: 1
  chunk_size: 100
train:
  steps: 4000
  batch_size: 8
  lr: 1.0e-4
  lr_backbone: 1.0e-4
  log_every: 50
  val_every: 250
  ckpt_every: 250
  val_batches: 4
  # One thread: at this size the second OpenMP thread gains little on a quiet 2-core CPU and, when the other
  # core is busy, spin-waits it into a 5-7x slowdown (bench/train.py). train.num_threads=null restores torch's.
  num_threads: 1
