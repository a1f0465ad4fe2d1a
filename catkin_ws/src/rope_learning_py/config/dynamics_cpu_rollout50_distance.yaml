# train_dynamics --config, the last phase (3c) of the shipped models/dynamics_cpu.pt: from the
# phase-3b weights (--init, dynamics_cpu_rollout50.yaml), 50-step rollouts with the `distance`
# loss, the mean point distance itself: the average deviation that the evaluation reports, which
# the squared loss of the phases before weighs toward the largest errors.
model:
  model: bilstm
  preset: cpu
training:
  epochs: 6
  steps_per_epoch: 150
  batch_size: 32
  learning_rate: 0.0003
  rollout_steps: 50
  loss: distance
  validation_fraction: 0.1
  validation_horizon: 50
  seed: 1
  compile: true
