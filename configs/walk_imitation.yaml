# AMP imitation alone (issue 12's external check): walk and idle clips, style reward only (task weight 0),
# reference-state and default starts. Done when the deterministic policy survives the full 10 s episode
# from >= 95% of 64 default starts and its video walks. Same networks, PPO, held std 0.03 and alive bonus
# as sit_cpu.yaml (without the bonus, leaning and falling out-earned standing: docs/results.md).
name: walk_imitation
task:
  name: sit  # any task: with task weight 0 only its observation layout matters
motion:
  dataset: configs/datasets/locomotion.yaml
env:
  rsi_prob: 0.8
amp:
  task_reward_weight: 0.0
  style_reward_weight: 1.0
  alive_bonus: 0.25
  disc_hidden: [256, 128]
  demo_batch_size: 512
  disc_minibatch_size: 2048
  replay_size: 100000
  demo_buffer_size: 50000
ppo:
  policy_hidden: [512, 256]
  value_hidden: [512, 256]
  learning_rate: 5.0e-5
  min_learning_rate: 1.0e-5
  max_learning_rate: 3.0e-4
  action_log_std: -3.5  # std 0.03, held
  action_log_std_final: -3.5
  horizon: 32
  minibatch_size: 2048
  epochs: 4
  batch_samples: 8192
  max_policy_lag: 2
actors:
  num_actors: 2
  envs_per_actor: 32
learner:
  run_dir: runs/walk_imitation
  checkpoint_every_updates: 10
  keep_checkpoints: 3
service:
  grpc_port: 0
  status_port: 0
