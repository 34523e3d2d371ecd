# The docker compose local cluster (docker-compose.yml): small networks and batches so a laptop-sized
# machine trains at a useful rate with a few actor containers. Mounted read-only at /configs.
name: compose
task:
  name: sit
scene:
  train_instances: 32
ppo:
  policy_hidden: [256, 256]
  value_hidden: [256, 256]
  horizon: 32
  minibatch_size: 1024
  epochs: 4
  batch_samples: 4096
amp:
  disc_hidden: [256, 256]
  demo_batch_size: 256
  disc_minibatch_size: 1024
  replay_size: 65536
actors:
  num_actors: 2
  envs_per_actor: 4
learner:
  device: cpu
  run_dir: /runs/compose
  checkpoint_every_updates: 10
service:
  grpc_port: 50051
  status_port: 8080
  redis_url: redis://redis:6379/0
