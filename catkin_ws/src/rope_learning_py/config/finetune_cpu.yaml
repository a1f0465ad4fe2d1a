# finetune_perception --config for the finetuning experiments and models/perception_real_cpu.pt.
# Algorithm 1 with the paper's batch of 48 images (24 pairs), threshold from the best 10 % of the
# training samples before finetuning, relaxed by 0.98 after 2 epochs without more effective
# samples. The mode and the quantile are set per variant on the command line.
finetune:
  epochs: 3
  pairs_per_batch: 24
  learning_rate: 0.0002
  mode: curriculum_temporal
  quantile: 0.10
  relax_factor: 0.98
  relax_patience: 2
  temporal_weight: 0.01
  sigma_px: 2.0
  seed: 0
