# train_perception --config for models/perception_cpu.pt: the dense coarse stage (model kind
# dense), both heads on one U-Net: the trace maps (the rope's mask, ends, direction and place along
# the rope at 112 x 112 cells) and 33 DSNT heatmaps at 56 x 56 cells (perception.dense,
# perception.trace). Trained on the 10 000 plain renders of data/perception.h5 (its last shard
# validates) and, with --extra-data, the 6 000 real-domain renders of data/perception_real.h5.
# Wider than the pilots (perception_dense_*_pilot.yaml) at the coarse levels, where the ordering
# along the rope is decided from the whole image.
model:
  kind: dense
  preset: cpu
  dense_head: both
  dsnt_points: 33
  widths: [16, 32, 64, 128, 192]
  encoder_convs: [1, 1, 2, 2, 2]
training:
  epochs: 10
  batch_size: 32
  learning_rate: 0.001
  validation_shards: 1
  validation_images: 500
  seed: 0
