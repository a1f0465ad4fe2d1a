# train_dynamics --config, phase 1 of the shipped models/dynamics_cpu.pt (bi-LSTM, cpu preset):
# the paper's one-step loss. Phase 2 (dynamics_cpu_rollout.yaml) continues from it.
model:
  model: bilstm
  preset: cpu
training:
  epochs: 5
  batch_size: 512
  learning_rate: 0.01
  rollout_steps: 1
  loss: mse
  validation_fraction: 0.1
  seed: 0
  compile: true
