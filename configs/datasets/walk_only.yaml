# Walking only (no idle clips) from the built-in real-mocap dataset: with idle clips in the demos,
# standing still is as demo-like as walking, and AMP imitation learned to stand (docs/results.md).
motions:
  - file: ../../physhsi/data/motions/walk_cmu_143_11.npz
  - file: ../../physhsi/data/motions/walk_amp_humanoid_walk.npz
  - file: ../../physhsi/data/motions/walk_amp_humanoid_run.npz
    weight: 0.5
