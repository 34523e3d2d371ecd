builtin_version: 3
motions:
- file: walk_cmu_143_11.npz
  weight: 1.0
- file: walk_amp_humanoid_walk.npz
  weight: 1.0
- file: walk_amp_humanoid_run.npz
  weight: 1.0
- file: idle_cmu_143_11.npz
  weight: 1.0
- file: idle_cmu_79_25.npz
  weight: 1.0
- file: sit_cmu_143_18.npz
  weight: 1.5
- file: sit_cmu_75_18.npz
  weight: 1.5
- file: lie_cmu_77_18_reversed.npz
  weight: 1.0
- file: lie_deepmimic_getup_reversed.npz
  weight: 1.0
- file: carry_cmu_143_11.npz
  weight: 1.5
- file: carry_cmu_115_06.npz
  weight: 1.5
- file: carry_cmu_79_25.npz
  weight: 1.5
- file: lie_bed_0.50.npz
  weight: 1.0
- file: lie_sofa_0.43.npz
  weight: 1.0
- file: sit_sofa_0.43.npz
  weight: 1.0
