# The study's image variant (issue 9): a row's state-only configuration with the top camera instead of object
# poses, frames resized to 60x80 when the cache is built (a 2x3 ResNet18 feature map). The episodes are rendered
# at 120x160 (16x fewer pixels than the reference's 480x640 to store and resize; software GL renders a
# frame in about the same time at either size, results/bench/eval_breakdown.txt) into their own root, beside the
# state-only data, and evaluation renders at that size too:
#   maeact collect --task insertion --episodes 50 --image-size 120x160 --no-shadows --out data/images_120x160/sim_insertion_scripted
#   maeact collect --task transfer_cube --episodes 50 --image-size 120x160 --no-shadows --out data/images_120x160/sim_transfer_cube_scripted
# The rows take the 12000-step schedule (`long.yaml`) of the state-only rows the verdict rests on (at 3000 steps
# every unified row was still behind, and the cosine decay itself held them back). Selection rollouts every
# 2000 steps instead of 1000: an image episode costs ~16 s here, so 7 points x 10 episodes per task is ~40 min
# of a row's ~4 h (evaluation with temporal ensemble, and of last.pt, is most of the rest; without it an episode
# costs ~1.5 s, one rendered observation per chunk: results/bench/eval_chunked_lazy_render.txt).
data:
  root: data/images_120x160
  image_size: [60, 80]
model:
  observation: images
train:
  eval_every: 2000
