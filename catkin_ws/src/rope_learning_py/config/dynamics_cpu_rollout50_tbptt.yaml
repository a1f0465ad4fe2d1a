# train_dynamics --config: 50-step rollouts with the `distance` loss and truncated backpropagation
# (detach_every 10: the loss sees all 50 states the model drifts into, the gradients run back 10
# steps at most), from a model already trained on 20- and 50-step rollouts (--init). With full
# backpropagation through 50 steps the bi-LSTM's loss diverged at 5e-4 and swung by several mm
# at 3e-4 (results/dynamics).
model:
  model: bilstm
  preset: cpu
training:
  epochs: 10
  steps_per_epoch: 150
  batch_size: 32
  learning_rate: 0.0003
  rollout_steps: 50
  detach_every: 10
  loss: distance
  validation_fraction: 0.1
  validation_horizon: 50
  seed: 4
  compile: true
