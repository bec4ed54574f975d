# The preset of the shipped policy: the paper's structure (per primitive a colour and a depth
# trunk, concatenation, two BN-ReLU-conv blocks, bilinear upsampling, 36 rotations in one batch)
# with a four-layer dilated FCN trunk at stride 4: 40 x 40 cells of 1.6 cm, each seeing 22 cm.
# Trainable on a 2-core CPU (docs/experiments/README.md gives the measurements behind it). Mirrors
# pushgrasp.learning.config.ModelConfig.
name: compact
trunk: light
pretrained_weights: null
trunk_scale: 0.5           # 4 mm/pixel, padded to 160 x 160
trunk_stride: 4            # 40 x 40 trunk grid (1.6 cm cells)
light_channels: [16, 32, 32, 32]
light_dilations: [1, 1, 2, 4]   # receptive field 55 canvas pixels = 22 cm
head_channels: 32
batchnorm: per_image
num_rotations: 36
rotation_chunk: 36
device: auto
precision: auto
channels_last: auto
