# train_dynamics --config: the shipped models/dynamics_cpu.pt (bi-LSTM, cpu preset), about
# 30 minutes on 2 CPU cores for 2 700 training sequences (270 000 actions).
model:
  model: bilstm
  preset: cpu
training:
  epochs: 14
  batch_size: 512
  learning_rate: 0.003
  rollout_steps: 1
  validation_fraction: 0.1
  seed: 0
  compile: true
