# train_dynamics --config, phase 3 of the shipped models/dynamics_cpu.pt: from the phase-2 weights
# (--init, dynamics_cpu_rollout.yaml) continued first with 20-step rollouts
# (dynamics_cpu_rollout20.yaml), then with this: the loss over 50-step open-loop rollouts through
# the recorded actions, the horizon the evaluation reports.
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
