# train_dynamics --config, phase 2 of the shipped models/dynamics_cpu.pt: from the phase-1 weights
# (--init), the multi-step loss over 6-step open-loop rollouts through the recorded actions, which
# teaches the model to stay on track when it is fed its own predictions (the planner's use).
model:
  model: bilstm
  preset: cpu
training:
  epochs: 8
  steps_per_epoch: 250
  batch_size: 96
  learning_rate: 0.003
  rollout_steps: 6
  loss: mse
  validation_fraction: 0.1
  seed: 0
  compile: true
