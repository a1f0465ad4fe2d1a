"""What every training and evaluation tool shares: checkpoints, resumable runs and their cards,
the command-line contract."""
