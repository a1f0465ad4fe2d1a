"""The coarse-to-fine perception network (paper Sec. III-A): model, data, losses, training,
inference and metrics."""
