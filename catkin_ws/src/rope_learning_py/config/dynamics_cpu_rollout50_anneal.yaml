# train_dynamics --config, phase 3d: from the phase-3c weights (--init,
# dynamics_cpu_rollout50_distance.yaml), the same 50-step rollouts and `distance` loss at a third of
# the learning rate, twice as long, on other windows (seed 2): the learning-rate tail that phase 3c,
# still falling when its schedule ended, did not get. Kept only if the validation rollout improves.
model:
  model: bilstm
  preset: cpu
training:
  epochs: 12
  steps_per_epoch: 150
  batch_size: 32
  learning_rate: 0.0001
  rollout_steps: 50
  loss: distance
  validation_fraction: 0.1
  validation_horizon: 50
  seed: 2
  compile: true
