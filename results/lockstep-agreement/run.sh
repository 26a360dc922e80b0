#!/usr/bin/env bash
# The lockstep agreement check (issue 58): one study checkpoint, the same 200 reported insertion episodes (seed
# groups 100000 and 200000, 100 each, with temporal ensemble) at G 8 and at G 1, then the comparison table.
set -euo pipefail
CK=runs/six-tasks-long/act_separate_insertion_six/seed0/best_success.pt
for G in 8 1; do
  /usr/bin/time -f "G $G wall %e s" maeact eval --ckpt $CK --tasks insertion --episodes 100 --seeds 2 \
    --temporal-ensemble on --group $G --workers 1 --out runs/lockstep-agreement/g$G
  cp runs/lockstep-agreement/g$G/eval.json results/lockstep-agreement/g$G/eval.json
done
python -m viz.eval_agreement results/lockstep-agreement/g{8,1}/eval.json > results/lockstep-agreement/agreement.md
