base: [act_separate_transfer_cube.yaml, ../_base/mini_images.yaml]
name: mini/act_separate_transfer_cube_images
description: "ACT (Separate) on transfer cube - CPU mini with 60x80 top-camera images (ResNet18, D 64, 2000 steps)"
