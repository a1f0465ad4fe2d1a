# train_perception --config, pilot (a) of the dense coarse stage: segment and trace (mask, end and
# direction maps at 112 x 112 cells, traced by perception.trace), the same data, network and
# wall-clock budget as perception_dense_dsnt_pilot.yaml (one thread each, side by side).
model:
  kind: dense
  preset: cpu
  dense_head: trace
training:
  epochs: 5
  batch_size: 32
  learning_rate: 0.001
  validation_shards: 1
  validation_images: 300
  seed: 0
