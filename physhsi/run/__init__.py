"""Run directories: resolved config, metrics log and checkpoints of one training run."""
