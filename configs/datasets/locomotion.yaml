# Locomotion only (walk + idle) from the built-in real-mocap dataset: the AMP imitation check of issue 12.
motions:
  - file: ../../physhsi/data/motions/walk_cmu_143_11.npz
  - file: ../../physhsi/data/motions/walk_amp_humanoid_walk.npz
  - file: ../../physhsi/data/motions/walk_amp_humanoid_run.npz
    weight: 0.5
  - file: ../../physhsi/data/motions/idle_cmu_143_11.npz
  - file: ../../physhsi/data/motions/idle_cmu_79_25.npz
