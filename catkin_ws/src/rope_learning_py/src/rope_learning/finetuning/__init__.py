"""Self-supervised finetuning of the perception network on unlabelled images (paper
Algorithm 1): data, objective, training."""
