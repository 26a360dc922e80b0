# The quickstart's default (`maeact quickstart`): a working MAE-ACT U+K+H policy in minutes on a 2-core CPU.
# State-only (no rendering in training), D 128 (`capacity_128.yaml`: half the mini's width, for speed), a shorter
# chunk (C 50: a smaller decoder, ~1 s of motion), lr 3e-4 with warm-up + cosine decay and a weight EMA for a
# stable last checkpoint, 2000 steps.
# Measured (30 demonstrations per task, 10 TE episodes per task): transfer cube 0.6, insertion 0.1; at lr 1e-4,
# 1500 steps and 20 demonstrations transfer cube was 0.2.
model:
  chunk_size: 50
train:
  steps: 2000
  lr: 3.0e-4
  lr_schedule: cosine
  warmup_steps: 100
  ema: 0.995
  val_every: 500
  ckpt_every: 500
