base: [mae_act_ukh.yaml, _base/mini.yaml, _base/capacity_128.yaml, _base/quickstart.yaml]
name: quickstart
description: "MAE-ACT U+K+H, state-only, D 128, C 50, lr 3e-4 cosine + EMA, 2000 steps - the quickstart's policy (minutes on a CPU)"
