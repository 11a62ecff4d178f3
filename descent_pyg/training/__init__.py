"""Training, checkpoints, distributed helpers and evaluation."""
