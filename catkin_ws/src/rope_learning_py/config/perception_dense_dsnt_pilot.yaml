# train_perception --config, pilot (b) of the dense coarse stage: dense coordinate heads (17 DSNT
# heatmaps at 56 x 56 cells, the direction-agnostic point loss), the same data, network and
# wall-clock budget as perception_dense_trace_pilot.yaml (one thread each, side by side).
model:
  kind: dense
  preset: cpu
  dense_head: dsnt
  dsnt_points: 17
training:
  epochs: 5
  batch_size: 32
  learning_rate: 0.001
  validation_shards: 1
  validation_images: 300
  seed: 0
