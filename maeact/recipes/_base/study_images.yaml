# The study's image variant (issue 9): a row's state-only configuration with the top camera instead of object
# poses, frames resized to 60x80 when the cache is built (a 2x3 ResNet18 feature map). The episodes are rendered
# at 120x160 (4x fewer pixels than the reference's 480x640, so evaluation renders at that size too and a rollout
# step costs the policy, not the renderer) into their own root, beside the state-only data:
#   maeact collect --task insertion --episodes 50 --image-size 120x160 --no-shadows --out data/images_120x160/sim_insertion_scripted
#   maeact collect --task transfer_cube --episodes 50 --image-size 120x160 --no-shadows --out data/images_120x160/sim_transfer_cube_scripted
data:
  root: data/images_120x160
  image_size: [60, 80]
model:
  observation: images
