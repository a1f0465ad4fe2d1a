# train_dynamics --config, phase 3b of the shipped models/dynamics_cpu.pt: from the phase-3a weights
# (--init, dynamics_cpu_rollout20.yaml), the loss over 50-step open-loop rollouts through the
# recorded actions, the horizon the evaluation reports (phase 3c,
# dynamics_cpu_rollout50_distance.yaml, follows).
model:
  model: bilstm
  preset: cpu
training:
  epochs: 8
  steps_per_epoch: 150
  batch_size: 32
  learning_rate: 0.0005
  rollout_steps: 50
  loss: mse
  validation_fraction: 0.1
  validation_horizon: 50
  seed: 0
  compile: true
