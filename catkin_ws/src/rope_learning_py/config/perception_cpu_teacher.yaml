# train_perception --config, phase 2 after models/perception_cpu.pt (measured, not shipped: see
# results/perception, "Tracking mode"): from the phase-1 weights (--init,
# perception_cpu.yaml), the refinement steps are also trained from the
# true chain moved by up to 6 cm (refine_teacher_sigma_m), besides the coarse head's own chain, so
# that they correct a coarse chain they are given (the tracking mode) instead of undoing the
# coarse head's typical errors.
model:
  kind: coarse_to_fine
  preset: cpu
training:
  epochs: 3
  batch_size: 32
  learning_rate: 0.0003
  validation_shards: 1
  seed: 1
  refine_teacher_sigma_m: 0.06
  refine_teacher_weight: 1.0
