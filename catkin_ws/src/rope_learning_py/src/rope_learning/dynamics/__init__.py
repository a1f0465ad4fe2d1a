"""The rope dynamics models (paper Sec. III-C): the bi-LSTM and its baselines, data, training,
batched rollouts and evaluation."""
