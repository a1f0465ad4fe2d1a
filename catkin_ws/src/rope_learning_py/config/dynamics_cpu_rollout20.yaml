# train_dynamics --config, phase 3a of the shipped models/dynamics_cpu.pt: from the phase-2 weights
# (--init, dynamics_cpu_rollout.yaml), the loss over 20-step open-loop rollouts through the
# recorded actions (phase 3b, dynamics_cpu_rollout50.yaml, goes on to 50 steps).
model:
  model: bilstm
  preset: cpu
training:
  epochs: 10
  steps_per_epoch: 150
  batch_size: 64
  learning_rate: 0.001
  rollout_steps: 20
  loss: mse
  validation_fraction: 0.1
  validation_horizon: 50
  seed: 0
  compile: true
