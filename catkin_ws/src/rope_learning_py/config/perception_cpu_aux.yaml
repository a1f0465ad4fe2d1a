# train_perception --config for the coarse-to-fine cpu network with the auxiliary dense head
# (aux_head: the rope's cells and the place along the rope on block 3), a second convolution in
# blocks 4 and 5, batch 16; trained on 10 000 plain images (data/perception.h5: 11 shard files of
# 1 000, the last validates). The pilots that chose these settings and the full run's results
# (measured, not shipped: 0.0452 m test RMS against the shipped 0.0467 m): results/perception.
model:
  kind: coarse_to_fine
  preset: cpu
  convs: [1, 1, 1, 2, 2]
  aux_head: true
training:
  epochs: 18
  batch_size: 16
  learning_rate: 0.001
  validation_shards: 1
  seed: 0
  aux_weight: 0.05
