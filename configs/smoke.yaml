# Tiny, fast settings for tests and smoke runs: small networks, few envs, short fragments.
name: smoke
task:
  name: sit
  episode_seconds: 2.0
scene:
  train_instances: 8
ppo:
  policy_hidden: [32, 32]
  value_hidden: [32, 32]
  horizon: 8
  minibatch_size: 64
  epochs: 2
  batch_samples: 128
amp:
  disc_hidden: [32, 32]
  demo_batch_size: 64
  disc_minibatch_size: 64
  replay_size: 1024
actors:
  num_actors: 1
  envs_per_actor: 2
learner:
  run_dir: runs/smoke
  checkpoint_every_updates: 2
service:
  grpc_port: 0
  status_port: 0
