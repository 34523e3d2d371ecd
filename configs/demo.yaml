# `make demo`: a few minutes of real training of the sit task on a laptop-class CPU (2 actors x 16 envs).
# Networks and batches are smaller than the paper's so that updates come every few seconds on 2 cores.
name: demo
task:
  name: sit
ppo:
  policy_hidden: [256, 128]
  value_hidden: [256, 128]
  learning_rate: 1.0e-4
  horizon: 32
  minibatch_size: 1024
  epochs: 4
  batch_samples: 2048
  max_policy_lag: 4
amp:
  disc_hidden: [256, 128]
  demo_batch_size: 512
  disc_minibatch_size: 1024
  replay_size: 20000
  demo_buffer_size: 20000
actors:
  num_actors: 2
  envs_per_actor: 16
learner:
  run_dir: runs/demo
  checkpoint_every_updates: 5
service:
  grpc_port: 0
  status_port: 8080
