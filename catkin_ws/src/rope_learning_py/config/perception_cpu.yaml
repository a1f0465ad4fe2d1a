# train_perception --config for the shipped models/perception_c2f_cpu.pt (coarse-to-fine, cpu preset;
# shipped as perception_cpu.pt before the dense coarse stage, perception_dense_cpu.yaml),
# trained on 10 000 plain images (data/perception.h5: 11 shard files of 1 000, the last validates).
model:
  kind: coarse_to_fine
  preset: cpu
training:
  epochs: 26
  batch_size: 32
  learning_rate: 0.001
  validation_shards: 1
  seed: 0
