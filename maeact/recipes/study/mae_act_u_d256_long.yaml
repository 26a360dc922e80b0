base: [../mini/mae_act_u.yaml, ../_base/capacity_256.yaml, ../_base/stable.yaml, ../_base/long.yaml]
name: study/mae_act_u_d256_long
description: "MAE-ACT U - mixture of expert queries, shared head, no K - D 256 study scale, 12000 steps (which mechanism keeps insertion: U+K+H without K and H)"
# bf16 autocast: it learns the same as fp32 for a two-task state-only row (results/fastpath-state: 100 episodes
# per cell within each other's intervals, curves on top of each other) and takes ~0.8x the time, which lets a
# 12000-step row finish inside one 3-hour session. The U+K+H row it is compared with trained in fp32.
train:
  amp: true
