# The image variant at CPU scale: frames resized to 60x80 when the cache is built (a 2x3 ResNet18 feature map),
# D 64; everything else as the state-only mini part.
data:
  image_size: [60, 80]
model:
  observation: images
  hidden_dim: 64
  ff_dim: 256
train:
  steps: 2000
