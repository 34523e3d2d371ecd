# The CUDA learner of the compose local cluster (deploy/docker-compose.gpu.yml). Identical to
# configs/compose.yaml except learner.device; tests/unit/test_deploy_compose.py keeps the two in step.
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
  device: cuda
  run_dir: /runs/compose
  checkpoint_every_updates: 10
service:
  grpc_port: 50051
  status_port: 8080
  redis_url: redis://redis:6379/0
