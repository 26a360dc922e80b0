# bf16 autocast for a state-only row: it learns the same as fp32 for a two-task state-only row
# (results/precision-state: 100 episodes per cell within each other's intervals, curves on top of each other) and
# takes ~0.8x the time, which lets a 12000-step row finish inside one 3-hour session. `train.amp: auto` keeps
# state-only rows in fp32 (the second study's rows trained in fp32), so a row that wants bf16 takes this part.
train:
  amp: true
